//! Value checks of the slope form, each naming its JSON path.

use crate::scene::{Scene, SceneError, SlopeSpec};

/// Value checks of the slope form, each naming its JSON path.
pub(crate) fn check(scene: &Scene, s: &SlopeSpec) -> Result<(), SceneError> {
    let bad = |path: String, msg: String| Err(SceneError::invalid(path, msg));
    let finite3 = |v: &[f64; 3]| v.iter().all(|c| c.is_finite());
    if !finite3(&s.domain.min) {
        return bad("slope.domain.min".into(), "must be finite".into());
    }
    if !finite3(&s.domain.max) {
        return bad("slope.domain.max".into(), "must be finite".into());
    }
    for k in 0..3 {
        if s.domain.max[k] <= s.domain.min[k] {
            return bad(
                "slope.domain.max".into(),
                format!("must exceed slope.domain.min along {}", ["x", "y", "z"][k]),
            );
        }
    }
    if s.surface.len() < 2 {
        return bad(
            "slope.surface".into(),
            "needs at least 2 (x, z) points".into(),
        );
    }
    for (i, p) in s.surface.iter().enumerate() {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return bad(format!("slope.surface[{i}]"), "must be finite".into());
        }
        if i > 0 && p[0] <= s.surface[i - 1][0] {
            return bad(
                format!("slope.surface[{i}]"),
                format!(
                    "x must increase along the profile ({} after {})",
                    p[0],
                    s.surface[i - 1][0]
                ),
            );
        }
    }
    if !scene.materials.contains_key(&s.material) {
        return bad(
            "slope.material".into(),
            format!("unknown material '{}'", s.material),
        );
    }
    let joint = |path: String, name: &str| {
        if scene.joints.contains_key(name) {
            Ok(())
        } else {
            Err(SceneError::invalid(path, format!("unknown joint '{name}'")))
        }
    };
    joint("slope.intact".into(), &s.intact)?;
    let orientation = |path: &str, dip: f64, dd: f64| {
        if !(dip.is_finite() && (0.0..=90.0).contains(&dip)) {
            return Err(SceneError::invalid(
                format!("{path}.dip_deg"),
                "must be between 0 and 90",
            ));
        }
        if !dd.is_finite() {
            return Err(SceneError::invalid(
                format!("{path}.dip_direction_deg"),
                "must be finite",
            ));
        }
        Ok(())
    };
    for (i, js) in s.joint_sets.iter().enumerate() {
        let path = format!("slope.joint_sets[{i}]");
        orientation(&path, js.dip_deg, js.dip_direction_deg)?;
        if !(js.spacing.is_finite() && js.spacing > 0.0) {
            return bad(format!("{path}.spacing"), "must be > 0".into());
        }
        if !finite3(&js.origin) {
            return bad(format!("{path}.origin"), "must be finite".into());
        }
        if !(js.persistence.is_finite() && (0.0..=1.0).contains(&js.persistence)) {
            return bad(
                format!("{path}.persistence"),
                "must be between 0 and 1".into(),
            );
        }
        joint(format!("{path}.joint"), &js.joint)?;
    }
    for (i, pl) in s.planes.iter().enumerate() {
        let path = format!("slope.planes[{i}]");
        orientation(&path, pl.dip_deg, pl.dip_direction_deg)?;
        if !finite3(&pl.through) {
            return bad(format!("{path}.through"), "must be finite".into());
        }
        joint(format!("{path}.joint"), &pl.joint)?;
    }
    if let Some(v) = s.min_block_volume {
        if !(v.is_finite() && v >= 0.0) {
            return bad("slope.min_block_volume".into(), "must be ≥ 0".into());
        }
    }
    if let Some(v) = s.max_aspect_ratio {
        if !(v.is_finite() && v >= 1.0) {
            return bad("slope.max_aspect_ratio".into(), "must be ≥ 1".into());
        }
    }
    if s.max_blocks == Some(0) {
        return bad("slope.max_blocks".into(), "must be ≥ 1".into());
    }
    if let Some(a) = s.x_azimuth_deg {
        if !a.is_finite() {
            return bad("slope.x_azimuth_deg".into(), "must be finite".into());
        }
    }
    Ok(())
}
