//! Set-up of the loads: the scene's `loads` resolved onto the model (blocks in model order,
//! contacts and their lumped points).

use super::{Anchors, Bolt, Dowel, Loads, PointLoad, Water};
use crate::dynamics::model::BlockState;
use crate::dynamics::v3::sub;
use crate::geometry::ConvexPolyhedron;
use crate::loads::{bolt_blocks, crossing_point, seismic_acceleration};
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
    /// The (scene) blocks of each bolt's head and anchor.
    pub(crate) fn blocks(&self) -> &[[usize; 2]] {
        &self.blocks
    }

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
}

/// The model's [`Loads`]: the seismic acceleration, the wet contacts' resultants (`water`:
/// contact, U, Q, computed from each contact polygon while the lumped points were built), and the point
/// loads and bolts on their blocks (bolts installed at set-up; an equilibrium start installs
/// them again at its state).
pub(crate) fn build_loads(
    site: &LoadSite,
    sites: &BoltSites,
    blocks: &BlockState,
    water: Vec<(u32, f64, [f64; 3])>,
    n_contacts: usize,
) -> Result<Loads, SceneError> {
    let Some(spec) = site.scene.loads.as_ref() else {
        return Ok(Loads::default());
    };
    let mut loads = Loads {
        seismic: seismic_acceleration(site.scene),
        base: crate::loads::BaseRecord::of(site.scene),
        ..Default::default()
    };
    if !water.is_empty() {
        let nc = n_contacts;
        let mut w = Water {
            uplift: vec![0.0; nc],
            moment: vec![[0.0; 3]; nc],
            work: vec![0.0; nc],
            wet: water.len(),
        };
        for (ci, u, q) in water {
            w.uplift[ci as usize] = u;
            w.moment[ci as usize] = q;
        }
        loads.water = w;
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
