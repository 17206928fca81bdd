//! Simbody's `SemiExplicitEuler2Integrator` (SCONE `ModelOpenSim4`'s default integrator) on
//! the engine's evaluation, for `.osim` models ([`crate::Integrator::SemiExplicitEuler2`]).
//!
//! As Simbody (`SemiExplicitEuler2Integrator.cpp`, `attemptDAEStep`): one semi-explicit Euler
//! step of h (u += h u̇₀, q += h u, z += h ż₀) against two of h/2 (the second from the
//! evaluation at t + h/2); the two half steps are kept, their difference is the error
//! (order 2). The error norm (`IntegratorRep.h`, `calcErrorNorm`) is the largest of three
//! weighted RMS norms: over q (unit weights, N = I for planar joints), over u and over z
//! (the muscle states), each entry scaled by 1/|y₀| where |y₀| > 1 (`calcRelativeScaling`
//! at the step's start). The step size follows `AbstractIntegratorRep::adjustStepSize`
//! (safety 0.9, shrink ≥ 0.1× and ≤ 0.9× on failure, growth ≤ 5× and only beyond 1.2×, no
//! growth after a step cut short by the report time) and `takeOneStep`'s choice of the step
//! end (the control step's end when within 0.95…1.001 of a step).

use crate::step::{
    forward_dynamics, integrate, integrate_from, next_attempt, stage_outputs, Rates, StepError,
};
use crate::{Data, Model, State, VecN};
use std::sync::atomic::AtomicBool;

/// Simbody's `calcRelativeScaling` with unit weights: 1/|y| where |y| > 1, else 1.
#[inline(always)]
fn scale(y0: f64) -> f64 {
    let a = y0.abs();
    if a > 1.0 {
        1.0 / a
    } else {
        1.0
    }
}

/// The error norm of (two half steps `s1`) − (one step `big`) from `s0`.
#[inline(always)]
fn error_norm(model: &Model, s0: &State, s1: &State, big: &State) -> f64 {
    let n = model.dofs.len();
    let (mut eq, mut eu) = (0.0, 0.0);
    for i in 0..n {
        eq += (s1.q[i] - big.q[i]).powi(2);
        eu += ((s1.qd[i] - big.qd[i]) * scale(s0.qd[i])).powi(2);
    }
    let nm = model.num_muscles();
    let mut ez = 0.0;
    for m in 0..nm {
        let (a0, a1, ab) = (&s0.muscles[m], &s1.muscles[m], &big.muscles[m]);
        ez += ((a1.activation - ab.activation) * scale(a0.activation)).powi(2);
        ez += ((a1.fiber_length - ab.fiber_length) * scale(a0.fiber_length)).powi(2);
    }
    let rms = |sum: f64, k: usize| if k > 0 { (sum / k as f64).sqrt() } else { 0.0 };
    let e = rms(eq, n).max(rms(eu, n)).max(rms(ez, 2 * nm));
    if e.is_nan() {
        f64::INFINITY
    } else {
        e
    }
}

/// Simbody's `adjustStepSize` for an error of order 2: the next step size, and whether the
/// step succeeded (the new step is not smaller).
#[inline(always)]
fn adjust_step(h: f64, err: f64, accuracy: f64, limited: bool, max_step: f64) -> (f64, bool) {
    const SAFETY: f64 = 0.9;
    const MIN_SHRINK: f64 = 0.1;
    const MAX_GROW: f64 = 5.0;
    let mut new = if !err.is_finite() {
        MIN_SHRINK * h
    } else if err == 0.0 {
        MAX_GROW * h
    } else {
        SAFETY * h * (accuracy / err).sqrt()
    };
    if new > h && (limited || new < 1.2 * h) {
        new = h;
    }
    if new < h {
        new = if err <= accuracy { h } else { new.min(0.9 * h) };
    }
    new = new.min(MAX_GROW * h).max(MIN_SHRINK * h).min(max_step);
    (new, new >= h)
}

/// One control step by SemiExplicitEuler2 at `accuracy`, the longest step `dt_control`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn semi_explicit_euler2_steps(
    model: &Model,
    state: &mut State,
    data: &mut Data,
    excitations: &[f64],
    tau_ext: &VecN,
    dt_control: f64,
    accuracy: f64,
    cancel: Option<&AtomicBool>,
) -> Result<(), StepError> {
    let max_step = dt_control;
    let t_end = state.t + dt_control;
    let mut h = if data.step_size > 0.0 {
        data.step_size.min(max_step)
    } else {
        max_step
    };
    // The evaluation at the start: the last control step's final one when it matches, with
    // the excitations it was made with. SCONE sets the new controls between steps without
    // invalidating Simbody's realized state (scone-core `ModelOpenSim4::AdvanceSimulationTo`:
    // `UpdateControlValues`, then `TimeStepper::stepTo`; OpenSim `Model::getControls` caches
    // them until q or u change), and `AbstractIntegratorRep::stepTo` realizes the derivatives
    // at the step's start only when the state is below Stage::Acceleration: so the first
    // internal step's ż₀ (ȧ) is that of the previous control step's excitations, kept in
    // `data`; its retries too (ż₀ is the saved `getPreviousZDot`). Later stages and steps see
    // the new ones.
    match data.cache {
        Some(c) if c.0 == *state && c.1 == *tau_ext => {}
        _ => forward_dynamics(model, state, data, excitations, tau_ext, 0.0)?,
    }
    data.cache = None;
    // The accepted state, the trial (two half steps) and the one big step in three buffers
    // that all start as `state`: each attempt writes every field the model uses, so their
    // unused muscle slots stay `state`'s, and on acceptance the trial and the accepted state
    // trade places (no state copies per attempt).
    let (mut b0, mut b1, mut big) = (*state, *state, *state);
    let (mut s0, mut s1) = (&mut b0, &mut b1);
    // The rates at s0, for a retry after a rejection (Simbody too keeps the step start's
    // derivatives: one realization per attempt plus one per accepted step); loaded when
    // `data` holds s0's evaluation, at the start and after each accepted step.
    let mut r0 = Rates::new();
    r0.load(data);
    let mut steps: u64 = 0;
    // `data` holds the evaluation at `s0`, or (after a rejection) its rates `r0`.
    while t_end - s0.t > 1e-12 * dt_control.max(1.0) {
        next_attempt(&mut steps, s0.t, dt_control, cancel)?;
        let remaining = t_end - s0.t;
        let limited = remaining < 0.95 * h;
        let h_try = if remaining > 1.001 * h { h } else { remaining };
        integrate_from(s0, &mut big, data, h_try);
        integrate_from(s0, s1, data, 0.5 * h_try);
        let err = if s1.is_finite(model)
            && forward_dynamics(model, s1, data, excitations, tau_ext, 0.0).is_ok()
        {
            integrate(s1, data, 0.5 * h_try);
            s1.t = s0.t + h_try;
            error_norm(model, s0, s1, &big)
        } else {
            f64::INFINITY
        };
        let (next, ok) = adjust_step(h, err, accuracy, limited, max_step);
        h = next;
        let ok = ok && s1.is_finite(model);
        if ok {
            if forward_dynamics(model, s1, data, excitations, tau_ext, 0.0).is_err() {
                return Err(StepError::NonFinite { t: s1.t });
            }
            std::mem::swap(&mut s0, &mut s1);
            r0.load(data);
            data.accepted_steps += 1;
        } else {
            // A retry starts from s0's rates: for the first step, those of the previous
            // control step's excitations (see above), as Simbody's saved `getPreviousZDot`.
            r0.restore(data);
            data.rejected_steps += 1;
        }
    }
    *state = *s0;
    state.t = t_end;
    data.step_size = h;
    // `data` holds the evaluation at the final state.
    data.t = t_end;
    stage_outputs(model, data);
    data.cache = Some((*state, *tau_ext, 0.0));
    Ok(())
}
