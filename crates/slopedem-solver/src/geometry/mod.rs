//! Convex polyhedra: construction and validation, face planes, exact mass properties
//! (tetrahedral decomposition), and plane/polygon helpers used by contact detection and by the
//! slope cutter. Pure geometry: no physics, no I/O.

pub mod cut;
pub mod document;

pub use document::{BlockGeometry, GeometryDoc};

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// A point or vector in world coordinates, metres.
pub type Vec3 = Vector3<f64>;

/// One planar face of a convex polyhedron.
#[derive(Debug, Clone, PartialEq)]
pub struct Face {
    /// Vertex indices, counter-clockwise seen from outside; up to four are kept inline, so a
    /// box or a generated slope block costs no allocation per face (a 100³ grid holds a
    /// million polyhedra at once during set-up).
    pub vertices: FaceVertices,
    /// Unit outward normal.
    pub normal: Vec3,
    /// Plane offset: points x on the face satisfy normal·x = offset.
    pub offset: f64,
}

/// The vertex index list of a [`Face`].
pub type FaceVertices = smallvec::SmallVec<[usize; 4]>;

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
    Vertex {
        /// Index of the vertex in the polyhedron's vertex list.
        index: usize,
        /// What is wrong with it.
        message: String,
    },
    /// A face is unusable (fewer than 3 vertices, index out of range, not planar, wrongly
    /// wound, an edge not shared with exactly one other face).
    #[error("face {index}: {message}")]
    Face {
        /// Index of the face in the polyhedron's face list.
        index: usize,
        /// What is wrong with it.
        message: String,
    },
    /// The solid as a whole is unusable (not closed, not convex, zero volume).
    #[error("{message}")]
    Solid {
        /// What is wrong with it.
        message: String,
    },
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
    ///
    /// Also rejected: a vertex used by no face, two vertices at the same point, a face of zero
    /// area (collinear corners) and a face polygon that is itself not convex. Collinear corners
    /// inside a face of positive area are accepted. The length tolerance is
    /// [`length_tolerance`] of the vertices.
    pub fn new(vertices: Vec<Vec3>, faces: Vec<Vec<usize>>) -> Result<Self, PolyhedronError> {
        check_counts(&vertices, &faces)?;
        check_face_indices(&vertices, &faces)?;
        let tol = length_tolerance(&vertices);
        let (lo, hi) = bounds(&vertices);
        let diameter = (hi - lo).norm();
        check_coincident(&vertices, tol)?;
        let built = face_planes(&vertices, &faces, tol)?;
        check_not_flat(&vertices, &built[0], tol)?;
        let edges = DirectedEdges::of(&faces);
        check_winding(&vertices, &faces, &built, &edges, tol)?;
        check_closed(&faces, &edges)?;
        check_face_polygons(&vertices, &built, tol)?;
        check_convex(&vertices, &built, tol)?;
        let poly = ConvexPolyhedron {
            vertices,
            faces: built,
        };
        let volume = poly.mass_properties().volume;
        if volume.is_nan() || volume <= tol * diameter * diameter {
            return Err(PolyhedronError::Solid {
                message: format!("has zero or negative volume ({volume:.3e} m³)"),
            });
        }
        Ok(poly)
    }

    /// A box of edge lengths `size` centred at `center`, rotated by `rotation` about its centre.
    /// Vertex i is the corner at signs (x: bit 0, y: bit 1, z: bit 2); faces in the order
    /// −x, +x, −y, +y, −z, +z. `size` must be positive and finite (the scene validator checks).
    pub fn cuboid(center: Vec3, size: Vec3, rotation: UnitQuaternion<f64>) -> Self {
        debug_assert!(
            size.iter().all(|s| s.is_finite() && *s > 0.0),
            "cuboid size {size:?}"
        );
        let h = size / 2.0;
        let vertices: Vec<Vec3> = (0..8)
            .map(|i| {
                let local = Vec3::new(
                    if i & 1 == 0 { -h.x } else { h.x },
                    if i & 2 == 0 { -h.y } else { h.y },
                    if i & 4 == 0 { -h.z } else { h.z },
                );
                center + rotation * local
            })
            .collect();
        let spec: [([usize; 4], Vec3); 6] = [
            ([0, 4, 6, 2], -Vec3::x()),
            ([1, 3, 7, 5], Vec3::x()),
            ([0, 1, 5, 4], -Vec3::y()),
            ([2, 6, 7, 3], Vec3::y()),
            ([0, 2, 3, 1], -Vec3::z()),
            ([4, 5, 7, 6], Vec3::z()),
        ];
        let faces = spec
            .iter()
            .map(|(idx, n)| {
                let normal = rotation * n;
                let offset = idx.iter().map(|&i| normal.dot(&vertices[i])).sum::<f64>() / 4.0;
                Face {
                    vertices: FaceVertices::from_slice(idx),
                    normal,
                    offset,
                }
            })
            .collect();
        ConvexPolyhedron { vertices, faces }
    }

    /// Exact volume, centroid and inertia tensor by tetrahedral decomposition.
    ///
    /// Each face is fanned from its first vertex; each triangle with the vertex mean forms a
    /// tetrahedron whose signed volume and second moment C = V/20·(Σ vi viᵀ + (Σ vi)(Σ vi)ᵀ)
    /// (vertices relative to the vertex mean) are summed; C is shifted to the centroid and
    /// I = tr(C)·E − C.
    pub fn mass_properties(&self) -> MassProperties {
        let r = self.vertices.iter().sum::<Vec3>() / self.vertices.len() as f64;
        let mut volume = 0.0;
        let mut first = Vec3::zeros();
        let mut second = Matrix3::zeros();
        for face in &self.faces {
            let a = self.vertices[face.vertices[0]] - r;
            for k in 1..face.vertices.len() - 1 {
                let b = self.vertices[face.vertices[k]] - r;
                let c = self.vertices[face.vertices[k + 1]] - r;
                let v = a.dot(&b.cross(&c)) / 6.0;
                let s = a + b + c;
                volume += v;
                first += s * (v / 4.0);
                second +=
                    (a * a.transpose() + b * b.transpose() + c * c.transpose() + s * s.transpose())
                        * (v / 20.0);
            }
        }
        let d = if volume != 0.0 {
            first / volume
        } else {
            Vec3::zeros()
        };
        let c = second - d * d.transpose() * volume;
        let c = (c + c.transpose()) * 0.5;
        let inertia = Matrix3::identity() * c.trace() - c;
        MassProperties {
            volume,
            centroid: r + d,
            inertia,
        }
    }

    /// Corner points of face `f`, counter-clockwise seen from outside.
    pub fn face_points(&self, f: usize) -> impl Iterator<Item = Vec3> + '_ {
        self.faces[f]
            .vertices
            .iter()
            .map(move |&i| self.vertices[i])
    }

    /// Area of face `f`, m².
    pub fn face_area(&self, f: usize) -> f64 {
        let pts: Vec<Vec3> = self.face_points(f).collect();
        0.5 * newell_normal(&pts).norm()
    }

    /// Axis-aligned bounding box (min, max).
    pub fn aabb(&self) -> (Vec3, Vec3) {
        bounds(&self.vertices)
    }

    /// The length tolerance used to validate this solid ([`length_tolerance`]).
    pub fn tolerance(&self) -> f64 {
        length_tolerance(&self.vertices)
    }
}

/// Length tolerance for a solid with these vertices: 1e-9 × the bounding-box diagonal, but
/// never below 64 ulps of the largest coordinate (so that far-off georeferenced coordinates
/// do not fail on round-off).
pub fn length_tolerance(vertices: &[Vec3]) -> f64 {
    let (lo, hi) = bounds(vertices);
    let diameter = (hi - lo).norm();
    let max_abs = vertices.iter().map(|v| v.amax()).fold(0.0, f64::max);
    (1e-9 * diameter).max(64.0 * f64::EPSILON * max_abs)
}

/// Newell's normal of a polygon: twice its area times its unit normal (right-hand rule on
/// the corner order). Exact for planar polygons, a best-fit normal for nearly planar ones.
pub fn newell_normal(points: &[Vec3]) -> Vec3 {
    let n = points.len();
    if n < 3 {
        return Vec3::zeros();
    }
    // Relative to the first point, for accuracy far from the origin.
    let o = points[0];
    let mut sum = Vec3::zeros();
    for k in 1..n - 1 {
        sum += (points[k] - o).cross(&(points[k + 1] - o));
    }
    sum
}

/// Area, area centroid and unit normal (right-hand rule on the corner order) of a planar
/// polygon. A degenerate polygon (fewer than 3 corners or zero area) gives area 0, the
/// vertex mean and a zero normal.
pub fn polygon_area_centroid(points: &[Vec3]) -> (f64, Vec3, Vec3) {
    if points.is_empty() {
        return (0.0, Vec3::zeros(), Vec3::zeros());
    }
    let mean = points.iter().sum::<Vec3>() / points.len() as f64;
    let nn = newell_normal(points);
    let len = nn.norm();
    if points.len() < 3 || len == 0.0 {
        return (0.0, mean, Vec3::zeros());
    }
    let normal = nn / len;
    let mut area = 0.0;
    let mut moment = Vec3::zeros();
    for k in 0..points.len() {
        let p = points[k] - mean;
        let q = points[(k + 1) % points.len()] - mean;
        let a = 0.5 * p.cross(&q).dot(&normal);
        area += a;
        moment += (p + q) * (a / 3.0);
    }
    (area, mean + moment / area, normal)
}

fn bounds(points: &[Vec3]) -> (Vec3, Vec3) {
    let mut lo = Vec3::repeat(f64::INFINITY);
    let mut hi = Vec3::repeat(f64::NEG_INFINITY);
    for v in points {
        lo = lo.inf(v);
        hi = hi.sup(v);
    }
    (lo, hi)
}

fn vertex_err(index: usize, message: String) -> PolyhedronError {
    PolyhedronError::Vertex { index, message }
}

fn face_err(index: usize, message: String) -> PolyhedronError {
    PolyhedronError::Face { index, message }
}

/// Finite vertices, at least 4 of them and 4 faces.
fn check_counts(vertices: &[Vec3], faces: &[Vec<usize>]) -> Result<(), PolyhedronError> {
    for (i, v) in vertices.iter().enumerate() {
        if !v.iter().all(|c| c.is_finite()) {
            return Err(vertex_err(
                i,
                format!("coordinates {:?} are not finite", v.as_slice()),
            ));
        }
    }
    if vertices.len() < 4 {
        return Err(PolyhedronError::Solid {
            message: format!("a solid needs at least 4 vertices, got {}", vertices.len()),
        });
    }
    if faces.len() < 4 {
        return Err(PolyhedronError::Solid {
            message: format!("a solid needs at least 4 faces, got {}", faces.len()),
        });
    }
    Ok(())
}

/// Each face has ≥ 3 distinct in-range indices, and every vertex is used by a face.
fn check_face_indices(vertices: &[Vec3], faces: &[Vec<usize>]) -> Result<(), PolyhedronError> {
    let mut used = vec![false; vertices.len()];
    for (f, face) in faces.iter().enumerate() {
        if face.len() < 3 {
            return Err(face_err(
                f,
                format!("has {} vertices, at least 3 are needed", face.len()),
            ));
        }
        for (k, &i) in face.iter().enumerate() {
            if i >= vertices.len() {
                return Err(face_err(
                    f,
                    format!(
                        "vertex index {i} is out of range (there are {} vertices)",
                        vertices.len()
                    ),
                ));
            }
            if face[..k].contains(&i) {
                return Err(face_err(f, format!("lists vertex {i} twice")));
            }
            used[i] = true;
        }
    }
    if let Some(i) = used.iter().position(|u| !u) {
        return Err(vertex_err(i, "is not used by any face".to_string()));
    }
    Ok(())
}

/// No two vertices within `tol` of each other (a sweep along x).
fn check_coincident(vertices: &[Vec3], tol: f64) -> Result<(), PolyhedronError> {
    let mut order: Vec<usize> = (0..vertices.len()).collect();
    order.sort_by(|&i, &j| vertices[i].x.total_cmp(&vertices[j].x).then(i.cmp(&j)));
    for (k, &i) in order.iter().enumerate() {
        for &j in &order[k + 1..] {
            if vertices[j].x - vertices[i].x > tol {
                break;
            }
            if (vertices[j] - vertices[i]).norm() <= tol {
                let (first, second) = (i.min(j), i.max(j));
                return Err(vertex_err(
                    second,
                    format!("is at the same point as vertex {first}"),
                ));
            }
        }
    }
    Ok(())
}

/// Face planes from the Newell normal; each face of positive area and planar within `tol`.
fn face_planes(
    vertices: &[Vec3],
    faces: &[Vec<usize>],
    tol: f64,
) -> Result<Vec<Face>, PolyhedronError> {
    let mut built = Vec::with_capacity(faces.len());
    for (f, face) in faces.iter().enumerate() {
        let pts: Vec<Vec3> = face.iter().map(|&i| vertices[i]).collect();
        let newell = newell_normal(&pts);
        let area = 0.5 * newell.norm();
        // Collinear within tolerance: the face is no wider than `tol` across its length.
        let mut length: f64 = 0.0;
        for (k, p) in pts.iter().enumerate() {
            for q in &pts[k + 1..] {
                length = length.max((p - q).norm());
            }
        }
        if area <= tol * length {
            return Err(face_err(
                f,
                "has zero area (its corners are collinear)".to_string(),
            ));
        }
        let normal = newell / (2.0 * area);
        let offset = pts.iter().map(|p| normal.dot(p)).sum::<f64>() / pts.len() as f64;
        for (k, p) in pts.iter().enumerate() {
            let d = normal.dot(p) - offset;
            if d.abs() > tol {
                return Err(face_err(
                    f,
                    format!(
                        "is not planar: vertex {} is {:.3e} m off the face plane",
                        face[k],
                        d.abs()
                    ),
                ));
            }
        }
        built.push(Face {
            vertices: FaceVertices::from_slice(face),
            normal,
            offset,
        });
    }
    Ok(built)
}

/// A flat solid: every vertex in the plane of one face.
fn check_not_flat(vertices: &[Vec3], face: &Face, tol: f64) -> Result<(), PolyhedronError> {
    if vertices
        .iter()
        .all(|v| (face.normal.dot(v) - face.offset).abs() <= tol)
    {
        return Err(PolyhedronError::Solid {
            message: "has zero volume: all vertices lie in one plane".into(),
        });
    }
    Ok(())
}

/// How many faces use each directed edge (u, v).
struct DirectedEdges(std::collections::HashMap<(usize, usize), u32>);

impl DirectedEdges {
    fn of(faces: &[Vec<usize>]) -> Self {
        let mut edges = std::collections::HashMap::new();
        for face in faces {
            for k in 0..face.len() {
                *edges
                    .entry((face[k], face[(k + 1) % face.len()]))
                    .or_insert(0) += 1;
            }
        }
        DirectedEdges(edges)
    }

    fn count(&self, u: usize, v: usize) -> u32 {
        self.0.get(&(u, v)).copied().unwrap_or(0)
    }

    /// Every edge of `face` used once in its direction and once in reverse.
    fn consistent(&self, face: &[usize]) -> bool {
        (0..face.len()).all(|k| {
            let (u, v) = (face[k], face[(k + 1) % face.len()]);
            self.count(u, v) == 1 && self.count(v, u) == 1
        })
    }
}

/// Outward winding: a face whose Newell normal points toward the vertex mean (interior), and
/// whose edges agree with its neighbours', is wound clockwise.
fn check_winding(
    vertices: &[Vec3],
    faces: &[Vec<usize>],
    built: &[Face],
    edges: &DirectedEdges,
    tol: f64,
) -> Result<(), PolyhedronError> {
    let mean = vertices.iter().sum::<Vec3>() / vertices.len() as f64;
    let inward: Vec<bool> = built
        .iter()
        .map(|fc| fc.offset - fc.normal.dot(&mean) < -tol)
        .collect();
    if inward.iter().all(|&i| i) {
        return Err(face_err(
            0,
            "is wound clockwise seen from outside, as is every face (the solid is inside out)"
                .into(),
        ));
    }
    for (f, face) in faces.iter().enumerate() {
        if inward[f] && !edges.consistent(face) {
            return Err(face_err(
                f,
                "is wound clockwise seen from outside (its normal points into the solid)".into(),
            ));
        }
    }
    Ok(())
}

/// Closed: each directed edge once, its reverse once.
fn check_closed(faces: &[Vec<usize>], edges: &DirectedEdges) -> Result<(), PolyhedronError> {
    for (f, face) in faces.iter().enumerate() {
        for k in 0..face.len() {
            let (u, v) = (face[k], face[(k + 1) % face.len()]);
            if edges.count(u, v) > 1 {
                return Err(face_err(
                    f,
                    format!("edge {u}->{v} is used by more than one face in the same direction (inconsistent winding)"),
                ));
            }
            match edges.count(v, u) {
                0 => {
                    return Err(face_err(
                        f,
                        format!(
                        "edge {u}->{v} is not shared with another face: the solid is not closed"
                    ),
                    ))
                }
                1 => {}
                _ => {
                    return Err(face_err(
                        f,
                        format!("edge {u}->{v} is shared by more than two faces"),
                    ));
                }
            }
        }
    }
    Ok(())
}

/// Each face polygon convex (and simple): every corner left of every edge.
fn check_face_polygons(vertices: &[Vec3], built: &[Face], tol: f64) -> Result<(), PolyhedronError> {
    for (f, fc) in built.iter().enumerate() {
        let pts: Vec<Vec3> = fc.vertices.iter().map(|&i| vertices[i]).collect();
        for k in 0..pts.len() {
            let e = pts[(k + 1) % pts.len()] - pts[k];
            let side = fc.normal.cross(&e) / e.norm(); // points into the face
            for (m, p) in pts.iter().enumerate() {
                if side.dot(&(p - pts[k])) < -tol {
                    return Err(face_err(
                        f,
                        format!(
                            "is not a convex polygon (vertex {} is outside its edge {}->{})",
                            fc.vertices[m],
                            fc.vertices[k],
                            fc.vertices[(k + 1) % pts.len()]
                        ),
                    ));
                }
            }
        }
    }
    Ok(())
}

/// Convex solid: every vertex on the inner side of every face plane.
fn check_convex(vertices: &[Vec3], built: &[Face], tol: f64) -> Result<(), PolyhedronError> {
    for (f, fc) in built.iter().enumerate() {
        for (i, v) in vertices.iter().enumerate() {
            let d = fc.normal.dot(v) - fc.offset;
            if d > tol {
                return Err(face_err(
                    f,
                    format!("the solid is not convex: vertex {i} lies {d:.3e} m outside this face's plane"),
                ));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_cube() -> (Vec<Vec3>, Vec<Vec<usize>>) {
        let c = ConvexPolyhedron::cuboid(
            Vec3::repeat(0.5),
            Vec3::repeat(1.0),
            UnitQuaternion::identity(),
        );
        (
            c.vertices,
            c.faces.into_iter().map(|f| f.vertices.to_vec()).collect(),
        )
    }

    fn assert_mat_close(a: &Matrix3<f64>, b: &Matrix3<f64>, tol: f64) {
        assert!(
            (a - b).amax() <= tol * b.amax().max(1e-300),
            "\n{a}\nvs\n{b}"
        );
    }

    fn rot(x: f64, y: f64, z: f64, angle: f64) -> UnitQuaternion<f64> {
        UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(Vec3::new(x, y, z)), angle)
    }

    fn face_index(e: PolyhedronError) -> usize {
        match e {
            PolyhedronError::Face { index, .. } => index,
            other => panic!("expected a face error, got {other:?}"),
        }
    }

    #[test]
    fn cuboid_validates_and_has_outward_normals() {
        let q = rot(1.0, 2.0, 3.0, 0.7);
        let c = ConvexPolyhedron::cuboid(Vec3::new(1.0, -2.0, 3.0), Vec3::new(1.0, 2.0, 3.0), q);
        let faces: Vec<Vec<usize>> = c.faces.iter().map(|f| f.vertices.to_vec()).collect();
        let v = ConvexPolyhedron::new(c.vertices.clone(), faces).expect("cuboid is valid");
        for (a, b) in v.faces.iter().zip(&c.faces) {
            assert!((a.normal - b.normal).norm() < 1e-12);
            assert!((a.offset - b.offset).abs() < 1e-12);
        }
    }

    #[test]
    fn box_inertia_matches_closed_form() {
        let (a, b, c) = (1.0, 2.0, 3.0);
        let p = ConvexPolyhedron::cuboid(
            Vec3::new(5.0, 6.0, 7.0),
            Vec3::new(a, b, c),
            UnitQuaternion::identity(),
        );
        let mp = p.mass_properties();
        let m = a * b * c;
        assert!((mp.volume - m).abs() < 1e-12);
        assert!((mp.centroid - Vec3::new(5.0, 6.0, 7.0)).norm() < 1e-12);
        let expect =
            Matrix3::from_diagonal(&Vec3::new(b * b + c * c, a * a + c * c, a * a + b * b))
                * (m / 12.0);
        assert_mat_close(&mp.inertia, &expect, 1e-12);
    }

    #[test]
    fn rotated_box_inertia_is_r_i_rt() {
        let size = Vec3::new(1.0, 2.0, 3.0);
        let q = rot(0.3, -1.0, 0.5, 1.1);
        let p = ConvexPolyhedron::cuboid(Vec3::new(-1.0, 2.0, 0.5), size, q);
        let mp = p.mass_properties();
        let m = 6.0;
        let i0 = Matrix3::from_diagonal(&Vec3::new(4.0 + 9.0, 1.0 + 9.0, 1.0 + 4.0)) * (m / 12.0);
        let r = q.to_rotation_matrix().into_inner();
        assert!((mp.volume - m).abs() < 1e-12);
        assert!((mp.centroid - Vec3::new(-1.0, 2.0, 0.5)).norm() < 1e-12);
        assert_mat_close(&mp.inertia, &(r * i0 * r.transpose()), 1e-12);
    }

    #[test]
    fn regular_tetrahedron_mass_properties() {
        let a = 2.0_f64;
        let s = a / (2.0 * 2.0_f64.sqrt());
        let off = Vec3::new(10.0, -3.0, 4.0);
        let v: Vec<Vec3> = [
            [1.0, 1.0, 1.0],
            [1.0, -1.0, -1.0],
            [-1.0, 1.0, -1.0],
            [-1.0, -1.0, 1.0],
        ]
        .iter()
        .map(|p| Vec3::new(p[0], p[1], p[2]) * s + off)
        .collect();
        // CCW from outside: the face opposite vertex k.
        let faces = vec![vec![1, 3, 2], vec![0, 2, 3], vec![0, 3, 1], vec![0, 1, 2]];
        let p = ConvexPolyhedron::new(v, faces).expect("valid tetrahedron");
        let mp = p.mass_properties();
        let vol = a.powi(3) / (6.0 * 2.0_f64.sqrt());
        assert!((mp.volume - vol).abs() < 1e-12 * vol);
        assert!((mp.centroid - off).norm() < 1e-12);
        assert_mat_close(
            &mp.inertia,
            &(Matrix3::identity() * (vol * a * a / 20.0)),
            1e-11,
        );
    }

    #[test]
    fn triangular_prism_mass_properties() {
        // Equilateral triangle of side s in the xy plane, extruded along z by l.
        let (s, l) = (3.0_f64, 5.0_f64);
        let h = s * 3.0_f64.sqrt() / 2.0;
        let tri = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(s, 0.0, 0.0),
            Vec3::new(s / 2.0, h, 0.0),
        ];
        let mut v: Vec<Vec3> = tri.to_vec();
        v.extend(tri.iter().map(|p| p + Vec3::new(0.0, 0.0, l)));
        let faces = vec![
            vec![0, 2, 1],
            vec![3, 4, 5],
            vec![0, 1, 4, 3],
            vec![1, 2, 5, 4],
            vec![2, 0, 3, 5],
        ];
        let p = ConvexPolyhedron::new(v, faces).expect("valid prism");
        let mp = p.mass_properties();
        let area = s * h / 2.0;
        let m = area * l;
        assert!((mp.volume - m).abs() < 1e-12 * m);
        assert!((mp.centroid - Vec3::new(s / 2.0, h / 3.0, l / 2.0)).norm() < 1e-12);
        let ixx = m * (s * s / 24.0 + l * l / 12.0);
        let expect = Matrix3::from_diagonal(&Vec3::new(ixx, ixx, m * s * s / 12.0));
        assert_mat_close(&mp.inertia, &expect, 1e-12);
    }

    #[test]
    fn rejects_non_finite_vertex() {
        let (mut v, f) = unit_cube();
        v[3].y = f64::NAN;
        assert!(matches!(
            ConvexPolyhedron::new(v, f),
            Err(PolyhedronError::Vertex { index: 3, .. })
        ));
    }

    #[test]
    fn rejects_unused_and_duplicate_vertices() {
        let (mut v, f) = unit_cube();
        v.push(Vec3::new(5.0, 5.0, 5.0));
        assert!(matches!(
            ConvexPolyhedron::new(v, f.clone()),
            Err(PolyhedronError::Vertex { index: 8, .. })
        ));
        let (mut v, mut f) = unit_cube();
        v.push(v[7]);
        f[5] = vec![4, 5, 8, 6];
        f[1] = vec![1, 3, 8, 5];
        assert!(matches!(
            ConvexPolyhedron::new(v, f),
            Err(PolyhedronError::Vertex { index: 8, .. })
        ));
    }

    #[test]
    fn rejects_short_out_of_range_and_repeated_faces() {
        let (v, mut f) = unit_cube();
        f[3] = vec![2, 6];
        assert_eq!(
            face_index(ConvexPolyhedron::new(v.clone(), f).unwrap_err()),
            3
        );
        let (_, mut f) = unit_cube();
        f[4] = vec![0, 2, 3, 9];
        let e = ConvexPolyhedron::new(v.clone(), f).unwrap_err();
        assert!(e.to_string().contains("out of range"), "{e}");
        assert_eq!(face_index(e), 4);
        let (_, mut f) = unit_cube();
        f[2] = vec![0, 1, 5, 1];
        let e = ConvexPolyhedron::new(v, f).unwrap_err();
        assert!(e.to_string().contains("twice"), "{e}");
        assert_eq!(face_index(e), 2);
    }

    #[test]
    fn rejects_non_planar_face() {
        let (mut v, f) = unit_cube();
        v[7].z += 0.01; // lifts a corner of the +z face (5) out of its plane
        let e = ConvexPolyhedron::new(v, f).unwrap_err();
        assert!(e.to_string().contains("not planar"), "{e}");
        assert_eq!(face_index(e), 5);
    }

    #[test]
    fn rejects_collinear_face() {
        let (mut v, mut f) = unit_cube();
        v.push(Vec3::new(0.5, 0.0, 0.0));
        f.push(vec![0, 8, 1]);
        let e = ConvexPolyhedron::new(v, f).unwrap_err();
        assert!(e.to_string().contains("zero area"), "{e}");
        assert_eq!(face_index(e), 6);
    }

    #[test]
    fn rejects_open_solid_naming_the_face_with_the_unmatched_edge() {
        let (v, mut f) = unit_cube();
        f.remove(5); // the +z face; face 0 (-x) has edge 4->6 unmatched
        let e = ConvexPolyhedron::new(v, f).unwrap_err();
        assert!(e.to_string().contains("not closed"), "{e}");
        assert_eq!(face_index(e), 0);
    }

    #[test]
    fn rejects_clockwise_face() {
        let (v, mut f) = unit_cube();
        f[2].reverse();
        let e = ConvexPolyhedron::new(v.clone(), f).unwrap_err();
        assert_eq!(
            e.to_string(),
            "face 2: is wound clockwise seen from outside (its normal points into the solid)"
        );
        let (_, mut f) = unit_cube();
        f.iter_mut().for_each(|x| x.reverse());
        assert_eq!(face_index(ConvexPolyhedron::new(v, f).unwrap_err()), 0);
    }

    #[test]
    fn rejects_non_convex_solid() {
        // A unit cube whose top is a dented pyramid of four triangles.
        let (mut v, f) = unit_cube();
        v.push(Vec3::new(0.5, 0.5, 0.8));
        let mut faces: Vec<Vec<usize>> = f[..5].to_vec();
        faces.extend([vec![4, 5, 8], vec![5, 7, 8], vec![7, 6, 8], vec![6, 4, 8]]);
        let e = ConvexPolyhedron::new(v, faces).unwrap_err();
        assert!(e.to_string().contains("not convex"), "{e}");
        assert_eq!(face_index(e), 5);
    }

    #[test]
    fn rejects_non_convex_face_polygon() {
        // An L-shaped prism: its top and bottom faces are non-convex polygons.
        let l = [
            (0.0, 0.0),
            (2.0, 0.0),
            (2.0, 1.0),
            (1.0, 1.0),
            (1.0, 2.0),
            (0.0, 2.0),
        ];
        let mut v: Vec<Vec3> = l.iter().map(|&(x, y)| Vec3::new(x, y, 0.0)).collect();
        v.extend(l.iter().map(|&(x, y)| Vec3::new(x, y, 1.0)));
        let mut faces = vec![vec![5, 4, 3, 2, 1, 0], vec![6, 7, 8, 9, 10, 11]];
        for k in 0..6 {
            let k1 = (k + 1) % 6;
            faces.push(vec![k, k1, k1 + 6, k + 6]);
        }
        let e = ConvexPolyhedron::new(v, faces).unwrap_err();
        assert!(
            e.to_string().contains("not convex") || e.to_string().contains("not a convex"),
            "{e}"
        );
        assert_eq!(face_index(e), 0);
    }

    #[test]
    fn rejects_flat_solid() {
        let v = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
        ];
        let f = vec![vec![0, 1, 2], vec![0, 2, 3], vec![0, 3, 2], vec![0, 2, 1]];
        assert!(matches!(
            ConvexPolyhedron::new(v, f),
            Err(PolyhedronError::Solid { .. })
        ));
    }

    #[test]
    fn polygon_centroid_of_a_triangle() {
        let p = [
            Vec3::new(0.0, 0.0, 1.0),
            Vec3::new(3.0, 0.0, 1.0),
            Vec3::new(0.0, 3.0, 1.0),
        ];
        let (a, c, n) = polygon_area_centroid(&p);
        assert!((a - 4.5).abs() < 1e-12);
        assert!((c - Vec3::new(1.0, 1.0, 1.0)).norm() < 1e-12);
        assert!((n - Vec3::z()).norm() < 1e-12);
    }
}
