//! The crate's error type: bad options and inputs are reported, never a panic.

/// What went wrong while planning or encoding an animation.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// An option or input value is out of range (the message names it).
    #[error("{0}")]
    BadOption(String),
    /// A frame rate or time window the caller can remedy with its own options (typed, so
    /// that a front end words it with its own names; the text names none).
    #[error("{0}")]
    Refused(Refusal),
    /// A recording has no samples.
    #[error("recording `{0}` has no samples (did the simulation run?)")]
    Empty(String),
    /// The output format is not one this crate writes.
    #[error("{0}")]
    Unsupported(String),
    /// The encoder failed.
    #[error("{0}")]
    Encode(String),
}

/// A frame rate or time window refused, with its numbers (the caller's options, worded by
/// the caller: the CLI's `crates/cli/src/words.rs`).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Refusal {
    /// The frame rate `fps` [1/s] is not in (0, 100].
    #[error("frame rate {fps}: must be > 0 and ≤ 100 frames per second")]
    FrameRate { fps: f64 },
    /// The window's start (`end` = From) or end (To) `t_s` [s] is not a finite time.
    #[error("window {end:?} {t_s}: must be a finite time in seconds")]
    NotFinite { end: WindowEnd, t_s: f64 },
    /// The window starts at `from_s` [s], at or after the recordings' end: they span
    /// `start_s..end_s` [s].
    #[error("window start {from_s} s: outside the recording ({start_s:.3}..{end_s:.3} s)")]
    StartOutside {
        from_s: f64,
        start_s: f64,
        end_s: f64,
    },
    /// The window ends at `to_s` [s], not after its start `from_s` [s].
    #[error("window end {to_s} s: must be after its start {from_s} s")]
    EndBeforeStart { from_s: f64, to_s: f64 },
    /// The window at the frame rate gives `frames` frames, more than `max`.
    #[error("{frames} frames: at most {max} (shorten the time window or lower the frame rate)")]
    TooManyFrames { frames: f64, max: usize },
}

/// An end of the time window.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WindowEnd {
    From,
    To,
}

/// The time window asked for ended at `to_s` [s], past the recordings' end `end_s` [s]: it
/// was drawn to the last frame (a warning, for the caller to word).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WindowCut {
    pub to_s: f64,
    pub end_s: f64,
}

/// Shorthand used throughout the crate.
pub type Result<T> = std::result::Result<T, RenderError>;
