//! The plain sensor snapshot that neuro reads once per control step, and the
//! time-stamped history that delayed pathways look back into
//! (SCONE `SensorDelayAdapter`, scone-semantics.md §2.6).

/// Names and sizes of the model that controllers are built against.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelInfo {
    /// Muscle names with side suffix, e.g. `hamstrings_r`; index = muscle index.
    pub muscle_names: Vec<String>,
    /// DOF names, e.g. `pelvis_tilt`, `knee_angle_r`; index = DOF index.
    pub dof_names: Vec<String>,
    /// Body weight, total mass × |g| [N].
    pub body_weight: f64,
}

impl ModelInfo {
    /// Index of the muscle called exactly `name`.
    pub fn muscle_index(&self, name: &str) -> Option<usize> {
        self.muscle_names.iter().position(|m| m == name)
    }

    /// Index of the DOF called exactly `name`.
    pub fn dof_index(&self, name: &str) -> Option<usize> {
        self.dof_names.iter().position(|d| d == name)
    }
}

/// Leg side (SCONE's naming, shared with the model and the measures).
pub use zml::Side;

/// Per-muscle sensor values (scone-semantics.md §2.4).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MuscleSensors {
    /// Fiber length / optimal fiber length [-].
    pub fiber_length_norm: f64,
    /// Fiber velocity / optimal fiber length [1/s], positive = lengthening.
    pub fiber_velocity_norm: f64,
    /// Tendon (MTU) force / max isometric force [-].
    pub force_norm: f64,
    /// Activation [-].
    pub activation: f64,
}

/// Per-DOF sensor values.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DofSensors {
    /// Position [rad] (rotational) or [m] (translational).
    pub pos: f64,
    /// Velocity [rad/s] or [m/s].
    pub vel: f64,
}

/// Per-leg sensor values.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LegSensors {
    /// |contact force| / body weight [-] (SCONE leg load, §2.1).
    pub load: f64,
    /// Vertical ground reaction force / body weight [-] (study §3.5).
    pub grf_y_norm: f64,
    /// x(foot COM) − x(pelvis COM) [m] (GSC sagittal position, §2.2).
    pub sag_pos: f64,
    /// Leg length [m] (§2.1).
    pub length: f64,
}

/// One snapshot of everything a controller may read.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Sensors {
    /// Time [s].
    pub t: f64,
    /// By muscle index of [`ModelInfo::muscle_names`].
    pub muscles: Vec<MuscleSensors>,
    /// By DOF index of [`ModelInfo::dof_names`].
    pub dofs: Vec<DofSensors>,
    /// `legs[0]` = right, `legs[1]` = left.
    pub legs: [LegSensors; 2],
    /// Torso (pelvis) pitch w.r.t. the vertical [rad], sign of SCONE's `pelvis_tilt`
    /// (negative = leaning forward when walking in +x).
    pub torso_angle: f64,
    /// Torso pitch rate [rad/s], same sign convention.
    pub torso_angular_velocity: f64,
}

impl Sensors {
    /// An all-zero snapshot sized for `info`.
    pub fn new(info: &ModelInfo) -> Self {
        Sensors {
            t: 0.0,
            muscles: vec![MuscleSensors::default(); info.muscle_names.len()],
            dofs: vec![DofSensors::default(); info.dof_names.len()],
            legs: [LegSensors::default(); 2],
            torso_angle: 0.0,
            torso_angular_velocity: 0.0,
        }
    }
}

/// One recorded channel of a [`Sensors`] snapshot; indices are muscle, DOF or leg indices.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Signal {
    FiberLength(usize),
    FiberVelocity(usize),
    Force(usize),
    Activation(usize),
    DofPos(usize),
    DofVel(usize),
    LegLoad(usize),
    LegGrfY(usize),
    LegSagPos(usize),
    LegLength(usize),
    TorsoAngle,
    TorsoAngularVelocity,
}

const MUSCLE_CH: usize = 4;
const DOF_CH: usize = 2;
const LEG_CH: usize = 4;

/// Why a frame could not be recorded.
#[derive(Clone, Debug, PartialEq)]
pub enum HistoryError {
    /// The snapshot's muscle or DOF count differs from the history's.
    Size { muscles: usize, dofs: usize },
    /// The snapshot's time lies before the last recorded frame.
    TimeBackwards { last: f64, t: f64 },
}

impl std::fmt::Display for HistoryError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            HistoryError::Size { muscles, dofs } => {
                write!(f, "sensor snapshot has {muscles} muscles / {dofs} dofs, history expects another size")
            }
            HistoryError::TimeBackwards { last, t } => write!(
                f,
                "sensor frame at t = {t} s lies before the last frame {last} s"
            ),
        }
    }
}

impl std::error::Error for HistoryError {}

/// Ring buffer of time-stamped sensor frames, recorded once per control step.
///
/// A read with delay τ linearly interpolates at `t_last − τ`; before the oldest
/// kept frame it returns the oldest frame (SCONE: the t = 0 frame), after the last
/// it returns the last. Capacity is fixed at construction (no allocation per step);
/// size it to cover the longest delay, see [`SensorHistory::new`].
#[derive(Clone, Debug)]
pub struct SensorHistory {
    n_muscles: usize,
    n_dofs: usize,
    width: usize,
    capacity: usize,
    times: Vec<f64>,
    data: Vec<f64>,
    /// Slot of the newest frame.
    newest: usize,
    len: usize,
}

impl SensorHistory {
    /// A history for `info` that keeps at least `horizon` [s] of frames recorded every `dt` [s].
    pub fn new(info: &ModelInfo, horizon: f64, dt: f64) -> Self {
        let frames = if dt > 0.0 && horizon.is_finite() && horizon > 0.0 {
            (horizon / dt).ceil() as usize + 2
        } else {
            2
        };
        Self::with_frames(info, frames.min(crate::timing::MAX_HISTORY_FRAMES))
    }

    /// A history that keeps `frames` (≥ 2) frames.
    pub fn with_frames(info: &ModelInfo, frames: usize) -> Self {
        Self::with_sizes(info.muscle_names.len(), info.dof_names.len(), frames)
    }

    /// A history for snapshots with `n_muscles` muscles and `n_dofs` DOFs that keeps
    /// `frames` (≥ 2) frames.
    pub fn with_sizes(n_muscles: usize, n_dofs: usize, frames: usize) -> Self {
        let width = n_muscles * MUSCLE_CH + n_dofs * DOF_CH + 2 * LEG_CH + 2;
        let capacity = frames.max(2);
        SensorHistory {
            n_muscles,
            n_dofs,
            width,
            capacity,
            times: vec![0.0; capacity],
            data: vec![0.0; capacity * width],
            newest: capacity - 1,
            len: 0,
        }
    }

    /// Forgets all frames.
    pub fn clear(&mut self) {
        self.len = 0;
        self.newest = self.capacity - 1;
    }

    /// Number of frames kept.
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Frames kept at most.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Time of the newest frame [s] (0 when empty).
    pub fn last_time(&self) -> f64 {
        if self.len == 0 {
            0.0
        } else {
            self.times[self.newest]
        }
    }

    /// Records `s` as the newest frame. A frame at the newest frame's time replaces it.
    pub fn push(&mut self, s: &Sensors) -> Result<(), HistoryError> {
        if s.muscles.len() != self.n_muscles || s.dofs.len() != self.n_dofs {
            return Err(HistoryError::Size {
                muscles: s.muscles.len(),
                dofs: s.dofs.len(),
            });
        }
        if self.len > 0 {
            let last = self.times[self.newest];
            if s.t < last {
                return Err(HistoryError::TimeBackwards { last, t: s.t });
            }
            if s.t > last {
                self.newest = (self.newest + 1) % self.capacity;
                self.len = (self.len + 1).min(self.capacity);
            }
        } else {
            self.newest = 0;
            self.len = 1;
        }
        self.times[self.newest] = s.t;
        let row = &mut self.data[self.newest * self.width..(self.newest + 1) * self.width];
        let mut k = 0;
        for m in &s.muscles {
            row[k..k + MUSCLE_CH].copy_from_slice(&[
                m.fiber_length_norm,
                m.fiber_velocity_norm,
                m.force_norm,
                m.activation,
            ]);
            k += MUSCLE_CH;
        }
        for d in &s.dofs {
            row[k] = d.pos;
            row[k + 1] = d.vel;
            k += DOF_CH;
        }
        for l in &s.legs {
            row[k..k + LEG_CH].copy_from_slice(&[l.load, l.grf_y_norm, l.sag_pos, l.length]);
            k += LEG_CH;
        }
        row[k] = s.torso_angle;
        row[k + 1] = s.torso_angular_velocity;
        Ok(())
    }

    /// Column of `sig` in a frame, or None when its index is out of range.
    #[inline]
    fn column(&self, sig: Signal) -> Option<usize> {
        let m0 = 0;
        let d0 = self.n_muscles * MUSCLE_CH;
        let l0 = d0 + self.n_dofs * DOF_CH;
        let t0 = l0 + 2 * LEG_CH;
        let muscle = |i: usize, c: usize| (i < self.n_muscles).then_some(m0 + i * MUSCLE_CH + c);
        let dof = |i: usize, c: usize| (i < self.n_dofs).then_some(d0 + i * DOF_CH + c);
        let leg = |i: usize, c: usize| (i < 2).then_some(l0 + i * LEG_CH + c);
        match sig {
            Signal::FiberLength(i) => muscle(i, 0),
            Signal::FiberVelocity(i) => muscle(i, 1),
            Signal::Force(i) => muscle(i, 2),
            Signal::Activation(i) => muscle(i, 3),
            Signal::DofPos(i) => dof(i, 0),
            Signal::DofVel(i) => dof(i, 1),
            Signal::LegLoad(i) => leg(i, 0),
            Signal::LegGrfY(i) => leg(i, 1),
            Signal::LegSagPos(i) => leg(i, 2),
            Signal::LegLength(i) => leg(i, 3),
            Signal::TorsoAngle => Some(t0),
            Signal::TorsoAngularVelocity => Some(t0 + 1),
        }
    }

    /// Whether `sig` names a channel of this history.
    pub fn has(&self, sig: Signal) -> bool {
        self.column(sig).is_some()
    }

    /// The newest value of `sig` (0 when empty or out of range).
    pub fn current(&self, sig: Signal) -> f64 {
        self.delayed(sig, 0.0)
    }

    /// The value of `sig` at `t_last − delay` [s], linearly interpolated
    /// (0 when the history is empty or `sig` is out of range).
    pub fn delayed(&self, sig: Signal, delay: f64) -> f64 {
        self.read(self.tap(delay), sig)
    }

    /// Where a read `delay` [s] before the newest frame lands: the frame search of
    /// [`SensorHistory::delayed`], which depends on the frame times only, done once for every
    /// signal read with that delay. Valid until the next [`SensorHistory::push`].
    pub(crate) fn tap(&self, delay: f64) -> Tap {
        if self.len == 0 {
            return Tap::Empty;
        }
        let t_new = self.times[self.newest];
        let target = t_new - delay;
        if delay <= 0.0 || target >= t_new {
            return Tap::At(self.newest);
        }
        // Frames newest to oldest: slot newest − k (mod capacity).
        let (mut t_hi, mut hi) = (t_new, self.newest);
        for _ in 1..self.len {
            let lo = if hi == 0 { self.capacity - 1 } else { hi - 1 };
            let t_lo = self.times[lo];
            if t_lo <= target {
                let span = t_hi - t_lo;
                let w = if span > 0.0 {
                    (target - t_lo) / span
                } else {
                    1.0
                };
                return Tap::Lerp { lo, hi, w };
            }
            t_hi = t_lo;
            hi = lo;
        }
        Tap::At(hi)
    }

    /// `sig` at `tap` (of this history, since its last push): v_lo + w·(v_hi − v_lo).
    pub(crate) fn read(&self, tap: Tap, sig: Signal) -> f64 {
        let Some(c) = self.column(sig) else {
            return 0.0;
        };
        let v = |slot: usize| self.data[slot * self.width + c];
        match tap {
            Tap::Empty => 0.0,
            Tap::At(slot) => v(slot),
            Tap::Lerp { lo, hi, w } => {
                let (v_lo, v_hi) = (v(lo), v(hi));
                v_lo + w * (v_hi - v_lo)
            }
        }
    }
}

/// A delayed read's frames in a [`SensorHistory`] ([`SensorHistory::tap`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) enum Tap {
    /// No frame yet (reads 0).
    #[default]
    Empty,
    /// One frame's value (the newest for no delay, the oldest past the history).
    At(usize),
    /// Between frames `lo` (older) and `hi`, weight `w` [-] on `hi`.
    Lerp { lo: usize, hi: usize, w: f64 },
}

/// The taps of one controller update, by delay: reflexes share a few delays (Table I), so
/// most find theirs here instead of searching the frames again.
#[derive(Default)]
pub(crate) struct TapMemo {
    taps: [(f64, Tap); 8],
    len: usize,
}

impl TapMemo {
    /// `history`'s tap for `delay` (equal delays give equal taps).
    pub(crate) fn get(&mut self, history: &SensorHistory, delay: f64) -> Tap {
        if let Some((_, t)) = self.taps[..self.len].iter().find(|(d, _)| *d == delay) {
            return *t;
        }
        let t = history.tap(delay);
        if self.len < self.taps.len() {
            self.taps[self.len] = (delay, t);
            self.len += 1;
        }
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn info() -> ModelInfo {
        ModelInfo {
            muscle_names: vec!["a_r".into(), "a_l".into()],
            dof_names: vec!["q".into()],
            body_weight: 700.0,
        }
    }

    #[test]
    fn delayed_reads_interpolate_and_clamp() {
        let info = info();
        let mut h = SensorHistory::new(&info, 0.05, 0.005);
        let mut s = Sensors::new(&info);
        for k in 0..40 {
            s.t = k as f64 * 0.005;
            s.muscles[1].force_norm = k as f64;
            s.dofs[0].vel = -(k as f64);
            h.push(&s).unwrap();
        }
        // 39 frames recorded; newest = 39.
        assert_eq!(h.current(Signal::Force(1)), 39.0);
        assert!((h.delayed(Signal::Force(1), 0.02) - 35.0).abs() < 1e-9);
        assert!((h.delayed(Signal::Force(1), 0.0075) - 37.5).abs() < 1e-9);
        assert!((h.delayed(Signal::DofVel(0), 0.01) + 37.0).abs() < 1e-9);
        // Beyond the kept horizon: the oldest kept frame.
        let oldest = 39.0 - (h.capacity() - 1) as f64;
        assert_eq!(h.delayed(Signal::Force(1), 10.0), oldest);
        assert_eq!(
            h.delayed(Signal::Force(5), 0.0),
            0.0,
            "out of range reads 0"
        );
    }

    #[test]
    fn before_first_frame_reads_first_frame() {
        let info = info();
        let mut h = SensorHistory::new(&info, 0.1, 0.005);
        let mut s = Sensors::new(&info);
        s.torso_angle = 0.3;
        h.push(&s).unwrap();
        s.t = 0.005;
        s.torso_angle = 0.5;
        h.push(&s).unwrap();
        assert_eq!(h.delayed(Signal::TorsoAngle, 0.05), 0.3);
        s.t = 0.0;
        assert!(matches!(
            h.push(&s),
            Err(HistoryError::TimeBackwards { .. })
        ));
        s.muscles.pop();
        s.t = 1.0;
        assert!(matches!(h.push(&s), Err(HistoryError::Size { .. })));
    }
}
