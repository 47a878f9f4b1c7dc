//! The scene document (contract section 1): serde types, parsing with JSON paths, validation.
//!
//! [`parse_scene`] is the one entry point: it deserialises the document (rejecting unknown
//! fields, so a misspelt `frictoin_deg` is an error, not a silent default) and then checks
//! every value, returning the first problem as a [`SceneError`] that names the JSON path.

mod error;
mod history;
mod loads;

mod validate;

pub use crate::contact::LpRule;
pub use error::{SceneError, SceneErrorKind};
pub use history::{check_ids as check_history_ids, HistoryBlocks, HistorySpec, MAX_HISTORY_IDS};
pub use loads::{
    BaseAcceleration, BaseMotionSpec, BoltSpec, ForceSpec, LoadsSpec, SeismicSpec, WaterSpec,
    MAX_BOLTS, MAX_FORCES, MAX_RECORD_SAMPLES,
};
pub use validate::{block_polyhedron, box_rotation, MAX_LP_REFINE};

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A whole scene document, version 1.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Must be 1.
    pub version: u32,
    /// Free text shown in results and job lists.
    #[serde(default)]
    pub label: String,
    /// Gravity vector, m/s². The z axis is not special.
    pub gravity: [f64; 3],
    /// Rock materials by name.
    pub materials: BTreeMap<String, Material>,
    /// Joint (contact face) properties by name.
    pub joints: BTreeMap<String, JointSpec>,
    /// Explicit blocks. Either `blocks` or `slope` must be given, not both.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub blocks: Option<Vec<BlockSpec>>,
    /// A slope to be cut into blocks by its joint sets (contract "Slope form").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slope: Option<SlopeSpec>,
    /// How contact faces are found and discretised.
    #[serde(default)]
    pub contacts: ContactsSpec,
    /// Duration, time step, damping, stop criterion, recording.
    pub control: Control,
    /// Static loads besides gravity: water, seismic coefficient, forces, bolts (contract
    /// 1.1 §2).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "loads::object_only"
    )]
    pub loads: Option<LoadsSpec>,
}

/// A rock material.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Density, kg/m³ (> 0).
    pub density: f64,
}

/// Strength and stiffness of a joint. Exactly one stiffness form is given:
/// direct (`kn`, `ks`), `wave`, `rock` or `infill` (seed paper eq. 11, 14, 15, 17, 18).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct JointSpec {
    /// Friction angle φ in degrees, 0 ≤ φ < 90.
    pub friction_deg: f64,
    /// Peak cohesion, Pa (default 0). Lost at an LP once it slips or opens.
    #[serde(default)]
    pub cohesion: f64,
    /// Peak tensile strength, Pa (default 0: no tension). Lost at an LP once it slips or opens.
    #[serde(default)]
    pub tensile_strength: f64,
    /// Direct normal stiffness per unit area, N/m³.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kn: Option<f64>,
    /// Direct shear stiffness per unit area, N/m³.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ks: Option<f64>,
    /// Stiffness from the measured wave velocities of the rock mass (eq. 14, 15).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wave: Option<WaveStiffness>,
    /// Stiffness from intact rock and joint in series (eq. 11).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rock: Option<RockStiffness>,
    /// Stiffness from a soft infill layer (eq. 17, 18).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub infill: Option<InfillStiffness>,
    /// Keeps the joint's faces dry under `loads.water` (default false).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub drained: bool,
}

/// `"wave": {"vp", "vs", "block_size"}`: Kn = vp²·ρ/L (eq. 14), Ks = 4·ρ·vs²/(3L) (eq. 15).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WaveStiffness {
    /// P-wave velocity of the jointed rock mass, m/s.
    pub vp: f64,
    /// S-wave velocity of the jointed rock mass, m/s.
    pub vs: f64,
    /// Block size L, m.
    pub block_size: f64,
}

/// `"rock": {"young", "block_size", "joint_kn", "ks_ratio"}`: k_q = E·Kn_j/(L·Kn_j + E) (eq. 11).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RockStiffness {
    /// Young's modulus of the intact rock E, Pa.
    pub young: f64,
    /// Block size L, m.
    pub block_size: f64,
    /// Normal stiffness of the joint itself Kn_j, N/m³.
    pub joint_kn: f64,
    /// ks / kn.
    pub ks_ratio: f64,
}

/// `"infill": {...}`: π1 = E·Tj/(Ej·L), E_q = E/(1+π1) (eq. 17), k_q = E_q/L (eq. 18).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct InfillStiffness {
    /// Young's modulus of the intact rock E, Pa.
    pub young: f64,
    /// Young's modulus of the infill Ej, Pa.
    pub infill_young: f64,
    /// Infill thickness Tj, m.
    pub infill_thickness: f64,
    /// Block size L, m.
    pub block_size: f64,
    /// ks / kn.
    pub ks_ratio: f64,
}

/// One rigid block: a box or a convex polyhedron.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BlockSpec {
    /// Unique id.
    pub id: String,
    /// Name of an entry of `materials`.
    pub material: String,
    /// A fixed block is a boundary that never moves.
    #[serde(default)]
    pub fixed: bool,
    /// An axis-aligned box, optionally rotated about its centre.
    #[serde(default, rename = "box", skip_serializing_if = "Option::is_none")]
    pub box_: Option<BoxSpec>,
    /// A convex polyhedron by vertices and counter-clockwise faces.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub polyhedron: Option<PolyhedronSpec>,
    /// Initial velocity of the centroid, m/s (free blocks only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity: Option<[f64; 3]>,
    /// Initial angular velocity, rad/s, world frame (free blocks only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angular_velocity: Option<[f64; 3]>,
    /// Makes a free `box` block the seed's deformable 25-point system (contract 1.1 §7;
    /// [`crate::deformable`]); absent: the block is rigid.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deformable: Option<DeformableSpec>,
}

/// `blocks[].deformable`: the rock of a deformable block (contract 1.1 §7).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DeformableSpec {
    /// Young's modulus E of the intact rock, Pa (> 0).
    pub young: f64,
    /// Poisson's ratio ν, 0 ≤ ν < 0.5.
    pub poisson: f64,
    /// Indentation η of the lumped points toward the centroid (seed Fig. 7), 0 ≤ η ≤
    /// [`crate::deformable::MAX_INDENT`]; default 0 (the LPs lie on the faces). With η > 0
    /// the joint's springs become the rock layer between the indented points, K_n = E/(η·L).
    #[serde(default)]
    pub indent: f64,
}

/// `"box": {"center", "size", "rotation"}`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BoxSpec {
    /// Centre, m.
    pub center: [f64; 3],
    /// Edge lengths along x, y, z before rotation, m (> 0).
    pub size: [f64; 3],
    /// Rotation about the box centre.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation: Option<RotationSpec>,
}

/// A rotation by `angle_deg` about `axis` (right-hand rule).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RotationSpec {
    /// Rotation axis (need not be unit length, must not be zero).
    pub axis: [f64; 3],
    /// Angle in degrees.
    pub angle_deg: f64,
}

/// `"polyhedron": {"vertices", "faces"}`; faces list vertex indices counter-clockwise seen
/// from outside.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PolyhedronSpec {
    /// Vertex coordinates, m.
    pub vertices: Vec<[f64; 3]>,
    /// Faces as lists of vertex indices.
    pub faces: Vec<Vec<usize>>,
}

/// `contacts`: contact detection and discretisation settings.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ContactsSpec {
    /// Joint used by contact faces not named in `pairs` (default `"default"`).
    #[serde(default = "default_joint_name")]
    pub joint: String,
    /// Distance within which two faces count as coplanar, m (default 1e-6).
    #[serde(default = "default_tolerance")]
    pub tolerance: f64,
    /// Largest initial gap that still makes a (force-free until closed) contact, m (default 0).
    #[serde(default)]
    pub max_gap: f64,
    /// Joint overrides for named block pairs.
    #[serde(default)]
    pub pairs: Vec<PairSpec>,
    /// Lumped-point rule (default `triangle_centroid`).
    #[serde(default)]
    pub lp_rule: LpRule,
    /// Split every LP triangle r times into four (4^r LPs per triangle), default 0, at most 5.
    #[serde(default)]
    pub lp_refine: u32,
}

impl Default for ContactsSpec {
    fn default() -> Self {
        ContactsSpec {
            joint: default_joint_name(),
            tolerance: default_tolerance(),
            max_gap: 0.0,
            pairs: Vec::new(),
            lp_rule: LpRule::default(),
            lp_refine: 0,
        }
    }
}

fn default_joint_name() -> String {
    "default".to_string()
}
fn default_tolerance() -> f64 {
    1.0e-6
}

/// A joint override for the contact faces between blocks `a` and `b`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PairSpec {
    /// Block id.
    pub a: String,
    /// Block id.
    pub b: String,
    /// Joint name.
    pub joint: String,
}

/// `control`: how long, with what time step, damping, stop rule and recording.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Control {
    /// Simulated time, s (> 0).
    pub duration: f64,
    /// Step limit (default 10,000,000).
    #[serde(default = "default_max_steps")]
    pub max_steps: u64,
    /// Fixed time step, s; null or absent for automatic.
    #[serde(default)]
    pub dt: Option<f64>,
    /// Automatic dt = dt_factor × T_min, in (0, 0.3] (default 0.1).
    #[serde(default = "default_dt_factor")]
    pub dt_factor: f64,
    /// Mass and contact damping as fractions of critical.
    #[serde(default)]
    pub damping: Damping,
    /// Stop criterion.
    #[serde(default)]
    pub stop: Stop,
    /// One energy record every that many steps (default 10; the first and last always).
    #[serde(default = "default_record_every")]
    pub record_every: u64,
    /// false keeps every block's orientation fixed (translation only). Default true.
    #[serde(default = "default_true")]
    pub rotation: bool,
    /// `dynamic` (default) or `fos`.
    #[serde(default)]
    pub analysis: Analysis,
    /// Strength-reduction settings for `analysis: "fos"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fos: Option<FosSpec>,
    /// Wall-clock limit for this job, s (the service also has `--max-job-seconds`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_wall_seconds: Option<f64>,
    /// The state the run starts from (contract 1.1 §1). Absent: [`Scene::initial`] resolves
    /// it (`equilibrium` for slope scenes and `analysis: "fos"`, `at_rest` otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial: Option<Initial>,
    /// Block histories to store (contract 1.1 §4); absent: none. An object or null (serde
    /// would also take an array of its fields).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "loads::object_only"
    )]
    pub history: Option<HistorySpec>,
}

fn default_max_steps() -> u64 {
    10_000_000
}
fn default_dt_factor() -> f64 {
    0.1
}
fn default_record_every() -> u64 {
    10
}
fn default_true() -> bool {
    true
}

/// `control.damping`.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct Damping {
    /// Mass-proportional damping ζm, fraction of critical (default 0).
    #[serde(default)]
    pub mass: f64,
    /// Stiffness-proportional (contact) damping ζc, fraction of critical (default 0).
    #[serde(default)]
    pub contact: f64,
}

/// Stop modes (contract `control.stop.mode`).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum StopMode {
    /// Run to `duration` / `max_steps`.
    #[default]
    None,
    /// Stop when E'k = Ek − Ek(sliding) < tolerance × max Ek seen (seed eq. 24).
    NonslidingEnergy,
    /// Stop when |Ek(n) − Ek(n−1)| / Ek(n) < epsilon (seed eq. 25).
    RelativeChange,
}

/// `control.stop`.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Stop {
    /// Stop mode (default `none`).
    #[serde(default)]
    pub mode: StopMode,
    /// For `nonsliding_energy` (default 1e-6).
    #[serde(default = "default_stop_tolerance")]
    pub tolerance: f64,
    /// For `relative_change` (default 1e-4).
    #[serde(default = "default_stop_epsilon")]
    pub epsilon: f64,
    /// No stop is taken before this step (default 100).
    #[serde(default = "default_min_steps")]
    pub min_steps: u64,
}

impl Default for Stop {
    fn default() -> Self {
        Stop {
            mode: StopMode::None,
            tolerance: default_stop_tolerance(),
            epsilon: default_stop_epsilon(),
            min_steps: default_min_steps(),
        }
    }
}

fn default_stop_tolerance() -> f64 {
    1.0e-6
}
fn default_stop_epsilon() -> f64 {
    1.0e-4
}
fn default_min_steps() -> u64 {
    100
}

/// `control.analysis`.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum Analysis {
    /// One dynamic run.
    #[default]
    Dynamic,
    /// Factor of safety by strength reduction.
    Fos,
}

/// `control.initial` (contract 1.1 §1).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Initial {
    /// Version 1: springs start unloaded and the body forces act at once.
    AtRest,
    /// The static elastic equilibrium of the free blocks under every static load, every LP
    /// bonded and linear (kn·Ai, ks·Ai), solved as one sparse system
    /// ([`crate::dynamics::equilibrium`]); the run starts there with zero velocities.
    Equilibrium,
}

impl Initial {
    /// The name in the scene and the result: `"at_rest"` or `"equilibrium"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Initial::AtRest => "at_rest",
            Initial::Equilibrium => "equilibrium",
        }
    }
}

/// `control.fos`.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FosSpec {
    /// Bisection stops when the bracket is narrower than this (default 0.01).
    #[serde(default = "fos_tolerance")]
    pub tolerance: f64,
    /// Lower end of the search (default 0.2).
    #[serde(default = "fos_min")]
    pub min: f64,
    /// Upper end of the search (default 5).
    #[serde(default = "fos_max")]
    pub max: f64,
    /// Trial limit (default 30).
    #[serde(default = "fos_max_trials")]
    pub max_trials: u32,
    /// A trial fails when a block moves further than this, m (default 0.01).
    #[serde(default = "fos_failure_displacement")]
    pub failure_displacement: f64,
}

impl Default for FosSpec {
    fn default() -> Self {
        FosSpec {
            tolerance: fos_tolerance(),
            min: fos_min(),
            max: fos_max(),
            max_trials: fos_max_trials(),
            failure_displacement: fos_failure_displacement(),
        }
    }
}

fn fos_tolerance() -> f64 {
    0.01
}
fn fos_min() -> f64 {
    0.2
}
fn fos_max() -> f64 {
    5.0
}
fn fos_max_trials() -> u32 {
    30
}
fn fos_failure_displacement() -> f64 {
    0.01
}

/// The slope form (contract section 1, "Slope form"): cut into blocks by [`crate::geometry`].
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SlopeSpec {
    /// Axis-aligned domain box.
    pub domain: DomainSpec,
    /// Ground profile as (x, z) points with increasing x, extruded over the domain's y range.
    pub surface: Vec<[f64; 2]>,
    /// Material of every generated block.
    pub material: String,
    /// Families of parallel joints.
    #[serde(default)]
    pub joint_sets: Vec<JointSetSpec>,
    /// Single joint planes.
    #[serde(default)]
    pub planes: Vec<PlaneSpec>,
    /// Which domain boundaries fix the blocks touching them.
    #[serde(default)]
    pub fixed: SlopeFixed,
    /// Joint for faces that are construction cuts, not joints.
    pub intact: String,
    /// Seed for persistence draws.
    #[serde(default)]
    pub seed: u64,
    /// Blocks smaller than this (m³) are slivers: merged into a neighbour where the union is
    /// convex, else dropped with a warning. Default: 1e-3 × (smallest joint-set spacing)³,
    /// or 1e-6 × the domain volume when there are no joint sets.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_block_volume: Option<f64>,
    /// Blocks more elongated than this are slivers too (ratio of the longest to the shortest
    /// edge of the box with the same principal second moments; a cube is 1). Default 100.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_aspect_ratio: Option<f64>,
    /// The scene is rejected if cutting would make more blocks than this. Default 1,000,000.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_blocks: Option<usize>,
    /// Azimuth (degrees clockwise from north) of the profile's x axis. Default 90: x east,
    /// y north, as in the contract. Another value rotates the slope about the vertical axis
    /// through the world origin: `domain` and `surface` are then in the slope's own frame
    /// (x along the azimuth, y 90° counter-clockwise from it, z up), while joint orientations,
    /// `origin`, `through` and the generated blocks are in world coordinates.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x_azimuth_deg: Option<f64>,
}

/// `slope.domain`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DomainSpec {
    /// Minimum corner, m.
    pub min: [f64; 3],
    /// Maximum corner, m.
    pub max: [f64; 3],
}

/// A joint set: parallel planes `spacing` apart through `origin`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct JointSetSpec {
    /// Dip, degrees from horizontal.
    pub dip_deg: f64,
    /// Dip direction, degrees clockwise from north (+y).
    pub dip_direction_deg: f64,
    /// Spacing, m.
    pub spacing: f64,
    /// A point on one plane of the set.
    #[serde(default)]
    pub origin: [f64; 3],
    /// Probability that a face of this set is a joint (else intact), default 1.
    #[serde(default = "default_one")]
    pub persistence: f64,
    /// Joint name.
    pub joint: String,
}

fn default_one() -> f64 {
    1.0
}

/// A single joint plane.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PlaneSpec {
    /// Dip, degrees.
    pub dip_deg: f64,
    /// Dip direction, degrees clockwise from north.
    pub dip_direction_deg: f64,
    /// A point on the plane.
    pub through: [f64; 3],
    /// Joint name.
    pub joint: String,
}

/// `slope.fixed`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SlopeFixed {
    /// Fix blocks touching z = min.
    #[serde(default = "default_true")]
    pub bottom: bool,
    /// Fix blocks touching the x end under the highest ground.
    #[serde(default = "default_true")]
    pub back: bool,
    /// Fix blocks touching y = min and y = max.
    #[serde(default = "default_true")]
    pub sides: bool,
}

impl Default for SlopeFixed {
    fn default() -> Self {
        SlopeFixed {
            bottom: true,
            back: true,
            sides: true,
        }
    }
}

/// Parses and validates a scene document. The error names the JSON path of the first problem.
pub fn parse_scene(json: &str) -> Result<Scene, SceneError> {
    let de = &mut serde_json::Deserializer::from_str(json);
    let scene: Scene =
        serde_path_to_error::deserialize(&mut *de).map_err(SceneError::from_serde)?;
    // Anything but whitespace after the document (`{…} xyz`) is malformed JSON.
    de.end().map_err(|e| SceneError {
        kind: SceneErrorKind::MalformedJson,
        path: String::new(),
        message: format!("trailing characters after the JSON document: {e}"),
    })?;
    validate::validate(&scene)?;
    Ok(scene)
}

/// Validates a scene value built in code (the same checks as [`parse_scene`]).
pub fn validate_scene(scene: &Scene) -> Result<(), SceneError> {
    validate::validate(scene)
}

impl Scene {
    /// The start this scene's run uses (contract 1.1 §1): `control.initial` when given, else
    /// `equilibrium` for a slope scene (`slope`) or `analysis: "fos"`, `at_rest` otherwise.
    pub fn initial(&self) -> Initial {
        match self.control.initial {
            Some(i) => i,
            // The equilibrium start does not model deformable blocks' internal springs (their
            // validation rejects asking for it).
            None if self.has_deformable() => Initial::AtRest,
            None if self.slope.is_some()
                || self.control.analysis == Analysis::Fos
                || self.base_motion().is_some() =>
            {
                Initial::Equilibrium
            }
            None => Initial::AtRest,
        }
    }

    /// Whether some block is deformable (`blocks[].deformable`).
    pub fn has_deformable(&self) -> bool {
        self.blocks
            .as_ref()
            .is_some_and(|b| b.iter().any(|b| b.deformable.is_some()))
    }

    /// The scene's base-motion record (`loads.base_motion`), if any.
    pub fn base_motion(&self) -> Option<&BaseMotionSpec> {
        self.loads.as_ref()?.base_motion.as_ref()
    }

    /// The canonical JSON form (keys sorted, no whitespace) used for hashing.
    pub fn canonical_json(&self) -> String {
        // serde_json::Value keeps maps sorted (BTreeMap) without the preserve_order feature.
        let v = serde_json::to_value(self).expect("scene serialises");
        serde_json::to_string(&v).expect("value serialises")
    }

    /// SHA-256 of [`Scene::canonical_json`], hex. The block list is fed to the hash one block
    /// at a time, so a million-block scene never exists as one JSON value for it (~1.5 GB).
    pub fn canonical_hash(&self) -> String {
        use sha2::{Digest, Sha256};
        let mut h = Sha256::new();
        self.write_canonical(&mut |bytes| h.update(bytes));
        h.finalize().iter().map(|b| format!("{b:02x}")).collect()
    }

    /// Feeds [`Scene::canonical_json`] to `out` in pieces. With sorted keys `"blocks"` is the
    /// first key of the document, so the canonical form of the scene with an empty block list
    /// starts `{"blocks":[]` and the blocks' own canonical forms go between those brackets.
    fn write_canonical(&self, out: &mut dyn FnMut(&[u8])) {
        let Some(blocks) = &self.blocks else {
            out(self.canonical_json().as_bytes());
            return;
        };
        let shell = Scene {
            version: self.version,
            label: self.label.clone(),
            gravity: self.gravity,
            materials: self.materials.clone(),
            joints: self.joints.clone(),
            blocks: Some(Vec::new()),
            slope: self.slope.clone(),
            contacts: self.contacts.clone(),
            control: self.control.clone(),
            loads: self.loads.clone(),
        }
        .canonical_json();
        let Some(rest) = shell.strip_prefix("{\"blocks\":[]") else {
            out(self.canonical_json().as_bytes());
            return;
        };
        out(b"{\"blocks\":[");
        for (i, b) in blocks.iter().enumerate() {
            if i > 0 {
                out(b",");
            }
            let v = serde_json::to_value(b).expect("block serialises");
            out(serde_json::to_string(&v)
                .expect("value serialises")
                .as_bytes());
        }
        out(b"]");
        out(rest.as_bytes());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// SHA-256 of the whole canonical document, the definition the streamed hash must keep.
    fn whole_hash(scene: &Scene) -> String {
        use sha2::{Digest, Sha256};
        Sha256::digest(scene.canonical_json().as_bytes())
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect()
    }

    #[test]
    fn the_streamed_scene_hash_is_the_hash_of_the_canonical_document() {
        for text in [
            include_str!("../../../../examples/stack-of-five.json"),
            include_str!("../../../../examples/sliding-block.json"),
            include_str!("../../../../examples/toppling-column.json"),
            include_str!("../../../../examples/wedge-slope.json"),
        ] {
            let scene = parse_scene(text).expect("example");
            assert_eq!(
                scene.canonical_hash(),
                whole_hash(&scene),
                "{}",
                scene.label
            );
            // The streamed path (not its fallback) runs for block scenes: "blocks" comes first.
            if scene.blocks.is_some() {
                assert!(scene.canonical_json().starts_with("{\"blocks\":[{"));
            }
        }
        // It sees every block: changing one changes the hash.
        let mut scene =
            parse_scene(include_str!("../../../../examples/stack-of-five.json")).unwrap();
        let before = scene.canonical_hash();
        scene.blocks.as_mut().unwrap()[2].id.push('x');
        assert_ne!(scene.canonical_hash(), before);
        assert_eq!(scene.canonical_hash(), whole_hash(&scene));
    }
}
