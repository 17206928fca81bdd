//! The reference-gait rule (issue 13): the mimic stage's reference is a Geyer–Herr reflex
//! gait chosen from a sweep over seeds by a written rule, never by hand.
//!
//! **Rule.** Among the sweep's finished tasks whose best `.par`, re-simulated, walks the
//! whole duration (no fall, and it steps), choose the one whose largest relative deviation from the
//! study's Geyer–Herr gait ([`target`], the reflex gait of `models/study/paper.json`: 1.07
//! m/s, 1.79 Hz, 0.60 m; §5) is smallest, over the three quantities velocity, step frequency
//! and step length:
//! `max_q |ours_q − study_q| / study_q`. Ties go to the lower seed (then the lower task
//! name). The choice is *accepted* when that deviation is at most 10 % on all three
//! ([`TOLERANCE`]), the requirement; otherwise it is still the nearest walker,
//! reported as outside the tolerance. A minimax rule, not a sum: a gait at human speed with
//! a slow cadence (our first reference: 1.58 Hz) must not win by being close on the rest.

use report::StudyValues;
use serde::Serialize;

/// One row of the sweep report (`sweep::report` makes them; defined here, below `sweep`,
/// because the rule reads them and `sweep.md` ends with the rule's section).
#[derive(Clone, Debug, Serialize)]
pub struct ReportRow {
    pub task: String,
    pub seed: u64,
    pub overrides: Vec<String>,
    /// done, running, pending or failed.
    pub state: String,
    pub generations: Option<u64>,
    pub best_fitness: Option<f64>,
    /// The best `.par` re-simulated (finished simulation tasks).
    pub replay: Option<sim::Summary>,
}

/// The gait the rule aims at: the study's Geyer–Herr gait (§5), its published values for
/// the reflex stage ([`crate::spec::paper`]; `spec::tests::the_paper_data_is_read` checks
/// they are there).
pub fn target() -> &'static StudyValues {
    crate::spec::paper()
        .published("GH2010", "reflex")
        .expect("models/study/paper.json has the reflex gait's values")
}

/// The largest relative deviation per quantity for the choice to meet the goal.
pub const TOLERANCE: f64 = 0.10;

/// The reference the rule chose.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReferenceChoice {
    /// Task folder name under `tasks/`.
    pub task: String,
    pub seed: u64,
    pub overrides: Vec<String>,
    /// Velocity [m/s], step frequency [Hz], step length [m] of the re-simulated best.
    pub velocity_mps: f64,
    pub step_frequency_hz: f64,
    pub step_length_m: f64,
    /// Relative deviations from the target (signed: + above), velocity, frequency, length.
    pub deviation: [f64; 3],
    /// `max |deviation|`: what the rule minimizes.
    pub max_abs_deviation: f64,
    /// Whether all three are within [`TOLERANCE`].
    pub within_tolerance: bool,
    /// How many tasks were candidates (finished and walking the whole duration).
    pub candidates: usize,
}

/// Signed relative deviations (velocity, frequency, length) of a summary from `target`.
pub fn deviations(s: &sim::Summary, target: &StudyValues) -> [f64; 3] {
    [
        (s.velocity_mps - target.velocity_mps) / target.velocity_mps,
        (s.step_frequency_hz - target.step_frequency_hz) / target.step_frequency_hz,
        (s.step_length_m - target.step_length_m) / target.step_length_m,
    ]
}

/// The rule of the module docs over a sweep report's rows; `None` when no finished task
/// walks the whole duration.
pub fn choose_reference(rows: &[ReportRow], target: &StudyValues) -> Option<ReferenceChoice> {
    let walkers: Vec<(&ReportRow, &sim::Summary, [f64; 3], f64)> = rows
        .iter()
        .filter(|r| r.state == "done")
        .filter_map(|r| r.replay.as_ref().map(|s| (r, s)))
        // Walking: no fall, and steps (a model that stands still for the whole run does not walk).
        .filter(|(_, s)| !s.fell && s.duration_s > 0.0 && s.step_frequency_hz > 0.0)
        .filter_map(|(r, s)| {
            let d = deviations(s, target);
            let m = d.iter().map(|x| x.abs()).fold(0.0, f64::max);
            // A NaN is no candidate.
            (m.is_finite() && d.iter().all(|x| x.is_finite())).then_some((r, s, d, m))
        })
        .collect();
    let n = walkers.len();
    let (r, s, d, m) = walkers.into_iter().min_by(|a, b| {
        a.3.total_cmp(&b.3)
            .then(a.0.seed.cmp(&b.0.seed))
            .then(a.0.task.cmp(&b.0.task))
    })?;
    Some(ReferenceChoice {
        task: r.task.clone(),
        seed: r.seed,
        overrides: r.overrides.clone(),
        velocity_mps: s.velocity_mps,
        step_frequency_hz: s.step_frequency_hz,
        step_length_m: s.step_length_m,
        deviation: d,
        max_abs_deviation: m,
        within_tolerance: m <= TOLERANCE,
        candidates: n,
    })
}

/// The `## Reference gait` section of `sweep.md`: the rule, the choice, and whether it is
/// within 10 % on all three.
pub fn markdown(rows: &[ReportRow], target: &StudyValues) -> String {
    let mut md = format!(
        "## Reference gait (rule)\n\n\
         Rule: among the finished tasks whose best `.par` walks the whole duration, the one with the \
         smallest largest relative deviation from the study's Geyer–Herr gait ({:.2} m/s, {:.2} Hz, \
         {:.2} m; §5) over velocity, step frequency and step length; ties to the lower seed. \
         Goal: within {:.0} % on all three.\n\n",
        target.velocity_mps,
        target.step_frequency_hz,
        target.step_length_m,
        TOLERANCE * 100.0
    );
    match choose_reference(rows, target) {
        None => md.push_str("No reference: no finished task walks the whole duration.\n"),
        Some(c) => {
            md.push_str(&format!(
                "Chosen: **{}** (seed {}{}), of {} walking task(s): {:.3} m/s ({:+.1} %), {:.3} Hz ({:+.1} %), \
                 {:.3} m ({:+.1} %); largest deviation {:.1} %.\n\n",
                c.task,
                c.seed,
                if c.overrides.is_empty() {
                    String::new()
                } else {
                    format!(", {}", c.overrides.join(" "))
                },
                c.candidates,
                c.velocity_mps,
                c.deviation[0] * 100.0,
                c.step_frequency_hz,
                c.deviation[1] * 100.0,
                c.step_length_m,
                c.deviation[2] * 100.0,
                c.max_abs_deviation * 100.0
            ));
            md.push_str(if c.within_tolerance {
                "Within 10 % of the study's gait on all three: yes.\n"
            } else {
                "Within 10 % of the study's gait on all three: **no** (the nearest walker is used; the goal is not met).\n"
            });
        }
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(task: &str, seed: u64, state: &str, s: Option<(f64, bool, f64, f64, f64)>) -> ReportRow {
        ReportRow {
            task: task.into(),
            seed,
            overrides: vec![],
            state: state.into(),
            generations: Some(10),
            best_fitness: Some(1.0),
            replay: s.map(|(dur, fell, v, f, l)| sim::Summary {
                duration_s: dur,
                fell,
                velocity_mps: v,
                step_frequency_hz: f,
                step_length_m: l,
                cost_of_transport: 3.0,
            }),
        }
    }

    #[test]
    fn picks_the_nearest_walker_and_rejects_a_faller_and_a_farther_walker() {
        let rows = vec![
            // Exactly the study's gait, but it falls: rejected.
            row("0000-s1", 1, "done", Some((7.0, true, 1.07, 1.79, 0.60))),
            // Walks, 12 % slow cadence: farther (max dev 0.12).
            row("0001-s2", 2, "done", Some((20.0, false, 1.07, 1.58, 0.66))),
            // Walks, max dev 5 %: chosen.
            row("0002-s3", 3, "done", Some((20.0, false, 1.02, 1.75, 0.58))),
            // Not finished: ignored even though it would be nearer.
            row(
                "0003-s4",
                4,
                "running",
                Some((20.0, false, 1.07, 1.79, 0.60)),
            ),
            // Finished without a replay (a mimic scenario): ignored.
            row("0004-s5", 5, "done", None),
        ];
        let c = choose_reference(&rows, target()).unwrap();
        assert_eq!(c.task, "0002-s3");
        assert_eq!(c.candidates, 2);
        assert!(c.within_tolerance);
        assert!((c.max_abs_deviation - 0.05 / 1.07).abs() < 1e-12, "{c:?}");
        let md = markdown(&rows, target());
        assert!(md.contains("Chosen: **0002-s3** (seed 3)"), "{md}");
        assert!(md.contains("all three: yes"), "{md}");
    }

    #[test]
    fn minimax_not_sum_ties_to_the_lower_seed_and_outside_tolerance_is_said() {
        // s7: one large deviation (15 % cadence), others perfect (sum 0.15);
        // s8: 11 % on all three (sum 0.33) — the minimax rule picks s8, a sum would pick s7.
        let rows = vec![
            row(
                "0000-s7",
                7,
                "done",
                Some((20.0, false, 1.07, 1.79 * 0.85, 0.60)),
            ),
            row(
                "0001-s9",
                9,
                "done",
                Some((20.0, false, 1.07 * 1.11, 1.79 * 0.89, 0.60 * 1.11)),
            ),
            row(
                "0002-s8",
                8,
                "done",
                Some((20.0, false, 1.07 * 1.11, 1.79 * 0.89, 0.60 * 1.11)),
            ),
        ];
        let c = choose_reference(&rows, target()).unwrap();
        assert_eq!((c.task.as_str(), c.seed), ("0002-s8", 8));
        assert!(!c.within_tolerance);
        assert!(markdown(&rows, target()).contains("all three: **no**"));
    }

    #[test]
    fn no_walker_no_choice() {
        let rows = vec![
            row("0000-s1", 1, "done", Some((3.0, true, 1.07, 1.79, 0.60))),
            row("0001-s2", 2, "failed", None),
        ];
        assert_eq!(choose_reference(&rows, target()), None);
        assert!(markdown(&rows, target()).contains("No reference"));
        // Stood (or slid) for the whole duration without a step: not walking.
        let still = vec![row(
            "0000-s1",
            1,
            "done",
            Some((20.0, false, 0.1, 0.0, 0.0)),
        )];
        assert_eq!(choose_reference(&still, target()), None);
        // A walker 60 % too slow is still the choice when it is the only one, said to miss.
        let slow = vec![row(
            "0000-s1",
            1,
            "done",
            Some((20.0, false, 0.428, 1.79, 0.60)),
        )];
        let c = choose_reference(&slow, target()).unwrap();
        assert!(!c.within_tolerance && (c.max_abs_deviation - 0.6).abs() < 1e-12);
    }
}
