//! The library's errors and warnings, as values.
//!
//! - [`Error::Input`]: malformed files, unknown names, out-of-range values; an
//!   [`InputError`] names the file, line and field where they are known. (A CLI maps it to
//!   exit 2.)
//! - Everything else is a failure while running: I/O on an output, the optimizer, a log,
//!   an unstable sensor history. (Exit 1.)
//! - [`Error::Interrupted`]: the caller's cancellation flag stopped a run after a
//!   checkpoint. (Exit 130.)
//! - [`Warning`]: something accepted but worth telling (an ignored Hyfydy-only key, a failed
//!   initial-load fit); returned with the value it concerns, never printed here.

use std::fmt;
use std::path::{Path, PathBuf};

/// Where an input problem is: a file and, where known, a 1-based line.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Location {
    pub file: PathBuf,
    pub line: Option<u32>,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(l) => write!(f, "{}:{l}", self.file.display()),
            None => write!(f, "{}", self.file.display()),
        }
    }
}

impl From<&zml::Loc> for Location {
    fn from(l: &zml::Loc) -> Self {
        Location {
            file: l.file.as_ref().clone(),
            line: Some(l.line),
        }
    }
}

/// Bad input, located: displays as `file:line: field `name`: message`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct InputError {
    pub at: Option<Location>,
    /// The key the problem is about.
    pub field: Option<String>,
    pub msg: String,
}

impl InputError {
    /// A message without a location.
    pub fn new(msg: impl Into<String>) -> Self {
        InputError {
            at: None,
            field: None,
            msg: msg.into(),
        }
    }

    /// A message about file `path` (no line).
    pub fn in_file(path: &Path, msg: impl Into<String>) -> Self {
        InputError {
            at: Some(Location {
                file: path.to_path_buf(),
                line: None,
            }),
            field: None,
            msg: msg.into(),
        }
    }

    /// A message at a tree location, about `field`.
    pub fn at(loc: &zml::Loc, field: Option<&str>, msg: impl Into<String>) -> Self {
        InputError {
            at: Some(loc.into()),
            field: field.map(String::from),
            msg: msg.into(),
        }
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(at) = &self.at {
            write!(f, "{at}: ")?;
        }
        if let Some(field) = &self.field {
            write!(f, "field `{field}`: ")?;
        }
        f.write_str(&self.msg)
    }
}

impl From<zml::Error> for InputError {
    fn from(e: zml::Error) -> Self {
        InputError {
            at: e.loc.as_ref().map(Location::from),
            field: e.field,
            msg: e.msg,
        }
    }
}

/// What can go wrong in `sim` (and in the crates above it, which reuse it).
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Malformed or inconsistent input (scenario, model, controller, state, `.par`, flags).
    #[error("{0}")]
    Input(InputError),
    /// Reading or writing `path` failed while running.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// The optimizer failed while running (its state, a checkpoint that cannot be written).
    #[error("{0}")]
    Optimizer(optim::Error),
    /// An MCAP log could not be written; the message names the file.
    #[error("{0}")]
    Log(String),
    /// Any other failure while running (a trace or report that cannot be built, a sensor
    /// history out of order).
    #[error("{0}")]
    Runtime(String),
    /// More evaluations of one generation failed than the scenario's `max_errors` allows.
    #[error(
        "{failures} evaluations of generation {generation} failed (more than the scenario's max_errors)"
    )]
    TooManyFailures { failures: usize, generation: u64 },
    /// The caller's cancellation flag stopped the run after its checkpoint.
    #[error("interrupted: checkpoint written; resume the run to continue")]
    Interrupted,
    /// Bad input that the caller can remedy with one of its own options (a CLI names its
    /// flags, [`Refusal`]'s text does not): exit status and handling as [`Error::Input`].
    #[error("{0}")]
    Refused(Refusal),
    /// The executor `executor` (e.g. `slurm`) cannot be used here (`why`): a failure while
    /// running, as [`Error::Runtime`]; a front end names its own option for it.
    #[error("{executor} executor: {why}")]
    ExecutorUnavailable { executor: String, why: String },
}

/// Bad input with typed data, worded without naming any caller's option; a front end
/// words the remedy in its own terms (the CLI: `crates/cli/src/main.rs`, `describe`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Refusal {
    /// `dir` already holds a run.
    #[error("{}: already holds a run (resume it, use another folder, or start over to set the old run aside)", dir.display())]
    FolderHoldsRun { dir: PathBuf },
    /// Another run holds `dir`'s lock; `holder` says which (pid, host, start).
    #[error("{}: results folder in use by another run ({holder}); wait for it to end, or use another folder", dir.display())]
    FolderInUse { dir: PathBuf, holder: String },
    /// A results folder's `run.json` at `path` is damaged (`why`).
    #[error("{}: damaged run settings: {why} (start over to begin a new run in the folder, keeping the old files aside)", path.display())]
    DamagedRunInfo { path: PathBuf, why: String },
    /// A results folder's `run.json` at `path` is missing beside its checkpoint.
    #[error("{}: missing beside the checkpoint (damaged folder); start over with the scenario to begin again, keeping the old files aside", path.display())]
    RunInfoMissing { path: PathBuf },
    /// A results folder's checkpoint cannot be read (`why` names the file).
    #[error("{why} (damaged checkpoint; start over with the scenario to begin again, keeping the old files aside)")]
    DamagedCheckpoint { why: String },
    /// The run's init `.par` at `path` does not exist.
    #[error("{}: init file: no such file", path.display())]
    InitMissing { path: PathBuf },
    /// More evaluation threads than `max` (`per_core` per core on `cores` cores).
    #[error(
        "{threads} threads: at most {max} ({per_core} per core, {cores} cores); 0 means all cores"
    )]
    TooManyThreads {
        threads: usize,
        max: usize,
        per_core: usize,
        cores: usize,
    },
    /// A replay's output `path` is unusable (`why`).
    #[error("{}: {why}", path.display())]
    ReplayOutput { path: PathBuf, why: OutputProblem },
    /// No scenario to replay `par` with: neither `config` nor a same-name `.scone` beside it.
    #[error("{}: no {config} or same-name .scone beside the .par; name the scenario", par.display())]
    NoScenario { par: PathBuf, config: &'static str },
    /// A benchmark's simulated duration [s] that is not > 0.
    #[error("bench duration {seconds}: must be > 0 [s]")]
    BenchDuration { seconds: f64 },
    /// A benchmark with no repeat.
    #[error("bench repeats 0: must be ≥ 1")]
    BenchRepeats,
    /// A range of seeds (`text`, meant as `A..B` inclusive or one seed) that is refused.
    #[error("seeds `{text}`: {why}")]
    Seeds { text: String, why: SeedsProblem },
    /// A study's scenario folder has no `path` for `controller` at stage `stage`.
    #[error("{}: no such scenario (controller `{controller}`, stage `{stage}`; see the scenario folder)", path.display())]
    NoStageScenario {
        path: PathBuf,
        controller: String,
        stage: String,
    },
    /// The output folder (or its file `path`) holds other work: `what` ("another sweep
    /// (…)", "a study run with quick = true", "another run").
    #[error("{}: holds {what}; use another folder", path.display())]
    HoldsOther { path: PathBuf, what: String },
    /// A trace's simulated duration [s] that is not a finite number > 0.
    #[error("max duration {seconds}: must be a finite number of seconds > 0")]
    TraceDuration { seconds: f64 },
    /// A planned battery's job count changed since it was planned (`jobs` now, `planned`
    /// then).
    #[error("the battery now has {jobs} jobs, the plan {planned}: plan it again (another folder)")]
    PlanChanged { jobs: usize, planned: usize },
}

/// Why a range of seeds is refused ([`Refusal::Seeds`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum SeedsProblem {
    #[error("expected A..B (inclusive) or one seed")]
    Syntax,
    /// `last` < `first`.
    #[error("{last} < {first}")]
    Reversed { first: u64, last: u64 },
    /// More than `max` seeds.
    #[error("more than {max} seeds")]
    TooMany { max: usize },
}

impl Refusal {
    /// The file or folder refused, where there is one.
    pub fn path(&self) -> Option<&Path> {
        match self {
            Refusal::FolderHoldsRun { dir } | Refusal::FolderInUse { dir, .. } => Some(dir),
            Refusal::DamagedRunInfo { path, .. }
            | Refusal::RunInfoMissing { path }
            | Refusal::InitMissing { path }
            | Refusal::ReplayOutput { path, .. } => Some(path),
            Refusal::NoScenario { par, .. } => Some(par),
            Refusal::NoStageScenario { path, .. } | Refusal::HoldsOther { path, .. } => Some(path),
            Refusal::DamagedCheckpoint { .. }
            | Refusal::TooManyThreads { .. }
            | Refusal::BenchDuration { .. }
            | Refusal::BenchRepeats
            | Refusal::Seeds { .. }
            | Refusal::TraceDuration { .. }
            | Refusal::PlanChanged { .. } => None,
        }
    }
}

/// Why a replay's output path is refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum OutputProblem {
    #[error("the output is a folder; give a file name")]
    Folder,
    #[error("the output would overwrite an input of the replay; choose another file")]
    Input,
    #[error(
        "the output would overwrite a results-folder or scenario file; give a new `.mcap` file"
    )]
    ResultsFile,
}

/// `Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// Bad input with a plain message.
    pub fn input(msg: impl Into<String>) -> Self {
        Error::Input(InputError::new(msg))
    }

    /// Bad input about file `path`.
    pub fn input_in(path: &Path, msg: impl Into<String>) -> Self {
        Error::Input(InputError::in_file(path, msg))
    }

    /// A failure while running.
    pub fn runtime(msg: impl Into<String>) -> Self {
        Error::Runtime(msg.into())
    }

    /// An I/O failure on `path` while running.
    pub fn io(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
        move |source| Error::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    /// True for bad input: [`Error::Input`] and [`Error::Refused`].
    pub fn is_input(&self) -> bool {
        matches!(self, Error::Input(_) | Error::Refused(_))
    }
}

impl From<Refusal> for Error {
    fn from(r: Refusal) -> Self {
        Error::Refused(r)
    }
}

impl From<InputError> for Error {
    fn from(e: InputError) -> Self {
        Error::Input(e)
    }
}

impl From<zml::Error> for Error {
    fn from(e: zml::Error) -> Self {
        Error::Input(e.into())
    }
}

/// An optimizer error that concerns an input file (a malformed `.par`, an unreadable
/// init file or checkpoint to resume from): bad input, with the optimizer's message.
pub fn par_input(e: optim::Error) -> Error {
    Error::input(e.to_string())
}

/// Something accepted but worth telling; located like an [`InputError`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Warning(pub InputError);

impl Warning {
    pub fn new(msg: impl Into<String>) -> Self {
        Warning(InputError::new(msg))
    }
    pub fn at(loc: &zml::Loc, field: Option<&str>, msg: impl Into<String>) -> Self {
        Warning(InputError::at(loc, field, msg))
    }
    pub fn in_file(path: &Path, msg: impl Into<String>) -> Self {
        Warning(InputError::in_file(path, msg))
    }
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.0.fmt(f)
    }
}
