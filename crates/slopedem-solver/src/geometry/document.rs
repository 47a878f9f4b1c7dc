//! The geometry document (contract 1.1 §5): every block's polyhedron at set-up, in the world
//! frame, as `GET /v1/jobs/{id}/geometry` and `slopedem run SCENE --geometry FILE` give it.
//! Built from the [`Assembly`] a run sets up from, so generated slope blocks are included and
//! block `i` is the result's block `i`.

use crate::assembly::Assembly;
use serde::{Deserialize, Serialize};

/// `{"blocks": [...]}`: one entry per block, in the result's block order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GeometryDoc {
    /// The blocks.
    pub blocks: Vec<BlockGeometry>,
}

/// One block's polyhedron.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BlockGeometry {
    /// Block id.
    pub id: String,
    /// Whether the block is a fixed boundary.
    pub fixed: bool,
    /// Centroid (centre of mass, uniform density), m: the point a block's result
    /// `displacement` moves and its `rotation` turns about (slopedem's addition).
    pub centroid: [f64; 3],
    /// Vertex coordinates, m.
    pub vertices: Vec<[f64; 3]>,
    /// Faces as vertex indices, counter-clockwise seen from outside.
    pub faces: Vec<Vec<u32>>,
}

impl GeometryDoc {
    /// The geometry of an assembly, before set-up consumes it.
    pub fn of(assembly: &Assembly) -> GeometryDoc {
        let blocks = assembly
            .polyhedra
            .iter()
            .zip(&assembly.ids)
            .zip(&assembly.fixed)
            .map(|((p, id), &fixed)| {
                let c = p.mass_properties().centroid;
                BlockGeometry {
                    id: id.clone(),
                    fixed,
                    centroid: [c.x, c.y, c.z],
                    vertices: p.vertices.iter().map(|v| [v.x, v.y, v.z]).collect(),
                    faces: p
                        .faces
                        .iter()
                        .map(|f| f.vertices.iter().map(|&i| i as u32).collect())
                        .collect(),
                }
            })
            .collect();
        GeometryDoc { blocks }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::parse_scene;

    #[test]
    fn a_slope_scene_gives_every_generated_block_closed_and_in_result_order() {
        let mut scene =
            parse_scene(include_str!("../../../../examples/planar-slope.json")).expect("scene");
        let assembly = crate::assembly::assemble(&mut scene).expect("assembles");
        let doc = GeometryDoc::of(&assembly);
        assert_eq!(doc.blocks.len(), assembly.ids.len());
        assert!(doc.blocks.iter().any(|b| b.fixed) && doc.blocks.iter().any(|b| !b.fixed));
        for (b, id) in doc.blocks.iter().zip(&assembly.ids) {
            assert_eq!(&b.id, id);
            assert!(b.vertices.len() >= 4 && b.faces.len() >= 4, "{}", b.id);
            let n = b.vertices.len() as u32;
            assert!(b.faces.iter().flatten().all(|&i| i < n), "{}", b.id);
            // The centroid lies inside the vertices' bounding box.
            for k in 0..3 {
                let lo = b.vertices.iter().map(|v| v[k]).fold(f64::MAX, f64::min);
                let hi = b.vertices.iter().map(|v| v[k]).fold(f64::MIN, f64::max);
                assert!(lo < b.centroid[k] && b.centroid[k] < hi, "{}", b.id);
            }
        }
        let text = serde_json::to_string(&doc).expect("serialises");
        let back: GeometryDoc = serde_json::from_str(&text).expect("parses");
        assert_eq!(back, doc);
    }
}
