//! Joint stiffness and strength (seed paper section 4.1): the four ways a scene can give the
//! normal and shear stiffness of a joint, resolved to kn, ks per unit area (N/m³), and the
//! Mohr–Coulomb strength parameters used at every lumped point.

use crate::scene::JointSpec;

/// A joint's resolved properties, as the contact kernel uses them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLaw {
    /// Normal stiffness per unit area, N/m³.
    pub kn: f64,
    /// Shear stiffness per unit area, N/m³.
    pub ks: f64,
    /// tan φ.
    pub tan_phi: f64,
    /// Peak cohesion, Pa.
    pub cohesion: f64,
    /// Peak tensile strength, Pa.
    pub tensile_strength: f64,
    /// π1 = E/(L·Kn) (seed eq. 17) for the rock and infill forms.
    pub pi1: Option<f64>,
}

/// Which stiffness form a joint used.
pub fn stiffness_form(j: &JointSpec) -> &'static str {
    if j.wave.is_some() {
        "wave"
    } else if j.rock.is_some() {
        "rock"
    } else if j.infill.is_some() {
        "infill"
    } else {
        "direct"
    }
}

/// Series stiffness of intact rock and a joint, k_q = E·Kn/(L·Kn + E) (seed eq. 11), N/m³.
pub fn series_stiffness(young: f64, block_size: f64, joint_kn: f64) -> f64 {
    young * joint_kn / (block_size * joint_kn + young)
}

/// Normal stiffness from the P-wave velocity, Kn = vp²·ρ/L (seed eq. 14), N/m³.
pub fn wave_normal_stiffness(vp: f64, density: f64, block_size: f64) -> f64 {
    vp * vp * density / block_size
}

/// Shear stiffness from the S-wave velocity, Ks = 4·Gq/(3L) with Gq = ρ·vs² (seed eq. 15), N/m³.
pub fn wave_shear_stiffness(vs: f64, density: f64, block_size: f64) -> f64 {
    4.0 * density * vs * vs / (3.0 * block_size)
}

/// π1 of a soft infill, E·Tj/(Ej·L) (seed eq. 17).
pub fn infill_pi1(young: f64, infill_young: f64, infill_thickness: f64, block_size: f64) -> f64 {
    young * infill_thickness / (infill_young * block_size)
}

/// Stiffness through a soft infill: E_q = E/(1+π1) (eq. 17), k_q = E_q/L (eq. 18), N/m³.
pub fn infill_stiffness(young: f64, pi1: f64, block_size: f64) -> f64 {
    young / (1.0 + pi1) / block_size
}

impl JointLaw {
    /// Resolves a joint for a contact between blocks of mean density `density` (used only by
    /// the wave form, whose stiffness depends on the density of the blocks in contact).
    pub fn resolve(j: &JointSpec, density: f64) -> JointLaw {
        let (kn, ks, pi1) = if let Some(w) = &j.wave {
            (
                wave_normal_stiffness(w.vp, density, w.block_size),
                wave_shear_stiffness(w.vs, density, w.block_size),
                None,
            )
        } else if let Some(r) = &j.rock {
            let kq = series_stiffness(r.young, r.block_size, r.joint_kn);
            (
                kq,
                r.ks_ratio * kq,
                Some(r.young / (r.block_size * r.joint_kn)),
            )
        } else if let Some(f) = &j.infill {
            let pi1 = infill_pi1(f.young, f.infill_young, f.infill_thickness, f.block_size);
            let kq = infill_stiffness(f.young, pi1, f.block_size);
            (kq, f.ks_ratio * kq, Some(pi1))
        } else {
            (j.kn.unwrap_or(0.0), j.ks.unwrap_or(0.0), None)
        };
        JointLaw {
            kn,
            ks,
            tan_phi: j.friction_deg.to_radians().tan(),
            cohesion: j.cohesion,
            tensile_strength: j.tensile_strength,
            pi1,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rel(a: f64, b: f64) -> f64 {
        ((a - b) / b).abs()
    }

    #[test]
    fn series_stiffness_eq11_by_hand() {
        // E = 10 GPa, L = 2 m, Kn = 20 GPa/m: k = 10e9·20e9/(2·20e9 + 10e9) = 4e9 N/m³.
        assert!(rel(series_stiffness(10e9, 2.0, 20e9), 4.0e9) < 1e-12);
        // Rigid rock (E → ∞) gives Kn/… → E_q = L·Kn, k = Kn (eq. 12).
        assert!(rel(series_stiffness(1e30, 2.0, 20e9), 20e9) < 1e-9);
    }

    #[test]
    fn wave_stiffness_eq14_eq15_by_hand() {
        // vp = 3000 m/s, ρ = 2600, L = 2: Kn = 9e6·2600/2 = 1.17e10.
        assert!(rel(wave_normal_stiffness(3000.0, 2600.0, 2.0), 1.17e10) < 1e-12);
        // vs = 1500: Gq = 2600·2.25e6 = 5.85e9, Ks = 4·5.85e9/6 = 3.9e9.
        assert!(rel(wave_shear_stiffness(1500.0, 2600.0, 2.0), 3.9e9) < 1e-12);
    }

    #[test]
    fn infill_eq17_eq18_by_hand() {
        // E = 20 GPa, Ej = 100 MPa, Tj = 0.01 m, L = 2 m: π1 = 20e9·0.01/(1e8·2) = 1.
        let pi1 = infill_pi1(20e9, 1e8, 0.01, 2.0);
        assert!(rel(pi1, 1.0) < 1e-12);
        // E_q = 10 GPa, k = 5e9 N/m³.
        assert!(rel(infill_stiffness(20e9, pi1, 2.0), 5e9) < 1e-12);
    }

    #[test]
    fn resolve_reports_pi1_for_rock_form() {
        let j: JointSpec = serde_json::from_str(
            r#"{"friction_deg": 30, "rock": {"young": 10e9, "block_size": 2, "joint_kn": 20e9, "ks_ratio": 0.5}}"#,
        )
        .unwrap();
        let law = JointLaw::resolve(&j, 2600.0);
        assert!(rel(law.kn, 4e9) < 1e-12);
        assert!(rel(law.ks, 2e9) < 1e-12);
        // π1 = E/(L·Kn) = 10e9/(2·20e9) = 0.25
        assert!(rel(law.pi1.unwrap(), 0.25) < 1e-12);
        assert!(rel(law.tan_phi, 30f64.to_radians().tan()) < 1e-15);
        assert_eq!(stiffness_form(&j), "rock");
    }
}
