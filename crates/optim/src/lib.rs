//! optim: CMA-ES and named parameter sets. Knows nothing about gait.

pub mod params;

pub use params::{parse_spec, AutoStd, ParInfo, Params, SearchPoint, Spec};
