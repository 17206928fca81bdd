//! Robustness of a two-step solution (§3.7.4): re-simulated with [`N_SWITCH`] switch times
//! t_i = T·(0.6 + 0.1·i), i = 0…9 (T the scenario's `switch_time`: 3.0 … 7.5 s for T = 5 s),
//! it is robust when at least [`MIN_ROBUST`] of them walk the whole duration (no fall). The
//! switch times are scenario overrides of the `SwitchController`'s `switch_time`.

use crate::state::{Replayed, Robustness};
use rayon::prelude::*;
use sim::overrides::Override;
use sim::results::{read_par, ResultsDir};
use sim::{Result, Scenario, SimulationObjective};
use std::path::{Path, PathBuf};
use zml::Node;

/// Switch times tried in the robustness check.
pub const N_SWITCH: usize = 10;
/// Switch times that must walk for a solution to count as robust.
pub const MIN_ROBUST: usize = 8;
/// Earlier-generation `.par` files tried at most (after the best).
pub const MAX_CANDIDATES: usize = 30;

/// Switch times of the robustness check [s] for a scenario switch time `t` [s].
pub fn switch_times(t: f64) -> Vec<f64> {
    (0..N_SWITCH).map(|i| t * (0.6 + 0.1 * i as f64)).collect()
}

/// The `switch_time` of a SwitchController block [s] (5 when absent).
fn switch_time_of(ctrl: &Node) -> Result<f64> {
    if ctrl.key != "SwitchController" {
        return Err(ctrl
            .error("the robustness check needs a SwitchController")
            .into());
    }
    match ctrl.get("switch_time") {
        None => Ok(neuro::switch::DEFAULT_SWITCH_TIME),
        Some(n) => {
            let t = n.text()?;
            match optim::parse_spec(t, optim::AutoStd::default()) {
                Ok(optim::Spec::Const(v)) | Ok(optim::Spec::Free { mean: v, .. }) => Ok(v),
                Ok(optim::Spec::Ref(r)) => Err(n.error(format!("`{r}`: expected a number")).into()),
                Err(e) => Err(n.error(format!("`{t}`: {e}")).into()),
            }
        }
    }
}

/// One objective per switch time for `scenario` (loaded with `overrides`, then each switch
/// time as one more override).
pub fn switch_objectives(
    scenario: &Path,
    overrides: &[Override],
) -> Result<(Vec<f64>, Vec<SimulationObjective>)> {
    let scn = Scenario::load_with(scenario, overrides)?;
    let ctrl = &scn.simulation()?.controller;
    let times = switch_times(switch_time_of(ctrl)?);
    let path = format!(
        "{}.{}.{}.switch_time",
        scn.optimizer_key, "SimulationObjective", ctrl.key
    );
    let objs = times
        .iter()
        .map(|t| {
            let mut o = overrides.to_vec();
            o.push(Override::new(&path, t.to_string()));
            SimulationObjective::new(Scenario::load_with(scenario, &o)?)
        })
        .collect::<Result<Vec<_>>>()?;
    Ok((times, objs))
}

/// Re-simulates `par` with each objective of [`switch_objectives`] (on `pool`).
pub fn robustness(
    objs: &[SimulationObjective],
    par: &Path,
    pool: &rayon::ThreadPool,
) -> Result<Robustness> {
    let pf = read_par(par)?;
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
        valid: None,
    })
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
    let (e, cpg) = match rule {
        Some(r) => o.cpg_report(&v, r, None)?,
        None => (o.evaluate(&v)?, None),
    };
    Ok(Replayed {
        fitness: e.fitness,
        summary: e.summary,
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
    } else {
        let first = r.failed_checks.first().map(String::as_str).unwrap_or("");
        format!("walks but fails the validity rule ({first})")
    }
}

/// The newest generation best of `run_dir` (starting with `best`) that walks the scenario's
/// whole duration without falling and, with a `rule`, meets the CPG validity rule (issue
/// 18), with its replay; else the newest that walks; else `best` itself. The string says
/// why (issue 18).
pub fn walking_best(
    scenario: &Path,
    overrides: &[Override],
    run_dir: &Path,
    best: &Path,
    max_candidates: usize,
    rule: Option<&neuro::ValidityRule>,
) -> Result<(PathBuf, Replayed, String)> {
    let first = replay_of(scenario, overrides, best, rule)?;
    let good = |r: &Replayed| !r.summary.fell && r.valid != Some(false);
    let criterion = if rule.is_some() {
        "walks the whole duration and is valid"
    } else {
        "walks the whole duration"
    };
    if good(&first) {
        return Ok((best.to_path_buf(), first, format!("best: {criterion}")));
    }
    let why_best = format!("best fails: {}", fault(&first));
    let cands: Vec<PathBuf> = ResultsDir::new(run_dir)
        .generation_pars()?
        .into_iter()
        .map(|g| g.path)
        .filter(|p| p != best)
        .collect();
    let mut walking: Option<(PathBuf, Replayed)> =
        (!first.summary.fell).then(|| (best.to_path_buf(), first.clone()));
    let mut tried = 1;
    for p in cands.into_iter().take(max_candidates) {
        tried += 1;
        let r = replay_of(scenario, overrides, &p, rule)?;
        if good(&r) {
            let why = format!(
                "{why_best}; {} is the newest that {criterion}",
                generation_label(&p)
            );
            return Ok((p, r, why));
        }
        if walking.is_none() && !r.summary.fell {
            walking = Some((p, r));
        }
    }
    Ok(match walking {
        Some((p, r)) => {
            let why = format!(
                "{why_best}; none of {tried} candidates {criterion}; {} is the newest that walks",
                generation_label(&p)
            );
            (p, r, why)
        }
        None => (
            best.to_path_buf(),
            first,
            format!("{why_best}; none of {tried} candidates walks; the best is kept"),
        ),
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
            if c.valid.is_some() { " and valid" } else { "" },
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
        .position(|r| eligible(r) && r.walking >= MIN_ROBUST)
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
        let r = |w: usize| Robustness {
            par: String::new(),
            walks: vec![],
            walking: w,
            valid: None,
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
    }

    #[test]
    fn robustness_reasons_name_the_generation_and_the_counts() {
        let r = |par: &str, w: usize, ok: Option<bool>| Robustness {
            par: par.into(),
            walks: vec![true; 10],
            walking: w,
            valid: ok,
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
}
