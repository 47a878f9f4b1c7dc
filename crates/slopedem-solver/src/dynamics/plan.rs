//! The step plan: which terms of the step loop a scene needs, chosen once before the loop.
//! Each flag selects a monomorphised variant of the kernels (const generics, and the tuple of
//! [`super::BlockTerm`]s the block pass is compiled for: `mass_damping` puts
//! [`super::MassDamping`] in it, gravity is always there), so nothing is tested per lumped
//! point or block per step. A new load adds its flag here (see [`super::terms`]).

/// What enters the hot loop for this scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StepPlan {
    /// Integrate rotation (else orientation stays fixed: `control.rotation: false`).
    pub rotation: bool,
    /// Track peak cohesion / tensile strength per LP (some joint has c > 0 or t > 0).
    pub cohesion: bool,
    /// Contact (stiffness-proportional) damping on LP relative velocities.
    pub contact_damping: bool,
    /// Mass-proportional damping in the block update.
    pub mass_damping: bool,
    /// Sliding flags are needed (always true unless the plan is forced for benchmarks);
    /// even then they are evaluated on record steps only.
    pub sliding_flags: bool,
    /// When an LP loses its peak cohesion and tensile strength.
    pub strength_loss: StrengthLoss,
    /// Water pressure on the wet contacts (`loads.water`; `loads.rs`'s water pass).
    pub water: bool,
    /// Point loads and bolts (`loads.forces`, `loads.bolts`; the anchor pass and its term).
    pub anchors: bool,
    /// Deformable blocks' internal springs (`blocks[].deformable`; the internal pass and its
    /// term, `deformable.rs`).
    pub deformable: bool,
}

/// When a lumped point loses its peak cohesion and tensile strength for good.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StrengthLoss {
    /// When it slips or opens: the contract's peak-then-residual rule (dynamic analysis).
    SlipOrOpen,
    /// Only when it opens: perfectly plastic Mohr–Coulomb, the limit-equilibrium assumption
    /// (factor-of-safety trials).
    Open,
    /// Never: forces are still capped by the strength, but the bond survives (the
    /// equilibrium stage of a factor-of-safety search, whose settling transient from the
    /// sudden application of gravity must not break bonds that the static state keeps).
    Never,
}

impl StepPlan {
    /// Every term on: used by `slopedem bench grid --full-plan` to measure what the plan saves.
    pub fn full() -> Self {
        StepPlan {
            rotation: true,
            cohesion: true,
            contact_damping: true,
            mass_damping: true,
            sliding_flags: true,
            strength_loss: StrengthLoss::SlipOrOpen,
            water: true,
            anchors: true,
            // Only a model that has deformable blocks can run their pass.
            deformable: false,
        }
    }

    /// Human-readable list of what this plan leaves out (`diagnostics.left_out`).
    pub fn left_out(&self) -> Vec<String> {
        let mut v = vec![
            "fixed blocks are not integrated".to_string(),
            "contacts between two fixed blocks are not built".to_string(),
            "energy, divergence checks and sliding flags run on record/check steps only"
                .to_string(),
        ];
        if !self.rotation {
            v.push("rotation (control.rotation is false)".into());
        }
        if !self.cohesion {
            v.push("cohesion and tensile strength (no joint has any)".into());
        }
        if !self.contact_damping {
            v.push("contact damping (control.damping.contact is 0)".into());
        }
        if !self.mass_damping {
            v.push("mass damping (control.damping.mass is 0)".into());
        }
        if !self.water {
            v.push("water pressure (no loads.water, or every joint drained or dry)".into());
        }
        if !self.anchors {
            v.push("point loads and bolts (no loads.forces or loads.bolts)".into());
        }
        if !self.deformable {
            v.push("internal springs of deformable blocks (no block is deformable)".into());
        }
        v
    }
}
