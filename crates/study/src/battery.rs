//! How robust is a gait? (issue 27): a battery of perturbations as data
//! (`models/batteries/standard.zml`), each kind's largest perturbation survived, and for a
//! CPG controller the phase-response curve.
//!
//! Kinds (one block each, any number, in file order):
//! - `push { direction = forward|backward  body = pelvis  phases = [0 0.25 0.5 0.75]
//!   duration = 0.1  max_impulse = 80  tolerance = 1  after = 3  prc_impulse = 10 }`:
//!   a horizontal force of impulse/duration on `body` (SCONE's `PerturbationController`,
//!   `sim::perturbation`) at each phase of the first right stride that starts (heel strike)
//!   at or after `after` [s]; the largest impulse [N·s] survived in [0, max_impulse]: a scan
//!   up in [`SCAN`] steps to the first fall, then bisection to `tolerance` below it (so the
//!   result is the largest impulse survived with every smaller scanned one survived:
//!   outcomes are not always monotone in the impulse).
//! - `slope { from = -6  to = 6  step = 1  after = 3 }` [°, s]: the ground tilts (positive
//!   uphill) ahead of the leading foot at `after`; every angle is run.
//! - `step_down { from = 0.01  to = 0.06  step = 0.01  after = 3 }` [m, s]: the ground drops
//!   by the height ahead of the leading foot at `after`; every height is run.
//!
//! For a `SwitchController` (the study's CPG gaits), `after` counts from [`SWITCH_MARGIN`]
//! past the plain run's hand-over to the CPG, so that the CPG meets the perturbations.
//!
//! Slopes and step-downs are the terrain overrides of the model block (`ground_slope`,
//! `ground_slope_start`, `ground_step`, `ground_step_x`). Survived = walked to the scenario's
//! end without a fall. Every simulation is independent and deterministic, so the results
//! are the same for any thread count.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sim::overrides::Override;
use sim::perturbation::PerturbationSpec;
use sim::{Error, Frame, Observer, Result, Scenario, SimulationObjective};
use std::path::{Path, PathBuf};
use zml::Node;

/// Margin ahead of the leading foot's COM where a slope or step starts [m] (the toe
/// spheres reach about 0.15 m ahead of it).
pub const TERRAIN_MARGIN: f64 = 0.3;

/// Steps of the upward scan of a push's impulse before the bisection.
pub const SCAN: usize = 8;

/// After a SwitchController's hand-over, the battery's perturbations wait this long [s].
pub const SWITCH_MARGIN: f64 = 1.0;

/// One kind of the battery.
#[derive(Clone, Debug, PartialEq)]
pub enum Kind {
    Push(PushKind),
    /// Ground angles [°] (positive uphill).
    Slope {
        angles: Vec<f64>,
        after: f64,
    },
    /// Step-down heights [m] (positive down).
    StepDown {
        heights: Vec<f64>,
        after: f64,
    },
}

/// A `push { … }` block.
#[derive(Clone, Debug, PartialEq)]
pub struct PushKind {
    /// +1 forward (+x), −1 backward.
    pub direction: f64,
    pub body: String,
    /// Fractions of the stride from right heel strike [-].
    pub phases: Vec<f64>,
    /// [s]
    pub duration: f64,
    /// Bisection bounds and tolerance [N·s].
    pub max_impulse: f64,
    pub tolerance: f64,
    /// The stride pushed is the first that starts at or after this [s].
    pub after: f64,
    /// Impulse of the phase-response runs [N·s] (CPG controllers only).
    pub prc_impulse: f64,
}

/// A battery file.
#[derive(Clone, Debug, PartialEq)]
pub struct Battery {
    pub file: PathBuf,
    pub kinds: Vec<Kind>,
}

fn grid(node: &Node, unit_min: Option<f64>) -> Result<Vec<f64>> {
    let from = node.f64("from")?;
    let to = node.f64("to")?;
    let step = node.f64("step")?;
    if !(step > 0.0) || to < from {
        return Err(node.error("needs from <= to and step > 0").into());
    }
    if let Some(lo) = unit_min {
        if from < lo {
            return Err(node
                .req("from")?
                .error(format!("must be at least {lo}"))
                .into());
        }
    }
    let n = ((to - from) / step + 1e-9).floor() as usize;
    if n > 1000 {
        return Err(node.error("more than 1000 values").into());
    }
    // Rounded to 1e-9 of the unit: 0.01 + 5 × 0.01 is 0.06, not 0.060000000000000005.
    Ok((0..=n)
        .map(|i| ((from + step * i as f64) * 1e9).round() / 1e9)
        .collect())
}

impl Battery {
    pub fn load(path: &Path) -> Result<Battery> {
        let root = zml::parse_file(path)?;
        Self::parse(&root, path)
    }

    pub fn parse(root: &Node, path: &Path) -> Result<Battery> {
        let mut kinds = Vec::new();
        for b in &root.children {
            kinds.push(match b.key.as_str() {
                "push" => {
                    b.check_keys(&[
                        "direction",
                        "body",
                        "phases",
                        "duration",
                        "max_impulse",
                        "tolerance",
                        "after",
                        "prc_impulse",
                    ])?;
                    let direction = match b.str("direction")? {
                        "forward" => 1.0,
                        "backward" => -1.0,
                        d => {
                            return Err(b
                                .req("direction")?
                                .error(format!("`{d}`: forward or backward"))
                                .into())
                        }
                    };
                    let pn = b.req("phases")?;
                    let phases = pn
                        .children
                        .iter()
                        .map(|c| {
                            let v = c.as_f64()?;
                            if !(0.0..1.0).contains(&v) {
                                return Err(c.error(format!("{v}: a phase is in [0, 1)")));
                            }
                            Ok(v)
                        })
                        .collect::<zml::Result<Vec<f64>>>()?;
                    if !pn.is_array || phases.is_empty() {
                        return Err(pn.error("expected a list `[0 0.25 …]`").into());
                    }
                    let duration = b.non_negative("duration", 0.1)?;
                    let max_impulse = b.non_negative("max_impulse", 80.0)?;
                    let tolerance = b.non_negative("tolerance", 1.0)?;
                    if duration == 0.0 || tolerance == 0.0 || max_impulse == 0.0 {
                        return Err(b
                            .error("duration, max_impulse and tolerance must be > 0")
                            .into());
                    }
                    Kind::Push(PushKind {
                        direction,
                        body: b.opt_str("body")?.unwrap_or("pelvis").to_string(),
                        phases,
                        duration,
                        max_impulse,
                        tolerance,
                        after: b.non_negative("after", 3.0)?,
                        prc_impulse: b.non_negative("prc_impulse", 10.0)?,
                    })
                }
                "slope" => {
                    b.check_keys(&["from", "to", "step", "after"])?;
                    Kind::Slope {
                        angles: grid(b, None)?,
                        after: b.non_negative("after", 3.0)?,
                    }
                }
                "step_down" => {
                    b.check_keys(&["from", "to", "step", "after"])?;
                    Kind::StepDown {
                        heights: grid(b, Some(0.0))?,
                        after: b.non_negative("after", 3.0)?,
                    }
                }
                k => {
                    return Err(b
                        .error(format!("unknown kind `{k}` (push, slope, step_down)"))
                        .into())
                }
            });
        }
        if kinds.is_empty() {
            return Err(Error::input_in(path, "no kind (push, slope, step_down)"));
        }
        Ok(Battery {
            file: path.to_path_buf(),
            kinds,
        })
    }
}

/// What the plain run tells the battery: right heel strikes, the CPG's rhythm, the leading
/// foot over time.
#[derive(Default)]
struct Watch {
    right_strikes: Vec<f64>,
    /// Onsets (u from ≤ 0 to > 0) of the CPG's first entrained neuron [s].
    cpg_onsets: Vec<f64>,
    last_u: Option<f64>,
    has_cpg: bool,
    /// A SwitchController's hand-over to the CPG [s].
    switched_at: Option<f64>,
    /// (t, leading foot COM x) per step.
    lead_x: Vec<(f64, f64)>,
}

impl Observer for Watch {
    fn frame(&mut self, f: &Frame) -> Result<()> {
        if f.events.heel_strike[0] {
            self.right_strikes.push(f.t);
        }
        if let Some(sw) = neuro::SwitchController::of(f.controller) {
            self.switched_at = self.switched_at.or(sw.switched_at());
        }
        if let Some(cpg) = neuro::cpg_of(f.controller) {
            self.has_cpg = true;
            let u = cpg.state.u[cpg.entrained_neurons()[0]];
            if self.last_u.is_some_and(|p| p <= 0.0) && u > 0.0 {
                self.cpg_onsets.push(f.t);
            }
            self.last_u = Some(u);
        }
        self.lead_x
            .push((f.t, f.data.foot_pos[0].x.max(f.data.foot_pos[1].x)));
        Ok(())
    }
}

/// One simulation of the battery.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Trial {
    /// Impulse [N·s], angle [°] or height [m].
    pub value: f64,
    pub survived: bool,
    /// Simulated time reached [s].
    pub duration_s: f64,
}

/// The outcome of one push (direction × phase).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PushResult {
    pub direction: String,
    pub body: String,
    /// [-]
    pub phase: f64,
    /// Push start [s].
    pub start_s: f64,
    /// Largest impulse survived, every smaller scanned impulse survived too [N·s].
    pub survived_ns: f64,
    /// Smallest impulse found to fell [N·s] (None: `max_impulse` survived).
    pub fell_ns: Option<f64>,
    pub trials: Vec<Trial>,
    /// CPG phase shift after a push of `prc_impulse` [cycles, + = advance] (CPG controllers;
    /// None when that push fell or the CPG had no onset after it).
    pub cpg_phase_shift: Option<f64>,
    pub prc_impulse_ns: f64,
}

/// The outcome of a grid kind (slopes, step-downs).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GridResult {
    /// `slope` or `step_down`.
    pub kind: String,
    /// The start of the terrain [m] (world x).
    pub at_x_m: f64,
    pub trials: Vec<Trial>,
    /// Largest value survived with every smaller one (towards 0) survived: uphill and
    /// downhill for slopes [°], the height for step-downs [m]. None: the first fell.
    pub largest_up: Option<f64>,
    pub largest_down: Option<f64>,
}

/// A battery's results.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BatteryResult {
    pub par: PathBuf,
    pub scenario: PathBuf,
    pub battery: PathBuf,
    /// The plain replay walked to the end.
    pub plain_survived: bool,
    pub plain_duration_s: f64,
    /// Stride of the pushes [s].
    pub stride_s: Option<f64>,
    pub is_cpg: bool,
    /// A SwitchController's hand-over in the plain run [s]; `after` counts from
    /// [`SWITCH_MARGIN`] past it.
    pub switched_at_s: Option<f64>,
    pub pushes: Vec<PushResult>,
    pub grids: Vec<GridResult>,
    pub simulations: usize,
}

/// What to run.
pub struct BatteryOptions<'a> {
    pub par: &'a Path,
    pub scenario: &'a Path,
    pub overrides: &'a [Override],
    pub battery: &'a Battery,
    /// Threads of the local pool.
    pub threads: usize,
}

struct Ctx<'a> {
    obj: SimulationObjective,
    values: Vec<f64>,
    opts: &'a BatteryOptions<'a>,
}

impl Ctx<'_> {
    fn survived(&self, ev: &sim::objective::Evaluation) -> bool {
        !ev.summary.fell && ev.summary.duration_s >= self.obj.max_duration() - 1e-9 * self.obj.dt
    }

    fn push_trial(
        &self,
        spec: &PerturbationSpec,
        obs: Option<&mut dyn Observer>,
    ) -> Result<sim::objective::Evaluation> {
        self.obj.simulate_with(&self.values, &[spec.clone()], obs)
    }

    fn terrain_trial(&self, ov: [Override; 2]) -> Result<sim::objective::Evaluation> {
        let mut o = self.opts.overrides.to_vec();
        o.extend(ov);
        let obj = SimulationObjective::new(Scenario::load_with(self.opts.scenario, &o)?)?;
        obj.evaluate(&self.values)
    }
}

fn model_path(obj: &SimulationObjective) -> String {
    format!(
        "{}.SimulationObjective.{}",
        obj.scenario.optimizer_key, obj.config.model_key
    )
}

/// One simulation job of a battery: a push search (direction × phase) or one grid value.
/// Jobs are independent: any executor may run them, in any order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum JobOutput {
    /// A push's result and the simulations it took.
    Push(PushResult, usize),
    /// One slope or step-down value.
    Grid(Trial),
}

type PushJob = (PushKind, usize, f64, f64);
type GridJob = (usize, &'static str, f64, f64, [Override; 2]);

/// A battery ready to run: the plain replay done, its jobs listed.
pub struct Prepared<'a> {
    ctx: Ctx<'a>,
    plain: sim::objective::Evaluation,
    plain_watch: Watch,
    is_cpg: bool,
    switched_at: Option<f64>,
    stride_s: Option<f64>,
    push_jobs: Vec<PushJob>,
    grid_jobs: Vec<GridJob>,
}

/// Replays the result `par` of `scenario` and lists `battery`'s jobs.
pub fn prepare<'a>(opts: &'a BatteryOptions<'a>) -> Result<Prepared<'a>> {
    let scn = Scenario::load_with(opts.scenario, opts.overrides)?;
    let pp = SimulationObjective::with_par(scn, opts.par)?;
    let ctx = Ctx {
        obj: pp.objective,
        values: pp.values,
        opts,
    };
    let mut plain_watch = Watch::default();
    let plain = ctx.obj.simulate(&ctx.values, Some(&mut plain_watch))?;
    let is_cpg = plain_watch.has_cpg;
    // A SwitchController's CPG drives only after its hand-over: the battery's `after`
    // counts from one second past it, so that the CPG meets the perturbations.
    let switched_at = plain_watch.switched_at;
    let from = |after: f64| switched_at.map_or(after, |t| after.max(t + SWITCH_MARGIN));
    let mut stride_s = None;
    // Every push of every kind, then every grid value: one job each (pushes bisect).
    let mut push_jobs = Vec::new();
    for k in &opts.battery.kinds {
        if let Kind::Push(p) = k {
            let body = ctx.obj.model.body_index(&p.body).ok_or_else(|| {
                Error::input_in(
                    &opts.battery.file,
                    format!("push: unknown body `{}`", p.body),
                )
            })?;
            let s = &plain_watch.right_strikes;
            let i = s.iter().position(|&t| t >= from(p.after));
            let (t0, stride) = match i {
                Some(i) if i + 1 < s.len() => (s[i], s[i + 1] - s[i]),
                _ => {
                    return Err(Error::runtime(format!(
                    "the plain run has no right stride after {} s to push in (it walked {:.2} s)",
                    p.after, plain.summary.duration_s
                )))
                }
            };
            stride_s = Some(stride);
            for &ph in &p.phases {
                // Mid control step: the push lasts exactly duration/dt steps.
                let dt = ctx.obj.dt;
                let start = (((t0 + ph * stride) / dt).floor() + 0.5) * dt;
                push_jobs.push((p.clone(), body, ph, start));
            }
        }
    }
    let lead_at = |t: f64| -> f64 {
        plain_watch
            .lead_x
            .iter()
            .take_while(|(ti, _)| *ti <= t + 1e-12)
            .map(|(_, x)| *x)
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let mut grid_jobs = Vec::new();
    let mp = model_path(&ctx.obj);
    for (gi, k) in opts.battery.kinds.iter().enumerate() {
        let (vals, after, kind) = match k {
            Kind::Slope { angles, after } => (angles, *after, "slope"),
            Kind::StepDown { heights, after } => (heights, *after, "step_down"),
            Kind::Push(_) => continue,
        };
        let x = lead_at(from(after)) + TERRAIN_MARGIN;
        for &v in vals {
            let ov = if kind == "slope" {
                [
                    Override::new(&format!("{mp}.ground_slope"), v.to_string()),
                    Override::new(&format!("{mp}.ground_slope_start"), x.to_string()),
                ]
            } else {
                [
                    Override::new(&format!("{mp}.ground_step"), (-v).to_string()),
                    Override::new(&format!("{mp}.ground_step_x"), x.to_string()),
                ]
            };
            grid_jobs.push((gi, kind, x, v, ov));
        }
    }
    Ok(Prepared {
        ctx,
        plain,
        plain_watch,
        is_cpg,
        switched_at,
        stride_s,
        push_jobs,
        grid_jobs,
    })
}

impl Prepared<'_> {
    /// The number of jobs: the pushes, then the grid values.
    pub fn jobs(&self) -> usize {
        self.push_jobs.len() + self.grid_jobs.len()
    }

    /// Runs job `index` (< [`Prepared::jobs`]).
    pub fn run_job(&self, index: usize) -> Result<JobOutput> {
        if index >= self.jobs() {
            return Err(Error::input(format!(
                "no battery job {index} (the battery has {})",
                self.jobs()
            )));
        }
        if let Some(j) = self.push_jobs.get(index) {
            return self.push_job(j).map(|(p, n)| JobOutput::Push(p, n));
        }
        let (_, _, _, v, ov) = &self.grid_jobs[index - self.push_jobs.len()];
        let ev = self.ctx.terrain_trial(ov.clone())?;
        Ok(JobOutput::Grid(Trial {
            value: *v,
            survived: self.ctx.survived(&ev),
            duration_s: ev.summary.duration_s,
        }))
    }

    fn push_job(&self, job: &PushJob) -> Result<(PushResult, usize)> {
        let (p, body, ph, start) = (&job.0, &job.1, &job.2, &job.3);
        let (ctx, plain_watch, is_cpg) = (&self.ctx, &self.plain_watch, self.is_cpg);
        let spec = |imp: f64| {
            PerturbationSpec::push(
                *body,
                *start,
                p.duration,
                plant::V2::new(p.direction * imp / p.duration, 0.0),
            )
        };
        let mut trials = Vec::new();
        let mut run = |imp: f64| -> Result<bool> {
            let ev = ctx.push_trial(&spec(imp), None)?;
            let ok = ctx.survived(&ev);
            trials.push(Trial {
                value: imp,
                survived: ok,
                duration_s: ev.summary.duration_s,
            });
            Ok(ok)
        };
        // Outcomes need not be monotone in the impulse (a gait that falls at 40 N·s
        // may survive 80): scan up in SCAN steps to the first fall, then bisect
        // between it and the scanned impulse below it.
        let (mut lo, mut hi) = (0.0, None);
        for i in 1..=SCAN {
            let imp = p.max_impulse * i as f64 / SCAN as f64;
            if run(imp)? {
                lo = imp;
            } else {
                hi = Some(imp);
                break;
            }
        }
        let fell = match hi {
            None => None,
            Some(mut hi) => {
                while hi - lo > p.tolerance {
                    let mid = 0.5 * (lo + hi);
                    if run(mid)? {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                Some(hi)
            }
        };
        let mut n = trials.len();
        let shift = if is_cpg && p.prc_impulse <= lo {
            let mut w = Watch::default();
            let ev = ctx.push_trial(&spec(p.prc_impulse), Some(&mut w))?;
            n += 1;
            if ctx.survived(&ev) {
                phase_shift(&plain_watch.cpg_onsets, &w.cpg_onsets, *start + p.duration)
            } else {
                None
            }
        } else {
            None
        };
        Ok((
            PushResult {
                direction: if p.direction > 0.0 {
                    "forward"
                } else {
                    "backward"
                }
                .into(),
                body: p.body.clone(),
                phase: *ph,
                start_s: *start,
                survived_ns: lo,
                fell_ns: fell,
                trials,
                cpg_phase_shift: shift,
                prc_impulse_ns: p.prc_impulse,
            },
            n,
        ))
    }

    /// Every job on a local pool of `threads`, in job order.
    pub fn run_local(&self, threads: usize) -> Result<Vec<JobOutput>> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads.max(1))
            .build()
            .map_err(|e| Error::runtime(e.to_string()))?;
        pool.install(|| {
            (0..self.jobs())
                .into_par_iter()
                .map(|i| self.run_job(i))
                .collect()
        })
    }

    /// The battery's result from every job's output, in job order (wherever they ran).
    pub fn assemble(self, outputs: Vec<JobOutput>) -> Result<BatteryResult> {
        if outputs.len() != self.jobs() {
            return Err(Error::runtime(format!(
                "{} battery job results for {} jobs",
                outputs.len(),
                self.jobs()
            )));
        }
        let Prepared {
            ctx,
            plain,
            is_cpg,
            switched_at,
            stride_s,
            push_jobs,
            grid_jobs,
            ..
        } = self;
        let opts = ctx.opts;
        let mut sims = 1usize;
        let mut outputs = outputs.into_iter();
        let mut pushes = Vec::new();
        for _ in &push_jobs {
            match outputs.next() {
                Some(JobOutput::Push(p, n)) => pushes.push((p, n)),
                _ => return Err(Error::runtime("battery job results out of order")),
            }
        }
        let mut grid_trials = Vec::new();
        for _ in &grid_jobs {
            match outputs.next() {
                Some(JobOutput::Grid(t)) => grid_trials.push(t),
                _ => return Err(Error::runtime("battery job results out of order")),
            }
        }
        let mut push_out = Vec::new();
        for r in pushes {
            let (p, n) = r;
            sims += n;
            push_out.push(p);
        }
        let mut grids: Vec<GridResult> = Vec::new();
        let mut last = None;
        for ((gi, kind, x, _, _), t) in grid_jobs.iter().zip(grid_trials) {
            sims += 1;
            if last != Some(*gi) {
                grids.push(GridResult {
                    kind: kind.to_string(),
                    at_x_m: *x,
                    trials: Vec::new(),
                    largest_up: None,
                    largest_down: None,
                });
                last = Some(*gi);
            }
            grids.last_mut().unwrap().trials.push(t);
        }
        for g in grids.iter_mut() {
            let contiguous = |up: bool| {
                let mut vs: Vec<&Trial> = g
                    .trials
                    .iter()
                    .filter(|t| if up { t.value >= 0.0 } else { t.value <= 0.0 })
                    .collect();
                vs.sort_by(|a, b| a.value.abs().total_cmp(&b.value.abs()));
                let mut best = None;
                for t in vs {
                    if !t.survived {
                        break;
                    }
                    best = Some(t.value);
                }
                best
            };
            g.largest_up = contiguous(true);
            g.largest_down = if g.kind == "slope" {
                contiguous(false)
            } else {
                None
            };
        }
        Ok(BatteryResult {
            par: opts.par.to_path_buf(),
            scenario: opts.scenario.to_path_buf(),
            battery: opts.battery.file.clone(),
            plain_survived: ctx.survived(&plain),
            plain_duration_s: plain.summary.duration_s,
            stride_s,
            is_cpg,
            switched_at_s: switched_at,
            pushes: push_out,
            grids,
            simulations: sims,
        })
    }
}

/// Runs `battery` on the result `par` of `scenario`, on a local pool of `opts.threads`.
pub fn run_battery(opts: &BatteryOptions) -> Result<BatteryResult> {
    let p = prepare(opts)?;
    let out = p.run_local(opts.threads)?;
    p.assemble(out)
}

/// CPG phase shift [cycles, + = advance] of a pushed run's onsets against the plain run's:
/// the third onset after `after` [s], matched by index (before the push both are the same
/// run), over the plain period there; wrapped to (−0.5, 0.5].
pub fn phase_shift(plain: &[f64], pushed: &[f64], after: f64) -> Option<f64> {
    let k = plain.iter().position(|&t| t > after)? + 2;
    let (&c, &p) = (plain.get(k)?, pushed.get(k)?);
    let period = plain.get(k + 1).or(plain.get(k.wrapping_sub(1)))?;
    let period = (period - c).abs();
    if period <= 0.0 {
        return None;
    }
    let mut d = (c - p) / period;
    d -= d.round();
    if d <= -0.5 {
        d += 1.0;
    }
    Some(d)
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("–".into(), |x| format!("{x:.digits$}"))
}

impl BatteryResult {
    /// The Markdown table: one row per push (direction × phase), one per grid kind.
    pub fn markdown(&self) -> String {
        let mut s = format!(
            "# Robustness battery\n\n`{}` in `{}`, battery `{}`: plain replay {} ({:.2} s){}; {} simulations.\n\n",
            self.par.display(),
            self.scenario.display(),
            self.battery.display(),
            if self.plain_survived { "walks" } else { "FALLS" },
            self.plain_duration_s,
            self.stride_s
                .map_or(String::new(), |t| format!(", stride {t:.3} s"))
                + &self.switched_at_s.map_or(String::new(), |t| format!(
                    ", CPG drives from {t:.3} s (perturbations from {:.3} s on)",
                    t + SWITCH_MARGIN
                )),
            self.simulations
        );
        if !self.pushes.is_empty() {
            s += "| push | body | phase | start (s) | largest survived (N·s) | first fell (N·s) | CPG phase shift (cycles) |\n|---|---|---|---|---|---|---|\n";
            for p in &self.pushes {
                s += &format!(
                    "| {} | {} | {:.0} % | {:.3} | {:.1} | {} | {} |\n",
                    p.direction,
                    p.body,
                    100.0 * p.phase,
                    p.start_s,
                    p.survived_ns,
                    p.fell_ns
                        .map_or(format!("> {:.1}", p.survived_ns), |f| format!("{f:.1}")),
                    opt(p.cpg_phase_shift, 3)
                );
            }
            s += "\n";
        }
        for g in &self.grids {
            let unit = if g.kind == "slope" { "°" } else { " m" };
            s += &format!(
                "**{}** (from x = {:.2} m): {}\n\n",
                g.kind,
                g.at_x_m,
                g.trials
                    .iter()
                    .map(|t| format!("{}{unit} {}", t.value, if t.survived { "✓" } else { "✗" }))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
            if g.kind == "slope" {
                s += &format!(
                    "largest survived: uphill {}°, downhill {}°\n\n",
                    opt(g.largest_up, 0),
                    opt(g.largest_down, 0)
                );
            } else {
                s += &format!("largest survived: {} m\n\n", opt(g.largest_up, 3));
            }
        }
        s
    }

    /// One CSV row per simulation: kind, direction, phase, value, survived, duration.
    pub fn csv(&self) -> String {
        let mut s = String::from("kind,direction,phase,value,survived,duration_s\n");
        for p in &self.pushes {
            for t in &p.trials {
                s += &format!(
                    "push,{},{},{},{},{}\n",
                    p.direction, p.phase, t.value, t.survived, t.duration_s
                );
            }
        }
        for g in &self.grids {
            for t in &g.trials {
                s += &format!("{},,,{},{},{}\n", g.kind, t.value, t.survived, t.duration_s);
            }
        }
        s
    }

    pub fn figure(&self) -> report::battery::BatteryFigure {
        let mut f = report::battery::BatteryFigure {
            title: format!("Robustness of {}", self.par.display()),
            ..Default::default()
        };
        for p in &self.pushes {
            let series = |v: &mut Vec<(String, Vec<(f64, f64)>)>, y: f64| {
                let name = format!("{} {}", p.direction, p.body);
                match v.iter_mut().find(|(n, _)| *n == name) {
                    Some((_, pts)) => pts.push((p.phase, y)),
                    None => v.push((name, vec![(p.phase, y)])),
                }
            };
            series(&mut f.pushes, p.survived_ns);
            if let Some(d) = p.cpg_phase_shift {
                series(&mut f.prc, d);
            }
        }
        for g in &self.grids {
            f.grids.push((
                g.kind.clone(),
                g.trials.iter().map(|t| (t.value, t.survived)).collect(),
            ));
        }
        f
    }

    /// Writes `robustness.md`, `.csv`, `.json` and `.svg` into `dir`; their paths.
    pub fn write(&self, dir: &Path) -> Result<Vec<PathBuf>> {
        std::fs::create_dir_all(dir).map_err(|e| Error::Io {
            path: dir.to_path_buf(),
            source: e,
        })?;
        let p = |ext: &str| dir.join(format!("robustness.{ext}"));
        let json = serde_json::to_string_pretty(self).map_err(|e| Error::runtime(e.to_string()))?;
        for (path, text) in [
            (p("md"), self.markdown()),
            (p("csv"), self.csv()),
            (p("json"), json),
        ] {
            sim::results::write_atomic(&path, text.as_bytes())?;
        }
        report::battery::write_battery_figure(&p("svg"), &self.figure())
            .map_err(|e| Error::runtime(e.to_string()))?;
        Ok(["md", "csv", "json", "svg"].map(p).to_vec())
    }
}

/// The default battery, `models/batteries/standard.zml` (compiled in, so that it runs from
/// any folder).
pub const STANDARD: &str = include_str!("../../../models/batteries/standard.zml");

/// The standard battery.
pub fn standard() -> Result<Battery> {
    let path = Path::new("models/batteries/standard.zml");
    Battery::parse(&zml::parse_str(STANDARD, path)?, path)
}

/// A battery as the tasks of a run folder (`study::executor`, `Work::Battery`): one task
/// per job, each preparing the battery again (one plain replay) and running its job, so
/// that SLURM (or any executor) can run the jobs anywhere; [`BatteryPlan::outputs`]
/// gathers them for [`Prepared::assemble`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BatteryPlan {
    /// Absolute paths.
    pub par: PathBuf,
    pub scenario: PathBuf,
    /// `key.path=value` as written.
    pub overrides: Vec<String>,
    /// The battery file; none: the standard battery.
    pub battery: Option<PathBuf>,
    /// Jobs (= tasks) of the battery.
    pub jobs: usize,
}

impl BatteryPlan {
    /// The battery this plan names.
    pub fn load_battery(&self) -> Result<Battery> {
        match &self.battery {
            Some(f) => Battery::load(f),
            None => standard(),
        }
    }

    /// The overrides, parsed.
    pub fn parsed_overrides(&self) -> Result<Vec<Override>> {
        self.overrides
            .iter()
            .map(|o| Override::parse(o).map_err(Error::from))
            .collect()
    }

    /// Runs job `index` (single-threaded); the task's summary: `{ "output": … }` with every
    /// number that is not an integer written as its IEEE bits, so that the result crosses
    /// JSON text exactly.
    pub fn run_job(&self, index: usize) -> Result<serde_json::Value> {
        let battery = self.load_battery()?;
        let ov = self.parsed_overrides()?;
        let opts = BatteryOptions {
            par: &self.par,
            scenario: &self.scenario,
            overrides: &ov,
            battery: &battery,
            threads: 1,
        };
        let p = prepare(&opts)?;
        if p.jobs() != self.jobs {
            return Err(sim::Refusal::PlanChanged {
                jobs: p.jobs(),
                planned: self.jobs,
            }
            .into());
        }
        let out = p.run_job(index)?;
        let v = serde_json::to_value(&out).map_err(|e| Error::runtime(e.to_string()))?;
        Ok(serde_json::json!({ "output": exact::encode(v) }))
    }

    /// Job `index`'s output from its task summary ([`BatteryPlan::run_job`]).
    pub fn output(summary: &serde_json::Value) -> Result<JobOutput> {
        let v = summary
            .get("output")
            .ok_or_else(|| Error::runtime("a battery task's done.json has no `output`"))?;
        serde_json::from_value(exact::decode(v.clone())?)
            .map_err(|e| Error::runtime(format!("a battery task's output: {e}")))
    }
}

/// f64 through JSON text, bit for bit: serde_json's default parser may round the last bit
/// of a float, so every non-integer number travels as `{"f64": "<16 hex digits>"}`.
mod exact {
    use serde_json::{Map, Number, Value};
    use sim::{Error, Result};

    pub fn encode(v: Value) -> Value {
        match v {
            Value::Number(n) if n.is_f64() => {
                let bits = n.as_f64().expect("f64").to_bits();
                let mut m = Map::new();
                m.insert("f64".into(), Value::String(format!("{bits:016x}")));
                Value::Object(m)
            }
            Value::Array(a) => Value::Array(a.into_iter().map(encode).collect()),
            Value::Object(o) => Value::Object(o.into_iter().map(|(k, v)| (k, encode(v))).collect()),
            v => v,
        }
    }

    pub fn decode(v: Value) -> Result<Value> {
        Ok(match v {
            Value::Object(o) if o.len() == 1 && o.contains_key("f64") => {
                let s = o["f64"].as_str().unwrap_or_default();
                let bits = u64::from_str_radix(s, 16)
                    .map_err(|_| Error::runtime(format!("`{s}`: not the bits of an f64")))?;
                Number::from_f64(f64::from_bits(bits))
                    .map(Value::Number)
                    .ok_or_else(|| Error::runtime("a non-finite number"))?
            }
            Value::Array(a) => Value::Array(a.into_iter().map(decode).collect::<Result<_>>()?),
            Value::Object(o) => Value::Object(
                o.into_iter()
                    .map(|(k, v)| Ok((k, decode(v)?)))
                    .collect::<Result<_>>()?,
            ),
            v => v,
        })
    }

    #[cfg(test)]
    #[test]
    fn floats_cross_json_text_bit_for_bit() {
        let x: [f64; 5] = [0.1 + 0.2, 6.745000000000001, 1e-300, -2.5, 3.0];
        let v = serde_json::json!({ "a": x, "n": 7, "s": "t" });
        let text = serde_json::to_string(&encode(v.clone())).unwrap();
        let back = decode(serde_json::from_str(&text).unwrap()).unwrap();
        assert_eq!(back, v);
        let got: Vec<f64> = serde_json::from_value(back["a"].clone()).unwrap();
        assert!(got.iter().zip(x).all(|(a, b)| a.to_bits() == b.to_bits()));
    }
}
