//! Mass-proportional damping (contract `control.damping.mass`, seed eq. 1 with cβ = 0).
//!
//! The contract's per-block force −2ζ·sqrt(m·K)·v is applied with K the block's contact
//! stiffness as a 3×3 tensor: C = 2ζ·sqrt(m)·K^½ for translation and
//! C_r = 2ζ·I^½ (I^-½ K_r I^-½)^½ I^½ for rotation (K_r = Σ [r]×ᵀ k [r]× over the block's LPs).
//! Every pure translational or rotational mode of a block on its joints then decays as
//! exp(−ζ·ω·t) whatever its direction (vertical bounce on kn, sway on ks, torsion). The
//! matrices are formed once at set-up in the initial world frame (small displacements).
//!
//! The update is centred (trapezoidal in the damping term), second order, and does not lower
//! the stability limit: (M + hC/2)·v⁺ = (M − hC/2)·v⁻ + h·F, i.e. v⁺ = A·v⁻ + B·F.

use nalgebra::{Matrix3, SymmetricEigen};

/// Pre-computed centred-update matrices of one free block, row-major 3×3.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DampingMatrices {
    /// Translation, full step: v⁺ = at·v⁻ + bt·F.
    pub at: [f64; 9],
    /// See `at`.
    pub bt: [f64; 9],
    /// Rotation, full step: L⁺ = ar·L⁻ + br·M.
    pub ar: [f64; 9],
    /// See `ar`.
    pub br: [f64; 9],
    /// Translation, the opening half step.
    pub at_half: [f64; 9],
    /// See `at_half`.
    pub bt_half: [f64; 9],
    /// Rotation, the opening half step.
    pub ar_half: [f64; 9],
    /// See `ar_half`.
    pub br_half: [f64; 9],
}

fn to_rows(m: &Matrix3<f64>) -> [f64; 9] {
    let mut r = [0.0; 9];
    for i in 0..3 {
        for j in 0..3 {
            r[3 * i + j] = m[(i, j)];
        }
    }
    r
}

/// Square root of a symmetric positive semi-definite matrix (negative eigenvalues from
/// round-off are clamped to zero).
pub fn sqrtm_spd(m: &Matrix3<f64>) -> Matrix3<f64> {
    let sym = (m + m.transpose()) * 0.5;
    let e = SymmetricEigen::new(sym);
    let d = Matrix3::from_diagonal(&e.eigenvalues.map(|x| x.max(0.0).sqrt()));
    e.eigenvectors * d * e.eigenvectors.transpose()
}

/// Critical-damping matrices (translation, rotation) of a block with mass `m`, world inertia
/// `inertia`, contact stiffness tensors `kt`, `kr`, at damping ratio `zeta`.
pub fn critical_damping(
    m: f64,
    inertia: &Matrix3<f64>,
    kt: &Matrix3<f64>,
    kr: &Matrix3<f64>,
    zeta: f64,
) -> (Matrix3<f64>, Matrix3<f64>) {
    let ct = sqrtm_spd(kt) * (2.0 * zeta * m.sqrt());
    let ih = sqrtm_spd(inertia);
    let ih_inv = ih.try_inverse().unwrap_or_else(Matrix3::zeros);
    let cr = ih * sqrtm_spd(&(ih_inv * kr * ih_inv)) * ih * (2.0 * zeta);
    (ct, cr)
}

impl DampingMatrices {
    /// Builds the update matrices for time step `dt` (and dt/2 for the opening half step).
    /// Fails, naming the matrix, when M + hC/2 or E + hC/2·I⁻¹ has no finite inverse (a mass
    /// or inertia that vanishes; validation rejects such scenes first).
    pub fn new(
        m: f64,
        inertia: &Matrix3<f64>,
        kt: &Matrix3<f64>,
        kr: &Matrix3<f64>,
        zeta: f64,
        dt: f64,
    ) -> Result<Self, String> {
        let (ct, cr) = critical_damping(m, inertia, kt, kr, zeta);
        let e = Matrix3::identity();
        let inv_i = inertia.try_inverse().unwrap_or_else(Matrix3::zeros);
        let finite = |x: Matrix3<f64>, what: &str| {
            if x.iter().all(|v| v.is_finite()) {
                Ok(x)
            } else {
                Err(format!("{what} has no finite inverse (mass {m:e} kg)"))
            }
        };
        let trans = |h: f64| -> Result<_, String> {
            let lhs = (e * m + ct * (h / 2.0))
                .try_inverse()
                .ok_or_else(|| format!("M + hC/2 is singular (mass {m:e} kg)"))?;
            let lhs = finite(lhs, "M + hC/2")?;
            Ok((
                to_rows(&(lhs * (e * m - ct * (h / 2.0)))),
                to_rows(&(lhs * h)),
            ))
        };
        let rot = |h: f64| -> Result<_, String> {
            let g = cr * inv_i * (h / 2.0);
            let lhs = (e + g)
                .try_inverse()
                .ok_or_else(|| "E + hC/2·I⁻¹ is singular".to_string())?;
            let lhs = finite(lhs, "E + hC/2·I⁻¹")?;
            Ok((to_rows(&(lhs * (e - g))), to_rows(&(lhs * h))))
        };
        let (at, bt) = trans(dt)?;
        let (ar, br) = rot(dt)?;
        let (at_half, bt_half) = trans(dt / 2.0)?;
        let (ar_half, br_half) = rot(dt / 2.0)?;
        Ok(DampingMatrices {
            at,
            bt,
            ar,
            br,
            at_half,
            bt_half,
            ar_half,
            br_half,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_dimensional_case_is_the_contract_formula() {
        // Isotropic K: C = 2ζ·sqrt(m·K) on every axis.
        let m = 2600.0;
        let k = 1e10;
        let kt = Matrix3::identity() * k;
        let i = Matrix3::identity() * 433.0;
        let (ct, _) = critical_damping(m, &i, &kt, &kt, 0.05);
        assert!((ct[(0, 0)] - 2.0 * 0.05 * (m * k).sqrt()).abs() < 1e-6 * ct[(0, 0)]);
        assert!(ct[(0, 1)].abs() < 1e-9 * ct[(0, 0)]);
    }

    #[test]
    fn centred_update_matches_trapezoid() {
        // Scalar check: v⁺ = ((1 − c·h/2m)·v⁻ + h·F/m)/(1 + c·h/2m).
        let (m, k, zeta, h) = (10.0, 1000.0, 0.2, 1e-3);
        let kt = Matrix3::identity() * k;
        let i = Matrix3::identity();
        let d = DampingMatrices::new(m, &i, &kt, &kt, zeta, h).unwrap();
        let c = 2.0 * zeta * (m * k).sqrt();
        let a = (1.0 - c * h / (2.0 * m)) / (1.0 + c * h / (2.0 * m));
        let b = h / m / (1.0 + c * h / (2.0 * m));
        assert!((d.at[0] - a).abs() < 1e-14);
        assert!((d.bt[4] - b).abs() < 1e-14);
    }

    #[test]
    fn a_vanishing_mass_is_an_error_not_a_panic() {
        // A block of subnormal density: mass and inertia (almost) zero, no contact stiffness.
        for m in [0.0, 1e-320] {
            let i = Matrix3::identity() * m;
            let z = Matrix3::zeros();
            assert!(
                DampingMatrices::new(m, &i, &z, &z, 0.1, 1e-4).is_err(),
                "m = {m}"
            );
        }
    }
}
