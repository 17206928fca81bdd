//! Stop rules (SCONE `spot/stop_condition.cpp`, `docs/scone-semantics.md` §4.4, plus
//! pycma's `tolx` and `tolconditioncov`). Stop reasons are data, as in pycma.

use serde::{Deserialize, Serialize};

/// Why a run stopped (or, for the local criteria, why an IPOP restart happened).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum StopReason {
    /// The caller aborted (e.g. the `minimize` callback returned `Break`).
    Aborted,
    /// More evaluations of one generation failed (non-finite fitness) than allowed;
    /// `failures` counts them.
    TooManyFailures { failures: usize },
    /// max − min of one generation's fitness (`range`, fitness units) fell below
    /// `flat_fitness_epsilon`.
    FlatFitness { range: f64 },
    /// `max_generations` generations were completed.
    MaxGenerations,
    /// `max_evaluations` evaluations were done.
    MaxEvaluations,
    /// Relative progress (`progress`, 1/generation) of the generation-best trend fell
    /// below `min_progress`.
    MinProgress { progress: f64 },
    /// The best fitness reached `target_fitness`.
    TargetFitness,
    /// σ·max(√C_ii, |p_c,i|) < `tol_x` in every coordinate (pycma `tolx`); units of the parameters.
    TolX,
    /// The condition number of C (`condition`; `f64::MAX` if C became non-finite)
    /// exceeded `max_condition` (pycma `tolconditioncov`).
    ConditionCov { condition: f64 },
}

impl StopReason {
    /// True for the criteria that end a local search, after which IPOP may restart.
    pub fn is_local(&self) -> bool {
        matches!(
            self,
            StopReason::FlatFitness { .. }
                | StopReason::MinProgress { .. }
                | StopReason::TolX
                | StopReason::ConditionCov { .. }
        )
    }
}

/// Stop criteria, each off when `None`. Counts are over the whole run (all restarts).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StopSettings {
    /// Maximum generations (SCONE `max_generations`, default 100000).
    pub max_generations: Option<u64>,
    /// Maximum objective evaluations. Default none.
    pub max_evaluations: Option<u64>,
    /// Stop once the best fitness is ≤ this (SCONE `target_fitness`; minimisation). Default none.
    pub target_fitness: Option<f64>,
    /// SCONE `min_progress`: stop when −slope/|trend| of the generation-best fitness over
    /// the window, per generation, is below this. Default none (SCONE uses 1e-5).
    pub min_progress: Option<f64>,
    /// SCONE `min_progress_samples` = window size in generations. Default 500.
    pub min_progress_samples: usize,
    /// Stop when max − min of a generation's fitness is below this (fitness units).
    /// Default 1e-12 (SCONE's is 1e-6: see [`StopSettings::scone`]).
    pub flat_fitness_epsilon: Option<f64>,
    /// pycma `tolx` (parameter units). Default 1e-11.
    pub tol_x: Option<f64>,
    /// pycma `tolconditioncov`: maximum condition number of C. Default 1e14.
    pub max_condition: Option<f64>,
    /// Stop when more than this many evaluations of one generation fail. Default none
    /// (a failure just scores the worst fitness).
    pub max_failures: Option<usize>,
}

impl Default for StopSettings {
    fn default() -> Self {
        StopSettings {
            max_generations: Some(100_000),
            max_evaluations: None,
            target_fitness: None,
            min_progress: None,
            min_progress_samples: 500,
            flat_fitness_epsilon: Some(1e-12),
            tol_x: Some(1e-11),
            max_condition: Some(1e14),
            max_failures: None,
        }
    }
}

impl StopSettings {
    /// SCONE's CmaOptimizer defaults: flat fitness 1e-6, min_progress 1e-5 over 500
    /// generations, 100000 generations, none of pycma's extra tolerances.
    pub fn scone() -> Self {
        StopSettings {
            min_progress: Some(1e-5),
            flat_fitness_epsilon: Some(1e-6),
            tol_x: None,
            max_condition: None,
            ..Default::default()
        }
    }
}

/// The fitted trend of the generation-best fitness over the progress window.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    /// Repeated-median slope, fitness units per generation.
    pub slope: f64,
    /// Trend value at the latest generation (SCONE's "predicted fitness"), fitness units.
    pub predicted: f64,
    /// −slope / |trend at the window's middle|, 1/generation (SCONE's "progress").
    pub progress: f64,
}

/// Median of `v` (reordered in place, O(n)); the mean of the two middle values for
/// even length. `v` must not be empty.
pub(crate) fn median_in_place(v: &mut [f64]) -> f64 {
    let n = v.len();
    let (left, mid, _) = v.select_nth_unstable_by(n / 2, |a, b| a.total_cmp(b));
    let upper = *mid;
    if n % 2 == 1 {
        upper
    } else {
        let lower = left.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        0.5 * (lower + upper)
    }
}

/// Siegel's repeated-median line through (i, y_i), i = 0..n: slope =
/// med_i med_{j≠i} (y_j − y_i)/(j − i), intercept = med_i (y_i − slope·i).
/// Returns (slope, intercept); O(n²), the two scratch vectors are reused.
pub fn repeated_median(y: &[f64], scratch: &mut Vec<f64>, inner: &mut Vec<f64>) -> (f64, f64) {
    let n = y.len();
    if n < 2 {
        return (0.0, y.first().copied().unwrap_or(0.0));
    }
    scratch.clear();
    for i in 0..n {
        inner.clear();
        inner.extend(
            (0..n)
                .filter(|&j| j != i)
                .map(|j| (y[j] - y[i]) / (j as f64 - i as f64)),
        );
        scratch.push(median_in_place(inner));
    }
    let slope = median_in_place(scratch);
    scratch.clear();
    scratch.extend(y.iter().enumerate().map(|(i, &yi)| yi - slope * i as f64));
    let intercept = median_in_place(scratch);
    (slope, intercept)
}

/// SCONE's progress of a full window of generation-best fitness values (minimisation).
pub fn progress(window: &[f64], scratch: &mut Vec<f64>, inner: &mut Vec<f64>) -> Progress {
    let (slope, intercept) = repeated_median(window, scratch, inner);
    let mid = intercept + slope * (window.len() as f64 - 1.0) / 2.0;
    let predicted = intercept + slope * (window.len() as f64 - 1.0);
    Progress {
        slope,
        predicted,
        progress: -slope / mid.abs().max(f64::MIN_POSITIVE),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn repeated_median_ignores_outliers() {
        let mut y: Vec<f64> = (0..50).map(|i| 10.0 - 0.5 * i as f64).collect();
        y[3] = 1e6;
        y[40] = -1e6;
        let (s, c) = repeated_median(&y, &mut Vec::new(), &mut Vec::new());
        assert!((s + 0.5).abs() < 1e-12, "{s}");
        assert!((c - 10.0).abs() < 1e-12, "{c}");
        let p = progress(&y, &mut Vec::new(), &mut Vec::new());
        // Trend at the middle (i = 24.5) is 10 − 12.25 = −2.25.
        assert!((p.progress - 0.5 / 2.25).abs() < 1e-12, "{p:?}");
        assert!((p.predicted - (10.0 - 0.5 * 49.0)).abs() < 1e-12);
    }

    #[test]
    fn flat_window_has_zero_progress() {
        let p = progress(&[3.0; 20], &mut Vec::new(), &mut Vec::new());
        assert_eq!(p.progress, 0.0);
        let mut even = [4.0, 1.0, 3.0, 2.0];
        assert_eq!(median_in_place(&mut even), 2.5);
        assert!(StopReason::TolX.is_local() && !StopReason::TargetFitness.is_local());
    }
}
