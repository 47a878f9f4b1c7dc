//! The static loads of a scene (contract 1.1 §2, `loads`): water pressure in the joints, a
//! pseudo-static seismic coefficient, applied forces and rock bolts.

use serde::{Deserialize, Deserializer, Serialize};

/// Deserialises an optional struct from a JSON object or null only: serde's derived structs
/// also accept an array of their fields in order (`"loads": [null, null]`), which the
/// contract does not allow.
pub(super) fn object_only<'de, D, T>(d: D) -> Result<Option<T>, D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de>,
{
    struct ObjectOrNull<T>(std::marker::PhantomData<T>);
    impl<'de, T: Deserialize<'de>> serde::de::Visitor<'de> for ObjectOrNull<T> {
        type Value = Option<T>;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("an object or null")
        }
        fn visit_unit<E: serde::de::Error>(self) -> Result<Self::Value, E> {
            Ok(None)
        }
        fn visit_none<E: serde::de::Error>(self) -> Result<Self::Value, E> {
            Ok(None)
        }
        fn visit_map<A: serde::de::MapAccess<'de>>(self, map: A) -> Result<Self::Value, A::Error> {
            T::deserialize(serde::de::value::MapAccessDeserializer::new(map)).map(Some)
        }
    }
    d.deserialize_any(ObjectOrNull(std::marker::PhantomData))
}

/// `loads`: everything besides gravity that acts on the blocks. Every part is optional; a
/// scene without `loads` runs exactly as a version-1 scene.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LoadsSpec {
    /// Pore pressure in the joints from a phreatic surface.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "object_only"
    )]
    pub water: Option<WaterSpec>,
    /// Pseudo-static seismic coefficient.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "object_only"
    )]
    pub seismic: Option<SeismicSpec>,
    /// Constant point loads on free blocks.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub forces: Vec<ForceSpec>,
    /// Rock bolts, cables and anchors: axial bars between two blocks.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub bolts: Vec<BoltSpec>,
    /// An earthquake: the acceleration record of the rigid base (contract 1.1 §3).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "object_only"
    )]
    pub base_motion: Option<BaseMotionSpec>,
}

/// `loads.base_motion`: every fixed block moves as one rigid base with acceleration samples ×
/// `scale`, linear between samples (spaced `dt`), zero after the record ends; a missing
/// component is zero. Results are in the base's frame.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BaseMotionSpec {
    /// Sample spacing, s (> 0). The automatic time step is at most this.
    pub dt: f64,
    /// Factor on every sample (default 1: samples in m/s²; 9.81 for samples in g).
    #[serde(default = "default_scale")]
    pub scale: f64,
    /// The samples of each world component (x east, y north, z up), at t = 0, dt, 2·dt, …
    pub acceleration: BaseAcceleration,
}

fn default_scale() -> f64 {
    1.0
}

impl BaseMotionSpec {
    /// Duration of the record, s: the last sample of its longest component.
    pub fn duration(&self) -> f64 {
        let a = &self.acceleration;
        let n = a.x.len().max(a.y.len()).max(a.z.len());
        n.saturating_sub(1) as f64 * self.dt
    }
}

/// The three components of a base-motion record (each may be missing or empty: zero).
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BaseAcceleration {
    /// Samples along x.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub x: Vec<f64>,
    /// Samples along y.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub y: Vec<f64>,
    /// Samples along z.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub z: Vec<f64>,
}

/// Most bolts a scene may have: each end is located among all blocks at submit.
pub const MAX_BOLTS: usize = 2_000;
/// Most applied forces a scene may have.
pub const MAX_FORCES: usize = 100_000;

/// Most samples a base-motion component may have (10⁶: 2.8 hours at 100 Hz).
pub const MAX_RECORD_SAMPLES: usize = 1_000_000;

impl LoadsSpec {
    /// True when nothing is loaded (no water, no seismic coefficient, no force, no bolt).
    pub fn is_empty(&self) -> bool {
        self.water.is_none()
            && self.seismic.is_none()
            && self.forces.is_empty()
            && self.bolts.is_empty()
    }
}

/// `loads.water`: u = unit_weight·max(0, H − z) at a point, H the phreatic elevation from
/// `level` or `profile` (exactly one). Gravity must point along −z.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WaterSpec {
    /// Unit weight of water γw, N/m³ (default 9810).
    #[serde(default = "default_unit_weight")]
    pub unit_weight: f64,
    /// Phreatic elevation H, m (one level everywhere).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub level: Option<f64>,
    /// Phreatic elevation as [[x, z], …], x strictly increasing, linear between the points,
    /// constant beyond the ends and extruded along y (in the slope form: along the slope's
    /// strike, x being the profile's own x).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub profile: Option<Vec<[f64; 2]>>,
}

fn default_unit_weight() -> f64 {
    9810.0
}

/// `loads.seismic`: a constant body force m·|g|·(horizontal·d + vertical·u) on every free
/// block, d the horizontal unit vector at `direction_deg`, u = −g/|g|.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SeismicSpec {
    /// Horizontal coefficient k_h (α in Hoek–Bray), dimensionless (default 0).
    #[serde(default)]
    pub horizontal: f64,
    /// Azimuth of the horizontal force, degrees clockwise from north (+y; 90 = +x). Default:
    /// out of the slope in the slope form; required otherwise when `horizontal` ≠ 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub direction_deg: Option<f64>,
    /// Vertical coefficient k_v, upward positive, dimensionless (default 0).
    #[serde(default)]
    pub vertical: f64,
}

/// `loads.forces[]`: a constant force on a free block.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ForceSpec {
    /// Id of the (free) block it acts on.
    pub block: String,
    /// Force, N, world frame; its direction stays fixed.
    pub force: [f64; 3],
    /// Point of application, world frame at set-up, m (default: the centroid); it moves with
    /// the block.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub point: Option<[f64; 3]>,
}

/// `loads.bolts[]`: a straight bar from `head` to `anchor`, each end fixed in the block that
/// contains it.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BoltSpec {
    /// Name shown in the result.
    pub id: String,
    /// Head end, m (world frame at set-up).
    pub head: [f64; 3],
    /// Anchor end, m.
    pub anchor: [f64; 3],
    /// Axial stiffness E·A/L, N/m (> 0).
    pub stiffness: f64,
    /// Axial capacity (yield force), N (> 0).
    pub capacity: f64,
    /// Pretension, N, 0 ≤ pretension ≤ capacity (default 0).
    #[serde(default)]
    pub pretension: f64,
    /// Dowel shear stiffness where the bar crosses the joint, N/m (default 0: none).
    #[serde(default)]
    pub shear_stiffness: f64,
    /// Dowel shear capacity, N (default 0).
    #[serde(default)]
    pub shear_capacity: f64,
}

use super::validate::{finite, finite3, non_negative, positive};
use super::{Scene, SceneError};

type R = Result<(), SceneError>;

fn invalid(path: impl Into<String>, msg: impl Into<String>) -> SceneError {
    SceneError::invalid(path, msg)
}

/// Value checks of `loads` (each names its JSON path). For explicit blocks the blocks named by
/// forces and the blocks holding each bolt end are checked here too; the slope form's
/// generated blocks are checked at set-up.
pub(super) fn validate(scene: &Scene, loads: &LoadsSpec) -> R {
    if loads.bolts.len() > MAX_BOLTS {
        return Err(invalid(
            "loads.bolts",
            format!(
                "{} bolts, more than the {MAX_BOLTS} a scene may have",
                loads.bolts.len()
            ),
        ));
    }
    if loads.forces.len() > MAX_FORCES {
        return Err(invalid(
            "loads.forces",
            format!(
                "{} forces, more than the {MAX_FORCES} a scene may have",
                loads.forces.len()
            ),
        ));
    }
    if let Some(w) = &loads.water {
        validate_water(scene, w)?;
    }
    if let Some(s) = &loads.seismic {
        finite("loads.seismic.horizontal", s.horizontal)?;
        finite("loads.seismic.vertical", s.vertical)?;
        if let Some(d) = s.direction_deg {
            finite("loads.seismic.direction_deg", d)?;
        } else if s.horizontal != 0.0 && scene.slope.is_none() {
            return Err(invalid(
                "loads.seismic.direction_deg",
                "needed with a horizontal coefficient (only the slope form has a default: out of the slope)",
            ));
        }
        if scene.gravity.iter().all(|g| *g == 0.0) {
            return Err(invalid(
                "loads.seismic",
                "a seismic coefficient needs gravity (it is a multiple of |g|)",
            ));
        }
    }
    for (k, f) in loads.forces.iter().enumerate() {
        let path = format!("loads.forces[{k}]");
        finite3(&format!("{path}.force"), &f.force)?;
        if let Some(p) = &f.point {
            finite3(&format!("{path}.point"), p)?;
        }
        if let Some(blocks) = &scene.blocks {
            match blocks.iter().find(|b| b.id == f.block) {
                None => {
                    return Err(invalid(
                        format!("{path}.block"),
                        format!("unknown block \"{}\"", f.block),
                    ))
                }
                Some(b) if b.fixed => {
                    return Err(invalid(
                        format!("{path}.block"),
                        format!("block \"{}\" is fixed: a force on it does nothing", f.block),
                    ))
                }
                Some(_) => {}
            }
        }
    }
    if let Some(b) = &loads.base_motion {
        validate_base_motion(scene, b)?;
    }
    validate_bolts(scene, loads)
}

fn validate_base_motion(scene: &Scene, b: &BaseMotionSpec) -> R {
    positive("loads.base_motion.dt", b.dt)?;
    finite("loads.base_motion.scale", b.scale)?;
    let a = &b.acceleration;
    for (name, samples) in [("x", &a.x), ("y", &a.y), ("z", &a.z)] {
        let path = format!("loads.base_motion.acceleration.{name}");
        if samples.len() > MAX_RECORD_SAMPLES {
            return Err(invalid(
                path,
                format!(
                    "{} samples, more than the {MAX_RECORD_SAMPLES} a record may have",
                    samples.len()
                ),
            ));
        }
        if let Some(i) = samples.iter().position(|x| !x.is_finite()) {
            return Err(invalid(format!("{path}[{i}]"), "must be a finite number"));
        }
    }
    if a.x.is_empty() && a.y.is_empty() && a.z.is_empty() {
        return Err(invalid(
            "loads.base_motion.acceleration",
            "give samples for at least one of x, y, z",
        ));
    }
    if scene.control.analysis == super::Analysis::Fos {
        return Err(invalid(
            "loads.base_motion",
            "a factor-of-safety search is static: use loads.seismic for a pseudo-static coefficient",
        ));
    }
    Ok(())
}

fn validate_water(scene: &Scene, w: &WaterSpec) -> R {
    let g = scene.gravity;
    if !(g[0] == 0.0 && g[1] == 0.0 && g[2] < 0.0) {
        return Err(invalid(
            "loads.water",
            format!("water needs gravity along -z (pressure is γw·(H − z)); gravity is {g:?}"),
        ));
    }
    positive("loads.water.unit_weight", w.unit_weight)?;
    match (&w.level, &w.profile) {
        (Some(_), Some(_)) => Err(invalid("loads.water", "give level or profile, not both")),
        (None, None) => Err(invalid(
            "loads.water",
            "give level (an elevation) or profile ([[x, z], ...])",
        )),
        (Some(h), None) => finite("loads.water.level", *h),
        (None, Some(p)) => {
            if p.is_empty() {
                return Err(invalid(
                    "loads.water.profile",
                    "needs at least one [x, z] point",
                ));
            }
            for (i, q) in p.iter().enumerate() {
                let path = format!("loads.water.profile[{i}]");
                if !(q[0].is_finite() && q[1].is_finite()) {
                    return Err(invalid(path, "must be finite"));
                }
                if i > 0 && q[0] <= p[i - 1][0] {
                    return Err(invalid(
                        path,
                        format!("x must increase strictly ({} after {})", q[0], p[i - 1][0]),
                    ));
                }
            }
            Ok(())
        }
    }
}

fn validate_bolts(scene: &Scene, loads: &LoadsSpec) -> R {
    let mut ids = std::collections::HashSet::new();
    for (k, b) in loads.bolts.iter().enumerate() {
        let path = format!("loads.bolts[{k}]");
        if b.id.is_empty() {
            return Err(invalid(format!("{path}.id"), "must not be empty"));
        }
        if !ids.insert(b.id.as_str()) {
            return Err(invalid(
                format!("{path}.id"),
                format!("duplicate bolt id \"{}\"", b.id),
            ));
        }
        finite3(&format!("{path}.head"), &b.head)?;
        finite3(&format!("{path}.anchor"), &b.anchor)?;
        if b.head == b.anchor {
            return Err(invalid(format!("{path}.anchor"), "must differ from head"));
        }
        positive(&format!("{path}.stiffness"), b.stiffness)?;
        positive(&format!("{path}.capacity"), b.capacity)?;
        non_negative(&format!("{path}.pretension"), b.pretension)?;
        if b.pretension > b.capacity {
            return Err(invalid(
                format!("{path}.pretension"),
                format!("{} exceeds the capacity {}", b.pretension, b.capacity),
            ));
        }
        non_negative(&format!("{path}.shear_stiffness"), b.shear_stiffness)?;
        non_negative(&format!("{path}.shear_capacity"), b.shear_capacity)?;
        if b.shear_stiffness > 0.0 && b.shear_capacity == 0.0 {
            return Err(invalid(
                format!("{path}.shear_capacity"),
                "must be > 0 when shear_stiffness is given (a dowel with no capacity carries nothing)",
            ));
        }
    }
    if let (Some(blocks), false) = (&scene.blocks, loads.bolts.is_empty()) {
        let solids: Vec<_> = blocks
            .iter()
            .enumerate()
            .map(|(i, b)| super::block_polyhedron(&format!("blocks[{i}]"), b))
            .collect::<Result<_, _>>()?;
        let ids: Vec<String> = blocks.iter().map(|b| b.id.clone()).collect();
        let ends = crate::loads::bolt_blocks(loads, &solids, &ids)?;
        if let Some(k) = ends.iter().position(|e| e.iter().all(|&i| blocks[i].fixed)) {
            return Err(invalid(
                format!("loads.bolts[{k}]"),
                "both ends lie in fixed blocks: the bolt holds nothing",
            ));
        }
    }
    Ok(())
}
