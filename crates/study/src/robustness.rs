//! Robustness of a two-step solution (§3.7.4): re-simulated with [`N_SWITCH`] switch times,
//! it is robust when at least [`MIN_ROBUST`] of them walk the whole duration (no fall).
//! The switch times depend on the scenario's switch rule ([`SwitchPlan`]):
//! - `switch = fixed` at T: t_i = T·(0.6 + 0.1·i), i = 0…9 (3.0 … 7.5 s for T = 5 s), the
//!   same for every candidate, as scenario overrides of `switch_time`;
//! - `switch = periodic` (§3.7.3, "once stable periodic behavior is achieved"): the
//!   candidate is first replayed to find its own switch T_p (the first stance onset after
//!   the entrained CPG converged); then t_i = T_p + i·[`PERIODIC_SPACING`], i = 0…9, as
//!   overrides `min_switch_time = max_switch_time = t_i` and `if_not_periodic = switch`
//!   (which switch exactly at t_i). Every
//!   t_i is after the CPG became periodic, the study's condition, and the 0.5 s spacing (the
//!   fixed rule's for T = 5 s) puts the hand-over at different phases of the ≈ 1.15 s stride,
//!   "essentially changing the initial conditions". t_0 is the nominal switch itself.

use crate::restarts::Standing;
use crate::state::{CandidateCounts, Perturbed, Replayed, Robustness};
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use sim::overrides::Override;
use sim::results::{read_par, ResultsDir};
use sim::{Frame, Observer, Result, Scenario, SimulationObjective};
use std::path::{Path, PathBuf};

/// Switch times tried in the robustness check.
pub const N_SWITCH: usize = 10;
/// Switch times that must walk for a solution to count as robust.
pub const MIN_ROBUST: usize = 8;
/// Earlier-generation `.par` files tried at most (after the best).
pub const MAX_CANDIDATES: usize = 30;
/// Spacing of the switch times after a periodic switch [s].
pub const PERIODIC_SPACING: f64 = 0.5;

/// Switch times of the robustness check [s] for a scenario switch time `t` [s]
/// (`switch = fixed`).
pub fn switch_times(t: f64) -> Vec<f64> {
    (0..N_SWITCH).map(|i| t * (0.6 + 0.1 * i as f64)).collect()
}

/// Switch times of the robustness check [s] after a candidate's own periodic switch at
/// `t_p` [s] (`switch = periodic`).
pub fn periodic_switch_times(t_p: f64) -> Vec<f64> {
    (0..N_SWITCH)
        .map(|i| t_p + PERIODIC_SPACING * i as f64)
        .collect()
}

/// Overrides that hand a `switch = periodic` SwitchController (the block at override path
/// `block`) over at exactly `t` [s]: `min_switch_time = max_switch_time = t` and
/// `if_not_periodic = switch`.
pub fn pin_periodic_switch(block: &str, t: f64) -> [Override; 3] {
    let t = t.to_string();
    [
        Override::new(&format!("{block}.min_switch_time"), t.clone()),
        Override::new(&format!("{block}.max_switch_time"), t),
        Override::new(&format!("{block}.if_not_periodic"), "switch"),
    ]
}

/// One objective per switch time: `scenario` loaded with `overrides` and then `at(t)`.
fn objectives_at<I: IntoIterator<Item = Override>>(
    scenario: &Path,
    overrides: &[Override],
    times: &[f64],
    at: impl Fn(f64) -> I,
) -> Result<Vec<SimulationObjective>> {
    times
        .iter()
        .map(|&t| {
            let mut o = overrides.to_vec();
            o.extend(at(t));
            SimulationObjective::new(Scenario::load_with(scenario, &o)?)
        })
        .collect()
}

/// How the robustness check varies the switch (module doc).
pub enum SwitchPlan {
    /// `switch = fixed`: the same times and objectives for every candidate.
    Fixed {
        times: Vec<f64>,
        objs: Vec<SimulationObjective>,
    },
    /// `switch = periodic`: times after each candidate's own switch. `fallback_s` is used
    /// when the candidate's replay never switched (it fell first): `min_switch_time` [s].
    Periodic {
        scenario: PathBuf,
        overrides: Vec<Override>,
        /// Override path of the SwitchController block.
        block: String,
        fallback_s: f64,
    },
}

/// The robustness plan of `scenario` (loaded with `overrides`); an error unless its
/// controller is a SwitchController.
pub fn switch_plan(scenario: &Path, overrides: &[Override]) -> Result<SwitchPlan> {
    let scn = Scenario::load_with(scenario, overrides)?;
    let ctrl = &scn.simulation()?.controller;
    if ctrl.key != "SwitchController" {
        return Err(ctrl
            .error("the robustness check needs a SwitchController")
            .into());
    }
    let prefix = format!(
        "{}.{}.{}",
        scn.optimizer_key, "SimulationObjective", ctrl.key
    );
    let settings = neuro::SwitchSettings::from_node(ctrl)?;
    match settings.rule {
        neuro::SwitchRule::Periodic { min_time, .. } => Ok(SwitchPlan::Periodic {
            scenario: scenario.to_path_buf(),
            overrides: overrides.to_vec(),
            block: prefix,
            fallback_s: min_time,
        }),
        neuro::SwitchRule::Fixed => {
            let t = settings.switch_time.ok_or_else(|| {
                let n = ctrl.get("switch_time").unwrap_or(ctrl);
                n.error("expected a number (or a parameter spec)")
            })?;
            let times = switch_times(t);
            let path = format!("{prefix}.switch_time");
            let objs = objectives_at(scenario, overrides, &times, |t| {
                [Override::new(&path, t.to_string())]
            })?;
            Ok(SwitchPlan::Fixed { times, objs })
        }
    }
}

/// Re-simulates `par` with each switch time of `plan` (on `pool`). `replay` is the
/// candidate's replay in the scenario itself ([`replay_of`]): its `switched_at_s` is T_p
/// of a periodic plan; its validity verdict is recorded.
pub fn robustness(
    plan: &SwitchPlan,
    par: &Path,
    replay: &Replayed,
    pool: &rayon::ThreadPool,
) -> Result<Robustness> {
    let pf = read_par(par)?;
    let own;
    let (times, objs, switched_at_s) = match plan {
        SwitchPlan::Fixed { times, objs } => (times.clone(), objs, None),
        SwitchPlan::Periodic {
            scenario,
            overrides,
            block,
            fallback_s,
        } => {
            let t_p = replay.switched_at_s.unwrap_or(*fallback_s);
            let times = periodic_switch_times(t_p);
            own = objectives_at(scenario, overrides, &times, |t| {
                pin_periodic_switch(block, t)
            })?;
            (times, &own, replay.switched_at_s)
        }
    };
    let walks: Vec<Result<bool>> = pool.install(|| {
        objs.par_iter()
            .map(|o| {
                let v = pf.values_for(&o.space);
                let e = o.evaluate(&v)?;
                Ok(!e.summary.fell && e.summary.duration_s >= o.max_duration() - 1e-6)
            })
            .collect()
    });
    let walks = walks.into_iter().collect::<Result<Vec<_>>>()?;
    Ok(Robustness {
        par: par.display().to_string(),
        walking: walks.iter().filter(|w| **w).count(),
        walks,
        valid: replay.valid,
        switch_times_s: matches!(plan, SwitchPlan::Periodic { .. }).then_some(times),
        switched_at_s,
        survives: None,
    })
}

/// Records when a SwitchController's CPG took over.
#[derive(Default)]
struct SwitchedAt(Option<f64>);

impl Observer for SwitchedAt {
    fn frame(&mut self, f: &Frame) -> Result<()> {
        if self.0.is_none() {
            self.0 = neuro::SwitchController::of(f.controller).and_then(|s| s.switched_at());
        }
        Ok(())
    }
}

/// The study's CPG validity rule: `cpg-validity.zml` in the scenarios folder (issue 18),
/// None when the folder has none.
pub fn validity_rule(scenarios: &Path) -> Result<Option<neuro::ValidityRule>> {
    let p = scenarios.join(VALIDITY_FILE);
    if !p.is_file() {
        return Ok(None);
    }
    let root = zml::parse_file(&p)?;
    Ok(Some(neuro::ValidityRule::from_node(
        root.req("CpgValidity")?,
    )?))
}

/// The validity rule of a results folder's report: `cpg-validity.zml` in `dir` or the
/// nearest folder above it that has one (issue 26: a committed seed folder
/// `models/study/results/seeds/seed-S/` gets the study's `models/study/cpg-validity.zml`),
/// None when none has.
pub fn validity_rule_above(dir: &Path) -> Result<Option<neuro::ValidityRule>> {
    match validity_file_above(dir) {
        Some(f) => validity_rule(f.parent().unwrap_or(dir)),
        None => Ok(None),
    }
}

/// The `cpg-validity.zml` that [`validity_rule_above`] reads, None when none is there.
pub fn validity_file_above(dir: &Path) -> Option<PathBuf> {
    let start = std::fs::canonicalize(dir).unwrap_or_else(|_| dir.to_path_buf());
    start
        .ancestors()
        .map(|d| d.join(VALIDITY_FILE))
        .find(|f| f.is_file())
}

/// The validity rule's file in the scenarios folder.
pub const VALIDITY_FILE: &str = "cpg-validity.zml";

/// The fitness and gait summary of `par` in `scenario` (with `overrides`), and the CPG
/// validity rule's verdict when a rule is given.
pub fn replay_of(
    scenario: &Path,
    overrides: &[Override],
    par: &Path,
    rule: Option<&neuro::ValidityRule>,
) -> Result<Replayed> {
    let o = SimulationObjective::new(Scenario::load_with(scenario, overrides)?)?;
    let v = read_par(par)?.values_for(&o.space);
    let mut at = SwitchedAt::default();
    let (e, cpg) = match rule {
        Some(r) => o.cpg_report(&v, r, Some(&mut at))?,
        None => (o.simulate(&v, Some(&mut at))?, None),
    };
    Ok(Replayed {
        fitness: e.fitness,
        summary: e.summary,
        switched_at_s: at.0,
        survival: None,
        perturbed: None,
        periodic_at_switch: cpg
            .as_ref()
            .and_then(|c| c.switch.as_ref())
            .map(|s| s.periodic_at_switch),
        valid: cpg.as_ref().map(|c| c.validity.valid),
        failed_checks: cpg
            .iter()
            .flat_map(|c| {
                c.validity
                    .failures()
                    .map(|f| format!("{}: {}", f.name, f.detail))
            })
            .collect(),
    })
}

/// Replays `par` in `scenario` to twice the scenario's horizon (issue 26: a fall after
/// the horizon costs the optimizer nothing, so a published result must show how long it
/// walks beyond it).
pub fn survival_of(par: &Path, scenario: &Path) -> Result<report::Survival> {
    survival_with(scenario, &[], par)
}

/// [`survival_of`] for `scenario` loaded with `overrides`.
pub fn survival_with(
    scenario: &Path,
    overrides: &[Override],
    par: &Path,
) -> Result<report::Survival> {
    let mut scn = Scenario::load_with(scenario, overrides)?;
    let horizon = SURVIVAL_FACTOR * scn.simulation()?.max_duration;
    scn.simulation_mut()?.max_duration = horizon;
    let o = SimulationObjective::new(scn)?;
    let v = read_par(par)?.values_for(&o.space);
    let e = o.evaluate(&v)?;
    Ok(report::Survival {
        horizon_s: horizon,
        duration_s: e.summary.duration_s,
        fell: e.summary.fell,
    })
}

/// [`replay_of`], plus the survival replay when the result walks the horizon and is valid
/// (issue 26: the replay every selection ranks by, [`Replayed::walks`]).
pub fn replay_surviving(
    scenario: &Path,
    overrides: &[Override],
    par: &Path,
    rule: Option<&neuro::ValidityRule>,
) -> Result<Replayed> {
    let mut r = replay_of(scenario, overrides, par, rule)?;
    if !r.summary.fell && r.valid != Some(false) {
        add_survival(scenario, overrides, par, &mut r)?;
    }
    Ok(r)
}

/// Adds the survival replay ([`survival_with`]) to `r`.
pub fn add_survival(
    scenario: &Path,
    overrides: &[Override],
    par: &Path,
    r: &mut Replayed,
) -> Result<()> {
    r.survival = Some(survival_with(scenario, overrides, par)?);
    Ok(())
}

/// The survival replay's length, in horizons (issue 26).
pub const SURVIVAL_FACTOR: f64 = 2.0;

/// Perturbed copies of a result (issue 26: the study's §3.7.4 robustness selection applied
/// to the velocity steps, whose switch is the two-step solution's).
pub const PERTURBED_COPIES: usize = 20;
pub use crate::state::MIN_PERTURBED;
/// Relative change of every parameter in a copy [-]: ±0.1 %.
pub const PERTURBATION: f64 = 1e-3;

/// Copy `k` of parameter values `v`: every value × (1 ± [`PERTURBATION`]), the sign drawn
/// per parameter from ChaCha8 seeded with k (the same copies for every result, thread
/// count and executor). A value of 0 stays 0.
pub fn perturbed_copy(v: &[f64], k: usize) -> Vec<f64> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(k as u64);
    v.iter()
        .map(|x| {
            let s = if rng.gen::<bool>() { 1.0 } else { -1.0 };
            x * (1.0 + s * PERTURBATION)
        })
        .collect()
}

/// Replays [`PERTURBED_COPIES`] perturbed copies of `par` ([`perturbed_copy`]) in
/// `scenario` (with `overrides`) to twice its horizon, in parallel on the current rayon
/// pool: how many walk it.
pub fn perturbed(scenario: &Path, overrides: &[Override], par: &Path) -> Result<Perturbed> {
    let mut scn = Scenario::load_with(scenario, overrides)?;
    let horizon = SURVIVAL_FACTOR * scn.simulation()?.max_duration;
    scn.simulation_mut()?.max_duration = horizon;
    let o = SimulationObjective::new(scn)?;
    let v = read_par(par)?.values_for(&o.space);
    let walks: Vec<Result<bool>> = (0..PERTURBED_COPIES)
        .into_par_iter()
        .map(|k| {
            let e = o.evaluate(&perturbed_copy(&v, k))?;
            Ok(!e.summary.fell && e.summary.duration_s >= horizon - 1e-6)
        })
        .collect();
    let walking = walks
        .into_iter()
        .collect::<Result<Vec<_>>>()?
        .iter()
        .filter(|w| **w)
        .count();
    Ok(Perturbed {
        walking,
        copies: PERTURBED_COPIES,
        relative: PERTURBATION,
        horizon_s: horizon,
    })
}

/// [`replay_surviving`], plus the perturbed copies ([`perturbed`]) when the result walks
/// twice its horizon and is valid: the replay every velocity step's selection ranks by.
pub fn replay_robust(
    scenario: &Path,
    overrides: &[Override],
    par: &Path,
    rule: Option<&neuro::ValidityRule>,
    pool: &rayon::ThreadPool,
) -> Result<Replayed> {
    let r = replay_of(scenario, overrides, par, rule)?;
    with_robustness(scenario, overrides, par, r, pool)
}

/// `r` (the horizon's replay of `par`) with the survival replay when it walks and is valid,
/// and then the perturbed copies when it still does ([`replay_robust`]).
fn with_robustness(
    scenario: &Path,
    overrides: &[Override],
    par: &Path,
    mut r: Replayed,
    pool: &rayon::ThreadPool,
) -> Result<Replayed> {
    if !r.summary.fell && r.valid != Some(false) {
        add_survival(scenario, overrides, par, &mut r)?;
    }
    if r.walks() && r.valid != Some(false) {
        r.perturbed = Some(pool.install(|| perturbed(scenario, overrides, par))?);
    }
    Ok(r)
}

/// The generation of a `GGGG_….par` file (None for another name).
pub fn generation_of(par: &Path) -> Option<u64> {
    par.file_stem()
        .and_then(|s| s.to_str())
        .and_then(sim::results::parse_generation_stem)
        .map(|(g, _)| g)
}

fn generation_label(par: &Path) -> String {
    match generation_of(par) {
        Some(g) => format!("generation {g}"),
        None => par.display().to_string(),
    }
}

/// Why a replayed result does not count: it falls, or fails the validity rule.
fn fault(r: &Replayed) -> String {
    if r.summary.fell {
        format!("falls at {:.2} s", r.summary.duration_s)
    } else if let Some(s) = r.survival.filter(|s| !s.survives()) {
        format!(
            "falls at {:.2} s of its {:.0} s survival replay",
            s.duration_s, s.horizon_s
        )
    } else {
        let first = r.failed_checks.first().map(String::as_str).unwrap_or("");
        format!("walks but fails the validity rule ({first})")
    }
}

/// A velocity step attempt's choice ([`walking_best`]).
#[derive(Clone, Debug)]
pub struct StepChoice {
    pub par: PathBuf,
    /// Its replay ([`replay_robust`]; only the horizon's replay for a candidate slower than
    /// the floor).
    pub replay: Replayed,
    pub why: String,
    /// Whether it reaches the floor ([`Standing::reaches`]; true without a floor).
    pub reaches: bool,
    pub counts: CandidateCounts,
}

/// The velocity step's choice among the generation bests of `run_dir` (starting with
/// `best`, then newest first, at most `max_candidates` more), with its replay
/// ([`replay_robust`]) and why: the newest that walks twice the horizon, meets the CPG
/// validity rule (with a `rule`, issue 18) and walks in at least [`MIN_PERTURBED`] of its
/// [`PERTURBED_COPIES`] perturbed copies (issue 26); else, of those that walk twice the
/// horizon and are valid, the one with the most walking copies (the newest on ties); else
/// the newest that walks the horizon; else `best` itself.
///
/// With a `floor` (the nested step's standing and the margin, issue 26) only candidates
/// that reach it count; a candidate slower than it is not replayed further (it cannot be
/// published). When none reaches it the choice is `best` with `reaches` false.
#[allow(clippy::too_many_arguments)]
pub fn walking_best(
    scenario: &Path,
    overrides: &[Override],
    run_dir: &Path,
    best: &Path,
    max_candidates: usize,
    rule: Option<&neuro::ValidityRule>,
    pool: &rayon::ThreadPool,
    floor: Option<(&Standing, f64)>,
) -> Result<StepChoice> {
    let mut counts = CandidateCounts::default();
    // Ok: a candidate that counts; Err: one below the floor, with its replay and why.
    let mut replay = |p: &Path| -> Result<std::result::Result<Replayed, (Replayed, &str)>> {
        counts.tried += 1;
        let r = replay_of(scenario, overrides, p, rule)?;
        if let Some((n, m)) = floor {
            if r.summary.velocity_mps < n.velocity_mps + m {
                counts.slower += 1;
                return Ok(Err((r, "slower than the nested step")));
            }
        }
        let r = with_robustness(scenario, overrides, p, r, pool)?;
        if let Some((n, m)) = floor {
            if !r.standing().reaches(n, m) {
                counts.failing_bars += 1;
                return Ok(Err((r, "as fast as the nested step but below its bars")));
            }
        }
        Ok(Ok(r))
    };
    let first = replay(best)?;
    let good = |r: &Replayed| r.walks() && r.valid != Some(false);
    let criterion = if rule.is_some() {
        "walks twice the horizon and is valid"
    } else {
        "walks twice the horizon"
    };
    let copies = |r: &Replayed| r.perturbed.map_or(0, |p| p.walking);
    let robust_text = |r: &Replayed| {
        format!(
            "{}/{PERTURBED_COPIES} perturbed copies walk (≥ {MIN_PERTURBED})",
            copies(r)
        )
    };
    let chosen = |par: &Path, replay: Replayed, why: String, counts| StepChoice {
        par: par.to_path_buf(),
        replay,
        why,
        reaches: true,
        counts,
    };
    if let Ok(f) = &first {
        if good(f) && f.robust() {
            let why = format!("best: {criterion}; {}", robust_text(f));
            return Ok(chosen(best, f.clone(), why, counts));
        }
    }
    let why_best = match &first {
        Ok(f) if good(f) => format!("best is not robust: {}", robust_text(f)),
        Ok(f) => format!("best fails: {}", fault(f)),
        Err((_, why)) => format!("best is {why}"),
    };
    let cands: Vec<PathBuf> = ResultsDir::new(run_dir)
        .generation_pars()?
        .into_iter()
        .map(|g| g.path)
        .filter(|p| p != best)
        .collect();
    let ok_first = first.as_ref().ok();
    let mut most_robust: Option<(PathBuf, Replayed)> = ok_first
        .filter(|f| good(f))
        .map(|f| (best.to_path_buf(), f.clone()));
    let mut walking: Option<(PathBuf, Replayed)> = ok_first
        .filter(|f| !f.summary.fell)
        .map(|f| (best.to_path_buf(), f.clone()));
    let mut tried = 1;
    for p in cands.into_iter().take(max_candidates) {
        tried += 1;
        let Ok(r) = replay(&p)? else {
            continue;
        };
        if good(&r) && r.robust() {
            let why = format!(
                "{why_best}; {} is the newest that {criterion} and is robust ({})",
                generation_label(&p),
                robust_text(&r)
            );
            return Ok(chosen(&p, r, why, counts));
        }
        if good(&r)
            && most_robust
                .as_ref()
                .is_none_or(|(_, m)| copies(&r) > copies(m))
        {
            most_robust = Some((p.clone(), r.clone()));
        }
        if walking.is_none() && !r.summary.fell {
            walking = Some((p, r));
        }
    }
    let counted = |c: &CandidateCounts| {
        if floor.is_some() {
            format!(
                " ({} slower than the nested step, {} as fast but below its bars)",
                c.slower, c.failing_bars
            )
        } else {
            String::new()
        }
    };
    Ok(match (most_robust, walking, first) {
        (Some((p, r)), _, _) => {
            let why = format!(
                "{why_best}; none of {tried} candidates is robust; {} {criterion} with the most \
                 perturbed copies walking ({}), not robust",
                generation_label(&p),
                robust_text(&r)
            );
            chosen(&p, r, why, counts)
        }
        (None, Some((p, r)), _) => {
            let why = format!(
                "{why_best}; none of {tried} candidates {criterion}; {} is the newest that walks",
                generation_label(&p)
            );
            chosen(&p, r, why, counts)
        }
        (None, None, Ok(f)) => {
            let why = format!("{why_best}; none of {tried} candidates walks; the best is kept");
            chosen(best, f, why, counts)
        }
        (None, None, Err((f, _))) => StepChoice {
            par: best.to_path_buf(),
            replay: f,
            why: format!(
                "{why_best}; none of {tried} candidates reaches the nested step{}",
                counted(&counts)
            ),
            reaches: false,
            counts,
        },
    })
}

/// Why the robustness stage chose `tried[i]` (issue 18), e.g. `best: 9/10 switch times
/// walk and valid` or `best fails: 5/10 walk; generation 312 is the newest with ≥ 8/10
/// and valid`.
pub fn robustness_reason(tried: &[Robustness], i: usize, robust: bool) -> String {
    let n = |r: &Robustness| r.walks.len();
    let valid = |r: &Robustness| match r.valid {
        Some(true) => " and valid",
        Some(false) => " but invalid",
        None => "",
    };
    let label = |r: &Robustness| generation_label(Path::new(&r.par));
    let c = &tried[i];
    if i == 0 {
        let what = if robust {
            ""
        } else {
            " (not robust: the most robust of those tried)"
        };
        return format!(
            "best: {}/{} switch times walk{}{what}",
            c.walking,
            n(c),
            valid(c)
        );
    }
    let b = &tried[0];
    let head = format!("best fails: {}/{} walk{}", b.walking, n(b), valid(b));
    if robust {
        format!(
            "{head}; {} is the newest with ≥ {MIN_ROBUST}/{}{} ({}/{})",
            label(c),
            n(c),
            match c.valid {
                Some(true) => " and valid",
                Some(false) => " (none tried is valid)",
                None => "",
            },
            c.walking,
            n(c)
        )
    } else {
        format!(
            "{head}; none of {} candidates reaches {MIN_ROBUST}/{}; {} is the most robust{} ({}/{})",
            tried.len(),
            n(c),
            label(c),
            if c.valid == Some(true) { " valid one" } else { "" },
            c.walking,
            n(c)
        )
    }
}

/// The robustness stage's choice among `tried` (in the order tried: the best first, then
/// newest first): among the candidates that meet the CPG validity rule (issue 18; all of
/// them when none does or no rule was applied), the first robust one, else the most robust
/// (the first tried on ties).
pub fn choose(tried: &[Robustness]) -> Option<(usize, bool)> {
    let any_valid = tried.iter().any(|r| r.valid == Some(true));
    let eligible = |r: &Robustness| !any_valid || r.valid == Some(true);
    if let Some(i) = tried
        .iter()
        .position(|r| eligible(r) && r.walking >= MIN_ROBUST && r.survives != Some(false))
    {
        return Some((i, true));
    }
    let max = tried
        .iter()
        .filter(|r| eligible(r))
        .map(|r| r.walking)
        .max()?;
    tried
        .iter()
        .position(|r| eligible(r) && r.walking == max)
        .map(|i| (i, false))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn switch_times_and_choice() {
        let t = switch_times(5.0);
        assert_eq!(t.len(), N_SWITCH);
        assert!((t[0] - 3.0).abs() < 1e-12 && (t[9] - 7.5).abs() < 1e-12);
        // After a periodic switch at 7.8 s: the switch itself, then every 0.5 s.
        let p = periodic_switch_times(7.8);
        assert_eq!(p.len(), N_SWITCH);
        assert!(p[0] == 7.8 && (p[9] - 12.3).abs() < 1e-12);
        let r = |w: usize| Robustness {
            par: String::new(),
            walks: vec![],
            walking: w,
            valid: None,
            switch_times_s: None,
            switched_at_s: None,
            survives: None,
        };
        assert_eq!(choose(&[r(3), r(9), r(10)]), Some((1, true)));
        assert_eq!(choose(&[r(3), r(7), r(7)]), Some((1, false)));
        assert_eq!(choose(&[]), None);
        // Issue 18: a robust candidate that fails the validity rule is passed over.
        let v = |w: usize, ok: bool| Robustness {
            valid: Some(ok),
            ..r(w)
        };
        assert_eq!(choose(&[v(9, false), v(8, true)]), Some((1, true)));
        assert_eq!(
            choose(&[v(9, false), v(3, true), v(5, true)]),
            Some((2, false))
        );
        assert_eq!(
            choose(&[v(9, false), v(3, false)]),
            Some((0, true)),
            "none valid"
        );
        // Issue 26: a robust valid candidate that falls before twice its horizon is
        // passed over for one that walks it.
        let w = |w: usize, s: Option<bool>| Robustness {
            survives: s,
            ..v(w, true)
        };
        assert_eq!(
            choose(&[w(9, Some(false)), w(8, Some(true))]),
            Some((1, true))
        );
        assert_eq!(
            choose(&[w(9, Some(false)), w(3, None)]),
            Some((0, false)),
            "none survives: the most robust, not published as robust"
        );
    }

    #[test]
    fn robustness_reasons_name_the_generation_and_the_counts() {
        let r = |par: &str, w: usize, ok: Option<bool>| Robustness {
            par: par.into(),
            walks: vec![true; 10],
            walking: w,
            valid: ok,
            switch_times_s: None,
            switched_at_s: None,
            survives: None,
        };
        let tried = [r("/r/0398_40.1.par", 9, Some(true))];
        assert_eq!(
            robustness_reason(&tried, 0, true),
            "best: 9/10 switch times walk and valid"
        );
        let tried = [
            r("/r/0398_40.1.par", 5, Some(true)),
            r("/r/0312_41.0.par", 8, Some(true)),
        ];
        let (i, robust) = choose(&tried).unwrap();
        assert_eq!(
            robustness_reason(&tried, i, robust),
            "best fails: 5/10 walk and valid; generation 312 is the newest with ≥ 8/10 and valid (8/10)"
        );
        let tried = [
            r("/r/0398_40.1.par", 5, Some(true)),
            r("/r/0312_41.0.par", 6, Some(true)),
            r("/r/0200_45.0.par", 3, Some(true)),
        ];
        let (i, robust) = choose(&tried).unwrap();
        let why = robustness_reason(&tried, i, robust);
        assert!(
            why.contains("none of 3 candidates reaches 8/10; generation 312"),
            "{why}"
        );
        assert_eq!(generation_of(Path::new("/r/0312_41.0.par")), Some(312));
        assert_eq!(generation_of(Path::new("/r/ubg-two-step.par")), None);
    }

    /// Issue 26: the perturbed copies are ±0.1 % of every value, the same for every call,
    /// different between copies, and 0 stays 0.
    #[test]
    fn perturbed_copies_move_every_parameter_by_a_tenth_of_a_percent() {
        let v: Vec<f64> = (0..200)
            .map(|i| 0.5 + i as f64)
            .chain([0.0, -2.0])
            .collect();
        let a = perturbed_copy(&v, 3);
        assert_eq!(a, perturbed_copy(&v, 3), "deterministic");
        assert_ne!(a, perturbed_copy(&v, 4), "copies differ");
        let mut up = 0;
        for (x, y) in v.iter().zip(&a) {
            if *x == 0.0 {
                assert_eq!(*y, 0.0);
                continue;
            }
            let r = (y - x) / x;
            assert!((r.abs() - PERTURBATION).abs() < 1e-12, "{x} → {y}");
            up += usize::from(r > 0.0);
        }
        // Signs are drawn, not fixed: both directions occur about equally.
        assert!((60..140).contains(&up), "{up} of 201 up");
        assert_eq!((PERTURBED_COPIES, MIN_PERTURBED), (20, 16));
    }

    fn seed_par(seed: u64, stem: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join(format!("../../tests/data/issue26/seed-{seed}/{stem}.par"))
    }

    fn failed(r: &Replayed) -> Vec<String> {
        r.failed_checks
            .iter()
            .map(|c| c.split(':').take(2).collect::<Vec<_>>().join(":"))
            .collect()
    }

    /// Issue 26's test cases of the validity rule (`models/study/cpg-validity.zml`), on
    /// committed seed results replayed bare (their scenario beside them): seed 4's UBG
    /// step-1 A-F (output peak-to-trough 0.0055 in the gait) passed the old floor 0.0012 and
    /// fails the new one; seed 1's TLU step-2 In-E is silent, so the RG-F/RG-E loop through
    /// it is open: the interneuron check fails it (the old rule did not check it).
    #[test]
    fn the_validity_rule_fails_the_near_silent_neuron_and_the_open_interneuron_loop() {
        let study = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/study");
        let rule = validity_rule(&study).unwrap().expect("cpg-validity.zml");
        assert!(rule.interneurons && rule.decoupling.is_some());
        let old = neuro::ValidityRule::default();
        // Seed 4, UBG step 1: the ankle flexor.
        let par = seed_par(4, "ubg-step1");
        let scn = par.with_extension("scone");
        let now = replay_of(&scn, &[], &par, Some(&rule)).unwrap();
        let f = failed(&now);
        assert!(
            f.contains(&"rhythm:AF_r".to_string()) && f.contains(&"rhythm:AF_l".to_string()),
            "{:?}",
            now.failed_checks
        );
        assert_eq!(now.valid, Some(false));
        let before = replay_of(&scn, &[], &par, Some(&old)).unwrap();
        assert!(
            !failed(&before).iter().any(|c| c.starts_with("rhythm:AF")),
            "{:?}",
            before.failed_checks
        );
        assert_eq!(before.fitness.to_bits(), now.fitness.to_bits());
        // Seed 1, TLU step 2: In-E.
        let par = seed_par(1, "tlu-step2");
        let scn = par.with_extension("scone");
        let now = replay_of(&scn, &[], &par, Some(&rule)).unwrap();
        let f = failed(&now);
        assert!(
            f.contains(&"interneuron:InE_r".to_string()),
            "{:?}",
            now.failed_checks
        );
        // The study as written does not require decoupling; the decoupled variant does.
        assert!(!f.iter().any(|c| c.starts_with("decoupling")), "{f:?}");
        let mut decoupled = rule.clone();
        decoupled.decoupling.as_mut().unwrap().required = true;
        let f = failed(&replay_of(&scn, &[], &par, Some(&decoupled)).unwrap());
        assert!(f.contains(&"decoupling:legs".to_string()), "{f:?}");
        let before = replay_of(&scn, &[], &par, Some(&old)).unwrap();
        assert_eq!(before.valid, Some(true), "{:?}", before.failed_checks);
    }
}
