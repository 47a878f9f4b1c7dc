//! Convex polyhedra: construction and validation, face planes, exact mass properties
//! (tetrahedral decomposition), and plane/polygon helpers used by contact detection and by the
//! slope cutter. Pure geometry: no physics, no I/O.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// A point or vector in world coordinates, metres.
pub type Vec3 = Vector3<f64>;

/// One planar face of a convex polyhedron.
#[derive(Debug, Clone, PartialEq)]
pub struct Face {
    /// Vertex indices, counter-clockwise seen from outside.
    pub vertices: Vec<usize>,
    /// Unit outward normal.
    pub normal: Vec3,
    /// Plane offset: points x on the face satisfy normal·x = offset.
    pub offset: f64,
}

/// A validated closed convex polyhedron with outward-wound faces.
#[derive(Debug, Clone, PartialEq)]
pub struct ConvexPolyhedron {
    /// Vertex coordinates.
    pub vertices: Vec<Vec3>,
    /// Faces, each planar and counter-clockwise seen from outside.
    pub faces: Vec<Face>,
}

/// Why a vertex/face list is not an acceptable convex polyhedron. The index names the
/// offending vertex or face so that scene errors can say `blocks[3].polyhedron.faces[2]`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PolyhedronError {
    /// A vertex is unusable (non-finite, duplicate).
    #[error("vertex {index}: {message}")]
    Vertex { index: usize, message: String },
    /// A face is unusable (fewer than 3 vertices, index out of range, not planar, wrongly
    /// wound, an edge not shared with exactly one other face).
    #[error("face {index}: {message}")]
    Face { index: usize, message: String },
    /// The solid as a whole is unusable (not closed, not convex, zero volume).
    #[error("{message}")]
    Solid { message: String },
}

/// Mass properties per unit density.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassProperties {
    /// Volume, m³.
    pub volume: f64,
    /// Centroid (centre of volume), m.
    pub centroid: Vec3,
    /// Inertia tensor about the centroid in world axes, per unit density (m⁵):
    /// multiply by the density for kg·m².
    pub inertia: Matrix3<f64>,
}

impl ConvexPolyhedron {
    /// Builds and validates a polyhedron from vertices and faces (indices counter-clockwise
    /// seen from outside). Checks: finite vertices; each face ≥ 3 distinct in-range indices and
    /// planar within a tolerance relative to the solid's size; closed (every directed edge
    /// appears exactly once and its reverse exactly once); outward winding; convex (every
    /// vertex on the inner side of every face plane); volume > 0.
    pub fn new(vertices: Vec<Vec3>, faces: Vec<Vec<usize>>) -> Result<Self, PolyhedronError> {
        let _ = (vertices, faces);
        todo!("geometry helper")
    }

    /// A box of edge lengths `size` centred at `center`, rotated by `rotation` about its centre.
    pub fn cuboid(center: Vec3, size: Vec3, rotation: UnitQuaternion<f64>) -> Self {
        let _ = (center, size, rotation);
        todo!("geometry helper")
    }

    /// Exact volume, centroid and inertia tensor by tetrahedral decomposition.
    pub fn mass_properties(&self) -> MassProperties {
        todo!("geometry helper")
    }

    /// Corner points of face `f`, counter-clockwise seen from outside.
    pub fn face_points(&self, f: usize) -> impl Iterator<Item = Vec3> + '_ {
        self.faces[f].vertices.iter().map(move |&i| self.vertices[i])
    }

    /// Axis-aligned bounding box (min, max).
    pub fn aabb(&self) -> (Vec3, Vec3) {
        let mut lo = Vec3::repeat(f64::INFINITY);
        let mut hi = Vec3::repeat(f64::NEG_INFINITY);
        for v in &self.vertices {
            lo = lo.inf(v);
            hi = hi.sup(v);
        }
        (lo, hi)
    }
}
