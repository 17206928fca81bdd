//! Standard test functions (minimum 0), as in `docs/peers-and-crates.md` §3.4.

/// Σ x_i². Minimum 0 at x = 0.
pub fn sphere(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum()
}

/// Σ 10^{6 i/(n−1)} x_i²: axis-parallel ellipsoid with condition number 1e6. Minimum 0 at x = 0.
pub fn ellipsoid(x: &[f64]) -> f64 {
    let n = x.len();
    if n < 2 {
        return sphere(x);
    }
    x.iter()
        .enumerate()
        .map(|(i, v)| 1e6f64.powf(i as f64 / (n - 1) as f64) * v * v)
        .sum()
}

/// Σ 100 (x_{i+1} − x_i²)² + (1 − x_i)². Minimum 0 at x = 1.
pub fn rosenbrock(x: &[f64]) -> f64 {
    x.windows(2)
        .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_values() {
        assert_eq!(sphere(&[1.0, 2.0]), 5.0);
        assert_eq!(ellipsoid(&[1.0, 1.0]), 1.0 + 1e6);
        assert_eq!(rosenbrock(&[1.0; 5]), 0.0);
        assert_eq!(rosenbrock(&[0.0, 0.0]), 1.0);
    }
}
