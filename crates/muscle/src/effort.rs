//! Effort aggregation as SCONE's `EffortMeasure`: activation-power measures, SCONE's
//! trapezoidal `Statistic`, and the final average / cost-of-transport result (scone-semantics.md
//! §3.3).

use crate::metabolics::SPECIFIC_TENSION;
use crate::params::MuscleParams;

/// Σ aᵢᵖ over muscles (`MuscleActivation`, `Squared…`, `CubedMuscleActivation` for p = 1, 2, 3).
/// Divide the *aggregated* result by the muscle count for `use_average_per_muscle` (see
/// [`effort_result`]); `activations` are the activations [-] of this step.
#[inline]
pub fn activation_power_sum(activations: impl IntoIterator<Item = f64>, power: i32) -> f64 {
    activations.into_iter().map(|a| a.powi(power)).sum()
}

/// Σ aᵢ³ over muscles: SCONE `CubedMuscleActivation` per step.
#[inline]
pub fn cubed_muscle_activation(activations: impl IntoIterator<Item = f64>) -> f64 {
    activation_power_sum(activations, 3)
}

/// Muscle volume \[m³\] = (F_max/σ)·l_opt with SCONE's σ, for `use_muscle_volume_weighting`.
pub fn muscle_volume(params: &MuscleParams) -> f64 {
    params.max_isometric_force / SPECIFIC_TENSION * params.optimal_fiber_length
}

/// Volume-weighted mean Σ Vᵢ aᵢ³ / Σ Vᵢ [-]; `volumes` \[m³\] and `activations` [-] pair up.
pub fn cubed_muscle_activation_volume_weighted(volumes: &[f64], activations: &[f64]) -> f64 {
    let (num, den) = volumes
        .iter()
        .zip(activations)
        .fold((0.0, 0.0), |(n, d), (v, a)| (n + v * a * a * a, d + v));
    if den > 0.0 {
        num / den
    } else {
        0.0
    }
}

/// SCONE's `Statistic<>` in `LinearInterpolation` mode: trapezoidal integral over samples.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EffortStatistic {
    total: f64,
    initial: f64,
    start_time: f64,
    prev_time: f64,
    prev_value: f64,
    samples: usize,
}

impl EffortStatistic {
    /// Empty statistic.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds `value` at `time` \[s\]. Times must not decrease; an earlier time is an error.
    pub fn add_sample(&mut self, time: f64, value: f64) -> Result<(), String> {
        if self.samples == 0 {
            self.start_time = time;
            self.prev_time = time;
            self.prev_value = value;
            self.initial = value;
        }
        if time.is_nan() || time < self.prev_time {
            return Err(format!(
                "effort sample at t = {time} s before previous t = {} s",
                self.prev_time
            ));
        }
        self.total += (time - self.prev_time) * 0.5 * (self.prev_value + value);
        self.prev_time = time;
        self.prev_value = value;
        self.samples += 1;
        Ok(())
    }

    /// ∫ value dt over the samples [value·s].
    pub fn total(&self) -> f64 {
        self.total
    }

    /// Time average \[value\]; the only sample if there is one or no time passed; 0 when empty.
    pub fn average(&self) -> f64 {
        match self.samples {
            0 => 0.0,
            _ if self.samples == 1 || self.prev_time == self.start_time => self.initial,
            _ => self.total / (self.prev_time - self.start_time),
        }
    }

    /// Latest sample \[value\].
    pub fn latest(&self) -> f64 {
        self.prev_value
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.samples
    }

    /// True before the first sample.
    pub fn is_empty(&self) -> bool {
        self.samples == 0
    }
}

/// How an `EffortMeasure` turns its statistic into a result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EffortAggregation {
    /// `use_cost_of_transport`: divide the integral by body mass × distance (default false).
    pub use_cost_of_transport: bool,
    /// `min_distance` \[m\] (default 1.0).
    pub min_distance: f64,
    /// `use_average_per_muscle`: divide by the muscle count (default false).
    pub use_average_per_muscle: bool,
}

impl Default for EffortAggregation {
    fn default() -> Self {
        EffortAggregation {
            use_cost_of_transport: false,
            min_distance: 1.0,
            use_average_per_muscle: false,
        }
    }
}

/// Result of an effort measure: ∫Ė dt / (m_body · max(min_distance, |Δx_COM|)) [J/(kg·m) for
/// Wang2012] with cost of transport, else the time average; then ÷ muscle count if asked.
/// `body_mass` \[kg\], `com_dx` \[m\] (COM x displacement since the measure started).
pub fn effort_result(
    stat: &EffortStatistic,
    agg: &EffortAggregation,
    body_mass: f64,
    com_dx: f64,
    muscle_count: usize,
) -> f64 {
    let mut r = if agg.use_cost_of_transport {
        let d = agg.min_distance.max(com_dx.abs());
        stat.total() / (body_mass * d)
    } else {
        stat.average()
    };
    if agg.use_average_per_muscle && muscle_count > 0 {
        r /= muscle_count as f64;
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistic_is_trapezoidal() {
        let mut s = EffortStatistic::new();
        // Linear ramp v = 2t sampled at 0.1 s from 0 to 1: integral 1, average 1.
        for i in 0..=10 {
            let t = i as f64 * 0.1;
            s.add_sample(t, 2.0 * t).unwrap();
        }
        assert!((s.total() - 1.0).abs() < 1e-12);
        assert!((s.average() - 1.0).abs() < 1e-12);
        assert!(s.add_sample(0.5, 1.0).is_err());
        let mut one = EffortStatistic::new();
        one.add_sample(0.3, 7.0).unwrap();
        assert_eq!(one.average(), 7.0);
    }

    #[test]
    fn cubed_activation_and_cot() {
        let a = [0.5, 1.0, 0.0];
        assert!((cubed_muscle_activation(a) - 1.125).abs() < 1e-15);
        let mut s = EffortStatistic::new();
        s.add_sample(1.0, 1.125).unwrap();
        s.add_sample(3.0, 1.125).unwrap();
        // CoT with use_average_per_muscle (Examples3): 2.25 / (74.5 kg · 2 m) / 3 muscles.
        let agg = EffortAggregation {
            use_cost_of_transport: true,
            use_average_per_muscle: true,
            ..Default::default()
        };
        let r = effort_result(&s, &agg, 74.5, -2.0, 3);
        assert!((r - 2.25 / (74.5 * 2.0) / 3.0).abs() < 1e-15);
        // Short walks use min_distance = 1 m.
        let r = effort_result(&s, &agg, 74.5, 0.2, 3);
        assert!((r - 2.25 / 74.5 / 3.0).abs() < 1e-15);
        let w = cubed_muscle_activation_volume_weighted(&[1.0, 3.0], &[1.0, 0.5]);
        assert!((w - (1.0 + 3.0 * 0.125) / 4.0).abs() < 1e-15);
    }
}
