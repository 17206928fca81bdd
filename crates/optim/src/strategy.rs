//! Strategy constants of (μ/μ_w, λ)-CMA-ES: Hansen, "The CMA Evolution Strategy: A
//! Tutorial", arXiv:1604.00772 (2016), Table 1 and eqs. (49)–(53); checked against
//! pycma 4.5.0 (see `docs/peers-and-crates.md` §3.1).

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// Default population size λ = 4 + ⌊3 ln n⌋ (Table 1).
pub fn default_lambda(n: usize) -> usize {
    4 + (3.0 * (n.max(1) as f64).ln()).floor() as usize
}

/// All constants of one (n, λ, μ) configuration. Dimensionless unless noted.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Strategy {
    /// Search-space dimension (number of free parameters).
    pub n: usize,
    /// Population size λ (samples per generation).
    pub lambda: usize,
    /// Number of parents μ (positive recombination weights).
    pub mu: usize,
    /// λ recombination weights by rank: the first μ are positive and sum to 1; the
    /// rest are ≤ 0 (active CMA, eq. 53) or 0 when active CMA is off.
    pub weights: Vec<f64>,
    /// Variance-effective selection mass μ_eff = (Σw⁺)² / Σ(w⁺)².
    pub mu_eff: f64,
    /// Cumulation rate of the step-size path, c_σ = (μ_eff+2)/(n+μ_eff+3) (pycma's and
    /// SCONE's form; the tutorial writes n+μ_eff+5).
    pub c_sigma: f64,
    /// Step-size damping d_σ = 1 + 2 max(0, √((μ_eff−1)/(n+1)) − 1) + c_σ (eq. 55).
    pub d_sigma: f64,
    /// Cumulation rate of the rank-one path, c_c = (4+μ_eff/n)/(n+4+2μ_eff/n) (eq. 56).
    pub c_c: f64,
    /// Rank-one learning rate c₁ = 2/((n+1.3)² + μ_eff) (eq. 57).
    pub c_1: f64,
    /// Rank-μ learning rate c_μ = min(1−c₁, 2(¼+μ_eff+1/μ_eff−2)/((n+2)²+μ_eff)) (eq. 58).
    pub c_mu: f64,
    /// E‖N(0,I)‖ ≈ √n (1 − 1/(4n) + 1/(21n²)).
    pub chi_n: f64,
}

impl Strategy {
    /// Constants for dimension `n`, population `lambda` and `mu` parents; `active`
    /// turns on the negative weights of active CMA (Hansen's current default).
    pub fn new(n: usize, lambda: usize, mu: usize, active: bool) -> Result<Self> {
        if n == 0 {
            return Err(Error::Settings("no free parameter".into()));
        }
        if lambda < 2 {
            return Err(Error::Settings(format!(
                "lambda = {lambda}: need at least 2"
            )));
        }
        if mu == 0 || mu > lambda {
            return Err(Error::Settings(format!(
                "mu = {mu}: need 1 <= mu <= lambda = {lambda}"
            )));
        }
        let nf = n as f64;
        // Eq. (49): w'_i = ln((λ+1)/2) − ln i with μ = ⌊λ/2⌋; for another μ the
        // reference point moves to μ + ½ so that exactly μ weights are positive.
        let base = if mu == lambda / 2 {
            ((lambda as f64 + 1.0) / 2.0).ln()
        } else {
            (mu as f64 + 0.5).ln()
        };
        let raw: Vec<f64> = (1..=lambda)
            .map(|i| {
                if i <= mu {
                    base - (i as f64).ln()
                } else {
                    (base - (i as f64).ln()).min(0.0)
                }
            })
            .collect();
        let sum_pos: f64 = raw[..mu].iter().sum();
        let sum_pos_sq: f64 = raw[..mu].iter().map(|w| w * w).sum();
        let mu_eff = sum_pos * sum_pos / sum_pos_sq;
        let sum_neg: f64 = raw[mu..].iter().map(|w| -w).sum();
        let sum_neg_sq: f64 = raw[mu..].iter().map(|w| w * w).sum();

        let alpha_cov = 2.0;
        let c_c = (4.0 + mu_eff / nf) / (nf + 4.0 + 2.0 * mu_eff / nf);
        let c_sigma = (mu_eff + 2.0) / (nf + mu_eff + 3.0);
        let c_1 = alpha_cov / ((nf + 1.3).powi(2) + mu_eff);
        let c_mu = (1.0 - c_1).min(
            alpha_cov * (0.25 + mu_eff + 1.0 / mu_eff - 2.0)
                / ((nf + 2.0).powi(2) + alpha_cov * mu_eff / 2.0),
        );
        let d_sigma = 1.0 + 2.0 * (((mu_eff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + c_sigma;
        let chi_n = nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));

        let mut weights: Vec<f64> = raw[..mu].iter().map(|w| w / sum_pos).collect();
        if active && sum_neg > 0.0 {
            // Eq. (53): Σ|w⁻| = min(α_μ⁻, α_μeff⁻, α_posdef⁻).
            let mu_eff_neg = sum_neg * sum_neg / sum_neg_sq;
            let alpha_mu = 1.0 + c_1 / c_mu;
            let alpha_mu_eff = 1.0 + 2.0 * mu_eff_neg / (mu_eff + 2.0);
            let alpha_posdef = (1.0 - c_1 - c_mu) / (nf * c_mu);
            let scale = alpha_mu.min(alpha_mu_eff).min(alpha_posdef) / sum_neg;
            weights.extend(raw[mu..].iter().map(|w| w * scale));
        } else {
            weights.resize(lambda, 0.0);
        }
        Ok(Strategy {
            n,
            lambda,
            mu,
            weights,
            mu_eff,
            c_sigma,
            d_sigma,
            c_c,
            c_1,
            c_mu,
            chi_n,
        })
    }

    /// Generations between eigendecompositions, Hansen's lazy update
    /// 1/(10 n (c₁ + c_μ)) (tutorial §B.2, purecma), times `factor`; at least 1.
    pub fn eigen_gap(&self, factor: f64) -> f64 {
        (factor / (10.0 * self.n as f64 * (self.c_1 + self.c_mu))).max(1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn pycma_constants_at_n10() {
        // pycma 4.5.0 `es.sp` at n = 10 (peers-and-crates.md §3.1).
        assert_eq!(default_lambda(10), 10);
        let s = Strategy::new(10, 10, 5, true).unwrap();
        assert!(close(s.mu_eff, 3.167, 5e-4), "{}", s.mu_eff);
        assert!(close(s.c_c, 0.2950, 5e-5), "{}", s.c_c);
        assert!(close(s.c_1, 0.01528, 5e-6), "{}", s.c_1);
        assert!(close(s.c_mu, 0.02355, 5e-6), "{}", s.c_mu);
        assert!(close(s.c_sigma, 0.3196, 5e-5), "{}", s.c_sigma);
        assert!(close(s.d_sigma, 1.3196, 5e-5), "{}", s.d_sigma);
        let expect = [
            0.456, 0.271, 0.162, 0.085, 0.026, -0.080, -0.222, -0.345, -0.453, -0.550,
        ];
        for (w, e) in s.weights.iter().zip(expect) {
            assert!(close(*w, e, 6e-4), "{:?}", s.weights);
        }
        let pos: f64 = s.weights[..5].iter().sum();
        assert!(close(pos, 1.0, 1e-15));
    }

    #[test]
    fn lambda_sequence_and_odd_lambda() {
        // λ = 4 + ⌊3 ln n⌋ exactly.
        let got: Vec<usize> = [1, 2, 3, 5, 10, 20, 40, 100, 105]
            .iter()
            .map(|&n| default_lambda(n))
            .collect();
        assert_eq!(got, [4, 6, 7, 8, 10, 12, 15, 17, 17]);
        // Odd λ = 15: w_8 = ln 8 − ln 8 = 0, negatives from rank 9 on.
        let s = Strategy::new(40, 15, 7, true).unwrap();
        assert_eq!(s.weights[7], 0.0);
        assert!(s.weights[8] < 0.0);
        let passive = Strategy::new(40, 15, 7, false).unwrap();
        assert!(passive.weights[7..].iter().all(|&w| w == 0.0));
    }

    #[test]
    fn rejects_bad_sizes() {
        assert!(Strategy::new(0, 10, 5, true).is_err());
        assert!(Strategy::new(3, 1, 1, true).is_err());
        assert!(Strategy::new(3, 4, 5, true).is_err());
        assert!(Strategy::new(3, 4, 0, true).is_err());
    }
}
