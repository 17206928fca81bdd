//! The `cpg-walk` scenario layer: SCONE scenarios, measures, the simulation objective,
//! MCAP logs, and the commands of the `cpg-walk` binary.
//!
//! - [`scenario`]: `.scone` files → config structs (serde over the ZML tree).
//! - [`measures`]: SCONE measures as accumulators over one [`measures::StepInput`] per step.
//! - [`log`]: MCAP logs (JSON + jsonschema, zstd) that open in Foxglove.
//! - [`objective`]: the simulation objective (model + state + controller + measures).
//! - [`optimize`], [`replay`], [`check`], [`bench`]: the commands.
//! - [`mimic`]: the mimic objective (study §3.7.2); [`study`]: the `study` pipeline (§3.7–3.8).
//! - [`report_cmd`]: `trace` (replay into a gait trace) and `report` (Table III, Figs. 4–5).
//! - [`error`]: errors with exit codes (1 runtime, 2 bad input, 130 interrupted).

pub mod bench;
pub mod check;
pub mod error;
pub mod log;
pub mod measures;
pub mod mimic;
pub mod objective;
pub mod optimize;
pub mod replay;
pub mod report_cmd;
pub mod scenario;
pub mod study;
