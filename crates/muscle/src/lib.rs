//! Hill-type muscle–tendon units for the planar H0918 model: contraction dynamics, activation
//! dynamics, static-equilibrium initialization and SCONE's Wang 2012 metabolics.
//!
//! Pure functions of one MTU; no rigid bodies. The plant owns the state and integrates it:
//! `activation += dt·activation_rate`, `fiber_length += dt·fiber_velocity`.
//!
//! | module | contents |
//! |---|---|
//! | [`params`] | [`MuscleParams`], [`MuscleState`], [`MuscleModel`], [`FiberDamping`], [`ActivationModel`], [`MuscleConfig`] |
//! | [`mtu`] | [`MuscleParams::eval`] → [`MuscleOutput`], [`MuscleParams::equilibrium_fiber_length`] |
//! | [`curves`] | normalized curves: `hyfydy` (m2012fast polynomials), `geyer` (GH2010) |
//! | `m2012`, `gh2010` | the two contraction models (closed-form fiber velocity) |
//! | [`activation`] | Hyfydy and OpenSim excitation → activation dynamics |
//! | [`batch`] | [`MuscleBatch`]: all muscles at once, structure of arrays in SIMD lanes (crate `lanes`), bit-identical to `eval` |
//! | [`osim_curves`] | OpenSim's `SmoothSegmentedFunction` curves (Millard 2012), built from `.osim` properties |
//! | [`metabolics`] | [`wang2012_rate`], [`muscle_mass`], [`FiberRatios`] |
//!
//! Equations: `shared/docs/equations.md` §4–5; SCONE semantics §3.3 (the `EffortMeasure`
//! that aggregates these rates is `sim::measures::effort`).
//!
//! Choices where the sources are silent (see each item's docs):
//! - v_max = 10 l_opt/s for both models (Hyfydy default; GH2010's own 12 is not used).
//! - Tendon strain at F_max defaults to 0.0484866, where Hyfydy's tendon polynomial equals 1,
//!   so the default m2012fast curve is Hyfydy's exactly; GH2010 keeps its ε_ref = 0.04.
//! - GH2010 uses the same constant-height pennation as m2012fast (α₀ = 0 is the paper's model).
//! - Fiber floor: pennation limit acos 0.1 or the active range's end (m2012: 0.469 l_opt; GH2010:
//!   0.1 l_opt, below its buffer element).
//! - m2012fast damping: the exact solve by default ([`FiberDamping::Implicit`]); Hyfydy's
//!   unpublished "explicit method" candidates are options (evidence: models/SOURCE.md).

pub mod activation;
pub mod batch;
pub mod curves;
mod geometry;
mod gh2010;
mod m2012;
pub mod metabolics;
pub mod mtu;
pub mod osim_curves;
mod osim_millard;
mod output;
pub mod params;

pub use activation::{activation_derivative, effective_activation};
pub use batch::{BatchInput, BatchOutput, MuscleBatch};
pub use metabolics::{
    muscle_mass, wang2012_basal_rate, wang2012_model_rate, wang2012_rate, FiberRatios,
    Wang2012Muscle, Wang2012Rate,
};
pub use output::MuscleOutput;
pub use params::MAX_PENNATION;
pub use params::{
    strip_side, ActivationModel, FiberDamping, MuscleConfig, MuscleModel, MuscleParams, MuscleState,
};
