//! study: the study's pipeline (§3.7–3.8) over `sim`, and the gait traces and report that
//! end it.
//!
//! | module | contents |
//! |---|---|
//! | [`spec`] | the stages as data: [`Stage`], [`PAPER`] (mimic → full → robustness → velocity steps 1–3), quick mode as [`sim::Override`]s |
//! | [`state`] | [`StudyState`]: `study.json`, typed |
//! | [`pipeline`] | [`run`]: every stage per controller, resumable; [`prepare_scenario`] |
//! | [`robustness`] | switch times as overrides, the robustness check, the newest walking best |
//! | [`trace`] | gait traces of results ([`report::GaitTrace`]) |
//! | [`report`](mod@report) | [`write_report`]: trace what has no trace, then Table III, Figs. 4–5 and `report.html` |
//! | [`seeds`] | `cpg-walk report` of a multi-seed study folder: per-seed values from traces or `study.json`, the aggregate |
//! | [`cpg_figure`] | the CPG figure of a result: neurons in the gait beside a free run (issue 18) |
//! | [`html`] | `report.html`: the report crate's page with animations and provenance |
//! | [`animation`] | re-simulate and record results, draw them ([`render`] crate): `cpg-walk render` |
//! | [`reference`] | the reference-gait rule: the sweep task nearest the study's Geyer–Herr gait among those that walk |
//! | [`sweep`] | grids of optimizations over seeds × overrides: the task and seed rule, the sweep report |
//! | [`tasks`] | the pipeline as stages of tasks (one per seed × controller) for an executor |
//! | [`battery`] | the robustness battery (issue 27): pushes, slopes, step-downs as data; its jobs for any executor |
//! | [`battery_seeds`] | the battery of a multi-seed study side by side: reference, UBG, TLU per seed, median and range |
//! | [`executor`] | `plan.json`, one task under `exec`'s folder protocol, local runs, SLURM submission, status |
//!
//! Like `sim`, it prints nothing and installs no signal handler: progress comes back as
//! [`StudyEvent`]s, cancellation is a flag.

pub mod animation;
pub mod battery;
pub mod battery_seeds;
pub mod cpg_figure;
pub mod executor;
pub mod html;
pub mod pipeline;
pub mod reference;
pub mod report;
pub mod restarts;
pub mod robustness;
pub mod seeds;
pub mod spec;
pub mod state;
pub mod sweep;
pub mod tasks;
pub mod trace;

pub use animation::{render_results, Recorded, RenderFailure, RenderRequest, Rendered};
pub use pipeline::{
    free_parameter_count, prepare_scenario, run, StudyEvent, StudyOptions, StudyOutcome, STUDY_JSON,
};
pub use report::{write_report, ReportOutcome};
pub use robustness::{switch_times, MAX_CANDIDATES, MIN_ROBUST, N_SWITCH};
pub use spec::{quick_overrides, Publish, Stage, PAPER};
pub use state::{Replayed, Robustness, StageRecord, StudyState};
