//! Tests of the static equilibrium: closed-form settlements, the kernel's own forces at the
//! settled state, unsupported bodies, singular systems, the shipped examples, and a timing
//! run on grid scenes (ignored by default).

use super::*;
use crate::dynamics::kernel::contact_pass;
use crate::dynamics::par::chunk_bounds;
use crate::dynamics::v3::{dot, mat_vec, sub};
use crate::dynamics::{build_model, Built, StrengthLoss};

const RHO: f64 = 2600.0;
const G: f64 = 9.81;
const KN: f64 = 1e10;
const KS: f64 = 4e9;

fn box_json(
    id: &str,
    fixed: bool,
    center: [f64; 3],
    size: [f64; 3],
    rot: Option<([f64; 3], f64)>,
) -> String {
    let rot = match rot {
        Some((a, d)) => format!(
            r#","rotation":{{"axis":[{},{},{}],"angle_deg":{}}}"#,
            a[0], a[1], a[2], d
        ),
        None => String::new(),
    };
    format!(
        r#"{{"id":"{id}","material":"rock","fixed":{fixed},"box":{{"center":[{:e},{:e},{:e}],"size":[{},{},{}]{rot}}}}}"#,
        center[0], center[1], center[2], size[0], size[1], size[2]
    )
}

fn scene_json(blocks: &[String], gravity: [f64; 3]) -> String {
    format!(
        r#"{{"version":1,"label":"equilibrium test","gravity":[{:e},{:e},{:e}],
        "materials":{{"rock":{{"density":{RHO}}}}},
        "joints":{{"default":{{"kn":{KN:e},"ks":{KS:e},"friction_deg":30,"cohesion":0.0,"tensile_strength":0.0}}}},
        "blocks":[{}],
        "control":{{"duration":1.0}}}}"#,
        gravity[0],
        gravity[1],
        gravity[2],
        blocks.join(",")
    )
}

fn build(json: &str) -> Built {
    let mut scene = crate::scene::parse_scene(json).expect("scene parses");
    let assembly = crate::assembly::assemble(&mut scene).expect("scene assembles");
    build_model(&scene, assembly, None).expect("model builds")
}

fn idx(b: &Built, id: &str) -> usize {
    b.model_index[b.ids.iter().position(|x| x == id).expect("id")]
}

/// Area-weighted mean LP relative displacement of contact `c` under the solution `eq`, and
/// the contact's (current) normal and total area.
fn mean_lp_displacement(m: &Model, eq: &Equilibrium, c: usize) -> ([f64; 3], [f64; 3], f64) {
    let (ia, ib) = (m.contacts.a[c] as usize, m.contacts.b[c] as usize);
    let get = |i: usize| {
        if i < m.blocks.n_free {
            (eq.displacement[i], eq.rotation[i])
        } else {
            ([0.0; 3], [0.0; 3])
        }
    };
    let ((ua, wa), (ub, wb)) = (get(ia), get(ib));
    let mut sum = [0.0; 3];
    let mut area = 0.0;
    for l in m.contacts.lp_start[c] as usize..m.contacts.lp_start[c + 1] as usize {
        let al = m.lps.area[l];
        if al <= 0.0 {
            continue;
        }
        let (ra, rb) = m.arms(c, l);
        let d = sub(
            crate::dynamics::v3::add(ua, cross(wa, ra)),
            crate::dynamics::v3::add(ub, cross(wb, rb)),
        );
        for k in 0..3 {
            sum[k] += al * d[k];
        }
        area += al;
    }
    (
        [sum[0] / area, sum[1] / area, sum[2] / area],
        m.normal(c),
        area,
    )
}

/// Net force and moment on every free block from the real contact kernel (one force pass
/// with no strength limit: cohesion and tensile strength made unreachable, no friction) plus
/// gravity.
fn kernel_net(m: &Model) -> Vec<[f64; 6]> {
    let mut k = m.clone();
    let n = k.lps.len();
    k.lps.cohesion = vec![1e100; n];
    k.lps.tension = vec![1e100; n];
    // No friction term: with tension in the Coulomb limit (c·A + tan φ·Fn, Fn < 0 in
    // tension) a huge tan φ would make a tensile LP weaker, not stronger.
    k.contacts.tan_phi.iter_mut().for_each(|t| *t = 0.0);
    let chunks = chunk_bounds(k.n_contacts(), 512);
    contact_pass::<true, true, false, false>(
        &k.blocks,
        &mut k.contacts,
        &mut k.lps,
        &chunks,
        0.0,
        StrengthLoss::Never,
    );
    let b = &k.blocks;
    (0..b.n_free)
        .map(|i| {
            let f0 = crate::dynamics::v3::scale(k.gravity, b.mass[i]);
            let mut acc = [f0[0], f0[1], f0[2], 0.0, 0.0, 0.0];
            for &e in &b.gather[b.gather_start[i] as usize..b.gather_start[i + 1] as usize] {
                let c = (e >> 1) as usize;
                let (f, mo) = if e & 1 == 1 {
                    (k.contacts.force[c], k.contacts.moment_b[c])
                } else {
                    (
                        crate::dynamics::v3::scale(k.contacts.force[c], -1.0),
                        k.contacts.moment_a[c],
                    )
                };
                for q in 0..3 {
                    acc[q] += f[q];
                    acc[3 + q] += mo[q];
                }
            }
            acc
        })
        .collect()
}

/// Asserts the kernel's net force (moment) on every supported free block is below
/// `tol`·W (`tol`·W·L).
fn assert_kernel_balanced(m: &Model, eq: &Equilibrium, tol: f64) {
    let net = kernel_net(m);
    let g = dot(m.gravity, m.gravity).sqrt();
    for (i, f) in net.iter().enumerate() {
        if eq.unsupported.contains(&i) {
            continue;
        }
        let w = m.blocks.mass[i] * g;
        let l = block_size(m, i);
        let fr = len3([f[0], f[1], f[2]]) / w;
        let mr = len3([f[3], f[4], f[5]]) / (w * l);
        // The kernel's gap is a difference of stored coordinates: it cannot resolve forces
        // below kn·A·ε·|x| (|x| the coordinates' size), however exact the state.
        let mut floor = 0.0;
        for &e in &m.blocks.gather
            [m.blocks.gather_start[i] as usize..m.blocks.gather_start[i + 1] as usize]
        {
            let c = (e >> 1) as usize;
            let (ia, ib) = (m.contacts.a[c] as usize, m.contacts.b[c] as usize);
            let x = len3(m.blocks.pos[ia]).max(len3(m.blocks.pos[ib])) + l;
            let area: f64 = (m.contacts.lp_start[c]..m.contacts.lp_start[c + 1])
                .map(|q| m.lps.area[q as usize])
                .sum();
            floor += 4.0 * f64::EPSILON * x * m.contacts.kn[c] * area / w;
        }
        let t = tol.max(floor);
        assert!(
            fr < t && mr < t,
            "block {i}: force {fr:e} W, moment {mr:e} W·L (round-off floor {floor:e})"
        );
    }
}

fn opts(method: MethodChoice) -> EquilibriumOptions {
    EquilibriumOptions {
        method,
        ..Default::default()
    }
}

#[test]
fn equilibrium_single_block_on_flat_base_settles_by_w_over_kn_a() {
    // A 2 × 1.5 × 0.8 block on a larger fixed base: contact area 3 m².
    let json = scene_json(
        &[
            box_json("base", true, [0.0, 0.0, -0.5], [6.0, 5.0, 1.0], None),
            box_json("b", false, [0.3, -0.2, 0.4], [2.0, 1.5, 0.8], None),
        ],
        [0.0, 0.0, -G],
    );
    let built = build(&json);
    let m = &built.model;
    let i = idx(&built, "b");
    let w = RHO * 2.0 * 1.5 * 0.8 * G;
    let expect = w / (KN * 3.0);
    for method in [MethodChoice::Cholesky, MethodChoice::Pcg] {
        let eq = solve_equilibrium(m, &StaticLoads::gravity(m), &opts(method)).unwrap();
        let u = eq.displacement[i];
        assert!(
            eq.residual < 1e-10,
            "{method:?}: residual {:e}",
            eq.residual
        );
        assert!(
            (-u[2] - expect).abs() < 1e-9 * expect,
            "{method:?}: {u:?} vs {expect:e}"
        );
        assert!(
            u[0].abs() < 1e-9 * expect && u[1].abs() < 1e-9 * expect,
            "{u:?}"
        );
        assert!(
            len3(eq.rotation[i]) * 2.0 < 1e-9 * expect,
            "{:?}",
            eq.rotation[i]
        );
        assert!(eq.unsupported.is_empty());
        assert_eq!(eq.unknowns, 6);
        assert!((eq.max_displacement - expect).abs() < 1e-6 * expect);
    }
    let auto = solve_equilibrium(m, &StaticLoads::gravity(m), &Default::default()).unwrap();
    assert_eq!(auto.method, Method::Cholesky);
    assert_eq!(auto.method.as_str(), "cholesky");
    let mut moved = m.clone();
    let eq = settle_equilibrium(&mut moved, &StaticLoads::gravity(m), &Default::default()).unwrap();
    assert!((moved.blocks.pos[i][2] - m.blocks.pos[i][2] + expect).abs() < 1e-9 * expect);
    assert_kernel_balanced(&moved, &eq, 1e-9);
}

#[test]
fn equilibrium_block_on_incline_matches_normal_and_shear_compliance() {
    let psi_deg: f64 = 25.0;
    let psi = psi_deg.to_radians();
    // Base and block both turned by ψ about y; the block sits on the base's upper face.
    let n = [psi.sin(), 0.0, psi.cos()];
    let c = [
        n[0] * 1.0 + 0.4 * psi.cos(),
        0.0,
        n[2] * 1.0 - 0.4 * psi.sin(),
    ];
    let json = scene_json(
        &[
            box_json(
                "base",
                true,
                [0.0; 3],
                [8.0, 4.0, 1.0],
                Some(([0.0, 1.0, 0.0], psi_deg)),
            ),
            box_json(
                "b",
                false,
                c,
                [1.0, 1.0, 1.0],
                Some(([0.0, 1.0, 0.0], psi_deg)),
            ),
        ],
        [0.0, 0.0, -G],
    );
    let built = build(&json);
    let m = &built.model;
    assert_eq!(m.n_contacts(), 1, "one contact face");
    let i = idx(&built, "b");
    let w = RHO * G;
    for method in [MethodChoice::Cholesky, MethodChoice::Pcg] {
        let eq = solve_equilibrium(m, &StaticLoads::gravity(m), &opts(method)).unwrap();
        assert!(
            eq.residual < 1e-10,
            "{method:?}: residual {:e}",
            eq.residual
        );
        let (d, nc, area) = mean_lp_displacement(m, &eq, 0);
        assert!((area - 1.0).abs() < 1e-9);
        let dn = dot(nc, d);
        let dt = len3(sub(d, crate::dynamics::v3::scale(nc, dn)));
        let (en, et) = (w * psi.cos() / (KN * area), w * psi.sin() / (KS * area));
        assert!(
            (dn - en).abs() < 1e-6 * en,
            "{method:?}: normal {dn:e} vs {en:e}"
        );
        assert!(
            (dt - et).abs() < 1e-6 * et,
            "{method:?}: shear {dt:e} vs {et:e}"
        );
        // The block moves down the slope (+x along the surface, −z).
        assert!(eq.displacement[i][0] > 0.0 && eq.displacement[i][2] < 0.0);
    }
    // Settled with the kernel-consistent corrections, the real force pass balances.
    let mut moved = m.clone();
    let eq = settle_equilibrium(&mut moved, &StaticLoads::gravity(m), &Default::default()).unwrap();
    assert!(eq.residual < 1e-10);
    assert!(eq.imbalance < 1e-10, "imbalance {:e}", eq.imbalance);
    assert_kernel_balanced(&moved, &eq, 1e-9);
    // The stored shear force of the LPs carries W·sinψ in total.
    let s: [f64; 3] = (0..moved.lps.len()).fold([0.0; 3], |acc, l| {
        [
            acc[0] + moved.lps.shear[0][l],
            acc[1] + moved.lps.shear[1][l],
            acc[2] + moved.lps.shear[2][l],
        ]
    });
    assert!((len3(s) - w * psi.sin()).abs() < 1e-6 * w);
    // Velocities are zero and the orientation stays a unit quaternion.
    assert_eq!(moved.blocks.vel[i], [0.0; 3]);
    let q = moved.blocks.quat[i];
    assert!((q.iter().map(|v| v * v).sum::<f64>() - 1.0).abs() < 1e-14);
    // The turn is consistent with the quaternions: turn·n0 is the rotated normal.
    let t = moved.blocks.turn[i];
    let n0 = mat_vec(&t, [0.0, 0.0, 1.0]);
    assert!((len3(n0) - 1.0).abs() < 1e-14);
}

#[test]
fn equilibrium_stack_of_five_compresses_each_interface_by_the_weight_above() {
    let mut blocks = vec![box_json(
        "ground",
        true,
        [0.0, 0.0, -0.5],
        [4.0, 4.0, 1.0],
        None,
    )];
    for k in 0..5 {
        blocks.push(box_json(
            &format!("s{k}"),
            false,
            [0.0, 0.0, 0.5 + k as f64],
            [1.0; 3],
            None,
        ));
    }
    let built = build(&scene_json(&blocks, [0.0, 0.0, -G]));
    let m = &built.model;
    assert_eq!(m.n_contacts(), 5);
    let w = RHO * G;
    let mut sols = Vec::new();
    for method in [MethodChoice::Cholesky, MethodChoice::Pcg] {
        let eq = solve_equilibrium(m, &StaticLoads::gravity(m), &opts(method)).unwrap();
        assert!(
            eq.residual < 1e-10,
            "{method:?}: residual {:e}",
            eq.residual
        );
        for c in 0..m.n_contacts() {
            let (d, n, area) = mean_lp_displacement(m, &eq, c);
            // Interface height: the lower block's top.
            let (ia, ib) = (m.contacts.a[c] as usize, m.contacts.b[c] as usize);
            let z = 0.5 * (m.blocks.pos[ia][2] + m.blocks.pos[ib][2]);
            let above = (4.5 - z).round();
            let expect = above * w / (KN * area);
            let dn = dot(n, d);
            assert!(
                (dn - expect).abs() < 1e-9 * expect,
                "{method:?} z {z}: {dn:e} vs {expect:e}"
            );
        }
        // The top block settles by the sum of the five compressions.
        let top = idx(&built, "s4");
        let total = (1..=5).map(|k| k as f64).sum::<f64>() * w / KN;
        assert!((-eq.displacement[top][2] - total).abs() < 1e-9 * total);
        sols.push(eq);
    }
    // The two methods agree.
    for i in 0..5 {
        let (a, b) = (sols[0].displacement[i], sols[1].displacement[i]);
        assert!(len3(sub(a, b)) < 1e-9 * len3(a));
    }
    let mut moved = m.clone();
    let eq = settle_equilibrium(&mut moved, &StaticLoads::gravity(m), &Default::default()).unwrap();
    assert_kernel_balanced(&moved, &eq, 1e-9);
}

#[test]
fn equilibrium_reports_a_floating_block_and_accepts_a_model_without_free_blocks() {
    let json = scene_json(
        &[
            box_json("base", true, [0.0, 0.0, -0.5], [4.0, 4.0, 1.0], None),
            box_json("on", false, [0.0, 0.0, 0.5], [1.0; 3], None),
            box_json("fly", false, [0.0, 0.0, 5.0], [1.0; 3], None),
            // Two blocks touching each other but nothing fixed.
            box_json("p1", false, [3.0, 3.0, 8.5], [1.0; 3], None),
            box_json("p2", false, [3.0, 3.0, 9.5], [1.0; 3], None),
        ],
        [0.0, 0.0, -G],
    );
    let built = build(&json);
    let m = &built.model;
    let mut moved = m.clone();
    let eq = settle_equilibrium(&mut moved, &StaticLoads::gravity(m), &Default::default()).unwrap();
    let mut expect = vec![idx(&built, "fly"), idx(&built, "p1"), idx(&built, "p2")];
    expect.sort();
    assert_eq!(eq.unsupported, expect);
    assert_eq!(eq.unknowns, 6);
    assert!(eq.residual < 1e-10);
    for &i in &expect {
        assert_eq!(
            moved.blocks.pos[i], m.blocks.pos[i],
            "unsupported block stays as given"
        );
        assert_eq!(eq.displacement[i], [0.0; 3]);
    }
    let on = idx(&built, "on");
    assert!(moved.blocks.pos[on][2] < m.blocks.pos[on][2]);

    // No free block at all (the scene validator refuses such a scene; the model may still
    // be empty): nothing to solve, no error.
    let mut m = Model {
        gravity: [0.0, 0.0, -G],
        ..Default::default()
    };
    let loads = StaticLoads::gravity(&m);
    let eq = settle_equilibrium(&mut m, &loads, &Default::default()).unwrap();
    assert_eq!(eq.unknowns, 0);
    assert_eq!(eq.residual, 0.0);
    assert!(eq.unsupported.is_empty());
    // No gravity: zero load, zero displacement.
    let built = build(&scene_json(
        &[
            box_json("base", true, [0.0, 0.0, -0.5], [4.0, 4.0, 1.0], None),
            box_json("on", false, [0.0, 0.0, 0.5], [1.0; 3], None),
        ],
        [0.0, 0.0, 0.0],
    ));
    let eq = solve_equilibrium(
        &built.model,
        &StaticLoads::gravity(&built.model),
        &Default::default(),
    )
    .unwrap();
    assert_eq!(eq.max_displacement, 0.0);
    assert_eq!(eq.residual, 0.0);
}

#[test]
fn equilibrium_detects_singular_systems_as_typed_errors() {
    let json = scene_json(
        &[
            box_json("base", true, [0.0, 0.0, -0.5], [4.0, 4.0, 1.0], None),
            box_json("on", false, [0.0, 0.0, 0.5], [1.0; 3], None),
            box_json("top", false, [0.0, 0.0, 1.5], [1.0; 3], None),
        ],
        [0.0, 0.0, -G],
    );
    let built = build(&json);
    // No shear stiffness anywhere: sliding is a mechanism.
    let mut m = built.model.clone();
    m.contacts.ks.iter_mut().for_each(|k| *k = 0.0);
    for method in [
        MethodChoice::Auto,
        MethodChoice::Cholesky,
        MethodChoice::Pcg,
    ] {
        let e = solve_equilibrium(&m, &StaticLoads::gravity(&m), &opts(method)).unwrap_err();
        assert!(matches!(e, EquilibriumError::SingularBlock { .. }), "{e}");
    }
    // A non-finite stiffness is reported, never a NaN solution.
    let mut m = built.model.clone();
    m.contacts.kn[0] = f64::NAN;
    let e = solve_equilibrium(&m, &StaticLoads::gravity(&m), &Default::default()).unwrap_err();
    assert!(
        matches!(
            e,
            EquilibriumError::NotFinite { .. } | EquilibriumError::SingularBlock { .. }
        ),
        "{e}"
    );
    // Loads of the wrong length.
    let e =
        solve_equilibrium(&built.model, &StaticLoads::zero(1), &Default::default()).unwrap_err();
    assert!(matches!(
        e,
        EquilibriumError::LoadsLength {
            expected: 2,
            got: 1
        }
    ));
}

#[test]
fn equilibrium_of_point_loads_through_the_load_interface() {
    // A horizontal force at the top edge of a block on a flat base: shear W_h/(ks·A) and a
    // tilt; the kernel balances the applied moment too.
    let built = build(&scene_json(
        &[
            box_json("base", true, [0.0, 0.0, -0.5], [4.0, 4.0, 1.0], None),
            box_json("b", false, [0.0, 0.0, 0.5], [1.0; 3], None),
        ],
        [0.0, 0.0, -G],
    ));
    let m = &built.model;
    let i = idx(&built, "b");
    let mut loads = StaticLoads::gravity(m);
    let h = 0.1 * RHO * G;
    loads.add_force(m, i, [h, 0.0, 0.0], Some([0.0, 0.0, 1.0]));
    let eq = solve_equilibrium(m, &loads, &Default::default()).unwrap();
    assert!(eq.residual < 1e-10);
    let (d, n, area) = mean_lp_displacement(m, &eq, 0);
    let dt = len3(sub(d, crate::dynamics::v3::scale(n, dot(n, d))));
    assert!((dt - h / (KS * area)).abs() < 1e-9 * dt);
    assert!(
        eq.rotation[i][1] > 0.0,
        "tips about +y: {:?}",
        eq.rotation[i]
    );
    let mut moved = m.clone();
    let eq = settle_equilibrium(&mut moved, &loads, &Default::default()).unwrap();
    let net = net_forces(&moved, &loads);
    let w = RHO * G;
    assert!(
        len3([net[i][0], net[i][1], net[i][2]]) < 1e-9 * w,
        "{:?}",
        net[i]
    );
    assert!(eq.imbalance < 1e-10, "imbalance {:e}", eq.imbalance);
}

#[test]
fn equilibrium_of_the_examples_has_a_small_residual() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples");
    let mut names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension().is_some_and(|x| x == "json")
                && !p.to_string_lossy().ends_with(".expect.json")
        })
        .collect();
    names.sort();
    assert!(names.len() >= 5);
    for p in names {
        let json = std::fs::read_to_string(&p).unwrap();
        if crate::scene::parse_scene(&json).unwrap().has_deformable() {
            // No equilibrium model of the internal springs: solve_equilibrium refuses them
            // (tested below), and such a scene starts at rest.
            continue;
        }
        let built = build(&json);
        let m = &built.model;
        let loads = StaticLoads::gravity(m);
        let eq = solve_equilibrium(m, &loads, &Default::default())
            .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        assert!(
            eq.residual < 1e-10,
            "{}: residual {:e}",
            p.display(),
            eq.residual
        );
        let pcg = solve_equilibrium(m, &loads, &opts(MethodChoice::Pcg))
            .unwrap_or_else(|e| panic!("{} (pcg): {e}", p.display()));
        assert!(
            pcg.residual < 1e-10,
            "{} (pcg): residual {:e}",
            p.display(),
            pcg.residual
        );
        let scale = eq.max_displacement.max(1e-300);
        for i in 0..m.blocks.n_free {
            let du = len3(sub(eq.displacement[i], pcg.displacement[i]));
            assert!(
                du < 1e-6 * scale,
                "{}: block {i} {du:e} vs {scale:e}",
                p.display()
            );
        }
        let mut moved = m.clone();
        let st = settle_equilibrium(&mut moved, &loads, &Default::default())
            .unwrap_or_else(|e| panic!("{} (settle): {e}", p.display()));
        // Slope scenes sit tens of metres from the origin: the kernel's round-off floor
        // (see assert_kernel_balanced) is above 1e-9 there.
        assert!(
            st.imbalance < 1e-8,
            "{}: imbalance {:e}",
            p.display(),
            st.imbalance
        );
        assert_kernel_balanced(&moved, &st, 1e-9);
        eprintln!(
            "{}: {} free ({} unsupported), {} contacts, {} {:.3} s, residual {:.2e}, max displacement {:.3e} m, {} corrections, imbalance {:.1e}",
            p.file_name().unwrap().to_string_lossy(),
            m.blocks.n_free,
            st.unsupported.len(),
            m.n_contacts(),
            st.method.as_str(),
            st.seconds,
            st.residual,
            st.max_displacement,
            st.corrections,
            st.imbalance
        );
    }
}

/// User + system CPU seconds of this process.
fn cpu_seconds() -> f64 {
    // SAFETY: getrusage only writes the struct it is given.
    let mut r: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: as above; RUSAGE_SELF is a valid target.
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut r) };
    let t = |v: libc::timeval| v.tv_sec as f64 + v.tv_usec as f64 * 1e-6;
    t(r.ru_utime) + t(r.ru_stime)
}

/// `bench grid`-style cube grids on a fixed base (unit cubes, ρ 2600, kn 1e10, ks 5e9):
/// prints set-up and solve times, method, residual and memory. Sizes from
/// `EQ_GRID` (comma-separated edge counts, default "10,30"); `EQ_METHOD` = auto|cholesky|pcg.
/// `cargo test --release -p slopedem-solver equilibrium_grid_timing -- --ignored --nocapture`
#[test]
#[ignore]
fn equilibrium_grid_timing() {
    let sizes: Vec<usize> = std::env::var("EQ_GRID")
        .unwrap_or_else(|_| "10,30".into())
        .split(',')
        .map(|s| s.trim().parse().unwrap())
        .collect();
    let method = match std::env::var("EQ_METHOD").as_deref() {
        Ok("cholesky") => MethodChoice::Cholesky,
        Ok("pcg") => MethodChoice::Pcg,
        _ => MethodChoice::Auto,
    };
    for n in sizes {
        let t0 = Instant::now();
        let mut blocks = vec![box_json(
            "base",
            true,
            [n as f64 / 2.0, n as f64 / 2.0, -0.5],
            [n as f64 + 2.0, n as f64 + 2.0, 1.0],
            None,
        )];
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    blocks.push(box_json(
                        &format!("g{i}_{j}_{k}"),
                        false,
                        [i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5],
                        [1.0; 3],
                        None,
                    ));
                }
            }
        }
        let json = scene_json(&blocks, [0.0, 0.0, -9.81]).replace(&format!("{KS:e}"), "5e9");
        drop(blocks);
        let mut scene = crate::scene::parse_scene(&json).unwrap();
        drop(json);
        let assembly = crate::assembly::assemble(&mut scene).unwrap();
        let built = crate::dynamics::build_model(&scene, assembly, None).unwrap();
        let setup = t0.elapsed().as_secs_f64();
        let mut m = built.model;
        drop(scene);
        let rss0 = crate::memory::rss_bytes();
        let loads = StaticLoads::gravity(&m);
        let cpu0 = cpu_seconds();
        let eq = settle_equilibrium(&mut m, &loads, &opts(method)).unwrap();
        let cpu = cpu_seconds() - cpu0;
        let peak = crate::memory::peak_rss_bytes();
        let (hb, hc, hl) = m.heap_bytes();
        eprintln!(
            "grid {n}^3: {} blocks, {} contacts, {} LPs; set-up {setup:.2} s; {} in {:.2} s wall, {cpu:.2} s CPU ({} PCG iterations, {} corrections), residual {:.2e}, imbalance {:.1e}, max displacement {:.4e} m; estimated factor {:.0} MB, factor {:.0} MB; model {:.0} MB, RSS before solve {:.0} MB, peak RSS {:.0} MB",
            m.blocks.n_free,
            m.n_contacts(),
            m.n_lps(),
            eq.method.as_str(),
            eq.seconds,
            eq.iterations,
            eq.corrections,
            eq.residual,
            eq.imbalance,
            eq.max_displacement,
            eq.estimated_factor_bytes as f64 / 1e6,
            eq.factor_values as f64 * 8.0 / 1e6,
            (hb + hc + hl) as f64 / 1e6,
            rss0 as f64 / 1e6,
            peak as f64 / 1e6
        );
        assert!(eq.residual < 1e-9);
    }
}

#[test]
fn a_deformable_model_is_refused_by_name() {
    let json = include_str!("../../../../../examples/deformable-column.json");
    let built = build(json);
    let loads = StaticLoads::gravity(&built.model);
    let e = solve_equilibrium(&built.model, &loads, &Default::default()).expect_err("refused");
    assert!(matches!(e, EquilibriumError::Deformable), "{e}");
}
