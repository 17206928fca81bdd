//! optim: CMA-ES and named parameter sets. Knows nothing about gait.
//!
//! - [`params`]: SCONE's `mean~std<min,max>` parameters, [`Params`], [`SearchPoint`].
//! - [`compiled`]: a build's parameter requests resolved to indices once ([`Compiled`]).
//! - [`strategy`]: Hansen's default constants (λ, μ, weights, learning rates).
//! - [`cma`]: the (μ/μ_w, λ)-CMA-ES: [`Cma::ask`] / [`Cma::tell`], checkpoints, IPOP.
//! - [`bounds`]: reflection / resampling / clamping at the parameter bounds.
//! - [`stop`]: stop criteria and reasons, SCONE's `min_progress` trend.
//! - [`minimize`](mod@minimize): the population evaluated in parallel with rayon.
//! - [`par`]: SCONE `.par` files: read, write, seed a run.
//! - [`lstsq`](mod@lstsq): minimum-norm and bounded linear least squares (SVD).
//! - [`testfns`]: sphere, ellipsoid, Rosenbrock.
//! - [`bench`](mod@bench): update cost and throughput figures for `cpg-walk bench`.
//! - [`error`]: the crate's [`Error`].
//!
//! ```
//! use optim::{Cma, CmaSettings, ParInfo, StopSettings};
//! let infos: Vec<ParInfo> = (0..3)
//!     .map(|i| ParInfo { name: format!("x{i}"), mean: 1.0, std: 0.5, min: -2.0, max: 2.0 })
//!     .collect();
//! let stop = StopSettings { target_fitness: Some(1e-10), ..StopSettings::default() };
//! let mut cma = Cma::new(&infos, CmaSettings { lambda: Some(10), seed: 1, stop, ..Default::default() })?;
//! while !cma.is_stopped() {
//!     // Evaluate `evaluated` (in bounds); here sequentially, `minimize` uses rayon.
//!     let f: Vec<f64> = cma.ask().iter().map(|c| optim::testfns::sphere(&c.evaluated)).collect();
//!     cma.tell(&f)?;
//! }
//! assert!(cma.best().unwrap().fitness <= 1e-10);
//! # Ok::<(), optim::Error>(())
//! ```

pub mod bench;
pub mod bounds;
pub mod cma;
pub mod compiled;
pub mod error;
pub mod lstsq;
pub mod minimize;
pub mod par;
pub mod params;
pub mod stop;
pub mod strategy;
pub mod testfns;

pub use bounds::BoundaryHandling;
pub use cma::{Best, Candidate, Cma, CmaSettings, GenerationReport, Ipop, RestartRecord};
pub use compiled::{Compiled, CompiledPoint, Compiler};
pub use error::{Error, Result};
pub use minimize::{evaluate_population, evaluate_population_with, minimize, MinimizeResult};
pub use par::{
    apply_par, matches_pattern, ParApplied, ParEntry, ParFile, ParInit, ParMatch, ParSource,
    ParWarning,
};
pub use params::{parse_spec, AutoStd, ParInfo, Params, Request, SearchPoint, Spec};
pub use stop::{Progress, StopReason, StopSettings};
pub use strategy::Strategy;
