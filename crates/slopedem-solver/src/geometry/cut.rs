//! Cutting a convex polyhedron by a plane into two convex polyhedra, with every face carrying
//! a tag that says where it came from (a domain side, a joint plane, a construction cut...).
//!
//! Each face keeps the exact plane it was made by (`Face::normal`, `Face::offset` are the
//! cutting plane's, not recomputed from the corners), so two blocks cut by one plane share it
//! bit for bit, and contacts between them come out coplanar.

use super::{ConvexPolyhedron, Face, Vec3};
use std::collections::HashMap;

/// An oriented plane: points x with `normal·x = offset`; `normal` is a unit vector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    /// Unit normal.
    pub normal: Vec3,
    /// Offset along the normal.
    pub offset: f64,
}

impl Plane {
    /// The plane through `point` with (not necessarily unit) normal `normal`.
    pub fn through(normal: Vec3, point: Vec3) -> Plane {
        let n = normal.normalize();
        Plane {
            normal: n,
            offset: n.dot(&point),
        }
    }

    /// Signed distance of `p` from the plane (positive on the side the normal points to).
    pub fn distance(&self, p: &Vec3) -> f64 {
        self.normal.dot(p) - self.offset
    }

    /// The same plane with the opposite orientation.
    pub fn flipped(&self) -> Plane {
        Plane {
            normal: -self.normal,
            offset: -self.offset,
        }
    }
}

/// A convex polyhedron with one tag per face (`tags[f]` belongs to `solid.faces[f]`).
#[derive(Debug, Clone, PartialEq)]
pub struct TaggedPolyhedron<T> {
    /// The solid; face planes are the exact construction planes.
    pub solid: ConvexPolyhedron,
    /// Origin of each face.
    pub tags: Vec<T>,
}

impl<T: Clone> TaggedPolyhedron<T> {
    /// An axis-aligned box [lo, hi] with faces −x, +x, −y, +y, −z, +z tagged by `tags` in
    /// that order.
    pub fn from_box(lo: Vec3, hi: Vec3, tags: [T; 6]) -> Self {
        let c = (lo + hi) / 2.0;
        let mut solid = ConvexPolyhedron::cuboid(c, hi - lo, nalgebra::UnitQuaternion::identity());
        // Exact corners and planes (no rounding through the centre and half-size).
        for (i, v) in solid.vertices.iter_mut().enumerate() {
            *v = Vec3::new(
                if i & 1 == 0 { lo.x } else { hi.x },
                if i & 2 == 0 { lo.y } else { hi.y },
                if i & 4 == 0 { lo.z } else { hi.z },
            );
        }
        let offsets = [-lo.x, hi.x, -lo.y, hi.y, -lo.z, hi.z];
        for (f, face) in solid.faces.iter_mut().enumerate() {
            face.offset = offsets[f];
        }
        TaggedPolyhedron {
            solid,
            tags: tags.to_vec(),
        }
    }

    /// Splits by `plane` into the part below it (normal·x ≤ offset; its new face has outward
    /// normal +normal and tag `below_tag`) and the part above it (new face −normal, tag
    /// `above_tag`). Vertices within `eps` of the plane count as on it; a part that would be
    /// empty is `None` (the plane misses or only touches the solid: the whole solid is
    /// returned on its side).
    pub fn split(
        &self,
        plane: &Plane,
        eps: f64,
        below_tag: T,
        above_tag: T,
    ) -> (Option<Self>, Option<Self>) {
        let s: Vec<f64> = self
            .solid
            .vertices
            .iter()
            .map(|v| plane.distance(v))
            .collect();
        let sign: Vec<i8> = s
            .iter()
            .map(|&d| {
                if d > eps {
                    1
                } else if d < -eps {
                    -1
                } else {
                    0
                }
            })
            .collect();
        let any_pos = sign.iter().any(|&x| x > 0);
        let any_neg = sign.iter().any(|&x| x < 0);
        if !any_pos {
            return (Some(self.clone()), None);
        }
        if !any_neg {
            return (None, Some(self.clone()));
        }
        // Intersection points of crossing edges, computed once from the lower vertex index.
        let mut cross: HashMap<(usize, usize), Vec3> = HashMap::new();
        for face in &self.solid.faces {
            let k = face.vertices.len();
            for e in 0..k {
                let (i, j) = (face.vertices[e], face.vertices[(e + 1) % k]);
                if sign[i] * sign[j] < 0 {
                    let (a, b) = (i.min(j), i.max(j));
                    cross.entry((a, b)).or_insert_with(|| {
                        let (va, vb) = (self.solid.vertices[a], self.solid.vertices[b]);
                        va + (vb - va) * (s[a] / (s[a] - s[b]))
                    });
                }
            }
        }
        let below = self.side(plane, -1, &sign, &cross, below_tag);
        let above = self.side(&plane.flipped(), 1, &sign, &cross, above_tag);
        (below, above)
    }

    /// Keeps the part below `plane` (clipping), the new face tagged `tag`.
    pub fn clip(&self, plane: &Plane, eps: f64, tag: T) -> Option<Self> {
        self.split(plane, eps, tag.clone(), tag).0
    }

    /// One side of a split: keep vertices whose sign is `keep` or 0. `cut` is the plane
    /// oriented outward for this side.
    fn side(
        &self,
        cut: &Plane,
        keep: i8,
        sign: &[i8],
        cross: &HashMap<(usize, usize), Vec3>,
        tag: T,
    ) -> Option<Self> {
        let src = &self.solid;
        let mut vertices: Vec<Vec3> = Vec::new();
        let mut old_to_new: Vec<usize> = vec![usize::MAX; src.vertices.len()];
        let mut cross_to_new: HashMap<(usize, usize), usize> = HashMap::new();
        let mut on_plane: Vec<bool> = Vec::new();
        for (i, v) in src.vertices.iter().enumerate() {
            if sign[i] == keep || sign[i] == 0 {
                old_to_new[i] = vertices.len();
                vertices.push(*v);
                on_plane.push(sign[i] == 0);
            }
        }
        let mut faces: Vec<Face> = Vec::new();
        let mut tags: Vec<T> = Vec::new();
        for (f, face) in src.faces.iter().enumerate() {
            let k = face.vertices.len();
            if !face.vertices.iter().any(|&i| sign[i] == keep) {
                continue; // on the other side, or touching the plane only
            }
            let mut idx = Vec::with_capacity(k + 1);
            for e in 0..k {
                let (i, j) = (face.vertices[e], face.vertices[(e + 1) % k]);
                if sign[i] == keep || sign[i] == 0 {
                    idx.push(old_to_new[i]);
                }
                if sign[i] * sign[j] < 0 {
                    let key = (i.min(j), i.max(j));
                    let n = *cross_to_new.entry(key).or_insert_with(|| {
                        vertices.push(cross[&key]);
                        on_plane.push(true);
                        vertices.len() - 1
                    });
                    idx.push(n);
                }
            }
            faces.push(Face {
                vertices: idx.into(),
                normal: face.normal,
                offset: face.offset,
            });
            tags.push(self.tags[f].clone());
        }
        // The cut face: chain the kept faces' edges that lie in the plane, reversed.
        let mut next: HashMap<usize, usize> = HashMap::new();
        for face in &faces {
            let k = face.vertices.len();
            for e in 0..k {
                let (i, j) = (face.vertices[e], face.vertices[(e + 1) % k]);
                if on_plane[i] && on_plane[j] {
                    next.insert(j, i);
                }
            }
        }
        let cap = cut_face(&next, &vertices, cut);
        if cap.len() < 3 {
            return None;
        }
        faces.push(Face {
            vertices: cap.into(),
            normal: cut.normal,
            offset: cut.offset,
        });
        tags.push(tag);
        // Vertices that ended up in no face (none expected) would break validation: drop them.
        let mut used = vec![false; vertices.len()];
        faces
            .iter()
            .flat_map(|f| f.vertices.iter())
            .for_each(|&i| used[i] = true);
        if used.iter().any(|u| !u) {
            let mut remap = vec![usize::MAX; vertices.len()];
            let mut kept = Vec::new();
            for (i, v) in vertices.iter().enumerate() {
                if used[i] {
                    remap[i] = kept.len();
                    kept.push(*v);
                }
            }
            faces
                .iter_mut()
                .for_each(|f| f.vertices.iter_mut().for_each(|i| *i = remap[*i]));
            vertices = kept;
        }
        Some(TaggedPolyhedron {
            solid: ConvexPolyhedron { vertices, faces },
            tags,
        })
    }
}

/// Orders the cut face: follows the chain of in-plane edges; if it does not close over all
/// of them (a near-degenerate cut), falls back to sorting the points by angle about their
/// mean, counter-clockwise about the plane's normal.
fn cut_face(next: &HashMap<usize, usize>, vertices: &[Vec3], cut: &Plane) -> Vec<usize> {
    if next.is_empty() {
        return Vec::new();
    }
    let start = *next.keys().min().expect("non-empty");
    let mut chain = vec![start];
    let mut cur = start;
    while let Some(&n) = next.get(&cur) {
        if n == start {
            break;
        }
        if chain.len() > next.len() {
            break;
        }
        chain.push(n);
        cur = n;
    }
    if chain.len() == next.len() && next.get(&cur) == Some(&start) {
        return chain;
    }
    let mut pts: Vec<usize> = next.keys().copied().chain(next.values().copied()).collect();
    pts.sort_unstable();
    pts.dedup();
    let mean = pts.iter().map(|&i| vertices[i]).sum::<Vec3>() / pts.len() as f64;
    let n = cut.normal;
    let a = if n.x.abs() < 0.9 {
        Vec3::x()
    } else {
        Vec3::y()
    };
    let u = n.cross(&a).normalize();
    let w = n.cross(&u);
    let angle = |i: &usize| {
        let d = vertices[*i] - mean;
        w.dot(&d).atan2(u.dot(&d))
    };
    pts.sort_by(|p, q| angle(p).total_cmp(&angle(q)));
    pts
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_box() -> TaggedPolyhedron<u32> {
        TaggedPolyhedron::from_box(Vec3::zeros(), Vec3::repeat(1.0), [0, 1, 2, 3, 4, 5])
    }

    fn validate(p: &TaggedPolyhedron<u32>) -> ConvexPolyhedron {
        let faces = p.solid.faces.iter().map(|f| f.vertices.to_vec()).collect();
        let v = ConvexPolyhedron::new(p.solid.vertices.clone(), faces).expect("valid piece");
        for (a, b) in v.faces.iter().zip(&p.solid.faces) {
            assert!(
                (a.normal - b.normal).norm() < 1e-9,
                "stored plane differs from the corners"
            );
        }
        v
    }

    #[test]
    fn split_box_by_oblique_plane() {
        let b = unit_box();
        let plane = Plane::through(Vec3::new(1.0, 2.0, 3.0), Vec3::new(0.5, 0.4, 0.45));
        let (lo, hi) = b.split(&plane, 1e-12, 10, 11);
        let (lo, hi) = (lo.unwrap(), hi.unwrap());
        let (vl, vh) = (
            validate(&lo).mass_properties().volume,
            validate(&hi).mass_properties().volume,
        );
        assert!((vl + vh - 1.0).abs() < 1e-12);
        assert_eq!(*lo.tags.last().unwrap(), 10);
        assert_eq!(*hi.tags.last().unwrap(), 11);
        assert!((lo.solid.faces.last().unwrap().normal - plane.normal).norm() < 1e-15);
        assert!((hi.solid.faces.last().unwrap().normal + plane.normal).norm() < 1e-15);
    }

    #[test]
    fn split_through_vertices_and_edges() {
        // The diagonal plane x = y passes through 4 vertices of the unit box.
        let b = unit_box();
        let plane = Plane::through(Vec3::new(1.0, -1.0, 0.0), Vec3::zeros());
        let (lo, hi) = b.split(&plane, 1e-12, 7, 7);
        let (lo, hi) = (lo.unwrap(), hi.unwrap());
        for p in [&lo, &hi] {
            let v = validate(p);
            assert_eq!(v.vertices.len(), 6);
            assert_eq!(v.faces.len(), 5);
            assert!((v.mass_properties().volume - 0.5).abs() < 1e-12);
        }
        // Tags of the kept original faces survive.
        assert!(
            lo.tags.contains(&0)
                && lo.tags.contains(&3)
                && !lo.tags.contains(&1)
                && !lo.tags.contains(&2)
        );
    }

    #[test]
    fn plane_missing_or_touching_keeps_the_whole() {
        let b = unit_box();
        let touching = Plane::through(Vec3::z(), Vec3::new(0.0, 0.0, 1.0));
        let (lo, hi) = b.split(&touching, 1e-12, 9, 9);
        assert_eq!(lo.unwrap(), b);
        assert!(hi.is_none());
        let corner = Plane::through(Vec3::new(1.0, 1.0, 1.0), Vec3::zeros());
        let (lo, hi) = b.split(&corner, 1e-12, 9, 9);
        assert!(lo.is_none());
        assert_eq!(hi.unwrap(), b);
    }

    #[test]
    fn tiny_corner_face_on_a_large_solid_is_valid() {
        // A 10 m box with a corner cut off by a triangle of 0.1 mm sides.
        let b: TaggedPolyhedron<u32> =
            TaggedPolyhedron::from_box(Vec3::zeros(), Vec3::repeat(10.0), [0, 1, 2, 3, 4, 5]);
        let h = 1e-4 / 2f64.sqrt();
        let plane = Plane::through(Vec3::new(1.0, 1.0, 1.0), Vec3::new(10.0 - h, 10.0, 10.0));
        let cut = b.clip(&plane, 1e-12, 6).unwrap();
        let v = validate(&cut);
        assert_eq!(v.faces.len(), 7);
        assert!((v.face_area(6) - 3f64.sqrt() / 4.0 * 1e-8).abs() < 1e-15);
    }

    #[test]
    fn repeated_cuts_keep_volume() {
        let mut pieces = vec![unit_box()];
        let planes = [
            Plane::through(Vec3::new(1.0, 0.2, 0.1), Vec3::new(0.3, 0.0, 0.0)),
            Plane::through(Vec3::new(-0.3, 1.0, 0.4), Vec3::new(0.0, 0.6, 0.0)),
            Plane::through(Vec3::new(0.1, 0.1, 1.0), Vec3::new(0.0, 0.0, 0.5)),
            Plane::through(Vec3::new(1.0, 1.0, 1.0), Vec3::new(0.5, 0.5, 0.5)),
        ];
        for pl in &planes {
            pieces = pieces
                .iter()
                .flat_map(|p| {
                    let (a, b) = p.split(pl, 1e-12, 20, 21);
                    a.into_iter().chain(b)
                })
                .collect();
        }
        assert!(pieces.len() >= 10);
        let total: f64 = pieces
            .iter()
            .map(|p| validate(p).mass_properties().volume)
            .sum();
        assert!((total - 1.0).abs() < 1e-12);
    }
}
