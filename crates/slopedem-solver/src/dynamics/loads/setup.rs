//! Set-up of the loads: the scene's `loads` resolved onto the model (blocks in model order,
//! contacts and their lumped points).

use super::{Anchors, Bolt, Dowel, Loads, PointLoad, Water};
use crate::dynamics::model::{BlockState, Contacts, LumpedPoints};
use crate::dynamics::v3::sub;
use crate::geometry::ConvexPolyhedron;
use crate::loads::{bolt_blocks, crossing_point, seismic_acceleration, Phreatic};
use crate::scene::{Scene, SceneError};
use std::collections::HashMap;

/// The blocks that hold each bolt's ends (scene indices: head, anchor) and the point where the
/// bar leaves the head's block, found while the polyhedra exist.
#[derive(Debug, Clone, Default)]
pub(crate) struct BoltSites {
    blocks: Vec<[usize; 2]>,
    crossing: Vec<[f64; 3]>,
}

impl BoltSites {
    /// The sites of `scene`'s bolts among `polyhedra` (named by `ids`); errors name the bolt.
    pub(crate) fn find(
        scene: &Scene,
        polyhedra: &[ConvexPolyhedron],
        ids: &[String],
    ) -> Result<BoltSites, SceneError> {
        let Some(loads) = scene.loads.as_ref().filter(|l| !l.bolts.is_empty()) else {
            return Ok(BoltSites::default());
        };
        let blocks = bolt_blocks(loads, polyhedra, ids)?;
        let crossing = loads
            .bolts
            .iter()
            .zip(&blocks)
            .map(|(b, e)| crossing_point(&polyhedra[e[0]], b.head, b.anchor))
            .collect();
        Ok(BoltSites { blocks, crossing })
    }
}

/// Everything set-up needs to place the loads.
pub(crate) struct LoadSite<'a> {
    pub scene: &'a Scene,
    pub ids: &'a [String],
    pub fixed: &'a [bool],
    pub model_index: &'a [usize],
    pub joint_names: &'a [String],
}

/// The model's [`Loads`]: the seismic acceleration, the wet contacts' resultants, and the point
/// loads and bolts on their blocks (bolts installed at set-up; an equilibrium start installs
/// them again at its state).
pub(crate) fn build_loads(
    site: &LoadSite,
    sites: &BoltSites,
    blocks: &BlockState,
    contacts: &Contacts,
    lps: &LumpedPoints,
) -> Result<Loads, SceneError> {
    let Some(spec) = site.scene.loads.as_ref() else {
        return Ok(Loads::default());
    };
    let mut loads = Loads {
        seismic: seismic_acceleration(site.scene),
        ..Default::default()
    };
    if let Some(ph) = Phreatic::of(site.scene) {
        loads.water = wet_contacts(site, &ph, blocks, contacts, lps);
    }
    let mut a = Anchors::default();
    let index: HashMap<&str, usize> = site
        .ids
        .iter()
        .enumerate()
        .map(|(i, s)| (s.as_str(), i))
        .collect();
    for (k, f) in spec.forces.iter().enumerate() {
        let path = format!("loads.forces[{k}].block");
        let s = *index
            .get(f.block.as_str())
            .ok_or_else(|| SceneError::invalid(&path, format!("unknown block \"{}\"", f.block)))?;
        if site.fixed[s] {
            return Err(SceneError::invalid(
                path,
                format!("block \"{}\" is fixed", f.block),
            ));
        }
        let i = site.model_index[s];
        let arm = f.point.map_or([0.0; 3], |p| sub(p, blocks.pos[i]));
        a.points.push(PointLoad {
            block: i as u32,
            force: f.force,
            arm,
        });
    }
    for (k, b) in spec.bolts.iter().enumerate() {
        let [h, e] = sites.blocks[k].map(|s| site.model_index[s]);
        if site.fixed[sites.blocks[k][0]] && site.fixed[sites.blocks[k][1]] {
            return Err(SceneError::invalid(
                format!("loads.bolts[{k}]"),
                format!("bolt \"{}\": both ends lie in fixed blocks", b.id),
            ));
        }
        let c = sites.crossing[k];
        let dowel = (b.shear_stiffness > 0.0).then(|| Dowel {
            arms: [sub(c, blocks.pos[h]), sub(c, blocks.pos[e])],
            stiffness: b.shear_stiffness,
            capacity: b.shear_capacity,
            ..Default::default()
        });
        a.bolts.push(Bolt {
            blocks: [h as u32, e as u32],
            arms: [sub(b.head, blocks.pos[h]), sub(b.anchor, blocks.pos[e])],
            stiffness: b.stiffness,
            capacity: b.capacity,
            pretension: b.pretension,
            dowel,
            ..Default::default()
        });
    }
    let n_free = blocks.n_free as u32;
    let mut touched: Vec<u32> = a.points.iter().map(|p| p.block).collect();
    touched.extend(a.bolts.iter().flat_map(|b| b.blocks));
    touched.retain(|&i| i < n_free);
    touched.sort_unstable();
    touched.dedup();
    if !a.points.is_empty() || !a.bolts.is_empty() {
        a.force = vec![[0.0; 3]; blocks.n_free];
        a.moment = vec![[0.0; 3]; blocks.n_free];
    }
    a.touched = touched;
    loads.anchors = a;
    Ok(loads)
}

/// Pore-pressure resultants of every contact whose joint is not drained and whose LPs are
/// below the phreatic surface (the pressure at each LP's set-up position on a).
fn wet_contacts(
    site: &LoadSite,
    ph: &Phreatic,
    blocks: &BlockState,
    c: &Contacts,
    lps: &LumpedPoints,
) -> Water {
    let drained: Vec<bool> = site
        .joint_names
        .iter()
        .map(|j| site.scene.joints[j].drained)
        .collect();
    let mut w = Water::default();
    for ci in 0..c.a.len() {
        if drained[c.joint[ci] as usize] {
            continue;
        }
        let pa = blocks.pos[c.a[ci] as usize];
        let (mut u_sum, mut q) = (0.0, [0.0; 3]);
        for l in c.lp_start[ci] as usize..c.lp_start[ci + 1] as usize {
            let area = lps.area[l];
            if area <= 0.0 {
                continue;
            }
            let r = lps.arm(l);
            let force = ph.pressure([pa[0] + r[0], pa[1] + r[1], pa[2] + r[2]]) * area;
            u_sum += force;
            for k in 0..3 {
                q[k] += force * r[k];
            }
        }
        if u_sum > 0.0 {
            w.contact.push(ci as u32);
            w.uplift.push(u_sum);
            w.moment.push(q);
        }
    }
    w
}
