//! The typed `kinematics` report of a slope scene (fields in name order, as the result
//! document has always listed them; see the parent module for their meaning).

use serde::{Deserialize, Serialize};

/// `kinematics`: Markland's tests and the limit equilibrium of the removable bodies.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KinematicsReport {
    /// Removable bodies, lowest factor first.
    pub blocks: Vec<BodyReport>,
    /// Why there is no limit-equilibrium check (the slope could not be generated).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// The profile segments that are not level.
    pub faces: Vec<FaceReport>,
    /// The lateral limits of the planar and toppling tests, degrees.
    pub lateral_limits_deg: LateralLimits,
    /// Planar-sliding tests.
    pub planar: Vec<PlanarEntry>,
    /// The joint orientations tested.
    pub planes: Vec<PlaneReport>,
    /// Sources for which some face's test is possible.
    pub possible: Possible,
    /// Counts and the lowest factor (null without a limit-equilibrium check).
    pub summary: Option<Summary>,
    /// Toppling tests.
    pub toppling: Vec<TopplingEntry>,
    /// Wedge tests.
    pub wedge: Vec<WedgeEntry>,
}

/// A profile segment of the slope face.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaceReport {
    /// Dip, degrees.
    pub dip_deg: f64,
    /// Dip direction of the outward normal, degrees clockwise from north.
    pub dip_direction_deg: f64,
    /// Start (x, z), slope frame, m.
    pub from: [f64; 2],
    /// Index along the clipped profile.
    pub index: usize,
    /// End (x, z), slope frame, m.
    pub to: [f64; 2],
}

/// A joint orientation with the strength of its joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlaneReport {
    /// Cohesion, Pa.
    pub cohesion: f64,
    /// Dip, degrees.
    pub dip_deg: f64,
    /// Dip direction, degrees clockwise from north.
    pub dip_direction_deg: f64,
    /// Friction angle, degrees.
    pub friction_deg: f64,
    /// Joint name.
    pub joint: String,
    /// `joint_sets[i]` or `planes[i]`.
    pub source: String,
}

/// The lateral limits, degrees.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LateralLimits {
    /// Planar sliding, degrees.
    pub planar: f64,
    /// Toppling, degrees.
    pub toppling: f64,
}

/// Markland's planar test of one plane against one face orientation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanarEntry {
    /// Plane dip below the face dip.
    pub daylights: bool,
    /// Face dip, degrees.
    pub face_dip_deg: f64,
    /// Face dip direction, degrees.
    pub face_dip_direction_deg: f64,
    /// Faces with this orientation.
    pub faces: Vec<usize>,
    /// Angle between the dip directions, degrees.
    pub lateral_deg: f64,
    /// The plane's source.
    pub plane: String,
    /// All three conditions hold.
    pub possible: bool,
    /// Plane dip above its friction angle.
    pub steeper_than_friction: bool,
    /// Lateral angle within the limit.
    pub within_lateral_limit: bool,
}

/// Markland's toppling test (Goodman–Bray) of one plane against one face orientation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TopplingEntry {
    /// The plane dips into the face within the lateral limit.
    pub dips_into_face: bool,
    /// Face dip, degrees.
    pub face_dip_deg: f64,
    /// Face dip direction, degrees.
    pub face_dip_direction_deg: f64,
    /// Faces with this orientation.
    pub faces: Vec<usize>,
    /// (90° − dip) + φ, degrees.
    pub goodman_bray: f64,
    /// Angle from the direction opposite the face's, degrees.
    pub into_face_deg: f64,
    /// The plane's source.
    pub plane: String,
    /// Both conditions hold.
    pub possible: bool,
    /// goodman_bray below the face dip.
    pub steep_enough: bool,
}

/// Markland's wedge test of two planes against one face orientation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WedgeEntry {
    /// The face's dip in the line's trend, degrees (null when the line trends away).
    pub apparent_face_dip_deg: Option<f64>,
    /// 0 < plunge < apparent face dip.
    pub daylights: bool,
    /// Face dip, degrees.
    pub face_dip_deg: f64,
    /// Face dip direction, degrees.
    pub face_dip_direction_deg: f64,
    /// Faces with this orientation.
    pub faces: Vec<usize>,
    /// The smaller friction angle of the two planes, degrees.
    pub friction_deg: f64,
    /// Hoek–Bray wedge factor, friction only (null unless both planes are in contact).
    pub friction_only_factor: Option<f64>,
    /// The two planes' sources.
    pub planes: [String; 2],
    /// Plunge of the line of intersection, degrees.
    pub plunge_deg: f64,
    /// Both conditions hold.
    pub possible: bool,
    /// `both`, or the source of the one plane in contact.
    pub sliding_on: String,
    /// Plunge above the friction angle.
    pub steeper_than_friction: bool,
    /// Trend of the line of intersection, degrees.
    pub trend_deg: f64,
}

/// Sources for which some face's test is possible.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Possible {
    /// Planar sliding.
    pub planar: Vec<String>,
    /// Toppling.
    pub toppling: Vec<String>,
    /// Wedges (pairs of sources).
    pub wedge: Vec<[String; 2]>,
}

/// Limit equilibrium of one removable body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BodyReport {
    /// Block ids.
    pub blocks: Vec<String>,
    /// Σ c·A over the faces parallel to the sliding direction, N.
    pub cohesive_force: f64,
    /// Sliding direction.
    pub direction: Direction,
    /// The applied force (weight and loads) along the sliding direction, N.
    pub driving_force: f64,
    /// (cohesive + frictional) / driving, with the scene's loads.
    pub factor: f64,
    /// The same body's factor under its weight alone (dry, unsupported, static); null when the
    /// scene has no loads, or when the weight alone locks the body.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub factor_without_loads: Option<f64>,
    /// frictional / driving (null without drive).
    pub friction_only_factor: Option<f64>,
    /// Σ N·tan φ over the bearing faces, N.
    pub frictional_force: f64,
    /// The loads on the body besides its weight, when the scene has loads.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loads: Option<AppliedLoads>,
    /// `planar`, `wedge` or `falling`.
    pub mode: String,
    /// The bearing orientations.
    pub surfaces: Vec<Surface>,
    /// Volume, m³.
    pub volume: f64,
    /// Weight, N.
    pub weight: f64,
}

/// Trend and plunge of a direction, degrees.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Direction {
    /// Plunge below horizontal, degrees.
    pub plunge_deg: f64,
    /// Trend clockwise from north, degrees.
    pub trend_deg: f64,
}

/// One bearing orientation of a body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Surface {
    /// Area, m².
    pub area: f64,
    /// Dip of the bearing surface, degrees.
    pub dip_deg: f64,
    /// Its dip direction, degrees.
    pub dip_direction_deg: f64,
    /// Joint names.
    pub joints: Vec<String>,
    /// Normal force, N.
    pub normal_force: f64,
    /// Plane sources.
    pub sources: Vec<String>,
}

/// Counts of the limit-equilibrium check and its lowest factor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Free bodies.
    pub bodies: usize,
    /// Falling bodies.
    pub falling: usize,
    /// Free blocks.
    pub free_blocks: usize,
    /// Bodies listed.
    pub listed: usize,
    /// The lowest factor (null when no body is removable).
    pub min_factor: Option<MinFactor>,
    /// Planar bodies.
    pub planar: usize,
    /// Removable bodies.
    pub removable: usize,
    /// Wedge bodies.
    pub wedge: usize,
}

/// The lowest limit-equilibrium factor and its body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MinFactor {
    /// Block ids.
    pub blocks: Vec<String>,
    /// Factor of safety, with the loads.
    pub factor: f64,
    /// The same body's factor without the loads (see [`BodyReport::factor_without_loads`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub factor_without_loads: Option<f64>,
    /// Mode.
    pub mode: String,
}

/// The loads on a body besides its weight, world frame, N.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AppliedLoads {
    /// −∫u dA·n over its contact faces (the water in its joints and tension cracks).
    pub water: [f64; 3],
    /// Mass × the seismic acceleration.
    pub seismic: [f64; 3],
    /// The pretension of every bolt tying it to another body, along the bar.
    pub bolts: [f64; 3],
    /// The applied forces on its blocks.
    pub forces: [f64; 3],
}
