//! The study over several seeds (issue 13): Table III with the median and range over seeds,
//! the seeds inside the normal ranges, the velocity gains with a bootstrap interval, the
//! study's claims as counts, robustness and CPG validity per seed, and a dot plot of the
//! velocity by stage.
//!
//! Knows nothing of study folders: the caller fills one [`SeedResult`] per seed (the study
//! crate does, from each seed's traces and `study.json`).

use crate::error::Result;
use crate::figures::{e, plot_err, tick};
use crate::normative::Normative;
use crate::paper::{Paper, Quantity, StudyValues};
use plotters::prelude::*;
use rand_chacha::rand_core::{RngCore, SeedableRng};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Where a seed's values for a stage come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Source {
    /// The seed's gait trace, stride analysis as its own Table III.
    Trace,
    /// `study.json`'s replay summary (heel strikes over the whole run).
    Replay,
}

/// One seed's result of one stage of one controller.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SeedStage {
    /// Gait velocity [m/s].
    pub velocity_mps: f64,
    /// Step frequency [Hz].
    pub step_frequency_hz: f64,
    /// Step length [m].
    pub step_length_m: f64,
    pub source: Source,
    /// Whether the re-simulated result fell before the end.
    pub fell: bool,
    /// The CPG validity rule's verdict (issue 18; None: no rule or no verdict).
    pub valid: Option<bool>,
    /// A velocity step's nested check (not below a nested, smaller step); `Some(false)`:
    /// reported as a failure.
    pub nested_ok: Option<bool>,
    /// Optimization attempts (restarts included), when recorded.
    pub attempts: Option<u32>,
    /// The result replayed to twice its horizon (issue 26), when replayed.
    pub survival: Option<Survival>,
    /// Its ±0.1 % perturbed copies that walk twice the horizon, and how many were replayed
    /// (issue 26), when recorded.
    pub perturbed: Option<[usize; 2]>,
    /// Mean velocity of the whole replay [m/s] (what the optimizer and the nested check
    /// see), when recorded.
    pub replay_velocity_mps: Option<f64>,
    /// A velocity step that published the nested step's parameters: no candidate of its
    /// runs reached them (issue 26), when recorded.
    pub no_improvement: Option<bool>,
}

/// A result replayed to twice its optimization horizon (issue 26: a fall after the horizon
/// costs the optimizer nothing).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct Survival {
    /// The replay's length [s] (twice the scenario's `max_duration`).
    pub horizon_s: f64,
    /// How long it walked [s] (= `horizon_s` unless it fell).
    pub duration_s: f64,
    pub fell: bool,
}

impl Survival {
    /// Walked the whole replay.
    pub fn survives(&self) -> bool {
        !self.fell && self.duration_s >= self.horizon_s - 1e-6
    }
}

impl SeedStage {
    /// Issue 26 (the study's §3.7.4 rule, applied to every published result): it walks twice
    /// its horizon and so do at least [`MIN_PERTURBED`] of its ±0.1 % perturbed copies.
    /// `None`: not replayed so (no verdict).
    pub fn robust(&self) -> Option<bool> {
        let (s, p) = (self.survival?, self.perturbed?);
        Some(s.survives() && p[0] >= MIN_PERTURBED)
    }

    /// Walk ratio = step length / step frequency [m·s].
    pub fn walk_ratio_m_s(&self) -> f64 {
        self.step_length_m / self.step_frequency_hz
    }

    fn get(&self, q: Quantity) -> f64 {
        match q {
            Quantity::Velocity => self.velocity_mps,
            Quantity::StepFrequency => self.step_frequency_hz,
            Quantity::StepLength => self.step_length_m,
            Quantity::WalkRatio => self.walk_ratio_m_s(),
        }
    }
}

/// The robustness stage's outcome of one seed and controller (§3.7.4).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct SeedRobustness {
    /// Switch times at which the chosen solution walks.
    pub walking: Option<usize>,
    /// Switch times tried (10 in the study).
    pub of: usize,
    /// Whether the choice meets the minimum.
    pub robust: Option<bool>,
    /// The chosen generation of the full run.
    pub chosen_generation: Option<u64>,
    /// Why it was chosen, when recorded.
    pub reason: Option<String>,
}

/// One seed's results of one controller.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct SeedController {
    /// Keyed by stage name ([`crate::ReportStage::name`]).
    pub stages: BTreeMap<String, SeedStage>,
    pub robustness: Option<SeedRobustness>,
}

/// One seed's results, controllers keyed `UBG`, `TLU`.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct SeedResult {
    pub seed: u64,
    pub controllers: BTreeMap<String, SeedController>,
}

impl SeedResult {
    fn stage(&self, ctrl: &str, st: &str) -> Option<&SeedStage> {
        self.controllers.get(ctrl).and_then(|c| c.stages.get(st))
    }
}

/// Bootstrap settings.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AggregateOptions {
    /// Percentile-bootstrap resamples of each median.
    pub resamples: usize,
    /// The bootstrap generator's seed (ChaCha20): the same data give the same interval.
    pub seed: u64,
    /// Which strides the per-seed values come from, in words (printed under the title).
    pub window: Option<String>,
    /// Count only robust results ([`SeedStage::robust`]; issue 26: a result that is not
    /// robust is not a published walking result): the others are left out of every cell,
    /// gain and claim, as a missing stage is.
    pub robust_only: bool,
}

impl Default for AggregateOptions {
    fn default() -> Self {
        AggregateOptions {
            resamples: 10_000,
            seed: 13,
            window: None,
            robust_only: false,
        }
    }
}

/// A count over seeds per controller and Table III stage: `| controller | stage | k of n |
/// per seed |` rows for the stages where `of` has a value for some seed (`ok`: whether it
/// counts, `word`: one seed's entry), the totals, and every value.
struct Counted<T> {
    rows: String,
    k: usize,
    n: usize,
    values: Vec<T>,
}

fn counted<T: Copy>(
    seeds: &[SeedResult],
    paper: &Paper,
    of: impl Fn(&SeedStage) -> Option<T>,
    ok: impl Fn(&T) -> bool,
    word: impl Fn(u64, &T) -> String,
) -> Counted<T> {
    let mut out = Counted {
        rows: String::new(),
        k: 0,
        n: 0,
        values: Vec::new(),
    };
    for c in controllers_of(seeds, paper) {
        for st in paper.table3_stages() {
            let v: Vec<(u64, T)> = seeds
                .iter()
                .filter_map(|s| Some((s.seed, of(s.stage(&c, &st.name)?)?)))
                .collect();
            if v.is_empty() {
                continue;
            }
            let k = v.iter().filter(|(_, x)| ok(x)).count();
            out.k += k;
            out.n += v.len();
            let each: Vec<String> = v.iter().map(|(seed, x)| word(*seed, x)).collect();
            let _ = writeln!(
                out.rows,
                "| {c} | {} | {k} of {} | {} |",
                st.label,
                v.len(),
                each.join("; ")
            );
            out.values.extend(v.into_iter().map(|(_, x)| x));
        }
    }
    out
}

/// The survival section of the aggregate (issue 26): per controller and stage how many
/// seeds' results walk twice their horizon, and per seed how long each walked. Empty when
/// no result was replayed so.
pub fn survival_markdown(seeds: &[SeedResult], paper: &Paper) -> String {
    let t = counted(
        seeds,
        paper,
        |x| x.survival,
        Survival::survives,
        |seed, x| {
            if x.survives() {
                format!("{seed}: walks")
            } else {
                format!("{seed}: falls at {:.1} s", x.duration_s)
            }
        },
    );
    if t.rows.is_empty() {
        return String::new();
    }
    let horizon = t.values.iter().fold(0.0f64, |h, x| h.max(x.horizon_s));
    format!(
        "\n## Survival to twice the horizon\n\nEvery published result replayed to {horizon:.0} s, \
         twice the optimization horizon (issue 26: a fall after the horizon costs nothing). \
         **{} of {}** walk the whole replay.\n\n| Controller | Stage | walk {horizon:.0} s | per seed |\n\
         |---|---|---|---|\n{}",
        t.k, t.n, t.rows
    )
}

/// The robustness section of the aggregate (issue 26): per controller and stage how many
/// seeds' published results walk twice their horizon in at least `MIN_PERTURBED` of their
/// ±0.1 % perturbed copies, and per seed the count. Empty when none was recorded.
pub fn robustness_markdown(seeds: &[SeedResult], paper: &Paper) -> String {
    let t = counted(
        seeds,
        paper,
        |x| x.perturbed,
        |p| p[0] >= MIN_PERTURBED,
        |seed, p| format!("{seed}: {}/{}", p[0], p[1]),
    );
    if t.rows.is_empty() {
        return String::new();
    }
    let copies = t.values.iter().fold(0, |m, p| m.max(p[1]));
    format!(
        "\n## Robustness: perturbed copies\n\nEvery published result's {copies} copies with \
         every parameter ×(1 ± 0.001) (sign per parameter from a seeded generator, the same \
         copies for every result) replayed to twice the horizon; robust: ≥ {MIN_PERTURBED} of \
         {copies} walk it (issue 26, the study's §3.7.4 rule applied to the velocity steps, \
         part of their selection; recorded for the two-step solutions, whose selection is the \
         switch-time rule). **{} of {}** robust.\n\n| Controller | Stage | \
         robust | copies walking, per seed |\n|---|---|---|---|\n{}",
        t.k, t.n, t.rows
    )
}

/// Copies of a result that must walk for it to count as robust (the study's 16 of 20).
pub const MIN_PERTURBED: usize = 16;

/// The nested checks' tolerance [m/s] (issue 26: step k + 1 at least as fast as step k
/// within 0.005 m/s).
pub const NESTED_TOLERANCE_MPS: f64 = 0.005;

/// The nested-steps section (issue 26): per controller, the comparisons of each stage with
/// the stage it is nested in ([`crate::ReportStage::nested_in`]: step k + 1 against step k)
/// in every seed, by the whole replay's velocity, and those below by more than `tol` [m/s].
/// Empty when no replay velocity was recorded.
pub fn nested_markdown(seeds: &[SeedResult], tol: f64, paper: &Paper) -> String {
    let pairs: Vec<(&str, &str, &str)> = paper
        .stages
        .iter()
        .filter_map(|b| Some((b.nested_in.as_deref()?, b.name.as_str(), b.short.as_str())))
        .collect();
    let mut rows = Vec::new();
    let (mut failed, mut all, mut kept_all) = (0, 0, 0);
    for c in controllers_of(seeds, paper) {
        let mut n = 0;
        let mut below = Vec::new();
        let mut kept = Vec::new();
        for s in seeds {
            let Some(sc) = s.controllers.get(&c) else {
                continue;
            };
            for &(a, b, short) in &pairs {
                let v = |st: &str| sc.stages.get(st).and_then(|x| x.replay_velocity_mps);
                let (Some(va), Some(vb)) = (v(a), v(b)) else {
                    continue;
                };
                n += 1;
                if vb < va - tol {
                    below.push(format!("seed {} {short} {:+.3}", s.seed, vb - va));
                }
                if sc.stages.get(b).and_then(|x| x.no_improvement) == Some(true) {
                    kept.push(format!("seed {} {short}", s.seed));
                }
            }
        }
        if n == 0 {
            continue;
        }
        failed += below.len();
        all += n;
        kept_all += kept.len();
        let list = |v: &[String]| {
            if v.is_empty() {
                "—".to_string()
            } else {
                v.join("; ")
            }
        };
        rows.push(format!(
            "| {c} | {} of {n} | {} | {} of {n} | {} |\n",
            below.len(),
            list(&below),
            kept.len(),
            list(&kept)
        ));
    }
    if rows.is_empty() {
        return String::new();
    }
    format!(
        "\n## Nested velocity steps\n\nStep k + 1 frees a superset of step k's parameters and \
         starts from step k's result, so it must end at least as fast: a failure is step k + 1 \
         below step k by more than {tol} m/s (the whole replay's mean velocity, what the \
         optimizer sees). **{failed} of {all}** comparisons fail. *No improvement*: steps \
         whose runs found no candidate that reaches step k (as fast within {tol} m/s, and \
         walking, valid and robust where step k is), which publish step k's parameters (a \
         point of their own space, their warm start): **{kept_all} of {all}**.\n\n| \
         Controller | failures | which (m/s) | no improvement | which |\n|---|---|---|---|---|\n{}",
        rows.concat()
    )
}

/// Median, min and max of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Stats {
    pub n: usize,
    pub median: f64,
    pub min: f64,
    pub max: f64,
}

/// The median (mean of the middle two for an even count) of the finite values; None if none.
pub fn median(values: &[f64]) -> Option<f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// [`Stats`] of the finite values; None if none.
pub fn stats(values: &[f64]) -> Option<Stats> {
    let v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    Some(Stats {
        n: v.len(),
        median: median(&v)?,
        min: v.iter().copied().fold(f64::INFINITY, f64::min),
        max: v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    })
}

/// Percentile-bootstrap interval of the median at `level` (e.g. 0.95): `resamples` resamples
/// with replacement drawn by ChaCha20 seeded with `seed`, the medians sorted, the
/// (1 − level)/2 and (1 + level)/2 quantiles (linear interpolation). Indices are
/// `next_u64() % n` (bias below n / 2⁶⁴). None with fewer than 2 finite values.
pub fn bootstrap_median_ci(
    values: &[f64],
    resamples: usize,
    seed: u64,
    level: f64,
) -> Option<(f64, f64)> {
    let v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    let n = v.len();
    if n < 2 || resamples == 0 {
        return None;
    }
    let mut rng = rand_chacha::ChaCha20Rng::seed_from_u64(seed);
    let mut meds = Vec::with_capacity(resamples);
    let mut buf = vec![0.0; n];
    for _ in 0..resamples {
        for b in buf.iter_mut() {
            *b = v[(rng.next_u64() % n as u64) as usize];
        }
        meds.push(median(&buf).expect("finite"));
    }
    meds.sort_by(f64::total_cmp);
    let q = |p: f64| {
        let x = p * (meds.len() - 1) as f64;
        let (i, f) = (x.floor() as usize, x - x.floor());
        let j = (i + 1).min(meds.len() - 1);
        meds[i] + f * (meds[j] - meds[i])
    };
    Some((q((1.0 - level) / 2.0), q((1.0 + level) / 2.0)))
}

const QUANTITIES: [(Quantity, &str, &str, &str); 4] = [
    (Quantity::Velocity, "walking_speed", "Gait velocity", "m/s"),
    (
        Quantity::StepFrequency,
        "step_frequency",
        "Step freq.",
        "Hz",
    ),
    (Quantity::StepLength, "step_length", "Step length", "m"),
    (Quantity::WalkRatio, "walk_ratio", "Walk ratio", "m·s"),
];

fn study_of(s: &StudyValues, q: Quantity) -> f64 {
    match q {
        Quantity::Velocity => s.velocity_mps,
        Quantity::StepFrequency => s.step_frequency_hz,
        Quantity::StepLength => s.step_length_m,
        Quantity::WalkRatio => s.step_length_m / s.step_frequency_hz,
    }
}

/// One cell row of the aggregated Table III: a controller and stage over the seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CellRow {
    pub controller: String,
    /// Stage name.
    pub stage: String,
    /// Seeds with this stage, and their seeds.
    pub seeds: Vec<u64>,
    /// Velocity [m/s], step frequency [Hz], step length [m], walk ratio [m·s].
    pub velocity: Option<Stats>,
    pub step_frequency: Option<Stats>,
    pub step_length: Option<Stats>,
    pub walk_ratio: Option<Stats>,
    /// Seeds inside all three normal ranges (velocity, step frequency, step length).
    pub in_normal_ranges: usize,
    pub fell: usize,
    /// Seeds whose nested check failed (`nested_ok == false`).
    pub nested_failures: usize,
    /// Seeds whose CPG validity verdict is invalid / has a verdict at all.
    pub cpg_invalid: usize,
    pub cpg_verdicts: usize,
    /// Seeds whose values come from the trace (the rest: `study.json` replays).
    pub from_trace: usize,
    pub study: Option<StudyValues>,
}

/// The velocity gain of a velocity step over the two-step solution, over seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GainRow {
    pub controller: String,
    /// Stage name.
    pub stage: String,
    /// Per seed with both stages: (seed, step velocity − two-step velocity [m/s]).
    pub gains: Vec<(u64, f64)>,
    pub stats: Option<Stats>,
    /// Percentile-bootstrap 95 % interval of the median [m/s].
    pub ci95: Option<(f64, f64)>,
    /// The study's gain from its published Table III [m/s].
    pub study: Option<f64>,
}

/// A claim of the study, counted over the seeds with both controllers and the stages it needs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Claim {
    pub text: String,
    /// Seeds where it holds.
    pub holds: Vec<u64>,
    /// Seeds where it does not.
    pub fails: Vec<u64>,
    /// Seeds with both controllers that miss a stage it needs (not counted).
    pub missing: Vec<u64>,
}

impl Claim {
    /// k of N.
    pub fn k(&self) -> usize {
        self.holds.len()
    }
    pub fn n(&self) -> usize {
        self.holds.len() + self.fails.len()
    }
}

/// Everything [`write_aggregate`] writes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Aggregate {
    pub seeds: Vec<u64>,
    pub cells: Vec<CellRow>,
    pub gains: Vec<GainRow>,
    pub claims: Vec<Claim>,
    pub options: AggregateOptions,
    /// Normal ranges used (velocity, step frequency, step length): (min, max).
    pub normal_ranges: [(f64, f64); 3],
}

/// The seeds' controllers in the paper's order, then the others by name.
fn controllers_of(seeds: &[SeedResult], paper: &Paper) -> Vec<String> {
    let mut cs: Vec<String> = seeds
        .iter()
        .flat_map(|s| s.controllers.keys().cloned())
        .collect();
    let rank = |c: &String| {
        paper
            .controllers
            .iter()
            .position(|x| x == c)
            .unwrap_or(usize::MAX)
    };
    cs.sort_by_key(|c| (rank(c), c.clone()));
    cs.dedup();
    cs
}

/// Aggregates the seeds (sorted by seed in the result): a cell per controller and Table III
/// stage of `paper`, the gains over its `gains_over` stage, its claims.
pub fn aggregate(
    seeds: &[SeedResult],
    norm: &Normative,
    opts: &AggregateOptions,
    paper: &Paper,
) -> Aggregate {
    let mut seeds: Vec<SeedResult> = seeds.to_vec();
    if opts.robust_only {
        for sc in seeds.iter_mut().flat_map(|s| s.controllers.values_mut()) {
            sc.stages.retain(|_, x| x.robust() == Some(true));
        }
    }
    seeds.sort_by_key(|s| s.seed);
    let range = |q: &str| {
        norm.range(q)
            .map_or((f64::NEG_INFINITY, f64::INFINITY), |r| (r.min, r.max))
    };
    let ranges = [
        range("walking_speed"),
        range("step_frequency"),
        range("step_length"),
    ];
    let inside = |x: f64, (a, b): (f64, f64)| x >= a && x <= b;
    let mut cells = Vec::new();
    let mut gains = Vec::new();
    for c in controllers_of(&seeds, paper) {
        for st in paper.table3_stages().map(|s| s.name.as_str()) {
            let have: Vec<(u64, &SeedStage)> = seeds
                .iter()
                .filter_map(|s| s.stage(&c, st).map(|x| (s.seed, x)))
                .collect();
            let q = |q: Quantity| stats(&have.iter().map(|(_, x)| x.get(q)).collect::<Vec<_>>());
            cells.push(CellRow {
                controller: c.clone(),
                stage: st.to_string(),
                seeds: have.iter().map(|(s, _)| *s).collect(),
                velocity: q(Quantity::Velocity),
                step_frequency: q(Quantity::StepFrequency),
                step_length: q(Quantity::StepLength),
                walk_ratio: q(Quantity::WalkRatio),
                in_normal_ranges: have
                    .iter()
                    .filter(|(_, x)| {
                        inside(x.velocity_mps, ranges[0])
                            && inside(x.step_frequency_hz, ranges[1])
                            && inside(x.step_length_m, ranges[2])
                    })
                    .count(),
                fell: have.iter().filter(|(_, x)| x.fell).count(),
                nested_failures: have
                    .iter()
                    .filter(|(_, x)| x.nested_ok == Some(false))
                    .count(),
                cpg_invalid: have.iter().filter(|(_, x)| x.valid == Some(false)).count(),
                cpg_verdicts: have.iter().filter(|(_, x)| x.valid.is_some()).count(),
                from_trace: have
                    .iter()
                    .filter(|(_, x)| x.source == Source::Trace)
                    .count(),
                study: paper.published(&c, st).cloned(),
            });
            let Some(base) = paper.gains_over.as_deref().filter(|b| *b != st) else {
                continue;
            };
            let g: Vec<(u64, f64)> = seeds
                .iter()
                .filter_map(|s| {
                    Some((
                        s.seed,
                        s.stage(&c, st)?.velocity_mps - s.stage(&c, base)?.velocity_mps,
                    ))
                })
                .collect();
            let gv: Vec<f64> = g.iter().map(|x| x.1).collect();
            let study = paper
                .published(&c, st)
                .zip(paper.published(&c, base))
                .map(|(a, b)| a.velocity_mps - b.velocity_mps);
            gains.push(GainRow {
                controller: c.clone(),
                stage: st.to_string(),
                stats: stats(&gv),
                ci95: bootstrap_median_ci(&gv, opts.resamples, opts.seed, 0.95),
                gains: g,
                study,
            });
        }
    }
    let both: Vec<&SeedResult> = seeds
        .iter()
        .filter(|s| {
            paper
                .controllers
                .iter()
                .all(|c| s.controllers.contains_key(c))
        })
        .collect();
    let claims = paper
        .claims
        .iter()
        .map(|spec| {
            let mut c = Claim {
                text: spec.text.clone(),
                holds: vec![],
                fails: vec![],
                missing: vec![],
            };
            for s in &both {
                let value = |c: &str, st: &str, q| s.stage(c, st).map(|x| x.get(q));
                match spec.test(&value) {
                    Some(true) => c.holds.push(s.seed),
                    Some(false) => c.fails.push(s.seed),
                    None => c.missing.push(s.seed),
                }
            }
            c
        })
        .collect();
    Aggregate {
        seeds: seeds.iter().map(|s| s.seed).collect(),
        cells,
        gains,
        claims,
        options: opts.clone(),
        normal_ranges: ranges,
    }
}

fn f2(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.2}")
    } else {
        "n/a".into()
    }
}

fn seed_list(v: &[u64]) -> String {
    if v.is_empty() {
        "none".into()
    } else {
        v.iter()
            .map(|s| s.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// The Markdown of `table3-seeds.md`: Table III, gains and claims over the robust results
/// (`robust`, issue 26), the same over every published result (`all`), labelled, then the
/// per-seed, survival, robustness and nested-step tables of `seeds`.
pub fn markdown(
    robust: &Aggregate,
    all: &Aggregate,
    seeds: &[SeedResult],
    paper: &Paper,
) -> String {
    let n_all: usize = all.cells.iter().map(|c| c.seeds.len()).sum();
    let n_robust: usize = robust.cells.iter().map(|c| c.seeds.len()).sum();
    let mut md = String::from("# Table III over seeds\n\n");
    if let Some(w) = &robust.options.window {
        let _ = write!(md, "**Window:** {w}\n\n");
    }
    let _ = write!(
        md,
        "**Published results:** robust ones only: **{n_robust} of {n_all}** seed-stages. A result \
         counts when it walks twice its horizon and so do at least {MIN_PERTURBED} of its ±0.1 % \
         perturbed copies (issue 26: the study's §3.7.4 robustness rule applied to every \
         published result, velocity steps included); the others are left out of every cell, \
         gain and claim below (*N seeds* says how many remain). The same over every published \
         result, robust or not, is the section *All published results* after them, labelled, \
         for comparison.\n\n{}\n## All published results, robust or not (for comparison \
         only)\n\nEvery published result counted, as before issue 26's robustness rule; \
         `{ALL_RESULTS_CSV}`.\n\n{}",
        table3_markdown(robust, paper, "##"),
        table3_markdown(all, paper, "###")
    );
    md.push_str(&per_seed_markdown(seeds, paper));
    md.push_str(&survival_markdown(seeds, paper));
    md.push_str(&robustness_markdown(seeds, paper));
    md.push_str(&nested_markdown(seeds, NESTED_TOLERANCE_MPS, paper));
    md
}

/// Table III over seeds, the gains and the claims of `a`, their section headings at level
/// `h` (`##`).
fn table3_markdown(a: &Aggregate, paper: &Paper, h: &str) -> String {
    let mut md = String::new();
    let n_trace: usize = a.cells.iter().map(|c| c.from_trace).sum();
    let n_all: usize = a.cells.iter().map(|c| c.seeds.len()).sum();
    let _ = writeln!(
        md,
        "{} seeds ({}). Each cell: the median over the seeds that have the stage, and the range \
         (min–max); *study*: the published Table III (reference values). Per-seed values: \
         {n_trace} of {n_all} seed-stages from the seed's gait trace (stride analysis, as the \
         seed's own Table III), {} from `study.json`'s replay summaries (heel strikes over the \
         whole run; a trace too short to analyse, or missing). Normal ranges: Finley & Cody \
         (1970), as the study cites: velocity {:.2}–{:.2} m/s, step frequency {:.2}–{:.2} Hz, \
         step length {:.2}–{:.2} m. *in ranges*: seeds inside all three. *nested fail*: velocity \
         steps that ended below a nested, smaller step (reported as failures; their values are \
         still in the cells). *CPG invalid*: seeds whose result fails the CPG validity rule, of \
         those with a verdict.\n",
        a.seeds.len(),
        seed_list(&a.seeds),
        n_all - n_trace,
        a.normal_ranges[0].0,
        a.normal_ranges[0].1,
        a.normal_ranges[1].0,
        a.normal_ranges[1].1,
        a.normal_ranges[2].0,
        a.normal_ranges[2].1,
    );
    md.push_str("| Controller | Stage | N seeds |");
    for (_, _, name, unit) in QUANTITIES {
        let _ = write!(md, " {name} ({unit}) median | range | study |");
    }
    md.push_str(" in ranges | fell | nested fail | CPG invalid |\n|---|---|---|");
    md.push_str(&"---|---|---|".repeat(4));
    md.push_str("---|---|---|---|\n");
    for c in &a.cells {
        let _ = write!(
            md,
            "| {} | {} | {} |",
            c.controller,
            paper.title(&c.stage),
            c.seeds.len()
        );
        for (q, _, _, _) in QUANTITIES {
            let s = match q {
                Quantity::Velocity => c.velocity,
                Quantity::StepFrequency => c.step_frequency,
                Quantity::StepLength => c.step_length,
                Quantity::WalkRatio => c.walk_ratio,
            };
            let study = c.study.as_ref().map_or("—".into(), |v| f2(study_of(v, q)));
            match s {
                Some(s) => {
                    let _ = write!(
                        md,
                        " {} | {}–{} | {study} |",
                        f2(s.median),
                        f2(s.min),
                        f2(s.max)
                    );
                }
                None => {
                    let _ = write!(md, " — | — | {study} |");
                }
            }
        }
        let _ = writeln!(
            md,
            " {}/{} | {} | {} | {}/{} |",
            c.in_normal_ranges,
            c.seeds.len(),
            c.fell,
            c.nested_failures,
            c.cpg_invalid,
            c.cpg_verdicts
        );
    }
    let _ = writeln!(
        md,
        "\n{h} Velocity gain over the two-step solution\n\nPer seed: step velocity − the same \
         seed's two-step velocity{}. Median over seeds with a percentile-bootstrap 95 % interval \
         ({} resamples, ChaCha20 seed {}; none with fewer than 2 seeds); *study*: from its \
         published Table III.\n",
        if a.options.robust_only {
            ", both robust"
        } else {
            ""
        },
        a.options.resamples,
        a.options.seed
    );
    md.push_str("| Controller | Step | N seeds | median gain (m/s) | 95 % CI | range | study |\n|---|---|---|---|---|---|---|\n");
    for g in &a.gains {
        let (med, range) = g.stats.map_or(("—".into(), "—".into()), |s| {
            (
                format!("{:+.3}", s.median),
                format!("{:+.3} to {:+.3}", s.min, s.max),
            )
        });
        let _ = writeln!(
            md,
            "| {} | {} | {} | {med} | {} | {range} | {} |",
            g.controller,
            paper
                .named(&g.stage)
                .map_or(g.stage.as_str(), |s| s.short.as_str()),
            g.gains.len(),
            g.ci95
                .map_or("—".into(), |(lo, hi)| format!("{lo:+.3} to {hi:+.3}")),
            g.study.map_or("—".into(), |x| format!("{x:+.2}"))
        );
    }
    let both = a.claims.first().map_or(0, |c| c.n() + c.missing.len());
    let missing = if a.options.robust_only {
        "no robust result of a stage"
    } else {
        "missing a stage"
    };
    let _ = writeln!(
        md,
        "\n{h} The study's claims, over the {both} seeds with both controllers\n\nN: the seeds \
         with both controllers and every stage the claim compares{} (a seed without one is not \
         counted: {missing}).\n",
        if a.options.robust_only {
            ", each a robust result"
        } else {
            ""
        }
    );
    for c in &a.claims {
        let _ = writeln!(
            md,
            "- {}: **{} of {}** (holds: {}; fails: {}{})",
            c.text.trim_start(),
            c.k(),
            c.n(),
            seed_list(&c.holds),
            seed_list(&c.fails),
            if c.missing.is_empty() {
                String::new()
            } else {
                format!("; {missing}: {}", seed_list(&c.missing))
            }
        );
    }
    md
}

/// The per-seed table: every published result, robust or not, with its notes.
fn per_seed_markdown(seeds: &[SeedResult], paper: &Paper) -> String {
    let mut md = String::new();
    md.push_str(
        "\n## Per seed\n\nVelocity (m/s) / step frequency (Hz) / step length (m); \
                 *r*: from the replay summary, not the trace; *fell*, *NESTED FAIL* (attempts), \
                 *CPG INVALID* / *valid* (the rule's verdict). Robustness: switch times that walk \
                 (of those tried), the chosen generation of the full run, and why.\n\n",
    );
    md.push_str("| Seed | Controller |");
    for st in paper.table3_stages() {
        let _ = write!(md, " {} |", st.short);
    }
    md.push_str(" robustness | chosen generation | reason |\n|---|---|");
    md.push_str(&"---|".repeat(paper.table3_stages().count()));
    md.push_str("---|---|---|\n");
    let mut seeds: Vec<&SeedResult> = seeds.iter().collect();
    seeds.sort_by_key(|s| s.seed);
    for s in seeds {
        for c in controllers_of(std::slice::from_ref(s), paper) {
            let sc = &s.controllers[&c];
            let _ = write!(md, "| {} | {} |", s.seed, c);
            for st in paper.table3_stages() {
                match sc.stages.get(&st.name) {
                    None => md.push_str(" missing |"),
                    Some(x) => {
                        let mut notes = Vec::new();
                        if x.source == Source::Replay {
                            notes.push("r".to_string());
                        }
                        if x.fell {
                            notes.push("fell".into());
                        }
                        if x.robust() == Some(false) {
                            notes.push("not robust".into());
                        }
                        if x.nested_ok == Some(false) {
                            notes.push("NESTED FAIL".into());
                        }
                        if x.no_improvement == Some(true) {
                            notes.push("no improvement: step k's parameters".into());
                        }
                        if let Some(n) = x.attempts {
                            notes.push(format!("{n} attempts"));
                        }
                        match x.valid {
                            Some(true) => notes.push("valid".into()),
                            Some(false) => notes.push("CPG INVALID".into()),
                            None => {}
                        }
                        let _ = write!(
                            md,
                            " {} / {} / {}{} |",
                            f2(x.velocity_mps),
                            f2(x.step_frequency_hz),
                            f2(x.step_length_m),
                            if notes.is_empty() {
                                String::new()
                            } else {
                                format!(" ({})", notes.join(", "))
                            }
                        );
                    }
                }
            }
            match &sc.robustness {
                None => md.push_str(" — | — | — |\n"),
                Some(r) => {
                    let _ = writeln!(
                        md,
                        " {}{} | {} | {} |",
                        r.walking.map_or("—".into(), |w| format!("{w}/{}", r.of)),
                        match r.robust {
                            Some(false) => " (below the minimum)",
                            _ => "",
                        },
                        r.chosen_generation.map_or("—".into(), |g| g.to_string()),
                        r.reason.as_deref().unwrap_or("—").replace('|', "/")
                    );
                }
            }
        }
    }
    md
}

fn csv_num(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.4}")
    } else {
        String::new()
    }
}

/// `table3-seeds.csv`: tidy, one line per controller, stage and quantity (the velocity
/// gains as quantity `velocity_gain`, with their interval).
pub fn csv(a: &Aggregate) -> String {
    let mut s = String::from(
        "controller,stage,quantity,unit,n_seeds,median,min,max,ci95_low,ci95_high,study_published,normal_min,normal_max,seeds_in_all_normal_ranges,fell,nested_failures,cpg_invalid,from_trace\n",
    );
    for c in &a.cells {
        for (i, (q, name, _, unit)) in QUANTITIES.iter().enumerate() {
            let st = match q {
                Quantity::Velocity => c.velocity,
                Quantity::StepFrequency => c.step_frequency,
                Quantity::StepLength => c.step_length,
                Quantity::WalkRatio => c.walk_ratio,
            };
            let (lo, hi) = a
                .normal_ranges
                .get(i)
                .map_or((String::new(), String::new()), |r| {
                    (csv_num(r.0), csv_num(r.1))
                });
            let _ = writeln!(
                s,
                "{},{},{},{},{},{},{},{},,,{},{},{},{},{},{},{},{}",
                c.controller,
                c.stage,
                name,
                unit.replace('·', "*"),
                c.seeds.len(),
                st.map_or(String::new(), |x| csv_num(x.median)),
                st.map_or(String::new(), |x| csv_num(x.min)),
                st.map_or(String::new(), |x| csv_num(x.max)),
                c.study
                    .as_ref()
                    .map_or(String::new(), |v| csv_num(study_of(v, *q))),
                lo,
                hi,
                c.in_normal_ranges,
                c.fell,
                c.nested_failures,
                c.cpg_invalid,
                c.from_trace
            );
        }
    }
    for g in &a.gains {
        let _ = writeln!(
            s,
            "{},{},velocity_gain,m/s,{},{},{},{},{},{},{},,,,,,,",
            g.controller,
            g.stage,
            g.gains.len(),
            g.stats.map_or(String::new(), |x| csv_num(x.median)),
            g.stats.map_or(String::new(), |x| csv_num(x.min)),
            g.stats.map_or(String::new(), |x| csv_num(x.max)),
            g.ci95.map_or(String::new(), |x| csv_num(x.0)),
            g.ci95.map_or(String::new(), |x| csv_num(x.1)),
            g.study.map_or(String::new(), csv_num),
        );
    }
    s
}

/// `table3-seeds-per-seed.csv`: one line per seed, controller and stage (in the paper's
/// stage order, others after by name).
pub fn per_seed_csv(seeds: &[SeedResult], paper: &Paper) -> String {
    let mut s = String::from(
        "seed,controller,stage,velocity_mps,step_frequency_hz,step_length_m,walk_ratio_m_s,source,fell,cpg_valid,nested_ok,attempts,robustness_walking,robustness_of,chosen_generation\n",
    );
    let mut v: Vec<&SeedResult> = seeds.iter().collect();
    v.sort_by_key(|s| s.seed);
    let o = |x: Option<String>| x.unwrap_or_default();
    for sr in v {
        for (c, sc) in &sr.controllers {
            let mut stages: Vec<(&String, &SeedStage)> = sc.stages.iter().collect();
            stages.sort_by_key(|(st, _)| {
                paper
                    .stages
                    .iter()
                    .position(|p| &p.name == *st)
                    .unwrap_or(usize::MAX)
            });
            for (st, x) in stages {
                let r = sc.robustness.as_ref();
                let _ = writeln!(
                    s,
                    "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                    sr.seed,
                    c,
                    st,
                    csv_num(x.velocity_mps),
                    csv_num(x.step_frequency_hz),
                    csv_num(x.step_length_m),
                    csv_num(x.walk_ratio_m_s()),
                    if x.source == Source::Trace {
                        "trace"
                    } else {
                        "replay"
                    },
                    x.fell,
                    o(x.valid.map(|b| b.to_string())),
                    o(x.nested_ok.map(|b| b.to_string())),
                    o(x.attempts.map(|b| b.to_string())),
                    o(r.and_then(|r| r.walking).map(|b| b.to_string())),
                    o(r.map(|r| r.of.to_string())),
                    o(r.and_then(|r| r.chosen_generation).map(|b| b.to_string())),
                );
            }
        }
    }
    s
}

// As the per-seed figures: UBG red, TLU blue.
const UBG_C: RGBColor = RGBColor(214, 39, 40);
const TLU_C: RGBColor = RGBColor(31, 119, 180);
const OTHER_C: [RGBColor; 3] = [
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
];

fn colour(c: &str, i: usize) -> RGBColor {
    match c {
        "UBG" => UBG_C,
        "TLU" => TLU_C,
        _ => OTHER_C[i % OTHER_C.len()],
    }
}

/// `fig-seeds-velocity.svg`: one dot per seed, velocity by stage, one colour per controller
/// (side by side within a stage), over the shaded normal band, the study's values as bars.
/// A seed whose result fell, failed its nested check or is not robust
/// ([`SeedStage::robust`]) is a hollow dot.
pub fn write_velocity_figure(
    path: &Path,
    a: &Aggregate,
    seeds: &[SeedResult],
    paper: &Paper,
) -> Result<()> {
    let err = plot_err(path);
    let ctrls = controllers_of(seeds, paper);
    let stages: Vec<&crate::ReportStage> = paper.table3_stages().collect();
    // The stage slots span -0.5 .. stages − 0.5.
    let right = stages.len() as f64 - 0.5;
    let nc = ctrls.len().max(1);
    let band = a.normal_ranges[0];
    let mut vals: Vec<f64> = seeds
        .iter()
        .flat_map(|s| s.controllers.values().flat_map(|c| c.stages.values()))
        .map(|x| x.velocity_mps)
        .filter(|v| v.is_finite())
        .collect();
    vals.extend(
        paper
            .published
            .iter()
            .filter(|r| paper.named(&r.stage).is_some_and(|s| s.table3))
            .map(|r| r.velocity_mps),
    );
    if band.0.is_finite() {
        vals.extend([band.0, band.1]);
    }
    let lo = vals.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = vals.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let pad = ((hi - lo) * 0.08).max(0.05);
    // Head room above the data for the legend (upper left).
    let (ylo, yhi) = ((lo - pad).max(0.0).min(lo), hi + pad + 0.35 * (hi - lo));
    // Each stage a slot of width 1; controllers at offsets within it.
    let width = 0.7 / nc as f64;
    let x_of = |stage_i: usize, ci: usize| stage_i as f64 - 0.35 + width * (ci as f64 + 0.5);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1000, 620)).into_drawing_area();
        root.fill(&WHITE).map_err(e).map_err(&err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!(
                    "Gait velocity by stage, one dot per seed ({} seeds)",
                    a.seeds.len()
                ),
                ("sans-serif", 22),
            )
            .margin(20)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(-0.5f64..right, ylo..yhi)
            .map_err(e)
            .map_err(&err)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(0)
            .y_desc("gait velocity (m/s)")
            .y_label_formatter(&tick)
            .label_style(("sans-serif", 15))
            .draw()
            .map_err(e)
            .map_err(&err)?;
        if band.0.is_finite() {
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(-0.5, band.0), (right, band.1)],
                    RGBColor(120, 190, 120).mix(0.18).filled(),
                )))
                .map_err(e)
                .map_err(&err)?
                .label(format!(
                    "normal range {:.2}–{:.2} m/s (Finley & Cody 1970)",
                    band.0, band.1
                ))
                .legend(|(x, y)| {
                    Rectangle::new(
                        [(x, y - 6), (x + 16, y + 6)],
                        RGBColor(120, 190, 120).mix(0.35).filled(),
                    )
                });
        }
        for (si, st) in stages.iter().enumerate() {
            // Stage name under the slot.
            let (px, py) = chart.backend_coord(&(si as f64, ylo));
            root.draw(&Text::new(
                st.short.clone(),
                (px - 28, py + 12),
                ("sans-serif", 16).into_font(),
            ))
            .map_err(e)
            .map_err(&err)?;
        }
        for (ci, c) in ctrls.iter().enumerate() {
            let col = colour(c, ci);
            let mut filled = Vec::new();
            let mut hollow = Vec::new();
            for (si, st) in stages.iter().enumerate() {
                let have: Vec<&SeedStage> =
                    seeds.iter().filter_map(|s| s.stage(c, &st.name)).collect();
                let m = have.len().max(1);
                for (k, x) in have.iter().enumerate() {
                    // Spread the seeds across the controller's slot (deterministic).
                    let dx = if m == 1 {
                        0.0
                    } else {
                        width * 0.6 * (k as f64 / (m - 1) as f64 - 0.5)
                    };
                    let p = (x_of(si, ci) + dx, x.velocity_mps);
                    if x.fell || x.nested_ok == Some(false) || x.robust() == Some(false) {
                        hollow.push(p);
                    } else {
                        filled.push(p);
                    }
                }
            }
            chart
                .draw_series(
                    filled
                        .iter()
                        .map(|&p| Circle::new(p, 5, col.mix(0.8).filled())),
                )
                .map_err(e)
                .map_err(&err)?
                .label(format!("{c}, one dot per seed"))
                .legend(move |(x, y)| Circle::new((x + 8, y), 5, col.filled()));
            chart
                .draw_series(
                    hollow
                        .iter()
                        .map(|&p| Circle::new(p, 5, col.stroke_width(2))),
                )
                .map_err(e)
                .map_err(&err)?;
            // The study's published value: a black-edged bar across the controller's slot.
            let bars: Vec<(f64, f64)> = stages
                .iter()
                .enumerate()
                .filter_map(|(si, st)| {
                    paper
                        .published(c, &st.name)
                        .map(|v| (x_of(si, ci), v.velocity_mps))
                })
                .collect();
            chart
                .draw_series(bars.iter().map(|&(x, y)| {
                    PathElement::new(
                        vec![(x - width * 0.45, y), (x + width * 0.45, y)],
                        col.stroke_width(4),
                    )
                }))
                .map_err(e)
                .map_err(&err)?
                .label(format!("{c}, study (published Table III)"))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 16, y)], col.stroke_width(4))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK.mix(0.4))
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(e)
            .map_err(&err)?;
        root.draw(&Text::new(
            "hollow: the result fell or failed its nested check".to_string(),
            (90, 598),
            ("sans-serif", 13).into_font(),
        ))
        .map_err(e)
        .map_err(&err)?;
        root.present().map_err(e).map_err(&err)?;
    }
    crate::error::write_atomic(path, svg.as_bytes())
}

/// What [`write_aggregate`] wrote.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AggregateFiles {
    pub table_md: PathBuf,
    /// Over the robust results ([`AggregateFiles::aggregate`]).
    pub table_csv: PathBuf,
    /// Over every published result ([`AggregateFiles::all_results`]).
    pub all_results_csv: PathBuf,
    pub per_seed_csv: PathBuf,
    pub figure: PathBuf,
    /// Over the robust results only (issue 26).
    pub aggregate: Aggregate,
    /// Over every published result, robust or not (for comparison).
    pub all_results: Aggregate,
}

impl AggregateFiles {
    /// The files written, in the order the CLI lists them.
    pub fn paths(&self) -> [&Path; 5] {
        [
            &self.table_md,
            &self.table_csv,
            &self.all_results_csv,
            &self.per_seed_csv,
            &self.figure,
        ]
    }
}

/// The file of Table III over every published result, robust or not (issue 26).
pub const ALL_RESULTS_CSV: &str = "table3-seeds-all-results.csv";

/// Writes `table3-seeds.md`, `table3-seeds.csv`, [`ALL_RESULTS_CSV`],
/// `table3-seeds-per-seed.csv` and `fig-seeds-velocity.svg` into `out_dir` (each
/// atomically), with the bundled normal ranges, the stages and claims of `paper`. Issue 26:
/// Table III, gains and claims count the robust results only ([`SeedStage::robust`]); the
/// same over every published result follows them, labelled, for comparison.
pub fn write_aggregate(
    seeds: &[SeedResult],
    out_dir: &Path,
    opts: &AggregateOptions,
    paper: &Paper,
) -> Result<AggregateFiles> {
    if seeds.is_empty() {
        return Err(crate::ReportError::BadTrace {
            label: out_dir.display().to_string(),
            msg: "no seed results to aggregate".into(),
        });
    }
    let norm = Normative::bundled()?;
    let with = |robust_only| AggregateOptions {
        robust_only,
        ..opts.clone()
    };
    std::fs::create_dir_all(out_dir).map_err(crate::error::io_err(out_dir))?;
    let f = AggregateFiles {
        table_md: out_dir.join("table3-seeds.md"),
        table_csv: out_dir.join("table3-seeds.csv"),
        all_results_csv: out_dir.join(ALL_RESULTS_CSV),
        per_seed_csv: out_dir.join("table3-seeds-per-seed.csv"),
        figure: out_dir.join("fig-seeds-velocity.svg"),
        aggregate: aggregate(seeds, &norm, &with(true), paper),
        all_results: aggregate(seeds, &norm, &with(false), paper),
    };
    let md = markdown(&f.aggregate, &f.all_results, seeds, paper);
    crate::error::write_atomic(&f.table_md, md.as_bytes())?;
    crate::error::write_atomic(&f.table_csv, csv(&f.aggregate).as_bytes())?;
    crate::error::write_atomic(&f.all_results_csv, csv(&f.all_results).as_bytes())?;
    crate::error::write_atomic(&f.per_seed_csv, per_seed_csv(seeds, paper).as_bytes())?;
    write_velocity_figure(&f.figure, &f.aggregate, seeds, paper)?;
    Ok(f)
}

#[cfg(test)]
mod tests {
    use super::*;

    const TWO_STEP: &str = "two-step";
    const STEP1: &str = "step1";
    const STEP2: &str = "step2";
    const STEP3: &str = "step3";

    /// The study's own data (`models/study/paper.json`), with the nesting of its steps.
    fn paper() -> Paper {
        let mut p = Paper::from_json(
            include_str!("../../../models/study/paper.json"),
            "paper.json",
        )
        .unwrap();
        for (st, n) in [(STEP2, STEP1), (STEP3, STEP2)] {
            p.stages
                .iter_mut()
                .find(|s| s.name == st)
                .unwrap()
                .nested_in = Some(n.into());
        }
        p
    }

    fn st(v: f64, f: f64) -> SeedStage {
        SeedStage {
            velocity_mps: v,
            step_frequency_hz: f,
            step_length_m: v / f,
            source: Source::Trace,
            fell: false,
            valid: Some(true),
            nested_ok: None,
            attempts: None,
            survival: None,
            perturbed: None,
            replay_velocity_mps: None,
            no_improvement: None,
        }
    }

    fn ctrl(stages: &[(&str, SeedStage)]) -> SeedController {
        SeedController {
            stages: stages
                .iter()
                .map(|(st, x)| (st.to_string(), x.clone()))
                .collect(),
            robustness: Some(SeedRobustness {
                walking: Some(7),
                of: 10,
                robust: Some(true),
                chosen_generation: Some(42),
                reason: Some("best walking".into()),
            }),
        }
    }

    /// Seed 1: every claim holds. Seed 2: every claim fails, TLU two-step below the
    /// frequency range and CPG-invalid, UBG step 3 a nested failure. Seed 3: TLU lacks
    /// step 3. Seed 4: UBG only (no claim counts it).
    fn fixture() -> Vec<SeedResult> {
        let mut s = Vec::new();
        let both = |seed, ubg: SeedController, tlu: SeedController| SeedResult {
            seed,
            controllers: [("UBG".to_string(), ubg), ("TLU".to_string(), tlu)]
                .into_iter()
                .collect(),
        };
        // Seed 1. UBG: 1.00 → 1.20 m/s at the same 1.60 Hz (length only); TLU 0.98 → 1.30
        // (step 1), step 3 raises both f (1.70 → 1.90) and L.
        s.push(both(
            1,
            ctrl(&[
                (TWO_STEP, st(1.00, 1.60)),
                (STEP1, st(1.05, 1.60)),
                (STEP2, st(1.10, 1.60)),
                (STEP3, st(1.20, 1.60)),
            ]),
            ctrl(&[
                (TWO_STEP, st(0.98, 1.70)),
                (STEP1, st(1.30, 1.80)),
                (STEP2, st(1.40, 1.85)),
                (STEP3, st(1.50, 1.90)),
            ]),
        ));
        // Seed 2. UBG 1.10 → 1.40 (+0.30) with frequency rising more than length;
        // TLU 1.00 → 1.05 (+0.05), step 3 at a lower frequency.
        let mut u3 = st(1.40, 2.00);
        u3.nested_ok = Some(false);
        u3.attempts = Some(3);
        let mut t0 = st(1.00, 1.30);
        t0.valid = Some(false);
        s.push(both(
            2,
            ctrl(&[
                (TWO_STEP, st(1.10, 1.60)),
                (STEP1, st(1.20, 1.60)),
                (STEP2, st(1.45, 1.70)),
                (STEP3, u3),
            ]),
            ctrl(&[
                (TWO_STEP, t0),
                (STEP1, st(1.05, 1.40)),
                (STEP2, st(1.10, 1.40)),
                (STEP3, st(1.20, 1.25)),
            ]),
        ));
        // Seed 3: TLU step 1 (1.25) > UBG step 3 (1.15); gains +0.45 vs +0.25; no TLU step 3.
        let mut t1 = st(1.25, 1.75);
        t1.source = Source::Replay;
        s.push(both(
            3,
            ctrl(&[
                (TWO_STEP, st(0.90, 1.60)),
                (STEP1, st(1.00, 1.60)),
                (STEP2, st(1.05, 1.60)),
                (STEP3, st(1.15, 1.60)),
            ]),
            ctrl(&[(TWO_STEP, st(0.80, 1.70)), (STEP1, t1)]),
        ));
        let mut u_fell = st(1.25, 1.60);
        u_fell.fell = true;
        s.push(SeedResult {
            seed: 4,
            controllers: [(
                "UBG".to_string(),
                ctrl(&[(TWO_STEP, st(1.20, 1.60)), (STEP1, u_fell)]),
            )]
            .into_iter()
            .collect(),
        });
        s
    }

    fn agg() -> Aggregate {
        aggregate(
            &fixture(),
            &Normative::bundled().unwrap(),
            &AggregateOptions::default(),
            &paper(),
        )
    }

    fn cell<'a>(a: &'a Aggregate, c: &str, s: &str) -> &'a CellRow {
        a.cells
            .iter()
            .find(|r| r.controller == c && r.stage == s)
            .unwrap()
    }

    #[test]
    fn median_and_range() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), Some(2.5));
        assert_eq!(median(&[f64::NAN, 5.0]), Some(5.0));
        assert_eq!(median(&[]), None);
        let a = agg();
        let u0 = cell(&a, "UBG", TWO_STEP);
        // 1.00, 1.10, 0.90, 1.20.
        assert_eq!(u0.seeds, [1, 2, 3, 4]);
        let v = u0.velocity.unwrap();
        assert!(
            (v.median - 1.05).abs() < 1e-12 && v.min == 0.90 && v.max == 1.20,
            "{v:?}"
        );
        assert_eq!(u0.step_frequency.unwrap().median, 1.60);
        let wr = u0.walk_ratio.unwrap();
        assert!((wr.max - 1.20 / 1.60 / 1.60).abs() < 1e-12);
        // A missing stage: TLU step 3 has seeds 1, 2 only; UBG step 2 lacks seed 4.
        assert_eq!(cell(&a, "TLU", STEP3).seeds, [1, 2]);
        assert_eq!(cell(&a, "UBG", STEP2).seeds, [1, 2, 3]);
        assert_eq!(a.seeds, [1, 2, 3, 4]);
    }

    #[test]
    fn normal_ranges_failures_and_sources_are_counted() {
        let a = agg();
        // UBG two-step: 0.90–1.20 m/s at 1.60 Hz, L 0.56–0.75; 0.90 m/s is below 0.92.
        let u0 = cell(&a, "UBG", TWO_STEP);
        assert_eq!(
            u0.in_normal_ranges, 3,
            "seed 3 (0.90 m/s) is below the range"
        );
        // TLU two-step: seed 1 inside (0.98 m/s, 1.70 Hz, 0.576 m); seed 2 at 1.30 Hz below
        // 1.50; seed 3 at 0.80 m/s below.
        let t0 = cell(&a, "TLU", TWO_STEP);
        assert_eq!(
            (t0.in_normal_ranges, t0.cpg_invalid, t0.cpg_verdicts),
            (1, 1, 3)
        );
        let u3 = cell(&a, "UBG", STEP3);
        assert_eq!(u3.nested_failures, 1);
        assert_eq!(cell(&a, "UBG", STEP1).fell, 1);
        assert_eq!(
            cell(&a, "TLU", STEP1).from_trace,
            2,
            "seed 3's TLU step 1 is a replay"
        );
        let md = markdown(&a, &a, &fixture(), &paper());
        assert!(md.contains("(NESTED FAIL, 3 attempts, valid)"), "{md}");
        assert!(md.contains("CPG INVALID"), "{md}");
        assert!(
            md.contains("| 4 | UBG |") && md.contains("missing |"),
            "{md}"
        );
        assert!(md.contains("7/10 | 42 | best walking |"), "{md}");
    }

    #[test]
    fn claims_hold_fail_and_skip_missing_stages() {
        let a = agg();
        let c = &a.claims;
        assert_eq!(c.len(), 5);
        // TLU step-1 velocity > UBG step-3: seed 1 (1.30 > 1.20), seed 3 (1.25 > 1.15);
        // seed 2 fails (1.05 < 1.40); seed 4 has no TLU: not counted.
        assert_eq!(
            (c[0].holds.clone(), c[0].fails.clone()),
            (vec![1, 3], vec![2])
        );
        assert_eq!((c[0].k(), c[0].n()), (2, 3));
        // Gains: seed 1 +0.32 > +0.20, seed 3 +0.45 > +0.25; seed 2 +0.05 < +0.30.
        assert_eq!(
            (c[1].holds.clone(), c[1].fails.clone()),
            (vec![1, 3], vec![2])
        );
        // The frequency/length claim: seed 1 holds, seed 2 fails both halves, seed 3 misses
        // TLU step 3.
        assert_eq!(
            (c[2].holds.clone(), c[2].fails.clone(), c[2].missing.clone()),
            (vec![1], vec![2], vec![3])
        );
        // The halves need one controller's stages each: UBG's half counts seed 3 too.
        assert_eq!((c[3].k(), c[3].n(), c[4].k(), c[4].n()), (1, 2, 2, 3));
        let md = markdown(&a, &a, &fixture(), &paper());
        assert!(
            md.contains("TLU step-1 velocity > UBG step-3 velocity: **2 of 3**"),
            "{md}"
        );
        assert!(md.contains("missing a stage: 3"), "{md}");
    }

    #[test]
    fn claims_fail_where_one_half_fails() {
        // TLU raises both, but UBG raises frequency more than length: the joint claim fails.
        let mut s = fixture();
        s.truncate(1);
        let u = s[0].controllers.get_mut("UBG").unwrap();
        u.stages.insert(STEP3.into(), st(1.30, 2.00));
        let a = aggregate(
            &s,
            &Normative::bundled().unwrap(),
            &Default::default(),
            &paper(),
        );
        assert_eq!((a.claims[2].k(), a.claims[2].n()), (0, 1));
        assert_eq!(a.claims[3].k(), 1);
        assert_eq!(a.claims[4].k(), 0);
    }

    /// The survival, perturbed-copies and nested sections: one count table per controller and
    /// Table III stage in the paper's order, and the nested pairs from `nested_in`.
    #[test]
    fn survival_robustness_and_nested_sections() {
        let mut s = fixture();
        s.truncate(2);
        let walks = Survival {
            horizon_s: 20.0,
            duration_s: 20.0,
            fell: false,
        };
        let falls = Survival {
            duration_s: 12.34,
            fell: true,
            ..walks
        };
        for (seed, sv, p, v2, v3) in [
            (0, walks, [17, 20], 1.10, 1.20),
            (1, falls, [3, 20], 1.45, 1.40),
        ] {
            let u = s[seed].controllers.get_mut("UBG").unwrap();
            for st in [TWO_STEP, STEP3] {
                let x = u.stages.get_mut(st).unwrap();
                x.survival = Some(sv);
                x.perturbed = Some(p);
            }
            u.stages.get_mut(STEP1).unwrap().replay_velocity_mps = Some(1.0);
            u.stages.get_mut(STEP2).unwrap().replay_velocity_mps = Some(v2);
            u.stages.get_mut(STEP3).unwrap().replay_velocity_mps = Some(v3);
        }
        let p = paper();
        let sv = survival_markdown(&s, &p);
        assert!(sv.contains("**2 of 4** walk the whole replay"), "{sv}");
        assert!(sv.contains("| walk 20 s | per seed |"), "{sv}");
        let rows: Vec<&str> = sv.lines().filter(|l| l.starts_with("| UBG")).collect();
        assert_eq!(
            rows,
            [
                "| UBG | Two-step optimization | 1 of 2 | 1: walks; 2: falls at 12.3 s |",
                "| UBG | Velocity control step 3 | 1 of 2 | 1: walks; 2: falls at 12.3 s |"
            ]
        );
        let rb = robustness_markdown(&s, &p);
        assert!(
            rb.contains("copies with every parameter") && rb.contains("**2 of 4** robust"),
            "{rb}"
        );
        assert!(
            rb.contains("| UBG | Velocity control step 3 | 1 of 2 | 1: 17/20; 2: 3/20 |"),
            "{rb}"
        );
        // Seed 2: step 3 (1.40) below step 2 (1.45) by more than the tolerance.
        let n = nested_markdown(&s, NESTED_TOLERANCE_MPS, &p);
        assert!(n.contains("**1 of 4** comparisons fail"), "{n}");
        assert!(n.contains("| UBG | 1 of 4 | seed 2 step 3 -0.050 |"), "{n}");
        // Nothing recorded: no section; no nesting in the paper: no comparison.
        assert_eq!(survival_markdown(&fixture(), &p), "");
        assert_eq!(robustness_markdown(&fixture(), &p), "");
        assert_eq!(
            nested_markdown(&s, NESTED_TOLERANCE_MPS, &Paper::default()),
            ""
        );
    }

    /// Issue 26: Table III, gains and claims count robust results only (walks twice the
    /// horizon, ≥ 16 of 20 perturbed copies walk); every published result, labelled, after
    /// them. Not robust: a fall at 30 s, 15 of 20 copies, no record at all.
    #[test]
    fn only_robust_results_count_and_all_results_are_beside_them() {
        let mut s = fixture();
        let walks = Survival {
            horizon_s: 40.0,
            duration_s: 40.0,
            fell: false,
        };
        for x in s
            .iter_mut()
            .flat_map(|r| r.controllers.values_mut())
            .flat_map(|c| c.stages.values_mut())
        {
            x.survival = Some(walks);
            x.perturbed = Some([16, 20]);
        }
        let ubg = |s: &mut Vec<SeedResult>, seed: usize, st: &str| {
            s[seed]
                .controllers
                .get_mut("UBG")
                .unwrap()
                .stages
                .get_mut(st)
                .unwrap()
                .clone()
        };
        let set = |s: &mut Vec<SeedResult>, seed: usize, st: &str, f: &dyn Fn(&mut SeedStage)| {
            f(s[seed]
                .controllers
                .get_mut("UBG")
                .unwrap()
                .stages
                .get_mut(st)
                .unwrap())
        };
        set(&mut s, 0, STEP3, &|x| {
            x.survival = Some(Survival {
                duration_s: 30.0,
                fell: true,
                ..walks
            })
        });
        set(&mut s, 1, STEP3, &|x| x.perturbed = Some([15, 20]));
        set(&mut s, 2, STEP3, &|x| {
            x.survival = None;
            x.perturbed = None
        });
        assert_eq!(ubg(&mut s, 0, STEP3).robust(), Some(false));
        assert_eq!(ubg(&mut s, 1, STEP3).robust(), Some(false));
        assert_eq!(ubg(&mut s, 2, STEP3).robust(), None);
        assert_eq!(ubg(&mut s, 0, STEP2).robust(), Some(true));
        let norm = Normative::bundled().unwrap();
        let robust = AggregateOptions {
            robust_only: true,
            ..Default::default()
        };
        let (p, a) = (paper(), aggregate(&s, &norm, &robust, &paper()));
        let all = aggregate(&s, &norm, &AggregateOptions::default(), &p);
        assert_eq!(cell(&a, "UBG", STEP3).seeds, [4_u64; 0]);
        assert_eq!(cell(&all, "UBG", STEP3).seeds, [1, 2, 3]);
        assert_eq!(cell(&a, "UBG", STEP2).seeds, [1, 2, 3]);
        let g3 = |a: &Aggregate| {
            a.gains
                .iter()
                .find(|g| g.controller == "UBG" && g.stage == STEP3)
                .unwrap()
                .gains
                .len()
        };
        assert_eq!((g3(&a), g3(&all)), (0, 3));
        // TLU step 1 > UBG step 3: seeds 1–3 counted over all, none over the robust ones.
        assert_eq!(all.claims[0].n(), 3);
        assert_eq!((a.claims[0].n(), a.claims[0].missing.len()), (0, 3));
        let d = tempfile::tempdir().unwrap();
        let f = write_aggregate(&s, d.path(), &AggregateOptions::default(), &p).unwrap();
        assert_eq!(f.aggregate, a);
        assert_eq!(f.all_results, all);
        let md = std::fs::read_to_string(&f.table_md).unwrap();
        // 8 + 8 + 6 + 2 seed-stages; the 3 UBG step 3 left out.
        assert!(
            md.contains("**Published results:** robust ones only: **21 of 24**"),
            "{md}"
        );
        let at = md.find("## All published results, robust or not").unwrap();
        assert!(
            md[..at].contains("no robust result of a stage: 1, 2, 3"),
            "{md}"
        );
        assert!(
            md[at..].contains("### Velocity gain over the two-step solution"),
            "{md}"
        );
        assert!(
            md[at..].contains("velocity: **2 of 3** (holds: 1, 3; fails: 2)"),
            "{md}"
        );
        assert!(
            md.contains("(not robust, NESTED FAIL, 3 attempts, valid)"),
            "{md}"
        );
    }

    /// A stage the paper adds is one more row of data: its cells, gains, per-seed column and
    /// figure slot follow without code (issue 29).
    #[test]
    fn a_new_stage_is_a_row_of_the_paper() {
        let mut p = paper();
        p.stages.push(crate::ReportStage {
            name: "step4".into(),
            label: "Velocity control step 4".into(),
            short: "step 4".into(),
            table3: true,
            ..Default::default()
        });
        let mut s = fixture();
        s[0].controllers
            .get_mut("TLU")
            .unwrap()
            .stages
            .insert("step4".into(), st(1.60, 2.00));
        let a = aggregate(&s, &Normative::bundled().unwrap(), &Default::default(), &p);
        assert_eq!(cell(&a, "TLU", "step4").seeds, [1]);
        assert!(cell(&a, "UBG", "step4").seeds.is_empty());
        let g = a
            .gains
            .iter()
            .find(|g| g.controller == "TLU" && g.stage == "step4");
        assert!((g.unwrap().stats.unwrap().median - 0.62).abs() < 1e-12);
        let md = markdown(&a, &a, &s, &p);
        assert!(md.contains("| step 3 | step 4 | robustness |"), "{md}");
        assert!(md.contains("| TLU | Velocity control step 4 | 1 |"), "{md}");
        assert!(per_seed_csv(&s, &p).contains("\n1,TLU,step4,1.6000,"));
        let d = tempfile::tempdir().unwrap();
        let f = write_aggregate(&s, d.path(), &Default::default(), &p).unwrap();
        let svg = std::fs::read_to_string(&f.figure).unwrap();
        assert!(
            svg.contains(">\nstep 4\n</text>"),
            "the figure has the slot"
        );
    }

    #[test]
    fn gains_with_a_deterministic_bootstrap() {
        let a = agg();
        let g = a
            .gains
            .iter()
            .find(|g| g.controller == "UBG" && g.stage == STEP3)
            .unwrap();
        // Seeds 1, 2, 3: +0.20, +0.30, +0.25 → median +0.25.
        assert_eq!(g.gains.len(), 3);
        assert!((g.stats.unwrap().median - 0.25).abs() < 1e-12);
        let (lo, hi) = g.ci95.unwrap();
        assert!(lo <= 0.25 && 0.25 <= hi && lo >= 0.20 - 1e-12 && hi <= 0.30 + 1e-12);
        assert!((g.study.unwrap() - 0.21).abs() < 1e-12, "1.25 − 1.04");
        // UBG step 1 has seed 4 too, where the step fell: its gain still counts (+0.05).
        let g1 = a
            .gains
            .iter()
            .find(|g| g.controller == "UBG" && g.stage == STEP1)
            .unwrap();
        assert_eq!(g1.gains.len(), 4);
        // TLU step 3: 2 seeds.
        let t3 = a
            .gains
            .iter()
            .find(|g| g.controller == "TLU" && g.stage == STEP3)
            .unwrap();
        assert_eq!(t3.gains.len(), 2);
        // Same data and seed → the same interval, bit for bit; another seed → another one.
        let x: Vec<f64> = (0..15).map(|i| ((i * 7919) % 23) as f64 * 0.01).collect();
        let a1 = bootstrap_median_ci(&x, 10_000, 5, 0.95).unwrap();
        let a2 = bootstrap_median_ci(&x, 10_000, 5, 0.95).unwrap();
        assert_eq!(a1.0.to_bits(), a2.0.to_bits());
        assert_eq!(a1.1.to_bits(), a2.1.to_bits());
        let m = median(&x).unwrap();
        assert!(a1.0 < m && m < a1.1, "{a1:?} around {m}");
        let others: Vec<(f64, f64)> = (6..12)
            .map(|s| bootstrap_median_ci(&x, 200, s, 0.95).unwrap())
            .collect();
        assert!(others.windows(2).any(|w| w[0] != w[1]), "the seed matters");
        // Two values a < b: resample medians a, (a+b)/2, b with 1/4, 1/2, 1/4: the
        // 2.5 % and 97.5 % quantiles are a and b.
        assert_eq!(
            bootstrap_median_ci(&[1.0, 2.0], 10_000, 1, 0.95),
            Some((1.0, 2.0))
        );
        assert_eq!(
            bootstrap_median_ci(&[3.0; 5], 100, 1, 0.95),
            Some((3.0, 3.0))
        );
        assert_eq!(bootstrap_median_ci(&[1.0], 100, 1, 0.95), None);
    }

    #[test]
    fn files_are_written_and_the_figure_has_one_dot_per_seed_stage() {
        let d = tempfile::tempdir().unwrap();
        let s = fixture();
        let f = write_aggregate(&s, d.path(), &AggregateOptions::default(), &paper()).unwrap();
        for p in f.paths() {
            assert!(p.is_file(), "{}", p.display());
        }
        // No result was replayed to twice its horizon: none is robust, so the robust table
        // has no seed; every published result is in the all-results table.
        let robust = std::fs::read_to_string(&f.table_csv).unwrap();
        assert!(
            robust.contains("UBG,two-step,walking_speed,m/s,0,,,,,,1.0400,"),
            "{robust}"
        );
        let csv = std::fs::read_to_string(&f.all_results_csv).unwrap();
        assert!(
            csv.contains("UBG,two-step,walking_speed,m/s,4,1.0500,0.9000,1.2000,,,1.0400,"),
            "{csv}"
        );
        assert!(
            csv.contains("UBG,step3,velocity_gain,m/s,3,0.2500"),
            "{csv}"
        );
        let svg = std::fs::read_to_string(&f.figure).unwrap();
        let stages: usize = s
            .iter()
            .flat_map(|x| x.controllers.values())
            .map(|c| c.stages.len())
            .sum();
        // + one legend dot per controller.
        assert_eq!(svg.matches("<circle").count(), stages + 2, "{svg}");
        assert!(svg.contains("normal range 0.92–1.82 m/s"));
        assert!(write_aggregate(&[], d.path(), &AggregateOptions::default(), &paper()).is_err());
    }
}
