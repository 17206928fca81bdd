//! Restarts of a velocity step that ends below the step it contains (issue 13).
//!
//! Step 3 frees a superset of step 2's parameters and step 2 of step 1's (their `exclude`
//! lists), and every step starts from the same two-step solution, so a larger step's
//! optimum is at least as fast as the smaller one's: a larger step whose published result
//! ends below the smaller step's is an optimizer shortfall. Such a step gets IPOP-style
//! restarts (Auger & Hansen 2005): restart k (1 ≤ k ≤ [`MAX_RESTARTS`]) runs in
//! `runs/<ctrl>-<stage>-restart<k>/` with λ·2^k, ⌈G/2^k⌉ generations (the same evaluation
//! budget as the first attempt's G generations of λ) and the seed [`restart_seed`] of the
//! study seed and k. Restarts stop as soon as an attempt's choice reaches the nested step
//! ([`Standing::reaches`]); the published result is the best such attempt by [`Standing`].
//!
//! Issue 26, no improvement: step k's published result is a point of step k + 1's space
//! (step k + 1 starts from it, its other parameters locked at the same two-step values), so
//! it is always a candidate of step k + 1 that reaches step k. When no attempt found a better
//! one ([`published`] gives [`Published::NoImprovement`]), step k + 1 publishes step k's
//! parameters, marked as such, rather than a slower or less robust result.

use serde::{Deserialize, Serialize};

/// How much slower [m/s] a step may end than the step nested in it and still count as not
/// below it (issue 26: "at least as fast within 0.005 m/s"; the `min_progress` stop's
/// resolution, README "Budget"). The study's default margin is its negative.
pub const NESTED_TOLERANCE_MPS: f64 = 0.005;

/// Restarts after the first attempt, at most.
pub const MAX_RESTARTS: u32 = 2;

/// Where a published result stands, for comparing a step with the step nested in it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Standing {
    /// Replayed velocity [m/s].
    pub velocity_mps: f64,
    /// Walks the whole duration (no fall).
    pub walks: bool,
    /// Meets the CPG validity rule (issue 18; true without a rule).
    pub valid: bool,
    /// Walks in enough of its ±0.1 % perturbed copies (issue 26; absent in old records:
    /// true).
    #[serde(default = "yes")]
    pub robust: bool,
}

fn yes() -> bool {
    true
}

impl Standing {
    /// A walking valid robust result ranks above a walking valid one (issue 26), above a
    /// walking invalid one, above a fall; within a class, the faster one ranks higher.
    fn class(&self) -> u8 {
        u8::from(self.walks)
            + u8::from(self.walks && self.valid)
            + u8::from(self.walks && self.valid && self.robust)
    }

    /// Whether `self` may be published for a step that contains `nested` (issue 26): at
    /// least its class (walks, valid, robust) and at least `margin` [m/s] faster (the study's
    /// margin −0.005: not slower by more than 0.005 m/s, the nested definition).
    pub fn reaches(&self, nested: &Standing, margin: f64) -> bool {
        self.class() >= nested.class() && self.velocity_mps >= nested.velocity_mps + margin
    }

    /// `0.93 m/s, walks, valid` (for messages).
    pub fn describe(&self) -> String {
        let walks = if self.walks { "walks" } else { "falls" };
        let valid = if self.valid { "" } else { ", invalid" };
        let robust = if self.robust || !self.walks || !self.valid {
            ""
        } else {
            ", not robust"
        };
        format!("{:.3} m/s, {walks}{valid}{robust}", self.velocity_mps)
    }

    /// Strictly better than `other` (a better class, or the same class and faster).
    fn better(&self, other: &Standing) -> bool {
        match self.class().cmp(&other.class()) {
            std::cmp::Ordering::Equal => self.velocity_mps > other.velocity_mps,
            o => o == std::cmp::Ordering::Greater,
        }
    }
}

/// The best of `attempts` (the first on ties); None when empty.
pub fn best(attempts: &[Standing]) -> Option<usize> {
    let mut it = attempts.iter().enumerate();
    let (mut i, mut b) = it.next()?;
    for (j, a) in it {
        if a.better(b) {
            (i, b) = (j, a);
        }
    }
    Some(i)
}

/// The seed of restart `k` of a stage run with seed `base`: SplitMix64 (Steele et al. 2014)
/// of the pair, cut to 32 bits (SCONE's seeds are 32-bit), so that restart seeds of nearby
/// study seeds neither coincide nor repeat each other's stream.
pub fn restart_seed(base: u64, k: u32) -> u64 {
    let mut z = base
        .wrapping_add(u64::from(k).wrapping_mul(0x9E37_79B9_7F4A_7C15))
        .wrapping_add(0xD1B5_4A32_D192_ED03);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    (z ^ (z >> 31)) & 0xFFFF_FFFF
}

/// λ of restart `k` (IPOP: doubled each restart).
pub fn restart_lambda(lambda: usize, k: u32) -> usize {
    lambda << k
}

/// Generations of restart `k` of a stage with `max_generations`: the same evaluations as
/// the first attempt, ⌈G / 2^k⌉ (at least 1).
pub fn restart_generations(max_generations: u64, k: u32) -> u64 {
    max_generations.div_ceil(1 << k).max(1)
}

/// The results folder name of restart `k` of stage `stem` (`<ctrl>-<stage>`); the first
/// attempt (k = 0) keeps the stage's own folder.
pub fn restart_folder(stem: &str, k: u32) -> String {
    if k == 0 {
        stem.to_string()
    } else {
        format!("{stem}-restart{k}")
    }
}

/// Whether another restart is due after `attempts` (the standings of their choices so far)
/// against the nested step's `nested` result: while none reaches it ([`Standing::reaches`]),
/// at most [`MAX_RESTARTS`] times.
pub fn needs_restart(attempts: &[Standing], nested: &Standing, margin: f64) -> bool {
    !attempts.iter().any(|a| a.reaches(nested, margin)) && attempts.len() <= MAX_RESTARTS as usize
}

/// What a velocity step publishes (issue 26).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Published {
    /// The choice of this attempt.
    Attempt(usize),
    /// The nested step's own parameters: no attempt found a candidate that reaches it.
    NoImprovement,
}

/// The published result of a step whose attempts chose `attempts` against the nested step's
/// `nested` (None: step 1, nothing nested): the best attempt ([`best`]) of those that reach
/// it, else [`Published::NoImprovement`]; without a nested step, the best attempt.
pub fn published(attempts: &[Standing], nested: Option<&Standing>, margin: f64) -> Published {
    let ok: Vec<usize> = (0..attempts.len())
        .filter(|&i| nested.is_none_or(|n| attempts[i].reaches(n, margin)))
        .collect();
    let reached: Vec<Standing> = ok.iter().map(|&i| attempts[i]).collect();
    match best(&reached) {
        Some(j) => Published::Attempt(ok[j]),
        None => Published::NoImprovement,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(v: f64, walks: bool, valid: bool) -> Standing {
        Standing {
            velocity_mps: v,
            walks,
            valid,
            robust: true,
        }
    }

    #[test]
    fn a_step_below_its_nested_step_is_restarted_and_one_above_is_not() {
        let step2 = s(1.10, true, true);
        // The committed study's step 3 (0.98 m/s) below its step 2 (1.10 m/s): restart.
        assert!(needs_restart(&[s(0.98, true, true)], &step2, 0.0));
        // As fast or faster: no restart.
        assert!(!needs_restart(&[s(1.10, true, true)], &step2, 0.0));
        assert!(!needs_restart(&[s(1.25, true, true)], &step2, 0.0));
        // A faster gait that falls, or fails the validity rule, is below a walking valid one.
        assert!(needs_restart(&[s(1.5, false, true)], &step2, 0.0));
        assert!(needs_restart(&[s(1.5, true, false)], &step2, 0.0));
        // A walking step reaches a nested step that fell when it is as fast (issue 26: by
        // velocity; a slower walking one is a nested failure).
        assert!(!needs_restart(
            &[s(1.2, true, true)],
            &s(1.2, false, true),
            0.0
        ));
        assert!(needs_restart(
            &[s(0.5, true, true)],
            &s(1.2, false, true),
            0.0
        ));
        // The first restart reached it: no more.
        assert!(!needs_restart(
            &[s(0.98, true, true), s(1.12, true, true)],
            &step2,
            0.0
        ));
        // At most MAX_RESTARTS restarts: after 1 + 2 attempts below, the step is a failure.
        let below = [s(0.9, true, true), s(0.95, true, true), s(0.97, true, true)];
        assert!(needs_restart(&below[..2], &step2, 0.0));
        assert!(!needs_restart(&below, &step2, 0.0));
        assert!(!below[best(&below).unwrap()].reaches(&step2, 0.0));
        // A margin demands that much more speed.
        assert!(needs_restart(&[s(1.12, true, true)], &step2, 0.05));
        // Issue 26: a faster step whose perturbed copies fall is below a robust one.
        let fragile = Standing {
            robust: false,
            ..s(1.5, true, true)
        };
        assert!(needs_restart(&[fragile], &step2, 0.0));
        assert_eq!(best(&[fragile, s(1.2, true, true)]), Some(1));
        assert!(fragile.describe().ends_with("not robust"));
    }

    #[test]
    fn a_step_that_finds_nothing_as_good_as_its_nested_step_publishes_that_step() {
        let m = -NESTED_TOLERANCE_MPS;
        let step2 = s(1.10, true, true);
        // Committed seed 3 UBG: step 3 chose 1.028 m/s against step 2's 1.100: no attempt
        // reaches it, so step 3 publishes step 2's parameters.
        let below = [
            s(1.028, true, true),
            s(1.05, true, true),
            s(1.09, true, true),
        ];
        assert_eq!(published(&below, Some(&step2), m), Published::NoImprovement);
        // Within the tolerance counts as reaching it, the faster of those that do wins.
        assert_eq!(
            published(
                &[s(1.096, true, true), s(1.2, false, true)],
                Some(&step2),
                m
            ),
            Published::Attempt(0)
        );
        assert_eq!(
            published(
                &[
                    s(1.09, true, true),
                    s(1.12, true, true),
                    s(1.11, true, true)
                ],
                Some(&step2),
                m
            ),
            Published::Attempt(1)
        );
        // Faster but in a lower class (not robust, invalid, falls) does not reach it: the
        // velocity step must keep step k's bars as well as its speed.
        let fragile = Standing {
            robust: false,
            ..s(1.3, true, true)
        };
        assert_eq!(
            published(
                &[fragile, s(1.4, true, false), s(1.5, false, true)],
                Some(&step2),
                m
            ),
            Published::NoImprovement
        );
        // A better class that is slower is still a nested failure by velocity.
        let step2_fragile = Standing {
            robust: false,
            ..step2
        };
        assert_eq!(
            published(&[s(1.0, true, true)], Some(&step2_fragile), m),
            Published::NoImprovement
        );
        assert_eq!(
            published(&[s(1.1, true, true)], Some(&step2_fragile), m),
            Published::Attempt(0)
        );
        // Step 1 (nothing nested): the best attempt, whatever it is.
        assert_eq!(
            published(&[s(0.9, false, true), s(0.8, true, true)], None, m),
            Published::Attempt(1)
        );
        // Restarts go on while no attempt reaches it, and stop when one does.
        assert!(needs_restart(&below[..1], &step2, m));
        assert!(!needs_restart(&below, &step2, m));
        assert!(!needs_restart(
            &[s(1.0, true, true), s(1.097, true, true)],
            &step2,
            m
        ));
    }

    #[test]
    fn the_published_attempt_is_the_best_walking_one_by_velocity() {
        assert_eq!(best(&[]), None);
        assert_eq!(
            best(&[s(1.0, true, true), s(1.3, false, true), s(1.1, true, true)]),
            Some(2)
        );
        assert_eq!(
            best(&[s(1.0, true, true), s(1.0, true, true)]),
            Some(0),
            "ties: first"
        );
        assert_eq!(
            best(&[s(1.4, true, false), s(1.0, true, true)]),
            Some(1),
            "valid first"
        );
    }

    #[test]
    fn restart_settings_are_ipop_and_deterministic() {
        assert_eq!(restart_lambda(10, 0), 10);
        assert_eq!(restart_lambda(10, 1), 20);
        assert_eq!(restart_lambda(10, 2), 40);
        assert_eq!(restart_generations(150, 1), 75);
        assert_eq!(restart_generations(150, 2), 38);
        assert_eq!(restart_generations(2, 2), 1);
        assert_eq!(restart_folder("ubg-step3", 0), "ubg-step3");
        assert_eq!(restart_folder("ubg-step3", 2), "ubg-step3-restart2");
        assert_eq!(restart_seed(1, 1), restart_seed(1, 1));
        let mut seen: Vec<u64> = (1..=5)
            .flat_map(|b| (1..=MAX_RESTARTS).map(move |k| restart_seed(b, k)))
            .chain(1..=5)
            .collect();
        seen.sort_unstable();
        seen.dedup();
        assert_eq!(
            seen.len(),
            15,
            "restart seeds differ from each other and the study seeds"
        );
        assert!(seen.iter().all(|s| *s <= u64::from(u32::MAX)));
    }
}
