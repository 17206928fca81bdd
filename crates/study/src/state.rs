//! `study.json`: what the study has done, per controller and stage (typed; written
//! atomically after every stage, so a study resumes where it stopped).

use serde::{Deserialize, Serialize};
use sim::{Error, Result, Summary};
use std::collections::BTreeMap;
use std::path::Path;

/// The replay of a stage's result.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Replayed {
    pub fitness: f64,
    pub summary: Summary,
    /// The CPG validity rule's verdict (issue 18; None without a rule or a CPG).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub valid: Option<bool>,
    /// The rule's failed checks, `name: detail`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub failed_checks: Vec<String>,
    /// When a SwitchController's CPG took over [s] (None without one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub switched_at_s: Option<f64>,
    /// Whether the entrained CPG was periodic then (§3.7.3; None without a rule).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub periodic_at_switch: Option<bool>,
    /// The result replayed to twice its horizon (issue 26; None: not replayed so).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub survival: Option<report::Survival>,
    /// Its ±0.1 % perturbed copies replayed to twice the horizon (issue 26, §3.7.4 for the
    /// velocity steps; None: not replayed so, which is done only for a result that walks
    /// twice its horizon and is valid).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub perturbed: Option<Perturbed>,
}

impl Replayed {
    /// Walks the whole duration, and twice it where that was replayed (issue 26).
    pub fn walks(&self) -> bool {
        !self.summary.fell && self.survival.is_none_or(|s| s.survives())
    }

    /// Enough of its perturbed copies walk ([`Perturbed::robust`]; false when not replayed).
    pub fn robust(&self) -> bool {
        self.perturbed.is_some_and(|p| p.robust())
    }

    /// Where it stands, for comparing a step with the step nested in it (issue 13).
    pub fn standing(&self) -> crate::restarts::Standing {
        crate::restarts::Standing {
            velocity_mps: self.summary.velocity_mps,
            walks: self.walks(),
            valid: self.valid != Some(false),
            robust: self.robust(),
        }
    }
}

/// Copies that must walk twice the horizon for a result to count as robust.
pub const MIN_PERTURBED: usize = 16;

/// The perturbed-copies check of a result (issue 26; `robustness::perturbed`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Perturbed {
    /// Copies that walk the horizon, of `copies`.
    pub walking: usize,
    pub copies: usize,
    /// Relative change of every parameter [-] (0.001).
    pub relative: f64,
    /// Replay length [s] (twice the scenario's horizon).
    pub horizon_s: f64,
}

impl Perturbed {
    /// At least [`MIN_PERTURBED`] of the copies walk.
    pub fn robust(&self) -> bool {
        self.walking >= MIN_PERTURBED
    }
}

/// Result of re-simulating one `.par` with every switch time (§3.7.4).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Robustness {
    pub par: String,
    /// Per switch time: whether it walked the whole duration.
    pub walks: Vec<bool>,
    /// How many walked.
    pub walking: usize,
    /// The CPG validity rule's verdict at the scenario's own switch time (issue 18).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub valid: Option<bool>,
    /// This candidate's switch times [s] (`switch = periodic`: after its own switch; for a
    /// fixed switch the stage's `switch_times_s`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub switch_times_s: Option<Vec<f64>>,
    /// Its own switch in the scenario [s] (`switch = periodic`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub switched_at_s: Option<f64>,
    /// Whether it walks twice its horizon (issue 26; None: not replayed so, which is done
    /// only for a robust valid candidate).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub survives: Option<bool>,
}

/// What a velocity step's candidates were against the nested step (issue 26).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CandidateCounts {
    /// Candidates replayed (the run's best and generation bests, newest first).
    pub tried: usize,
    /// Slower than the nested step by more than the margin (not replayed further).
    pub slower: usize,
    /// As fast, but below the nested step's class (falls within 40 s, invalid, or fewer
    /// perturbed copies walk).
    pub failing_bars: usize,
}

/// One optimization of a stage: the first attempt or a restart (issue 13).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Attempt {
    /// Its results folder.
    pub folder: String,
    /// Restart index (0: the first attempt).
    pub restart: u32,
    /// Population size.
    pub lambda: usize,
    pub seed: u64,
    /// Generation cap.
    pub max_generations: u64,
    /// Generations run.
    pub generations: u64,
    /// The run's best `.par`.
    pub best: String,
    /// The attempt's choice (newest walking best) and why.
    pub selected: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub chosen_generation: Option<u64>,
    pub choice: String,
    /// The choice replayed: velocity [m/s], whether it walks and meets the validity rule.
    pub velocity_mps: f64,
    pub walks: bool,
    pub valid: bool,
    /// Walks in enough of its perturbed copies (issue 26).
    #[serde(default)]
    pub robust: bool,
    /// Whether its choice reaches the nested step's result (issue 26,
    /// [`crate::restarts::Standing::reaches`]; None: nothing nested, or an old record).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reaches_nested: Option<bool>,
    /// Of the candidates replayed, how many were slower than the nested step (by more than
    /// the margin) and how many as fast but failing its bars (40 s, validity, perturbed
    /// copies): the evidence of whether the budget or the bars keep a step from improving.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub candidates: Option<CandidateCounts>,
}

/// One stage's record. Optimization stages fill the run fields; the mimic adds its fit,
/// the velocity steps their choice; the robustness stage its candidates.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StageRecord {
    #[serde(default, skip_serializing_if = "is_false")]
    pub done: bool,
    /// Wall time of the stage, all sessions [s].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wall_time_s: Option<f64>,
    /// Wall time of an unfinished stage so far [s].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub partial_wall_time_s: Option<f64>,
    // --- optimization stages
    /// The stage's scenario (the study copy).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scenario: Option<String>,
    /// Its results folder.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run: Option<String>,
    /// The run's best `.par`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub best: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub free_parameters: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub best_generation: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub best_fitness: Option<f64>,
    /// The published `.par` (`<ctrl>-<stage>.par`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub par: Option<String>,
    // --- the mimic's fit (§3.7.2)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rmse: Option<f64>,
    /// The entrained neuron's frequency while the reference gait drives it [Hz].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cpg_frequency_hz: Option<f64>,
    /// Its frequency in a feedback-free run [Hz] (issue 18; 0: the network comes to rest).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cpg_free_frequency_hz: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference_frequency_hz: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cost: Option<f64>,
    /// Number of fitted weights.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weights: Option<usize>,
    // --- a chosen result (velocity steps, robustness)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub selected: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub selected_is_best: Option<bool>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub replay: Option<Replayed>,
    /// The generation of the chosen `.par` (issue 18).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub chosen_generation: Option<u64>,
    /// Why it was chosen, e.g. `best: 9/10 switch times walk and valid`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub choice: Option<String>,
    // --- nested velocity steps (issue 13, [`crate::restarts`])
    /// The stage whose search space this one's contains.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nested_in: Option<String>,
    /// That stage's published result, replayed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nested: Option<crate::restarts::Standing>,
    /// Whether the published result is not below the nested stage's (false: a failure
    /// after every restart).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nested_ok: Option<bool>,
    /// Every attempt, the first one (the stage's own folder) and each restart.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub attempts: Option<Vec<Attempt>>,
    /// The index in `attempts` of the published one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub published_attempt: Option<usize>,
    /// No attempt found a candidate that reaches the nested step: the stage published the
    /// nested step's own parameters (issue 26, "no improvement over step k").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub no_improvement: Option<bool>,
    // --- robustness (§3.7.4)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub switch_times_s: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_walking: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub candidates: Option<Vec<Robustness>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub walking: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robust: Option<bool>,
}

fn is_false(b: &bool) -> bool {
    !b
}

/// The whole study's state.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StudyState {
    /// Whether the study runs in quick mode (a folder holds one kind).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quick: Option<bool>,
    /// The seed of every stage, when given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// controller → stage → record.
    #[serde(default)]
    pub controllers: BTreeMap<String, BTreeMap<String, StageRecord>>,
    /// Sum of the finished stages' wall times [s].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub total_wall_time_s: Option<f64>,
    /// The report folder, once written.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub report: Option<String>,
    /// Why the report could not be written.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub report_error: Option<String>,
}

impl StudyState {
    /// Reads `path`; an empty state when it does not exist.
    pub fn load(path: &Path) -> Result<StudyState> {
        match std::fs::read(path) {
            Ok(b) => serde_json::from_slice(&b)
                .map_err(|e| Error::input_in(path, format!("not a study state ({e})"))),
            Err(_) => Ok(StudyState::default()),
        }
    }

    /// Writes `path` atomically.
    pub fn save(&self, path: &Path) -> Result<()> {
        // Through a JSON value: keys come out sorted, as the file has always been written.
        let v = serde_json::to_value(self).expect("plain data");
        let bytes = serde_json::to_vec_pretty(&v).expect("plain data");
        sim::results::write_atomic(path, &bytes)
    }

    /// The record of `stage` of `controller` (created empty).
    pub fn stage(&mut self, controller: &str, stage: &str) -> &mut StageRecord {
        self.controllers
            .entry(controller.to_string())
            .or_default()
            .entry(stage.to_string())
            .or_default()
    }

    /// Whether `stage` of `controller` is done.
    pub fn is_done(&self, controller: &str, stage: &str) -> bool {
        self.controllers
            .get(controller)
            .and_then(|c| c.get(stage))
            .is_some_and(|s| s.done)
    }

    /// The sum of the recorded stage wall times [s].
    pub fn total_wall_time(&self) -> f64 {
        self.controllers
            .values()
            .flat_map(|c| c.values())
            .filter_map(|s| s.wall_time_s)
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_empty_stages() {
        let mut s = StudyState {
            quick: Some(true),
            ..Default::default()
        };
        s.stage("ubg", "mimic").done = true;
        s.stage("ubg", "mimic").wall_time_s = Some(1.5);
        s.stage("ubg", "full").partial_wall_time_s = Some(2.0);
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("study.json");
        s.save(&p).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(!text.contains("null"), "{text}");
        assert_eq!(StudyState::load(&p).unwrap(), s);
        assert!(s.is_done("ubg", "mimic") && !s.is_done("ubg", "full"));
        assert_eq!(s.total_wall_time(), 1.5);
        // A stage reset to `{}` reads back as not done.
        std::fs::write(&p, r#"{"controllers":{"ubg":{"mimic":{}}}}"#).unwrap();
        assert!(!StudyState::load(&p).unwrap().is_done("ubg", "mimic"));
        std::fs::write(&p, "[1]").unwrap();
        assert!(StudyState::load(&p).unwrap_err().is_input());
    }
}
