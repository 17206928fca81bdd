//! sim: the scenario layer of cpg-walk, as a library (SCONE keeps it in `sconelib`).
//! It prints nothing, installs no signal handler, returns typed errors and warnings as
//! values, and takes cancellation as a flag.
//!
//! Modules from the bottom up: each imports only modules above it in this table (no import
//! circles; `scripts/import-circles.py --crate sim`).
//!
//! | module | contents |
//! |---|---|
//! | [`error`] | [`Error`], [`InputError`], [`Warning`] |
//! | [`paths`] | the one rule for file paths written in a scenario |
//! | [`overrides`] | [`Override`]: `key.path=value`, as `sconecmd`'s |
//! | [`par`] | [`par::read_par`]: `.par` files as bad input |
//! | [`view`] | [`StepView`]: what measures read after a control step |
//! | [`gait`] | heel strikes, toe-offs, stance: one threshold each; the gait [`Summary`] |
//! | [`mimic_config`] | [`mimic_config::MimicConfig`]: the `MimicObjective` block's settings |
//! | [`scenario`] | [`Scenario`]: `.scone` files → settings with SCONE's defaults resolved once |
//! | [`measures`] | SCONE's measures, one file each, parsed once per objective |
//! | [`perturbation`] | SCONE `PerturbationController`s: external pushes beside the controller |
//! | [`simulation`] | [`Simulation`]: the closed loop (controller → plant → sensors) |
//! | [`observer`] | [`Frame`], [`Observer`]: what logs and recordings see per control step |
//! | [`objective`] | the [`Objective`] trait, [`SimulationObjective`] compiled from a scenario |
//! | [`episode`] | [`Episode`]: one simulation stepped from outside, with external excitations; the simulation objective's evaluations |
//! | [`cpg`] | is the CPG the rhythm? its record, diagnostics and validity (issue 18) |
//! | [`mimic`] | [`MimicObjective`] (study §3.7.2) |
//! | [`robust`] | the `robust { … }` block: K drawn conditions per candidate, aggregated |
//! | [`open`] | [`load`]: the objective a scenario names |
//! | [`lock`] | the exclusive lock on a results folder |
//! | [`mcap_log`] | MCAP logs that open in Foxglove (feature `mcap`) |
//! | [`results`] | [`ResultsDir`]: `config.scone`, `NNNN_<fitness>.par`, checkpoint, history |
//! | [`run`] | [`OptimizationRun`]: CMA-ES over an objective into a results folder |
//! | [`sto`] | SCONE `.sto` storage: [`sto::Storage`] read/write, [`sto::compare`], [`sto::StoRecorder`] |
//! | [`replay`] | re-simulation into a full-state MCAP log (feature `mcap`) |
//! | [`check`] | validation of model, scenario, controller, measure, state and `.par` files |
//! | [`bench`] | the figures of `cpg-walk bench` |
//!
//! Evaluate a `.par` of a scenario (see `examples/evaluate.rs`):
//! ```no_run
//! let obj = sim::SimulationObjective::load("models/gh2010-h0918v3.scone".as_ref(), &[])?;
//! let (x, _unknown) = obj.point_from_par("models/gh2010-h0918v3.par".as_ref())?;
//! let e = obj.evaluate(&x)?;
//! println!("{} m/s, fell: {}", e.summary.velocity_mps, e.summary.fell);
//! # Ok::<(), sim::Error>(())
//! ```

// Units are written in brackets (`[m]`, `[s]`), which rustdoc would read as links.
#![allow(rustdoc::broken_intra_doc_links)]

pub mod bench;
pub mod check;
pub mod cpg;
pub mod episode;
pub mod error;
pub mod gait;
pub mod lock;
#[cfg(feature = "mcap")]
pub mod mcap_log;
pub mod measures;
pub mod mimic;
pub mod mimic_config;
pub mod objective;
pub mod observer;
pub mod open;
pub mod overrides;
pub mod par;
pub mod paths;
pub mod perturbation;
#[cfg(feature = "mcap")]
pub mod replay;
pub mod results;
pub mod robust;
pub mod run;
pub mod scenario;
pub mod simulation;
pub mod sto;
pub mod view;

pub use episode::{Episode, Inputs};
pub use error::{
    Error, InputError, Location, OutputProblem, Refusal, Result, SeedsProblem, Warning,
};
pub use gait::{GaitEvents, StepEvents, Summary};
pub use measures::{Measure, MeasureModel, MeasureSpec, Term};
pub use mimic::MimicObjective;
pub use objective::{Evaluation, Objective, ParPoint, SimulationObjective};
pub use observer::{Frame, Observer};
pub use open::load;
pub use overrides::Override;
pub use results::{GenerationPar, ResultsDir};
pub use run::{OptimizationRun, RunEvent, RunOutcome, RunSettings, RunStop};
pub use scenario::{ObjectiveConfig, Scenario};
pub use simulation::Simulation;
pub use view::StepView;
