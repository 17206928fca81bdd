//! (μ/μ_w, λ)-CMA-ES over a named parameter set, driven by ask/tell.
//!
//! Equation numbers refer to Hansen, "The CMA Evolution Strategy: A Tutorial",
//! arXiv:1604.00772 (2016). SCONE's variant (σ₀ and C₀ from the parameter stds,
//! reflection at the bounds) is `docs/scone-semantics.md` §4.
//!
//! Determinism: all random numbers are drawn in [`Cma::ask`] on the calling thread
//! from one ChaCha20 stream, and every reduction in [`Cma::tell`] runs in a fixed
//! order, so results do not depend on how (or on how many threads) the caller
//! evaluates a population. The whole state, generator included, is serde data:
//! a checkpoint reloaded continues bit-identically.

use crate::bounds::{reflect, round_significant, BoundaryHandling};
use crate::error::{write_atomic, Error, Result};
use crate::params::ParInfo;
use crate::stop::{self, Progress, StopReason, StopSettings};
use crate::strategy::{default_lambda, Strategy};
use nalgebra::{DMatrix, DVector, SymmetricEigen};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha20Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::path::Path;

/// Version of the checkpoint layout written by [`Cma::save_checkpoint`].
pub const CHECKPOINT_FORMAT: u32 = 1;

/// IPOP restarts (Auger & Hansen, CEC 2005): after a local stop criterion the search
/// restarts from the initial mean and σ₀ with a larger population.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Ipop {
    /// How many restarts at most.
    pub max_restarts: usize,
    /// Factor on λ per restart (dimensionless, > 1; IPOP uses 2).
    pub increase: f64,
}

impl Default for Ipop {
    fn default() -> Self {
        Ipop {
            max_restarts: 9,
            increase: 2.0,
        }
    }
}

/// Settings of one run; every field has a documented default ([`CmaSettings::default`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CmaSettings {
    /// Population size λ. Default `None`: 4 + ⌊3 ln n⌋. The study uses 10.
    pub lambda: Option<usize>,
    /// Number of parents μ. Default `None`: ⌊λ/2⌋.
    pub mu: Option<usize>,
    /// Seed of the ChaCha20 generator. Default 123 (SCONE's `random_seed`).
    pub seed: u64,
    /// Active CMA (negative weights, eq. 53; Hansen's and pycma's default). Default true.
    pub active: bool,
    /// What happens to samples outside the bounds. Default [`BoundaryHandling::Reflect`].
    pub boundary: BoundaryHandling,
    /// Round evaluated values to this many significant digits (SCONE uses 8, so that
    /// a written `.par` replays exactly). Default `None`.
    pub round_digits: Option<u32>,
    /// Flat-fitness escape of c-cmaes/SCONE: if the best and the ⌊λ/2⌋-th fitness are
    /// equal, σ ← σ·exp(0.2 + c_σ/d_σ) (applied after the update). Default true.
    pub flat_fitness_escape: bool,
    /// Multiplies Hansen's lazy eigendecomposition gap 1/(10 n (c₁+c_μ)) generations.
    /// Default 1.0; larger trades accuracy of B, D for speed.
    pub eigen_lazy_factor: f64,
    /// Stop criteria.
    pub stop: StopSettings,
    /// IPOP restarts. Default `None`.
    pub ipop: Option<Ipop>,
}

impl Default for CmaSettings {
    fn default() -> Self {
        CmaSettings {
            lambda: None,
            mu: None,
            seed: 123,
            active: true,
            boundary: BoundaryHandling::Reflect,
            round_digits: None,
            flat_fitness_escape: true,
            eigen_lazy_factor: 1.0,
            stop: StopSettings::default(),
            ipop: None,
        }
    }
}

/// One sample of a generation. Vectors have one entry per [`ParInfo`] of the run
/// (fixed parameters, std = 0, sit at their mean), in the units of each parameter.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Candidate {
    /// The point to evaluate: inside the bounds (and rounded, if asked).
    pub evaluated: Vec<f64>,
    /// The CMA sample m + σ·y that enters the update (outside the bounds when reflected).
    pub sample: Vec<f64>,
    /// y = (x − m)/σ over the free parameters.
    y: DVector<f64>,
    /// z ~ N(0, I) with y = B·(D∘z), so C^{-½}·y = B·z.
    z: DVector<f64>,
}

/// The best evaluation so far.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Best {
    /// Its fitness (lower is better; failures score `f64::MAX`).
    pub fitness: f64,
    /// The evaluated point, one value per [`ParInfo`].
    pub point: Vec<f64>,
    /// 0-based index of the generation that produced it.
    pub generation: u64,
}

/// Summary of the last told generation: what SCONE writes into history.txt and `.par` files.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GenerationReport {
    /// 0-based index of the generation (over all restarts).
    pub generation: u64,
    /// Best fitness of this generation.
    pub best_fitness: f64,
    /// Median fitness of this generation (mean of the two middle ones for even λ).
    pub median_fitness: f64,
    /// Worst fitness of this generation.
    pub worst_fitness: f64,
    /// Evaluated point of this generation's best, one value per [`ParInfo`].
    pub best: Vec<f64>,
    /// Distribution mean that produced the generation (before the update), mapped
    /// into the bounds; fixed parameters at their value.
    pub mean: Vec<f64>,
    /// Per-parameter std σ√C_ii of that distribution (0 for fixed parameters).
    pub std: Vec<f64>,
    /// Step size σ of that distribution (dimensionless multiplier of √C).
    pub sigma: f64,
    /// Evaluations of this generation that failed (non-finite fitness).
    pub failures: usize,
}

/// One IPOP restart.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RestartRecord {
    /// Generations completed before the restart (over all restarts).
    pub generation: u64,
    /// Evaluations done before the restart.
    pub evaluations: u64,
    /// The local criteria that ended the previous search.
    pub reasons: Vec<StopReason>,
    /// Population size λ after the restart.
    pub lambda: usize,
}

/// Work buffers, not part of the state.
#[derive(Clone, Debug)]
struct Scratch {
    order: Vec<usize>,
    fit: Vec<f64>,
    med: Vec<f64>,
    inner: Vec<f64>,
    u: DVector<f64>,
    v: DVector<f64>,
}

impl Scratch {
    fn size(&mut self, n: usize) {
        if self.u.len() != n {
            self.u = DVector::zeros(n);
            self.v = DVector::zeros(n);
        }
    }
}

impl Default for Scratch {
    fn default() -> Self {
        Scratch {
            order: Vec::new(),
            fit: Vec::new(),
            med: Vec::new(),
            inner: Vec::new(),
            u: DVector::zeros(0),
            v: DVector::zeros(0),
        }
    }
}

/// A CMA-ES run: distribution, paths, generator, bookkeeping. See the module docs.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Cma {
    format: u32,
    settings: CmaSettings,
    infos: Vec<ParInfo>,
    /// Indices into `infos` of the free parameters (std > 0).
    free: Vec<usize>,
    lo: DVector<f64>,
    hi: DVector<f64>,
    x0: DVector<f64>,
    sigma0: f64,
    c0: DVector<f64>,
    strat: Strategy,
    mean: DVector<f64>,
    sigma: f64,
    /// Covariance C; only the lower triangle is kept up to date.
    c: DMatrix<f64>,
    /// Eigenvectors B of C (columns) and square roots D of its eigenvalues, C = B D² Bᵀ.
    b: DMatrix<f64>,
    d: DVector<f64>,
    p_sigma: DVector<f64>,
    p_c: DVector<f64>,
    /// Restart-local generation counter g (1-based after a tell), and that of the last decomposition.
    restart_generation: u64,
    eigen_generation: u64,
    eigen_count: u64,
    total_generations: u64,
    evaluations: u64,
    rng: ChaCha20Rng,
    pop: Vec<Candidate>,
    asked: bool,
    best: Option<Best>,
    last: Option<GenerationReport>,
    window: VecDeque<f64>,
    progress: Option<Progress>,
    restarts: Vec<RestartRecord>,
    stop: Vec<StopReason>,
    #[serde(skip)]
    scratch: Scratch,
}

impl Cma {
    /// A run over `infos`: parameters with std > 0 are free, those with std = 0 stay
    /// at their mean. σ₀ = RMS of the free stds and C₀ = diag((s_i/σ₀)²), so that
    /// σ₀√C_ii = s_i (SCONE, §4.2); the mean starts at the parameter means.
    pub fn new(infos: &[ParInfo], settings: CmaSettings) -> Result<Self> {
        for p in infos {
            let bad = |m: &str| Err(Error::Settings(format!("parameter `{}`: {m}", p.name)));
            if ![p.mean, p.std, p.min, p.max].iter().all(|v| v.is_finite()) {
                return bad("mean, std and bounds must be finite (unbounded is ±1e12, `params::DEFAULT_BOUND`)");
            }
            if p.std < 0.0 {
                return bad("std must be >= 0");
            }
            if p.min > p.max || (p.std > 0.0 && p.min == p.max) {
                return bad("min must be below max");
            }
            if p.mean < p.min || p.mean > p.max {
                return bad("mean lies outside the bounds");
            }
        }
        if !(settings.eigen_lazy_factor.is_finite() && settings.eigen_lazy_factor > 0.0) {
            return Err(Error::Settings("eigen_lazy_factor must be > 0".into()));
        }
        if let Some(ip) = &settings.ipop {
            if !(ip.increase.is_finite() && ip.increase > 1.0) {
                return Err(Error::Settings("ipop.increase must be > 1".into()));
            }
        }
        if let BoundaryHandling::Resample { max_tries } = settings.boundary {
            if max_tries == 0 {
                return Err(Error::Settings("resample max_tries must be >= 1".into()));
            }
        }
        let free: Vec<usize> = (0..infos.len()).filter(|&i| infos[i].std > 0.0).collect();
        let n = free.len();
        let lambda = settings.lambda.unwrap_or_else(|| default_lambda(n));
        let mu = settings.mu.unwrap_or(lambda / 2);
        let strat = Strategy::new(n, lambda, mu, settings.active)?;
        let col = |f: &dyn Fn(&ParInfo) -> f64| {
            DVector::from_iterator(n, free.iter().map(|&i| f(&infos[i])))
        };
        let x0 = col(&|p| p.mean);
        let stds = col(&|p| p.std);
        let sigma0 = (stds.norm_squared() / n as f64).sqrt();
        let c0 = stds.map(|s| (s / sigma0).powi(2));
        let mut cma = Cma {
            format: CHECKPOINT_FORMAT,
            lo: col(&|p| p.min),
            hi: col(&|p| p.max),
            infos: infos.to_vec(),
            free,
            sigma0,
            strat,
            mean: x0.clone(),
            sigma: sigma0,
            c: DMatrix::from_diagonal(&c0),
            b: DMatrix::identity(n, n),
            d: c0.map(f64::sqrt),
            x0,
            c0,
            p_sigma: DVector::zeros(n),
            p_c: DVector::zeros(n),
            restart_generation: 0,
            eigen_generation: 0,
            eigen_count: 0,
            total_generations: 0,
            evaluations: 0,
            rng: ChaCha20Rng::seed_from_u64(settings.seed),
            pop: Vec::new(),
            asked: false,
            best: None,
            last: None,
            window: VecDeque::new(),
            progress: None,
            restarts: Vec::new(),
            stop: Vec::new(),
            scratch: Scratch::default(),
            settings,
        };
        cma.reset_distribution();
        Ok(cma)
    }

    /// Samples a generation (or returns the pending one if `ask` was already called
    /// without `tell`). Evaluate `candidate.evaluated`; the order of the fitness
    /// values passed to [`Cma::tell`] is the order of this slice.
    pub fn ask(&mut self) -> &[Candidate] {
        if self.asked {
            return &self.pop;
        }
        let n = self.strat.n;
        let full = self.infos.len();
        let lambda = self.strat.lambda;
        if self.pop.len() != lambda || self.pop.first().is_some_and(|c| c.y.len() != n) {
            let fixed: Vec<f64> = self.infos.iter().map(|p| p.mean).collect();
            self.pop = (0..lambda)
                .map(|_| Candidate {
                    evaluated: fixed.clone(),
                    sample: fixed.clone(),
                    y: DVector::zeros(n),
                    z: DVector::zeros(n),
                })
                .collect();
        }
        debug_assert!(self.pop.iter().all(|c| c.evaluated.len() == full));
        let s = &mut self.scratch;
        s.size(n);
        for cand in &mut self.pop {
            // x = m + σ·B·(D∘z), z ~ N(0, I)  (eqs. 38–40).
            let mut tries = 0;
            loop {
                for zi in cand.z.iter_mut() {
                    *zi = self.rng.sample(StandardNormal);
                }
                s.u.copy_from(&cand.z);
                s.u.component_mul_assign(&self.d);
                cand.y.gemv(1.0, &self.b, &s.u, 0.0);
                s.v.copy_from(&self.mean);
                s.v.axpy(self.sigma, &cand.y, 1.0);
                let inside =
                    s.v.iter()
                        .zip(self.lo.iter().zip(self.hi.iter()))
                        .all(|(x, (l, h))| x >= l && x <= h);
                tries += 1;
                match self.settings.boundary {
                    BoundaryHandling::Resample { max_tries } if !inside && tries < max_tries => {
                        continue
                    }
                    _ => break,
                }
            }
            // The evaluated point is repaired (reflected or clamped); the update always
            // sees the Gaussian sample itself. (SCONE lets a clamped point overwrite the
            // sample; that collapses C along a bound and makes σ diverge when the optimum
            // lies on it, see the bound test.)
            let reflect_mode = self.settings.boundary == BoundaryHandling::Reflect;
            for (j, &i) in self.free.iter().enumerate() {
                let x = s.v[j];
                cand.sample[i] = x;
                let mut e = if reflect_mode {
                    reflect(x, self.lo[j], self.hi[j])
                } else {
                    x.clamp(self.lo[j], self.hi[j])
                };
                if let Some(digits) = self.settings.round_digits {
                    e = round_significant(e, digits).clamp(self.lo[j], self.hi[j]);
                }
                cand.evaluated[i] = e;
            }
        }
        self.asked = true;
        &self.pop
    }

    /// Updates the distribution with one fitness per candidate of the last [`Cma::ask`]
    /// (lower is better). A non-finite value counts as a failed evaluation and scores
    /// `f64::MAX`. Then checks the stop criteria (and restarts, with IPOP).
    pub fn tell(&mut self, fitness: &[f64]) -> Result<()> {
        if !self.asked {
            return Err(Error::Usage("tell without a pending ask".into()));
        }
        let lambda = self.strat.lambda;
        if fitness.len() != lambda {
            return Err(Error::Usage(format!(
                "{} fitness values for a population of {lambda}",
                fitness.len()
            )));
        }
        let n = self.strat.n;
        let nf = n as f64;
        // The distribution that produced this generation, for the report.
        let mean_mapped = self.mean_in_bounds();
        let std = self.std();
        let st = &self.strat;
        let s = &mut self.scratch;
        s.size(n); // scratch is not serialized: size it after a resume

        // Rank: ascending fitness, ties by index (a total, thread-independent order).
        s.fit.clear();
        s.fit.extend(
            fitness
                .iter()
                .map(|&f| if f.is_finite() { f } else { f64::MAX }),
        );
        let failures = fitness.iter().filter(|f| !f.is_finite()).count();
        s.order.clear();
        s.order.extend(0..lambda);
        let fit = &s.fit;
        s.order
            .sort_by(|&a, &b| fit[a].total_cmp(&fit[b]).then(a.cmp(&b)));
        let f_best = s.fit[s.order[0]];
        let f_worst = s.fit[s.order[lambda - 1]];
        s.med.clear();
        s.med.extend_from_slice(&s.fit);
        let f_median = stop::median_in_place(&mut s.med);
        let gen_index = self.total_generations;
        self.evaluations += lambda as u64;
        self.restart_generation += 1;
        self.total_generations += 1;

        // Report the generation with the distribution that produced it.
        let best_cand = &self.pop[s.order[0]];
        match &mut self.last {
            Some(r) => {
                r.generation = gen_index;
                r.best_fitness = f_best;
                r.median_fitness = f_median;
                r.worst_fitness = f_worst;
                r.best.clone_from(&best_cand.evaluated);
                r.mean = mean_mapped;
                r.std = std;
                r.sigma = self.sigma;
                r.failures = failures;
            }
            None => {
                self.last = Some(GenerationReport {
                    generation: gen_index,
                    best_fitness: f_best,
                    median_fitness: f_median,
                    worst_fitness: f_worst,
                    best: best_cand.evaluated.clone(),
                    mean: mean_mapped,
                    std,
                    sigma: self.sigma,
                    failures,
                })
            }
        }
        if self.best.as_ref().is_none_or(|b| f_best < b.fitness) {
            self.best = Some(Best {
                fitness: f_best,
                point: best_cand.evaluated.clone(),
                generation: gen_index,
            });
        }

        // Recombination (eq. 41, c_m = 1): v = y_w = Σ_{i≤μ} w_i y_{i:λ}; u = Σ w_i z_{i:λ}.
        let s = &mut self.scratch;
        s.u.fill(0.0);
        s.v.fill(0.0);
        for r in 0..st.mu {
            let cand = &self.pop[s.order[r]];
            s.v.axpy(st.weights[r], &cand.y, 1.0);
            s.u.axpy(st.weights[r], &cand.z, 1.0);
        }
        self.mean.axpy(self.sigma, &s.v, 1.0);

        // Step-size path (eq. 43): p_σ ← (1−c_σ)p_σ + √(c_σ(2−c_σ)μ_eff)·C^{-½}y_w, C^{-½}y_w = B·u.
        let cs = st.c_sigma;
        self.p_sigma.gemv(
            (cs * (2.0 - cs) * st.mu_eff).sqrt(),
            &self.b,
            &s.u,
            1.0 - cs,
        );
        let ps_norm = self.p_sigma.norm();
        // h_σ stall of the rank-one path (tutorial, after eq. 45).
        let g = self.restart_generation as f64;
        let h_sigma =
            ps_norm / (1.0 - (1.0 - cs).powf(2.0 * g)).sqrt() < (1.4 + 2.0 / (nf + 1.0)) * st.chi_n;
        // Covariance path (eq. 45).
        let cc = st.c_c;
        let hs = if h_sigma { 1.0 } else { 0.0 };
        self.p_c
            .axpy(hs * (cc * (2.0 - cc) * st.mu_eff).sqrt(), &s.v, 1.0 - cc);

        // Covariance (eq. 47 with active weights, eq. 46): C ← (1 + c₁δ(h_σ) − c₁ − c_μΣw)C
        //   + c₁ p_c p_cᵀ + c_μ Σ w°_i y_i y_iᵀ, w°_i = w_i · (n/‖C^{-½}y_i‖² if w_i < 0).
        let delta = (1.0 - hs) * cc * (2.0 - cc);
        let sum_w: f64 = st.weights.iter().sum();
        let decay = 1.0 + st.c_1 * delta - st.c_1 - st.c_mu * sum_w;
        self.c.syger(st.c_1, &self.p_c, &self.p_c, decay);
        for r in 0..lambda {
            let w = st.weights[r];
            if w == 0.0 {
                continue;
            }
            let cand = &self.pop[s.order[r]];
            let w_o = if w > 0.0 {
                w
            } else {
                let z2 = cand.z.norm_squared();
                if z2 > 0.0 {
                    w * nf / z2
                } else {
                    continue;
                }
            };
            self.c.syger(st.c_mu * w_o, &cand.y, &cand.y, 1.0);
        }

        // Step size (eq. 44).
        self.sigma *= ((cs / st.d_sigma) * (ps_norm / st.chi_n - 1.0)).exp();
        if self.settings.flat_fitness_escape
            && f_best == self.scratch.fit[self.scratch.order[lambda / 2]]
        {
            self.sigma *= (0.2 + cs / st.d_sigma).exp();
        }

        // Lazy eigendecomposition (tutorial §B.2).
        let mut reasons = Vec::new();
        if (self.restart_generation - self.eigen_generation) as f64
            >= self.strat.eigen_gap(self.settings.eigen_lazy_factor)
        {
            if let Err(condition) = self.decompose() {
                reasons.push(StopReason::ConditionCov { condition });
            }
        }

        self.check_stop(f_best, f_worst, failures, &mut reasons);
        self.asked = false;
        if !reasons.is_empty() {
            let restart = reasons.iter().all(StopReason::is_local)
                && self
                    .settings
                    .ipop
                    .as_ref()
                    .is_some_and(|ip| self.restarts.len() < ip.max_restarts);
            if restart {
                self.restart(reasons)?;
            } else {
                self.stop = reasons;
            }
        }
        Ok(())
    }

    /// C = B·D²·Bᵀ from the lower triangle of C. On a non-finite or degenerate C,
    /// returns the condition number to report (B and D are then left unchanged).
    fn decompose(&mut self) -> std::result::Result<(), f64> {
        let n = self.strat.n;
        let mut full = self.c.clone();
        full.fill_upper_triangle_with_lower_triangle();
        if !full.iter().all(|v| v.is_finite()) {
            return Err(f64::MAX);
        }
        let eig = SymmetricEigen::try_new(full, f64::EPSILON, 1000 * n.max(10)).ok_or(f64::MAX)?;
        let e_max = eig.eigenvalues.max();
        if e_max.is_nan() || e_max <= 0.0 {
            return Err(f64::MAX);
        }
        self.b = eig.eigenvectors;
        for (d, &e) in self.d.iter_mut().zip(eig.eigenvalues.iter()) {
            *d = e.max(e_max * 1e-20).sqrt();
        }
        self.eigen_generation = self.restart_generation;
        self.eigen_count += 1;
        Ok(())
    }

    fn check_stop(
        &mut self,
        f_best: f64,
        f_worst: f64,
        failures: usize,
        reasons: &mut Vec<StopReason>,
    ) {
        let st = &self.settings.stop;
        // SCONE's order (§4.4), then pycma's tolerances.
        if st.max_failures.is_some_and(|m| failures > m) {
            reasons.push(StopReason::TooManyFailures { failures });
        }
        if let Some(eps) = st.flat_fitness_epsilon {
            let range = f_worst - f_best;
            if range < eps {
                reasons.push(StopReason::FlatFitness { range });
            }
        }
        if st
            .max_generations
            .is_some_and(|m| self.total_generations >= m)
        {
            reasons.push(StopReason::MaxGenerations);
        }
        if st.max_evaluations.is_some_and(|m| self.evaluations >= m) {
            reasons.push(StopReason::MaxEvaluations);
        }
        if let Some(min_progress) = st.min_progress {
            let w = st.min_progress_samples.max(2);
            self.window.push_back(f_best);
            while self.window.len() > w {
                self.window.pop_front();
            }
            if self.window.len() == w {
                let p = stop::progress(
                    self.window.make_contiguous(),
                    &mut self.scratch.med,
                    &mut self.scratch.inner,
                );
                self.progress = Some(p);
                if p.progress < min_progress {
                    reasons.push(StopReason::MinProgress {
                        progress: p.progress,
                    });
                }
            }
        }
        if let (Some(t), Some(b)) = (st.target_fitness, &self.best) {
            if b.fitness <= t {
                reasons.push(StopReason::TargetFitness);
            }
        }
        if let Some(tol) = st.tol_x {
            let small = (0..self.strat.n)
                .all(|j| self.sigma * self.c[(j, j)].sqrt().max(self.p_c[j].abs()) < tol);
            if small {
                reasons.push(StopReason::TolX);
            }
        }
        if let Some(max_cond) = st.max_condition {
            let condition = (self.d.max() / self.d.min()).powi(2);
            if condition > max_cond
                && !reasons
                    .iter()
                    .any(|r| matches!(r, StopReason::ConditionCov { .. }))
            {
                reasons.push(StopReason::ConditionCov { condition });
            }
        }
    }

    /// IPOP: a new search from the initial mean and σ₀ with λ ← ⌈λ·increase⌉.
    fn restart(&mut self, reasons: Vec<StopReason>) -> Result<()> {
        let increase = self.settings.ipop.as_ref().map_or(2.0, |ip| ip.increase);
        let lambda = (self.strat.lambda as f64 * increase).ceil() as usize;
        let mu = match self.settings.mu {
            None => lambda / 2,
            Some(_) => ((self.strat.mu * lambda) as f64 / self.strat.lambda as f64)
                .round()
                .max(1.0) as usize,
        };
        self.strat = Strategy::new(self.strat.n, lambda, mu, self.settings.active)?;
        self.restarts.push(RestartRecord {
            generation: self.total_generations,
            evaluations: self.evaluations,
            reasons,
            lambda,
        });
        self.reset_distribution();
        Ok(())
    }

    fn reset_distribution(&mut self) {
        let n = self.strat.n;
        self.mean.copy_from(&self.x0);
        self.sigma = self.sigma0;
        self.c = DMatrix::from_diagonal(&self.c0);
        self.b = DMatrix::identity(n, n);
        self.d = self.c0.map(f64::sqrt);
        self.p_sigma.fill(0.0);
        self.p_c.fill(0.0);
        self.restart_generation = 0;
        self.eigen_generation = 0;
        self.window.clear();
        self.progress = None;
        self.asked = false;
    }

    /// Marks the run as stopped by the caller ([`StopReason::Aborted`]).
    pub fn abort(&mut self) {
        self.stop.push(StopReason::Aborted);
    }

    /// Writes the whole state (generator included) as JSON, atomically (temp file + rename).
    pub fn save_checkpoint(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        let json = serde_json::to_vec(self).map_err(|e| Error::Checkpoint {
            path: path.to_path_buf(),
            msg: e.to_string(),
        })?;
        write_atomic(path, &json)
    }

    /// Reads a state written by [`Cma::save_checkpoint`]; the run continues exactly
    /// as the uninterrupted one would have.
    pub fn load_checkpoint(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let bad = |msg: String| Error::Checkpoint {
            path: path.to_path_buf(),
            msg,
        };
        let bytes = std::fs::read(path).map_err(crate::error::io(path))?;
        let cma: Cma = serde_json::from_slice(&bytes).map_err(|e| bad(e.to_string()))?;
        if cma.format != CHECKPOINT_FORMAT {
            return Err(bad(format!(
                "format {} (this build reads {CHECKPOINT_FORMAT})",
                cma.format
            )));
        }
        cma.check_shapes().map_err(bad)?;
        Ok(cma)
    }

    fn check_shapes(&self) -> std::result::Result<(), String> {
        let n = self.strat.n;
        let full = self.infos.len();
        let vec_ok = [
            &self.lo,
            &self.hi,
            &self.x0,
            &self.c0,
            &self.mean,
            &self.d,
            &self.p_sigma,
            &self.p_c,
        ]
        .iter()
        .all(|v| v.len() == n);
        let mat_ok = self.c.shape() == (n, n) && self.b.shape() == (n, n);
        let free_ok = self.free.len() == n && self.free.iter().all(|&i| i < full);
        let pop_ok = self.pop.iter().all(|c| {
            c.evaluated.len() == full && c.sample.len() == full && c.y.len() == n && c.z.len() == n
        }) && (!self.asked || self.pop.len() == self.strat.lambda);
        let strat_ok = self.strat.weights.len() == self.strat.lambda;
        if vec_ok && mat_ok && free_ok && pop_ok && strat_ok {
            Ok(())
        } else {
            Err("inconsistent dimensions".into())
        }
    }

    /// The parameters of the run, in order (fixed ones have std = 0).
    pub fn infos(&self) -> &[ParInfo] {
        &self.infos
    }
    /// Indices into [`Cma::infos`] of the free parameters.
    pub fn free_indices(&self) -> &[usize] {
        &self.free
    }
    /// The settings the run was built with.
    pub fn settings(&self) -> &CmaSettings {
        &self.settings
    }
    /// The strategy constants in use (they change with IPOP restarts).
    pub fn strategy(&self) -> &Strategy {
        &self.strat
    }
    /// Population size λ of the next generation.
    pub fn lambda(&self) -> usize {
        self.strat.lambda
    }
    /// Generations completed (over all restarts).
    pub fn generation(&self) -> u64 {
        self.total_generations
    }
    /// Objective evaluations told so far.
    pub fn evaluations(&self) -> u64 {
        self.evaluations
    }
    /// Step size σ (dimensionless; σ√C_ii is the std of parameter i).
    pub fn sigma(&self) -> f64 {
        self.sigma
    }
    /// Initial step size σ₀ = RMS of the parameter stds.
    pub fn sigma0(&self) -> f64 {
        self.sigma0
    }
    /// Eigendecompositions done so far.
    pub fn eigen_count(&self) -> u64 {
        self.eigen_count
    }
    /// Condition number of C as of the last eigendecomposition (max/min eigenvalue).
    pub fn condition(&self) -> f64 {
        (self.d.max() / self.d.min()).powi(2)
    }
    /// Current distribution mean, one value per parameter (free ones may lie outside the bounds).
    pub fn mean(&self) -> Vec<f64> {
        self.full_from(|j| self.mean[j])
    }
    /// Current mean mapped into the bounds (reflected, or clamped), as SCONE writes it.
    pub fn mean_in_bounds(&self) -> Vec<f64> {
        let reflect_mode = self.settings.boundary == BoundaryHandling::Reflect;
        self.full_from(|j| {
            let (x, l, h) = (self.mean[j], self.lo[j], self.hi[j]);
            if reflect_mode {
                reflect(x, l, h)
            } else {
                x.clamp(l, h)
            }
        })
    }
    /// Current per-parameter std σ√C_ii (0 for fixed parameters), in parameter units.
    pub fn std(&self) -> Vec<f64> {
        let mut v = self.full_from(|j| self.sigma * self.c[(j, j)].sqrt());
        for (i, p) in self.infos.iter().enumerate() {
            if p.std == 0.0 {
                v[i] = 0.0;
            }
        }
        v
    }
    /// The best evaluation so far.
    pub fn best(&self) -> Option<&Best> {
        self.best.as_ref()
    }
    /// Summary of the last told generation.
    pub fn last_generation(&self) -> Option<&GenerationReport> {
        self.last.as_ref()
    }
    /// SCONE's trend of the generation-best fitness (once the progress window is full).
    pub fn progress(&self) -> Option<&Progress> {
        self.progress.as_ref()
    }
    /// IPOP restarts so far.
    pub fn restarts(&self) -> &[RestartRecord] {
        &self.restarts
    }
    /// The first reason the run stopped, if it did.
    pub fn stop_reason(&self) -> Option<&StopReason> {
        self.stop.first()
    }
    /// All criteria that fired at the stop (empty while running).
    pub fn stop_reasons(&self) -> &[StopReason] {
        &self.stop
    }
    /// True once a stop criterion fired (and no restart followed).
    pub fn is_stopped(&self) -> bool {
        !self.stop.is_empty()
    }

    fn full_from(&self, f: impl Fn(usize) -> f64) -> Vec<f64> {
        let mut v: Vec<f64> = self.infos.iter().map(|p| p.mean).collect();
        for (j, &i) in self.free.iter().enumerate() {
            v[i] = f(j);
        }
        v
    }

    /// One eigendecomposition of the current C, for benchmarks; does not change the state.
    pub(crate) fn eigen_once(&self) -> f64 {
        let mut full = self.c.clone();
        full.fill_upper_triangle_with_lower_triangle();
        SymmetricEigen::new(full).eigenvalues[0]
    }
}
