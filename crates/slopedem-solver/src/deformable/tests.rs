//! Checks of the 25-point system against formulas computed here: mass and inertia, the
//! continuum strains under uniform face tractions, the self-weight sag the shape springs are
//! calibrated on, and a rigid turn that stores nothing.

use super::*;
use nalgebra::{DMatrix, DVector};

const N: usize = 3 * POINTS;

fn spec(young: f64, poisson: f64, indent: f64) -> DeformableSpec {
    DeformableSpec {
        young,
        poisson,
        indent,
    }
}

/// The stiffness matrix K (u ↦ −forces(u)), 75×75.
fn stiffness(bp: &BoxPoints) -> DMatrix<f64> {
    let mut k = DMatrix::zeros(N, N);
    let mut f = [[0.0; 3]; POINTS];
    for j in 0..POINTS {
        for c in 0..3 {
            let mut u = [[0.0; 3]; POINTS];
            u[j][c] = 1.0;
            bp.forces(&u, &mut f);
            for i in 0..POINTS {
                for r in 0..3 {
                    k[(3 * i + r, 3 * j + c)] = -f[i][r];
                }
            }
        }
    }
    k
}

/// Solves K·u = f with the six rigid modes removed (Σ m·u = 0, Σ m·X × u = 0) by Lagrange
/// multipliers.
fn solve_free(bp: &BoxPoints, load: &[[f64; 3]; POINTS]) -> [[f64; 3]; POINTS] {
    let k = stiffness(bp);
    let mut a = DMatrix::zeros(N + 6, N + 6);
    a.view_mut((0, 0), (N, N)).copy_from(&k);
    for i in 0..POINTS {
        let (m, x) = (bp.mass[i], bp.rest[i]);
        for c in 0..3 {
            // Translation c.
            a[(N + c, 3 * i + c)] = m;
            a[(3 * i + c, N + c)] = m;
        }
        // Rotation rows: (X × u)_r = X_s u_t − X_t u_s.
        for r in 0..3 {
            let (s, t) = ((r + 1) % 3, (r + 2) % 3);
            for (col, v) in [(t, m * x[s]), (s, -m * x[t])] {
                a[(N + 3 + r, 3 * i + col)] += v;
                a[(3 * i + col, N + 3 + r)] += v;
            }
        }
    }
    let mut b = DVector::zeros(N + 6);
    for i in 0..POINTS {
        for c in 0..3 {
            b[3 * i + c] = load[i][c];
        }
    }
    let x = a.lu().solve(&b).expect("the constrained system is regular");
    let mut u = [[0.0; 3]; POINTS];
    for i in 0..POINTS {
        for c in 0..3 {
            u[i][c] = x[3 * i + c];
        }
    }
    u
}

/// Uniform traction `t` (Pa, a vector) on the faces ±`axis`: each LP carries ±(A/4)·t.
fn face_traction(bp: &BoxPoints, axis: usize, t: [f64; 3], load: &mut [[f64; 3]; POINTS]) {
    for (f, side) in [(2 * axis, 1.0), (2 * axis + 1, -1.0)] {
        for k in 0..4 {
            for c in 0..3 {
                load[lp_index(f, k)][c] += side * 0.25 * bp.area[axis] * t[c];
            }
        }
    }
}

#[test]
fn masses_match_the_blocks_mass_and_inertia() {
    for eta in [0.0, 0.1, MAX_INDENT] {
        let size = [2.0, 1.0, 0.5];
        let rho = 2600.0;
        let bp = BoxPoints::new(size, rho, &spec(1e9, 0.25, eta));
        let m = rho * size[0] * size[1] * size[2];
        let total: f64 = bp.mass.iter().sum();
        assert!((total - m).abs() < 1e-12 * m, "η {eta}: {total} vs {m}");
        assert!(bp.mass.iter().all(|&x| x > 0.0), "η {eta}");
        for a in 0..3 {
            let second: f64 = bp
                .rest
                .iter()
                .zip(&bp.mass)
                .map(|(x, w)| w * x[a] * x[a])
                .sum();
            let want = m * size[a] * size[a] / 12.0;
            assert!((second - want).abs() < 1e-12 * want, "η {eta}, axis {a}");
        }
    }
}

#[test]
fn a_free_block_under_face_tractions_strains_as_the_continuum() {
    let (e, nu) = (2e9, 0.25);
    let g = e / (2.0 * (1.0 + nu));
    for eta in [0.0, 0.1] {
        let bp = BoxPoints::new([2.0, 1.0, 0.5], 2600.0, &spec(e, nu, eta));
        for axis in 0..3 {
            let sigma = 3e6;
            let mut load = [[0.0; 3]; POINTS];
            let mut t = [0.0; 3];
            t[axis] = sigma;
            face_traction(&bp, axis, t, &mut load);
            let eps = bp.strain(&solve_free(&bp, &load));
            for c in 0..3 {
                let want = if c == axis {
                    sigma / e
                } else {
                    -nu * sigma / e
                };
                let got = eps[c][c];
                assert!(
                    (got - want).abs() < 1e-9 * sigma / e,
                    "η {eta}, load {axis}, strain {c}: {got:e} vs {want:e}"
                );
            }
        }
        // Pure shear τ on the x and z faces: γ_xz = 2ε_xz = τ/G, nothing else.
        let tau = 1e6;
        let mut load = [[0.0; 3]; POINTS];
        face_traction(&bp, 0, [0.0, 0.0, tau], &mut load);
        face_traction(&bp, 2, [tau, 0.0, 0.0], &mut load);
        let eps = bp.strain(&solve_free(&bp, &load));
        let gamma = 2.0 * eps[0][2];
        assert!(
            (gamma - tau / g).abs() < 1e-9 * tau / g,
            "η {eta}: {gamma:e}"
        );
        for (a, b) in [(0, 0), (1, 1), (2, 2), (0, 1), (1, 2)] {
            assert!(eps[a][b].abs() < 1e-9 * tau / g, "η {eta}: ε{a}{b}");
        }
    }
}

#[test]
fn a_block_on_its_face_sags_under_its_own_weight_as_the_continuum() {
    // Resting on its −z LPs: the centroid sits ρg(L·ℓ/4 + ℓ²/8)/E below them (σ grows
    // linearly from the top, integrated from the LPs' plane to the centroid).
    let (e, rho, grav) = (1e9, 2600.0, 9.81);
    for eta in [0.0, 0.1] {
        let size = [1.5, 0.8, 1.0];
        let bp = BoxPoints::new(size, rho, &spec(e, 0.0, eta));
        let m = bp.total_mass();
        let mut load = [[0.0; 3]; POINTS];
        for (l, w) in load.iter_mut().zip(&bp.mass) {
            l[2] = -w * grav;
        }
        for k in 0..4 {
            load[lp_index(5, k)][2] += 0.25 * m * grav;
        }
        let u = solve_free(&bp, &load);
        let base: f64 = (0..4).map(|k| u[lp_index(5, k)][2]).sum::<f64>() / 4.0;
        let sag = base - u[0][2];
        let (l, ell) = (size[2], bp.span[2]);
        let want = rho * grav * (l * ell / 4.0 + ell * ell / 8.0) / e;
        assert!(
            (sag - want).abs() < 1e-9 * want,
            "η {eta}: {sag:e} vs {want:e}"
        );
    }
}

#[test]
fn strain_and_shape_springs_store_nothing_for_an_affine_rigid_motion() {
    let bp = BoxPoints::new([1.0, 2.0, 3.0], 2000.0, &spec(5e9, 0.3, 0.05));
    // An infinitesimal rotation plus a translation: u = t + ω × X.
    let (t, w) = ([1e-3, -2e-3, 5e-4], [2e-6, -1e-6, 3e-6]);
    let mut u = [[0.0; 3]; POINTS];
    for (p, x) in u.iter_mut().zip(&bp.rest) {
        *p = crate::dynamics::v3::add(t, crate::dynamics::v3::cross(w, *x));
    }
    let mut f = [[0.0; 3]; POINTS];
    let energy = bp.forces(&u, &mut f);
    let scale = 5e9 * 1e-6 * 6.0;
    assert!(energy.abs() < 1e-20 * scale, "{energy:e}");
    for fi in f {
        for c in fi {
            assert!(c.abs() < 1e-9 * scale, "{c:e}");
        }
    }
}

#[test]
fn the_row_bounds_cover_the_highest_internal_frequency() {
    let bp = BoxPoints::new([1.0, 1.0, 1.0], 2600.0, &spec(1e9, 0.2, 0.0));
    let k = stiffness(&bp);
    let mut mk = k.clone();
    for i in 0..N {
        for j in 0..N {
            mk[(i, j)] = k[(i, j)] / (bp.mass[i / 3] * bp.mass[j / 3]).sqrt();
        }
    }
    let sym = (mk.clone() + mk.transpose()) * 0.5;
    let lmax = sym.symmetric_eigenvalues().max();
    let bound = bp.row_bounds().into_iter().fold(0.0, f64::max);
    assert!(
        lmax <= bound * (1.0 + 1e-12),
        "λmax {lmax:e} > bound {bound:e}"
    );
    // K is symmetric (the springs have an energy).
    assert!((k.clone() - k.transpose()).abs().max() < 1e-6 * k.abs().max());
}
