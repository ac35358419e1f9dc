//! Settings of the soft-leaf model: softness, junction, calibration and which leaves are soft.

use super::*;

pub const RUNAWAY_DISTANCE: f32 = 0.5;
/// The material's tear strain is the requested one times this, so that nothing tears while Rapier
/// still computes edge stress (docs/design.md#soft-body-leaves).
pub const TEAR_SCALE: f32 = 1000.0;

/// Natural frequencies (Hz) of the soft constraint families, and their damping ratio.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Softness {
    /// Structural edges (stretching).
    pub edge_hz: f32,
    /// Dihedral bending.
    pub bend_hz: f32,
    /// Shape matching (the whole blade pulled toward its best-fit rigid rest shape).
    pub shape_hz: f32,
    /// Damping ratio of every family.
    pub damping_ratio: f32,
}

impl Default for Softness {
    /// 600 / 1000 / 200 Hz (edge / bend / shape matching; the bending pair is scaled per blade
    /// by the calibration, the edges stay: docs/design.md#soft-body-leaves).
    fn default() -> Self {
        Self { edge_hz: 600.0, bend_hz: 1000.0, shape_hz: 200.0, damping_ratio: 1.0 }
    }
}

impl Softness {
    /// The bending frequencies (dihedral and shape matching) times `s`; the edges keep theirs
    /// (a blade bends, it hardly stretches: scaled edges let the finger stretch the blade's rim
    /// by > 100 % at the soft end of the calibrated range).
    pub fn scaled(&self, s: f32) -> Self {
        Self {
            edge_hz: self.edge_hz,
            bend_hz: self.bend_hz * s,
            shape_hz: self.shape_hz * s,
            damping_ratio: self.damping_ratio,
        }
    }

    pub(super) fn material(&self, tear_strain: f32) -> SoftBodyMaterial {
        let z = self.damping_ratio;
        SoftBodyMaterial {
            edge_softness: SpringCoefficients::new(self.edge_hz, z),
            bend_softness: SpringCoefficients::new(self.bend_hz, z),
            shape_matching_softness: SpringCoefficients::new(self.shape_hz, z),
            tear_strain: Some(tear_strain * TEAR_SCALE),
            ..SoftBodyMaterial::default()
        }
    }
}

/// How a soft blade hangs on its petiole.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Junction {
    /// The petiole keeps its spring to the stem (the chain's joint 0) and the blade's base
    /// particles are attached to it by two-way point constraints (`attach_particle`).
    #[default]
    Attached,
    /// The petiole is fixed at its settled pose and the blade's base particles are pinned.
    Pinned,
}

/// Settings of the soft-leaf model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SoftOptions {
    /// Reference softness, scaled per blade by the calibration.
    pub reference: Softness,
    /// Static tip sag each blade is calibrated to, metres; `None`: the chain model's own tip
    /// deflection of the same blade (docs/design.md#soft-body-leaves).
    pub target_sag: Option<f32>,
    /// Relative calibration tolerance on the sag (default 5 %).
    pub calibration_tolerance: f32,
    /// Most calibration rounds (sag measurements) per blade.
    pub calibration_rounds: usize,
    /// Longest simulated time of one calibration round, seconds (it stops earlier once static).
    pub calibration_time: f32,
    /// A calibration round is static once no particle moves faster than this, m/s.
    pub static_speed: f32,
    /// Extra soft substeps requested by the particles (on top of the world's solver iterations).
    pub extra_substeps: usize,
    /// Most extra substeps the calibration may add to a blade whose bending saturates (a fine
    /// mesh needs frequencies above the substep rate to sag as little as the chain).
    pub max_extra_substeps: usize,
    /// Leaves with a blade vertex this close to the fruit's centre are soft in a trial, metres.
    pub near_radius: f32,
    /// Tear strain of the blade edges: [`crate::sim::TrialRun::peak_stress`] is relative to it.
    pub tear_strain: f32,
    /// Contact skin of the blade surface (its half thickness for contacts), metres.
    pub thickness: f32,
    /// Blade vertices within this fraction of the blade length from the blade base are pinned
    /// (or attached).
    pub pin_fraction: f32,
    /// Petiole–blade junction.
    pub junction: Junction,
}

impl Default for SoftOptions {
    fn default() -> Self {
        Self {
            reference: Softness::default(),
            target_sag: None,
            calibration_tolerance: 0.05,
            calibration_rounds: 8,
            calibration_time: 3.0,
            static_speed: 2e-4,
            extra_substeps: 0,
            max_extra_substeps: 8,
            near_radius: 0.15,
            tear_strain: 0.05,
            thickness: 0.001,
            pin_fraction: 0.1,
            junction: Junction::Attached,
        }
    }
}

impl SoftOptions {
    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        let r = &self.reference;
        for (name, v) in
            [("edge frequency", r.edge_hz), ("bend frequency", r.bend_hz), ("shape-matching frequency", r.shape_hz)]
        {
            if !(v.is_finite() && v > 0.0) {
                bail!("soft leaves: {name} {v} Hz must be positive");
            }
        }
        if !(r.damping_ratio.is_finite() && r.damping_ratio >= 0.0) {
            bail!("soft leaves: damping ratio {} must be non-negative", r.damping_ratio);
        }
        if let Some(t) = self.target_sag
            && !(t.is_finite() && t > 0.0)
        {
            bail!("soft leaves: target sag {t} m must be positive");
        }
        for (name, v) in [
            ("calibration tolerance", self.calibration_tolerance),
            ("calibration time", self.calibration_time),
            ("static speed", self.static_speed),
            ("near radius", self.near_radius),
            ("tear strain", self.tear_strain),
            ("thickness", self.thickness),
        ] {
            if !(v.is_finite() && v > 0.0) {
                bail!("soft leaves: {name} {v} must be positive");
            }
        }
        if !(self.pin_fraction.is_finite() && (0.0..0.5).contains(&self.pin_fraction)) {
            bail!("soft leaves: pin fraction {} must lie in [0, 0.5)", self.pin_fraction);
        }
        if self.calibration_rounds == 0 {
            bail!("soft leaves: at least one calibration round");
        }
        Ok(())
    }
}
