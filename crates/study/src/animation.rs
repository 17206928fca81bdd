//! Animations of results: re-simulate a `.par` (as replay does), record every control step
//! and draw it with the [`render`] crate (GIF, animated SVG, PNG still), alone, side by side
//! or overlaid. `cpg-walk render` and the report's page use it.

use crate::trace::{labels_for, LabelOverrides};
use sim::results::{locate, write_atomic};
use sim::{Error, Evaluation, Result, Scenario, SimulationObjective, Warning};
use sim::{Frame, Observer};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Collects a [`render::Recording`] from the simulation's frames.
struct RecordingObserver<'a> {
    model: &'a plant::Model,
    rec: render::Recording,
}

impl Observer for RecordingObserver<'_> {
    fn frame(&mut self, f: &Frame) -> Result<()> {
        self.rec.push(self.model, f.state, f.data);
        Ok(())
    }
}

/// The render crate's summary from the objective's.
fn summary(e: &Evaluation) -> render::Summary {
    let s = &e.summary;
    render::Summary {
        velocity_mps: s.velocity_mps,
        step_frequency_hz: s.step_frequency_hz,
        step_length_m: s.step_length_m,
        duration_s: s.duration_s,
        fell: s.fell,
    }
}

/// A re-simulated result, recorded at every control step.
pub struct Recorded {
    pub par: PathBuf,
    pub scenario: PathBuf,
    pub model: plant::Model,
    pub recording: render::Recording,
    /// Scenario and objective warnings, unknown parameters, an unstable simulation.
    pub warnings: Vec<Warning>,
}

/// Re-simulates `par` under `scenario` and records every control step as `label`.
pub fn record(par: &Path, scenario: &Path, label: &str) -> Result<Recorded> {
    let sim::ParPoint {
        objective: obj,
        values,
        mut warnings,
    } = SimulationObjective::with_par(Scenario::load(scenario)?, par)?;
    let mut obs = RecordingObserver {
        model: &obj.model,
        rec: render::Recording::new(label),
    };
    let ev = obj.simulate(&values, Some(&mut obs))?;
    if let Some(e) = &ev.error {
        warnings.push(Warning::in_file(par, format!("{e} (scored as a fall)")));
    }
    let mut recording = obs.rec;
    recording.summary = summary(&ev);
    Ok(Recorded {
        par: par.to_path_buf(),
        scenario: scenario.to_path_buf(),
        model: obj.model,
        recording,
        warnings,
    })
}

/// A render-crate error as the library's (bad options are bad input, encoding a failure).
pub fn render_err(e: render::RenderError) -> Error {
    match e {
        render::RenderError::Encode(_) => Error::runtime(e.to_string()),
        _ => Error::input(e.to_string()),
    }
}

/// Why [`render_results`] wrote nothing.
#[derive(Debug)]
pub enum RenderFailure {
    /// The request's frame rate or time window, refused with its numbers: bad input that
    /// the caller words with its own option names (the CLI: `crates/cli/src/words.rs`).
    Refused(render::Refusal),
    /// Anything else: a result that cannot be found or simulated, another bad option, an
    /// encoder or write failure.
    Failed(Error),
}

impl std::fmt::Display for RenderFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RenderFailure::Refused(r) => r.fmt(f),
            RenderFailure::Failed(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for RenderFailure {}

impl From<Error> for RenderFailure {
    fn from(e: Error) -> Self {
        RenderFailure::Failed(e)
    }
}

impl From<render::RenderError> for RenderFailure {
    fn from(e: render::RenderError) -> Self {
        match e {
            render::RenderError::Refused(r) => RenderFailure::Refused(r),
            e => RenderFailure::Failed(render_err(e)),
        }
    }
}

/// A `.par` (or results folder) and its scenario: as replay finds them, and in a study
/// folder, which keeps `<stem>.scone` beside each `.par`.
pub fn locate_result(par_or_dir: &Path, scenario: Option<&Path>) -> Result<(PathBuf, PathBuf)> {
    match locate(par_or_dir, scenario) {
        Ok(x) => Ok(x),
        Err(e) if scenario.is_none() && par_or_dir.is_file() => {
            let own = par_or_dir.with_extension("scone");
            if own.is_file() {
                Ok((par_or_dir.to_path_buf(), own))
            } else {
                Err(e)
            }
        }
        Err(e) => Err(e),
    }
}

/// What to draw.
#[derive(Clone, Debug, Default)]
pub struct RenderRequest {
    /// A `.par` file or a results folder (its best `.par`).
    pub par_or_dir: PathBuf,
    pub scenario: Option<PathBuf>,
    /// Output file; its extension picks the format (default `<par>.gif`).
    pub out: Option<PathBuf>,
    /// More results drawn beside (or over) the first, each with its scenario if given.
    pub compare: Vec<(PathBuf, Option<PathBuf>)>,
    /// Size, frame rate, time window and layout.
    pub options: render::Options,
}

/// A written animation.
pub struct Rendered {
    pub out: PathBuf,
    pub format: render::Format,
    pub frames: usize,
    pub bytes: usize,
    /// Wall time of the re-simulations and of drawing and encoding [s].
    pub simulate_s: f64,
    pub render_s: f64,
    pub clips: Vec<Recorded>,
    /// The time window's end cut to the recordings' (a `to` past it), for the caller to tell.
    pub cut: Option<render::WindowCut>,
}

/// Re-simulates every result of `r`, draws them and writes the file atomically.
pub fn render_results(r: &RenderRequest) -> std::result::Result<Rendered, RenderFailure> {
    let first = locate_result(&r.par_or_dir, r.scenario.as_deref())?;
    let out = r
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("{}.gif", first.0.display())));
    let format = render::Format::from_path(&out)?;
    let mut inputs = vec![first];
    for (par, scn) in &r.compare {
        inputs.push(locate_result(par, scn.as_deref())?);
    }
    let t0 = Instant::now();
    let clips = inputs
        .iter()
        .map(|(par, scn)| record(par, scn, &labels_for(par, &LabelOverrides::default()).label))
        .collect::<Result<Vec<_>>>()?;
    let simulate_s = t0.elapsed().as_secs_f64();
    let views: Vec<render::Clip> = clips
        .iter()
        .map(|c| render::Clip {
            model: &c.model,
            recording: &c.recording,
        })
        .collect();
    let frames = render::frame_count(&views, &r.options)?;
    let cut = render::window_cut(&views, &r.options)?;
    let t1 = Instant::now();
    let bytes = render::render(&views, &r.options, format)?;
    let render_s = t1.elapsed().as_secs_f64();
    if let Some(d) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(d).map_err(Error::io(d))?;
    }
    write_atomic(&out, &bytes)?;
    Ok(Rendered {
        out,
        format,
        frames,
        bytes: bytes.len(),
        simulate_s,
        render_s,
        clips,
        cut,
    })
}
