//! Box constraints: SCONE's reflection (`spot/boundary_transformer.cpp`,
//! `docs/scone-semantics.md` §4.3 step 2), plus resampling and clamping.

use serde::{Deserialize, Serialize};

/// How a sample outside `[min, max]` is handled.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub enum BoundaryHandling {
    /// SCONE's default: each coordinate is mirrored at the bounds (a triangle wave
    /// of period 2(max − min)); the reflected point is evaluated, the unreflected
    /// sample enters the CMA update.
    #[default]
    Reflect,
    /// Draw the sample again, up to `max_tries` times (SCONE 2021); if it is still
    /// outside, the clamped point is evaluated and the last sample enters the update.
    Resample { max_tries: u32 },
    /// Clamp each coordinate into the box for evaluation; the sample enters the update.
    /// (SCONE lets the clamped point replace the sample; that collapses C along a
    /// bound and σ diverges when the optimum lies on it, so this crate does not.)
    Clamp,
}

/// `x` mirrored into `[lo, hi]` (identity inside, so default ±1e12 bounds cost no precision).
pub fn reflect(x: f64, lo: f64, hi: f64) -> f64 {
    if x >= lo && x <= hi {
        return x;
    }
    let w = hi - lo;
    let t = (x - lo).rem_euclid(2.0 * w);
    let r = if t > w { lo + (2.0 * w - t) } else { lo + t };
    r.clamp(lo, hi) // guards the last ulp of the modulo
}

/// Rounds `x` to `digits` significant decimal digits (SCONE evaluates rounded values).
pub fn round_significant(x: f64, digits: u32) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    // Going through the decimal text is exact about ties and never over/underflows.
    format!("{:.*e}", digits.saturating_sub(1) as usize, x)
        .parse()
        .unwrap_or(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reflection_is_a_triangle_wave() {
        assert_eq!(reflect(0.5, 0.0, 1.0), 0.5);
        assert_eq!(reflect(1.25, 0.0, 1.0), 0.75);
        assert_eq!(reflect(-0.25, 0.0, 1.0), 0.25);
        assert_eq!(reflect(2.25, 0.0, 1.0), 0.25);
        assert_eq!(reflect(-1.75, 0.0, 1.0), 0.25);
        assert_eq!(reflect(3.0, 0.0, 1.0), 1.0);
        for i in -1000..1000 {
            let r = reflect(i as f64 * 0.0137, -0.3, 0.2);
            assert!((-0.3..=0.2).contains(&r));
        }
        // Inside the ±1e12 default bounds nothing is touched.
        assert_eq!(reflect(1e-9 + 0.1, -1e12, 1e12), 1e-9 + 0.1);
    }

    #[test]
    fn rounding_to_significant_digits() {
        assert_eq!(round_significant(-0.0239230012345, 8), -0.023923001);
        assert_eq!(round_significant(123456789.0, 8), 123456790.0);
        assert_eq!(round_significant(0.0, 8), 0.0);
    }
}
