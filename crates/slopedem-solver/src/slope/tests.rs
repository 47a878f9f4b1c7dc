//! Tests of the slope form.

use super::profile::Frame;
use super::*;
use crate::scene::PairSpec;
use rand::SeedableRng;
use serde_json::{json, Value};
use std::collections::BTreeMap;

/// `diagnostics.generated` of `g` as JSON.
fn report(g: &Generated) -> Value {
    serde_json::to_value(&g.generated).expect("report serialises")
}

/// The block pairs of `g` as the scene form names them: ids and joint names (every test
/// scene has the same joints).
fn named_pairs(g: &Generated) -> Vec<PairSpec> {
    let sc = scene(slope_face());
    let names: Vec<&String> = sc.joints.keys().collect();
    g.pairs
        .iter()
        .map(|&((a, b), j)| PairSpec {
            a: g.ids[a].clone(),
            b: g.ids[b].clone(),
            joint: names[j as usize].clone(),
        })
        .collect()
}

/// Index of joint `name` in the test scene's joints (name order).
fn joint_of(sc: &Scene, name: &str) -> u32 {
    sc.joints.keys().position(|j| j == name).expect("joint") as u32
}

fn scene(slope: Value) -> Scene {
    let j = |phi: f64| json!({ "kn": 1e10, "ks": 5e9, "friction_deg": phi });
    let doc = json!({
        "version": 1,
        "gravity": [0.0, 0.0, -9.81],
        "materials": { "rock": { "density": 2600.0 } },
        "joints": { "default": j(30.0), "intact": j(45.0), "bedding": j(20.0), "fault": j(15.0),
                    "j1": j(25.0), "j2": j(26.0), "cross": j(30.0) },
        "slope": slope,
        "control": { "duration": 1.0 }
    });
    serde_json::from_value(doc).expect("scene")
}

fn slope_face() -> Value {
    json!({
        "domain": { "min": [0, 0, 0], "max": [60, 20, 40] },
        "surface": [[0, 40], [20, 40], [40, 10], [60, 10]],
        "material": "rock",
        "intact": "intact",
    })
}

fn with(mut base: Value, extra: Value) -> Value {
    for (k, v) in extra.as_object().unwrap() {
        base[k] = v.clone();
    }
    base
}

/// Rock cross-section of [`slope_face`] times its width.
const ROCK: f64 = (20.0 * 40.0 + 20.0 * 25.0 + 20.0 * 10.0) * 20.0;

fn volumes(g: &Generated) -> Vec<f64> {
    g.solids
        .iter()
        .map(|s| s.mass_properties().volume)
        .collect()
}

#[test]
fn single_daylighting_plane_gives_the_planar_sliding_block() {
    let t = 35f64.to_radians().tan();
    let xd = 20.0 + 20.0 / 1.5; // the plane daylights in the face at z = 20
                                // The domain ends at x = 45, before the (infinite) plane would cut the toe too.
    let mut short = slope_face();
    short["domain"]["max"][0] = json!(45.0);
    let rock = (20.0 * 40.0 + 20.0 * 25.0 + 5.0 * 10.0) * 20.0;
    let slope = with(
        short,
        json!({
            "planes": [ { "dip_deg": 35, "dip_direction_deg": 90, "through": [xd, 10, 20], "joint": "fault" } ],
            "fixed": { "bottom": true, "back": true, "sides": false },
        }),
    );
    let g = cut_blocks(&scene(slope.clone())).expect("generates");
    assert_eq!(g.solids.len(), 3);
    let free: Vec<usize> = (0..3).filter(|&i| !g.fixed[i]).collect();
    assert_eq!(free.len(), 1);
    let b = free[0];
    let xt = xd - 20.0 / t; // where the plane meets the crest
    let expect = 10.0 * (20.0 - xt) * 20.0;
    let v = volumes(&g);
    assert!(
        (v[b] - expect).abs() < 1e-9 * expect,
        "{} vs {expect}",
        v[b]
    );
    assert!((v.iter().sum::<f64>() - rock).abs() < 1e-9 * rock);
    // A triangular prism: the plane, the crest, the face and the two sides.
    assert_eq!(g.solids[b].faces.len(), 5);
    assert!(g.tags[b].contains(&Tag::Plane(0)));
    // Its only pair is across the fault.
    let named = named_pairs(&g);
    let pairs: Vec<&PairSpec> = named
        .iter()
        .filter(|p| p.a == g.ids[b] || p.b == g.ids[b])
        .collect();
    assert_eq!(pairs.len(), 1);
    assert_eq!(pairs[0].joint, "fault");
    assert_eq!(g.pairs.len(), 1, "the two fixed blocks make no pair");
    // With the sides fixed, it touches y = 0 and y = 20 and is fixed too.
    let fixed_sides = with(
        slope,
        json!({ "fixed": { "bottom": true, "back": true, "sides": true } }),
    );
    let g = cut_blocks(&scene(fixed_sides)).unwrap();
    assert!(g.fixed.iter().all(|&f| f));
    assert!(g
        .warnings
        .iter()
        .any(|w| w.contains("every generated block is fixed")));
}

#[test]
fn two_planes_and_a_slope_face_give_a_tetrahedral_wedge() {
    // 3DEC's sliding wedge: joints 40/130 and 60/220, their line of intersection trends
    // about 156°; the slope faces that way (x_azimuth_deg) so that the line daylights.
    let frame = Frame::new(160.0);
    let q = frame.to_world(Vec3::new(25.0, 0.0, 25.0)); // on the face, half way up
    let slope = json!({
        "domain": { "min": [0, -30, 0], "max": [60, 30, 40] },
        "surface": [[0, 40], [20, 40], [30, 10], [60, 10]],
        "material": "rock",
        "intact": "intact",
        "x_azimuth_deg": 160.0,
        "planes": [
            { "dip_deg": 40, "dip_direction_deg": 130, "through": [q.x, q.y, q.z], "joint": "j1" },
            { "dip_deg": 60, "dip_direction_deg": 220, "through": [q.x, q.y, q.z], "joint": "j2" }
        ],
    });
    let g = cut_blocks(&scene(slope)).expect("generates");
    let free: Vec<usize> = (0..g.solids.len()).filter(|&i| !g.fixed[i]).collect();
    assert_eq!(free.len(), 1, "one free block, the wedge");
    let w = &g.solids[free[0]];
    assert_eq!(w.vertices.len(), 4);
    assert_eq!(w.faces.len(), 4);
    // It rests on both joints, above both planes, with the line's daylight point a vertex.
    let named = named_pairs(&g);
    let mut joints: Vec<&str> = named
        .iter()
        .filter(|p| p.a == g.ids[free[0]] || p.b == g.ids[free[0]])
        .map(|p| p.joint.as_str())
        .collect();
    joints.sort();
    joints.dedup();
    assert_eq!(joints, vec!["j1", "j2"]);
    assert!(w.vertices.iter().any(|v| (v - q).norm() < 1e-9));
    let n1 = dip_normal(40.0, 130.0);
    let n2 = dip_normal(60.0, 220.0);
    for v in &w.vertices {
        assert!(n1.dot(&(v - q)) > -1e-9 && n2.dot(&(v - q)) > -1e-9);
    }
    let rock = (20.0 * 40.0 + 10.0 * 25.0 + 30.0 * 10.0) * 60.0;
    let total: f64 = volumes(&g).iter().sum();
    assert!((total - rock).abs() < 1e-9 * rock);
}

fn jointed() -> Value {
    with(
        slope_face(),
        json!({
            "joint_sets": [
                { "dip_deg": 35, "dip_direction_deg": 90, "spacing": 5.0, "joint": "bedding" },
                { "dip_deg": 80, "dip_direction_deg": 270, "spacing": 6.0, "origin": [1, 0, 0], "joint": "cross" },
                { "dip_deg": 70, "dip_direction_deg": 10, "spacing": 7.0, "origin": [0, 2, 0], "joint": "j1" }
            ],
            "planes": [ { "dip_deg": 60, "dip_direction_deg": 100, "through": [30, 10, 15], "joint": "fault" } ],
        }),
    )
}

#[test]
fn volumes_sum_to_the_rock_and_contacts_cover_every_internal_face() {
    let slope = with(
        jointed(),
        json!({ "min_block_volume": 0.0, "max_aspect_ratio": 1e12 }),
    );
    let g = cut_blocks(&scene(slope)).expect("generates");
    assert!(g.solids.len() > 300, "{} blocks", g.solids.len());
    assert_eq!(report(&g)["slivers"]["dropped"], 0);
    assert_eq!(report(&g)["degenerate_dropped"], 0);
    let total: f64 = volumes(&g).iter().sum();
    assert!((total - ROCK).abs() < 1e-9 * ROCK, "{total} vs {ROCK}");
    assert!((report(&g)["rock_volume"].as_f64().unwrap() - ROCK).abs() < 1e-9 * ROCK);
    // Every face between two blocks is covered by contact polygons: their areas sum to it.
    let mut covered: BTreeMap<(usize, usize), f64> = BTreeMap::new();
    for c in &g.contacts {
        *covered.entry((c.a, c.face_a)).or_default() += c.area;
        *covered.entry((c.b, c.face_b)).or_default() += c.area;
        assert!(
            c.gap.abs() < 1e-9,
            "generated faces are coplanar: gap {}",
            c.gap
        );
    }
    let mut internal = 0;
    for (b, s) in g.solids.iter().enumerate() {
        for f in 0..s.faces.len() {
            if matches!(g.tags[b][f], Tag::Set(..) | Tag::Plane(_) | Tag::Intact) {
                internal += 1;
                let area = s.face_area(f);
                let got = covered.get(&(b, f)).copied().unwrap_or(0.0);
                assert!(
                    (got - area).abs() <= 1e-6 * area.max(1.0),
                    "block {b} face {f}: {got} of {area}"
                );
            }
        }
    }
    assert!(internal > 1000);
    // Every contact has the joint of its plane.
    let sc = scene(jointed());
    for (c, &j) in g.contacts.iter().zip(&g.joints) {
        let want = match g.tags[c.a][c.face_a] {
            Tag::Set(0, _) => "bedding",
            Tag::Set(1, _) => "cross",
            Tag::Set(2, _) => "j1",
            Tag::Plane(0) => "fault",
            Tag::Intact => "intact",
            t => panic!("contact on a {t:?} face"),
        };
        assert_eq!(j, joint_of(&sc, want));
    }
    // Fixed flags follow the boundaries (back is x = 0, under the crest).
    for (b, t) in g.tags.iter().enumerate() {
        let on = t
            .iter()
            .any(|t| matches!(t, Tag::Bottom | Tag::XMin | Tag::YMin | Tag::YMax));
        assert_eq!(g.fixed[b], on);
    }
    assert!(g.fixed.iter().any(|f| !f));
    // The generated blocks pass the scene's polyhedron checks, and rebuilding one from its
    // own vertex and face lists (what an explicit polyhedron block goes through) gives it back.
    let a = generate(&sc).unwrap();
    let gen = serde_json::to_value(&a.slope.as_ref().unwrap().generated).unwrap();
    assert_eq!(gen["blocks"].as_u64().unwrap() as usize, a.polyhedra.len());
    assert!(gen["pairs"].as_u64().unwrap() > 0);
    for p in &a.polyhedra {
        let v = p.vertices.clone();
        let faces = p.faces.iter().map(|f| f.vertices.to_vec()).collect();
        let rebuilt = ConvexPolyhedron::new(v, faces).expect("valid block");
        assert_eq!(&rebuilt, p);
    }
}

#[test]
fn persistence_is_seeded_and_realised() {
    let make = |seed: u64| {
        with(
            slope_face(),
            json!({
                "seed": seed,
                "joint_sets": [
                    { "dip_deg": 35, "dip_direction_deg": 90, "spacing": 3.0, "persistence": 0.4, "joint": "bedding" },
                    { "dip_deg": 90, "dip_direction_deg": 0, "spacing": 4.0, "joint": "cross" }
                ],
            }),
        )
    };
    let a = cut_blocks(&scene(make(7))).unwrap();
    let b = cut_blocks(&scene(make(7))).unwrap();
    let c = cut_blocks(&scene(make(8))).unwrap();
    assert_eq!(a.joints, b.joints);
    assert_eq!(a.pairs, b.pairs);
    assert_ne!(a.joints, c.joints);
    let p = &report(&a)["persistence"][0];
    let faces = p["faces"].as_u64().unwrap();
    let joints = p["joint_faces"].as_u64().unwrap();
    assert!(faces > 100);
    let realised = p["realised"].as_f64().unwrap();
    assert!((realised - joints as f64 / faces as f64).abs() < 1e-12);
    assert!((realised - 0.4).abs() < 0.1, "realised {realised}");
    let counted = a
        .contacts
        .iter()
        .zip(&a.joints)
        .filter(|(c, _)| matches!(a.tags[c.a][c.face_a], Tag::Set(0, _)))
        .filter(|(_, j)| **j == joint_of(&scene(make(7)), "bedding"))
        .count();
    assert_eq!(counted as u64, joints);
    assert_eq!(report(&a)["persistence"][1]["realised"], 1.0);
}

#[test]
fn thin_slabs_are_merged_into_their_neighbours() {
    // A horizontal set with a plane 1 cm above the bottom: 1 cm slabs, merged upward.
    let slope = with(
        slope_face(),
        json!({
            "joint_sets": [
                { "dip_deg": 0, "dip_direction_deg": 0, "spacing": 10.0, "origin": [0, 0, 0.01], "joint": "bedding" },
                { "dip_deg": 90, "dip_direction_deg": 90, "spacing": 10.0, "origin": [5, 0, 0], "joint": "cross" }
            ],
        }),
    );
    let g = cut_blocks(&scene(slope)).unwrap();
    let merged = report(&g)["slivers"]["merged"].as_u64().unwrap();
    assert!(merged >= 6, "merged {merged}");
    assert_eq!(report(&g)["slivers"]["dropped"], 0);
    assert!(g
        .warnings
        .iter()
        .any(|w| w.contains("merged into a neighbour")));
    let total: f64 = volumes(&g).iter().sum();
    assert!((total - ROCK).abs() < 1e-9 * ROCK);
    let thinnest = report(&g)["thinnest_block"]["thickness"].as_f64().unwrap();
    assert!(thinnest > 1.0, "thinnest {thinnest}");
    // A sliver that cannot be merged (it would make the union non-convex) is dropped.
    let wedge = with(
        slope_face(),
        json!({
            "planes": [ { "dip_deg": 89.9, "dip_direction_deg": 90, "through": [0.01, 10, 0], "joint": "fault" } ],
            "min_block_volume": 1.0,
        }),
    );
    let g = cut_blocks(&scene(wedge)).unwrap();
    let s = &report(&g)["slivers"];
    assert_eq!(
        s["merged"].as_u64().unwrap() + s["dropped"].as_u64().unwrap(),
        1
    );
}

#[test]
fn errors_name_the_field() {
    let err = |slope: Value| cut_blocks(&scene(slope)).err().expect("rejected").path;
    let mut s = slope_face();
    s["surface"] = json!([[0, 40], [20, 40], [20, 10], [60, 10]]);
    assert_eq!(err(s), "slope.surface[2]");
    let s = with(
        slope_face(),
        json!({ "joint_sets": [ { "dip_deg": 35, "dip_direction_deg": 90, "spacing": 0.0, "joint": "bedding" } ] }),
    );
    assert_eq!(err(s), "slope.joint_sets[0].spacing");
    let s = with(
        slope_face(),
        json!({ "joint_sets": [ { "dip_deg": 35, "dip_direction_deg": 90, "spacing": 1.0, "joint": "nope" } ] }),
    );
    assert_eq!(err(s), "slope.joint_sets[0].joint");
    let s = with(
        slope_face(),
        json!({ "planes": [ { "dip_deg": 95, "dip_direction_deg": 90, "through": [0, 0, 0], "joint": "fault" } ] }),
    );
    assert_eq!(err(s), "slope.planes[0].dip_deg");
    let s = with(
        slope_face(),
        json!({ "max_blocks": 100, "joint_sets": [
        { "dip_deg": 0, "dip_direction_deg": 0, "spacing": 0.1, "joint": "bedding" } ] }),
    );
    assert_eq!(err(s), "slope.joint_sets[0].spacing");
    let mut s = slope_face();
    s["surface"] = json!([[0, -5], [60, -1]]);
    assert_eq!(err(s), "slope.surface");
    let mut s = slope_face();
    s["material"] = json!("granite");
    assert_eq!(err(s), "slope.material");
    let mut sc = scene(slope_face());
    sc.slope = None;
    assert_eq!(cut_blocks(&sc).err().unwrap().path, "slope");
}

fn timed(spacing: f64) {
    let slope = with(
        slope_face(),
        json!({
            "joint_sets": [
                { "dip_deg": 35, "dip_direction_deg": 90, "spacing": spacing, "joint": "bedding" },
                { "dip_deg": 80, "dip_direction_deg": 270, "spacing": spacing, "origin": [0.3, 0, 0], "joint": "cross" },
                { "dip_deg": 75, "dip_direction_deg": 10, "spacing": spacing, "origin": [0, 0.2, 0], "joint": "j1" }
            ],
        }),
    );
    let sc = scene(slope);
    let t = std::time::Instant::now();
    let c0 = crate::contact::tests::cpu_seconds();
    let a = generate(&sc).unwrap();
    let (blocks, warnings) = (&a.polyhedra, &a.warnings);
    let gen = serde_json::to_value(&a.slope.as_ref().unwrap().generated).unwrap();
    let pairs = vec![(); gen["pairs"].as_u64().unwrap() as usize];
    println!(
        "slope spacing {spacing}: {} blocks, {} pairs, {} merged, {} dropped, {:.2} s (cpu {:.2} s), \
         peak RSS {:.0} MB, threads {}; {:?}",
        blocks.len(),
        pairs.len(),
        gen["slivers"]["merged"],
        gen["slivers"]["dropped"],
        t.elapsed().as_secs_f64(),
        crate::contact::tests::cpu_seconds() - c0,
        crate::contact::tests::peak_rss_mb(),
        rayon::current_num_threads(),
        warnings
    );
}

#[test]
#[ignore = "stress: cargo test --release --lib -- --ignored --nocapture slope_stress"]
fn slope_stress_random_sets() {
    use rand::Rng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(42);
    let mut bad = 0;
    for trial in 0..300 {
        let mut sets = Vec::new();
        for _ in 0..rng.random_range(1..4) {
            sets.push(json!({
                "dip_deg": rng.random_range(0.0..90.0), "dip_direction_deg": rng.random_range(0.0..360.0),
                "spacing": rng.random_range(2.0..8.0),
                "origin": [rng.random_range(0.0..10.0), rng.random_range(0.0..10.0), rng.random_range(0.0..10.0)],
                "joint": "bedding" }));
        }
        let planes = vec![
            json!({ "dip_deg": rng.random_range(20.0..80.0), "dip_direction_deg": rng.random_range(0.0..360.0),
            "through": [rng.random_range(10.0..50.0), 10.0, rng.random_range(5.0..35.0)], "joint": "fault" }),
        ];
        let az = if trial % 2 == 0 {
            90.0
        } else {
            rng.random_range(0.0..360.0)
        };
        let slope = with(
            slope_face(),
            json!({ "joint_sets": sets, "planes": planes, "x_azimuth_deg": az }),
        );
        let g = cut_blocks(&scene(slope.clone())).unwrap();
        let total: f64 = volumes(&g).iter().sum();
        let dropped = report(&g)["slivers"]["dropped_volume"].as_f64().unwrap();
        let degenerate = report(&g)["degenerate_dropped"].as_u64().unwrap();
        let err = (total + dropped - ROCK).abs() / ROCK;
        // Internal faces are covered by contacts (where no sliver was dropped).
        let mut covered: BTreeMap<(usize, usize), f64> = BTreeMap::new();
        for c in &g.contacts {
            *covered.entry((c.a, c.face_a)).or_default() += c.area;
            *covered.entry((c.b, c.face_b)).or_default() += c.area;
        }
        let mut uncovered = 0;
        if dropped == 0.0 {
            for (b, s) in g.solids.iter().enumerate() {
                for f in 0..s.faces.len() {
                    if matches!(g.tags[b][f], Tag::Set(..) | Tag::Plane(_) | Tag::Intact) {
                        let area = s.face_area(f);
                        let got = covered.get(&(b, f)).copied().unwrap_or(0.0);
                        if (got - area).abs() > 1e-6 * area.max(1.0) {
                            uncovered += 1;
                        }
                    }
                }
            }
        }
        if degenerate > 0 || err > 1e-9 || uncovered > 0 {
            println!("trial {trial}: uncovered faces {uncovered}");
            bad += 1;
            println!(
                "trial {trial}: {} blocks, degenerate {degenerate}, volume error {err:.2e}, {:?}",
                g.solids.len(),
                g.warnings
            );
        }
    }
    assert_eq!(bad, 0);
}

#[test]
#[ignore = "timing: cargo test --release --lib -- --ignored --nocapture slope_10k"]
fn timing_slope_10k() {
    timed(1.45);
}

#[test]
#[ignore = "timing: cargo test --release --lib -- --ignored --nocapture slope_100k"]
fn timing_slope_100k() {
    timed(0.67);
}
