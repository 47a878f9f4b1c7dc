//! Deformable blocks: the seed paper's BPEC model (section 3.2, Figs. 4, 5 and 7; contract 1.1
//! §7). A deformable box is a 25-point mass–spring system: its centroid and 24 lumped points
//! (LPs), four on each face at the midpoints of face centre → corner. Everything here is in the
//! box's own frame (axes along its edges, origin at its centroid) and knows nothing of the
//! step loop; `dynamics` turns each point into a body and calls [`BoxPoints::forces`] once per
//! step in the block's co-rotated frame ([`rotation`]). docs/deformable.md derives it all.
//!
//! - **Masses** ([`BoxPoints::new`]): the seed matches the rotational inertia about the
//!   centroid. By symmetry every LP gets the same mass m and the centroid the rest; the second
//!   moments Σ m·X_a² = M·L_a²/12 then hold on all three axes at once for any edge lengths,
//!   which gives m = M/(36·s²) with s = 1 − η the points' scale (LPs indented by η), and the
//!   centroid M − 24·m. That is M/36 and M/3 with the LPs on the faces, and needs
//!   s² ≥ 2/3 (η ≤ [`MAX_INDENT`]) for a centroid mass ≥ 0.
//! - **Strain springs**: six springs on the block's face-mean strain ε, the difference of the
//!   mean displacements of opposite faces' LPs over their distance ℓ_a = s·L_a (ε_ab the
//!   symmetric part), with the energy ½·A_a·ℓ_a·ε:C:ε of isotropic rock (E, ν). The force on
//!   an LP of face ±a is then ∓(A_a/4)·σ·e_a: its quarter of the face's traction. So a block
//!   under uniform face tractions deforms exactly as the continuum does (ε = C⁻¹σ: σ/E along
//!   the load, −ν·σ/E across it, γ = τ/G in shear), whatever the other springs.
//! - **Shape springs**: every point is tied, with per-axis stiffness k_c·m_i, to the affine
//!   field that best fits the displacements (mass-weighted least squares). They see no affine
//!   displacement, so they leave the strain springs' exactness alone, and they give the 63
//!   non-affine modes their stiffness. k_c = 36·E/(ρ·L_c²) puts the centroid of a block
//!   resting on a face under its own weight where the continuum's is (ρ·g·ℓ²/(8E) below the
//!   affine fit; docs/deformable.md), for any η.

// Tensor algebra over axis indices reads best as index loops.
#![allow(clippy::needless_range_loop)]

pub mod rotation;

use crate::scene::DeformableSpec;

/// Points of the system: the centroid and 24 LPs.
pub const POINTS: usize = 25;

/// Largest indentation η: 1 − sqrt(2/3) would leave the centroid no mass, so η stays a little
/// below it.
pub const MAX_INDENT: f64 = 0.18;

/// Face `f` (0 +x, 1 −x, 2 +y, 3 −y, 4 +z, 5 −z) of a box: its axis and its side.
pub fn face_axis(f: usize) -> (usize, f64) {
    (f / 2, if f.is_multiple_of(2) { 1.0 } else { -1.0 })
}

/// Point index of LP `k` (0..4) of face `f`.
pub fn lp_index(f: usize, k: usize) -> usize {
    1 + 4 * f + k
}

/// The box-frame position of LP `k` of face `f` of a box with edges `size`, on the face
/// (η = 0), m: ±L_a/2 along the face's axis and ±L_t/4, ±L_u/4 along the other two.
pub fn face_point(size: [f64; 3], f: usize, k: usize) -> [f64; 3] {
    let (a, side) = face_axis(f);
    let (t, u) = ((a + 1) % 3, (a + 2) % 3);
    let signs = [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)][k];
    let mut p = [0.0; 3];
    p[a] = side * 0.5 * size[a];
    p[t] = signs.0 * 0.25 * size[t];
    p[u] = signs.1 * 0.25 * size[u];
    p
}

/// A deformable block of the assembly: its box and its rock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeformableBox {
    /// Edge lengths, m.
    pub size: [f64; 3],
    /// Orientation of the box frame in the world (w, i, j, k).
    pub rotation: [f64; 4],
    /// The rock.
    pub spec: DeformableSpec,
}

/// The 25-point system of one deformable box, in its own frame.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxPoints {
    /// Rest positions, m: the centroid (0) and the LPs at s = 1 − η of their face positions.
    pub rest: [[f64; 3]; POINTS],
    /// Point masses, kg (index 0 the centroid).
    pub mass: [f64; POINTS],
    /// Edge lengths of the box, m.
    pub size: [f64; 3],
    /// Distance between the LP planes of opposite faces, s·L_a, m.
    pub span: [f64; 3],
    /// Face areas A_a = L_t·L_u, m².
    pub area: [f64; 3],
    /// Shape-spring stiffness per unit mass on each displacement component, k_c, 1/s².
    pub shape_k: [f64; 3],
    /// Lamé's λ, Pa.
    pub lambda: f64,
    /// Shear modulus G = μ = E/(2(1 + ν)), Pa.
    pub mu: f64,
    /// 1/Σ m·X_a², 1/(kg·m²).
    inv_second: [f64; 3],
    /// Total mass, kg.
    total: f64,
}

impl BoxPoints {
    /// The system of a box with edges `size` (m) and density `density` (kg/m³) of rock `spec`.
    pub fn new(size: [f64; 3], density: f64, spec: &DeformableSpec) -> BoxPoints {
        let s = 1.0 - spec.indent;
        let total = density * size[0] * size[1] * size[2];
        let m_lp = total / (36.0 * s * s);
        let mut rest = [[0.0; 3]; POINTS];
        let mut mass = [m_lp; POINTS];
        mass[0] = total - 24.0 * m_lp;
        for f in 0..6 {
            for k in 0..4 {
                rest[lp_index(f, k)] = face_point(size, f, k).map(|x| s * x);
            }
        }
        let mut second = [0.0; 3];
        for (x, m) in rest.iter().zip(&mass) {
            for a in 0..3 {
                second[a] += m * x[a] * x[a];
            }
        }
        let (e, nu) = (spec.young, spec.poisson);
        BoxPoints {
            rest,
            mass,
            size,
            span: size.map(|l| s * l),
            area: [size[1] * size[2], size[0] * size[2], size[0] * size[1]],
            shape_k: size.map(|l| 36.0 * e / (density * l * l)),
            lambda: e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu)),
            mu: e / (2.0 * (1.0 + nu)),
            inv_second: second.map(|x| 1.0 / x),
            total,
        }
    }

    /// The face-mean strain tensor of displacements `u` (box frame, m), symmetric 3×3.
    pub fn strain(&self, u: &[[f64; 3]; POINTS]) -> [[f64; 3]; 3] {
        let mut mean = [[0.0; 3]; 6];
        for (f, m) in mean.iter_mut().enumerate() {
            for k in 0..4 {
                let p = u[lp_index(f, k)];
                for c in 0..3 {
                    m[c] += 0.25 * p[c];
                }
            }
        }
        let mut d = [[0.0; 3]; 3];
        for a in 0..3 {
            for c in 0..3 {
                d[a][c] = (mean[2 * a][c] - mean[2 * a + 1][c]) / self.span[a];
            }
        }
        let mut e = [[0.0; 3]; 3];
        for a in 0..3 {
            for b in 0..3 {
                e[a][b] = 0.5 * (d[a][b] + d[b][a]);
            }
        }
        e
    }

    /// Stress σ = λ·tr(ε)·I + 2μ·ε, Pa.
    pub fn stress(&self, e: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
        let tr = e[0][0] + e[1][1] + e[2][2];
        let mut s = [[0.0; 3]; 3];
        for a in 0..3 {
            for b in 0..3 {
                s[a][b] = 2.0 * self.mu * e[a][b] + if a == b { self.lambda * tr } else { 0.0 };
            }
        }
        s
    }

    /// Internal forces `f` (N, box frame) of displacements `u` (m, box frame, from the rest
    /// positions): the strain springs and the shape springs (see the module docs). Returns the
    /// elastic energy stored in them, J.
    pub fn forces(&self, u: &[[f64; 3]; POINTS], f: &mut [[f64; 3]; POINTS]) -> f64 {
        let e = self.strain(u);
        let sig = self.stress(&e);
        let mut energy = 0.0;
        for a in 0..3 {
            for b in 0..3 {
                energy += 0.5 * self.area[0] * self.span[0] * sig[a][b] * e[a][b];
            }
        }
        // Shape springs: u − (t + H·X), the mass-weighted affine fit (Σ m·X = 0).
        let mut t = [0.0; 3];
        let mut h = [[0.0; 3]; 3];
        for ((p, x), m) in u.iter().zip(&self.rest).zip(&self.mass) {
            for c in 0..3 {
                t[c] += m * p[c];
                for a in 0..3 {
                    h[c][a] += m * p[c] * x[a];
                }
            }
        }
        for c in 0..3 {
            t[c] /= self.total;
            for a in 0..3 {
                h[c][a] *= self.inv_second[a];
            }
        }
        for i in 0..POINTS {
            let (x, m) = (self.rest[i], self.mass[i]);
            for c in 0..3 {
                let d = u[i][c] - t[c] - (h[c][0] * x[0] + h[c][1] * x[1] + h[c][2] * x[2]);
                f[i][c] = -self.shape_k[c] * m * d;
                energy += 0.5 * self.shape_k[c] * m * d * d;
            }
        }
        // Strain springs: an LP of face ±a carries ∓(A_a/4)·σ·e_a.
        for face in 0..6 {
            let (a, side) = face_axis(face);
            let q = -side * 0.25 * self.area[a];
            for k in 0..4 {
                let fi = &mut f[lp_index(face, k)];
                for c in 0..3 {
                    fi[c] += q * sig[c][a];
                }
            }
        }
        energy
    }

    /// The stiffness matrix's Gershgorin row bound of each point, Σ_j ‖K_ij‖_F / m_i, 1/s²
    /// (the internal springs' share of the time-step bound, seed section 4.3). ‖·‖_F of a
    /// 3×3 block does not change under rotation, so the bound holds in the co-rotated frame.
    pub fn row_bounds(&self) -> [f64; POINTS] {
        // K's column (j, c) is −forces(e_jc).
        let mut k = vec![[[0.0; 3]; POINTS]; 3 * POINTS];
        let mut f = [[0.0; 3]; POINTS];
        for j in 0..POINTS {
            for c in 0..3 {
                let mut u = [[0.0; 3]; POINTS];
                u[j][c] = 1.0;
                self.forces(&u, &mut f);
                k[3 * j + c] = f;
            }
        }
        let mut rows = [0.0; POINTS];
        for (i, row) in rows.iter_mut().enumerate() {
            for j in 0..POINTS {
                let mut fro = 0.0;
                for c in 0..3 {
                    for r in 0..3 {
                        fro += k[3 * j + c][i][r] * k[3 * j + c][i][r];
                    }
                }
                *row += fro.sqrt();
            }
            *row /= self.mass[i];
        }
        rows
    }

    /// The total mass, kg.
    pub fn total_mass(&self) -> f64 {
        self.total
    }
}

/// Strain tensor `e` (box frame) turned into the world frame by `r` (row-major), in the
/// contract's order [exx, eyy, ezz, eyz, exz, exy].
pub fn world_strain(r: &[f64; 9], e: &[[f64; 3]; 3]) -> [f64; 6] {
    let mut w = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            let mut s = 0.0;
            for a in 0..3 {
                for b in 0..3 {
                    s += r[3 * i + a] * e[a][b] * r[3 * j + b];
                }
            }
            w[i][j] = s;
        }
    }
    [w[0][0], w[1][1], w[2][2], w[1][2], w[0][2], w[0][1]]
}

#[cfg(test)]
mod tests;
