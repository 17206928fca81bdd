//! Frame planning shared by every output format: which instants are drawn, where each panel
//! sits, where its camera looks and what its text says.

use crate::error::{Refusal, RenderError, Result, WindowCut, WindowEnd};
use crate::record::Recording;
use crate::scene::{Figure, Rig};
use plant::{Model, V2};

/// World → pixel mapping of one panel.
#[derive(Clone, Copy, Debug)]
pub struct Camera {
    /// Panel's left edge in the image [px].
    pub x0: f32,
    /// Panel width [px].
    pub width: f32,
    /// Pixels per metre.
    pub scale: f64,
    /// World x at the panel's centre [m].
    pub center_x: f64,
    /// Image y of world y = 0 [px].
    pub ground_px: f64,
}

impl Camera {
    /// The pixel (x, y) of world point `p`.
    pub fn px(&self, p: V2) -> (f32, f32) {
        (
            self.x0 + 0.5 * self.width + ((p.x - self.center_x) * self.scale) as f32,
            (self.ground_px - p.y * self.scale) as f32,
        )
    }
}

/// One solution to draw: a model and its recorded trajectory.
#[derive(Clone, Copy, Debug)]
pub struct Clip<'a> {
    pub model: &'a Model,
    pub recording: &'a Recording,
}

/// How several clips share the picture.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Layout {
    /// One panel per clip, left to right, each camera following its own pelvis.
    #[default]
    SideBySide,
    /// One panel; the first clip opaque, the others faded over it; the camera follows the first.
    Overlay,
}

/// Animation settings.
#[derive(Clone, Debug, PartialEq)]
pub struct Options {
    /// Panel width [px].
    pub width: u32,
    /// Panel height [px].
    pub height: u32,
    /// Frames per second [Hz].
    pub fps: f64,
    /// First instant drawn [s] (default: the latest start of the clips).
    pub from: Option<f64>,
    /// Last instant drawn [s] (default: the latest end; a clip that ended earlier, by a fall,
    /// holds its last pose).
    pub to: Option<f64>,
    pub layout: Layout,
    /// World height shown by a panel [m].
    pub view_height_m: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            width: 480,
            height: 360,
            fps: 25.0,
            from: None,
            to: None,
            layout: Layout::SideBySide,
            view_height_m: 2.0,
        }
    }
}

/// Largest panel side [px] and largest frame count: bounds on what a flag can ask for.
pub const MAX_SIDE: u32 = 4096;
pub const MAX_FRAMES: usize = 100_000;
/// Largest picture area over all panels [px²].
pub const MAX_AREA: u64 = 16 * 1024 * 1024;

/// The text drawn for one clip.
#[derive(Clone, Debug, PartialEq)]
pub struct ClipText {
    pub label: String,
    /// `v 1.06 m/s  f 1.58 Hz  L 0.67 m`.
    pub summary: String,
    /// `fell at 3.21 s` once the clip has ended by a fall.
    pub fell: Option<String>,
}

/// One panel of one frame.
#[derive(Clone, Debug)]
pub struct PanelView {
    pub camera: Camera,
    /// Figures, the camera's clip first.
    pub figures: Vec<Figure>,
    pub texts: Vec<ClipText>,
    /// `t = 3.45 s`.
    pub time: String,
    /// Ground line: a point and its forward direction.
    pub ground: (V2, V2),
}

/// Everything one frame shows.
#[derive(Clone, Debug)]
pub struct FrameView {
    /// Frame time [s].
    pub t: f64,
    pub panels: Vec<PanelView>,
}

/// The validated plan of an animation.
pub struct Plan<'a> {
    pub clips: Vec<Clip<'a>>,
    rigs: Vec<Rig>,
    pub opts: Options,
    /// Frame times [s].
    pub times: Vec<f64>,
    /// Picture size [px].
    pub size: (u32, u32),
    /// Panels and the clips each shows.
    pub panels: Vec<Vec<usize>>,
    /// The time window's end cut to the recordings' (an end past it), for the caller to tell.
    pub cut: Option<WindowCut>,
}

fn bad(msg: String) -> RenderError {
    RenderError::BadOption(msg)
}

fn refused(r: Refusal) -> RenderError {
    RenderError::Refused(r)
}

/// `v 1.06 m/s  f 1.58 Hz  L 0.67 m`.
pub fn summary_line(r: &Recording) -> String {
    let s = &r.summary;
    format!(
        "v {:.2} m/s  f {:.2} Hz  L {:.2} m",
        s.velocity_mps, s.step_frequency_hz, s.step_length_m
    )
}

impl<'a> Plan<'a> {
    /// Checks `opts` against `clips` and lays out frames and panels.
    pub fn new(clips: &[Clip<'a>], opts: &Options) -> Result<Plan<'a>> {
        if clips.is_empty() {
            return Err(bad("no clip to draw".into()));
        }
        for c in clips {
            if c.recording.samples.is_empty() {
                return Err(RenderError::Empty(c.recording.label.clone()));
            }
            if let Some(s) = c.recording.samples.iter().find(|s| {
                !s.t.is_finite()
                    || !s.q.iter().all(|x| x.is_finite())
                    || s.activation.len() != c.model.num_muscles()
            }) {
                return Err(bad(format!(
                    "`{}`: sample at t = {} s is not finite or has {} activations for {} muscles",
                    c.recording.label,
                    s.t,
                    s.activation.len(),
                    c.model.num_muscles()
                )));
            }
        }
        let o = opts;
        if !(o.fps.is_finite() && o.fps > 0.0 && o.fps <= 100.0) {
            return Err(refused(Refusal::FrameRate { fps: o.fps }));
        }
        for (name, v) in [("width", o.width), ("height", o.height)] {
            if !(64..=MAX_SIDE).contains(&v) {
                return Err(bad(format!("{name} {v} px: must be 64..{MAX_SIDE}")));
            }
        }
        if !(o.view_height_m.is_finite() && o.view_height_m > 0.1) {
            return Err(bad(format!(
                "view height {} m: must be > 0.1 m",
                o.view_height_m
            )));
        }
        let start = clips
            .iter()
            .filter_map(|c| c.recording.span())
            .map(|s| s.0)
            .fold(f64::NEG_INFINITY, f64::max);
        let end = clips
            .iter()
            .filter_map(|c| c.recording.span())
            .map(|s| s.1)
            .fold(f64::NEG_INFINITY, f64::max);
        let from = o.from.unwrap_or(start);
        let to = o.to.unwrap_or(end);
        for (end, t_s) in [(WindowEnd::From, from), (WindowEnd::To, to)] {
            if !t_s.is_finite() {
                return Err(refused(Refusal::NotFinite { end, t_s }));
            }
        }
        if from >= end {
            return Err(refused(Refusal::StartOutside {
                from_s: from,
                start_s: start,
                end_s: end,
            }));
        }
        if to <= from {
            return Err(refused(Refusal::EndBeforeStart {
                from_s: from,
                to_s: to,
            }));
        }
        // Any time before the first frame (a start of 0 typed for "the start") starts at
        // it; an end past the last frame stops there, and says so.
        let from = from.max(start);
        let cut = (to > end + 1e-9).then_some(WindowCut {
            to_s: to,
            end_s: end,
        });
        let to = to.min(end);
        // Both ends drawn: the last frame shows the end (a fall) of the recording.
        let n = ((to - from) * o.fps + 1e-9).floor() + 1.0;
        if n > MAX_FRAMES as f64 {
            return Err(refused(Refusal::TooManyFrames {
                frames: n,
                max: MAX_FRAMES,
            }));
        }
        let times: Vec<f64> = (0..n as usize).map(|k| from + k as f64 / o.fps).collect();
        let panels: Vec<Vec<usize>> = match o.layout {
            Layout::SideBySide => (0..clips.len()).map(|i| vec![i]).collect(),
            Layout::Overlay => vec![(0..clips.len()).collect()],
        };
        let size = (o.width * panels.len() as u32, o.height);
        if size.0 as u64 * size.1 as u64 > MAX_AREA {
            return Err(bad(format!(
                "{}×{} px picture: at most {MAX_AREA} px²",
                size.0, size.1
            )));
        }
        Ok(Plan {
            rigs: clips.iter().map(|c| Rig::new(c.model)).collect(),
            clips: clips.to_vec(),
            opts: o.clone(),
            times,
            size,
            panels,
            cut,
        })
    }

    /// Scale [px/m] and image y of the ground [px].
    fn scale(&self) -> (f64, f64) {
        let h = self.opts.height as f64;
        let scale = h / self.opts.view_height_m;
        (scale, h - 0.1 * h)
    }

    /// The figure of clip `c` at frame time `t`.
    pub fn figure(&self, c: usize, t: f64) -> Figure {
        let clip = &self.clips[c];
        let s = clip
            .recording
            .at(t)
            .expect("Plan::new checked that no recording is empty");
        self.rigs[c].figure(clip.model, s)
    }

    /// The text of clip `c` at time `t`.
    pub fn text(&self, c: usize, t: f64) -> ClipText {
        let r = self.clips[c].recording;
        let end = r.span().map_or(0.0, |s| s.1);
        ClipText {
            label: r.label.clone(),
            summary: summary_line(r),
            fell: (r.summary.fell && t >= end - 1e-9)
                .then(|| format!("fell at {:.2} s", r.summary.duration_s)),
        }
    }

    /// Everything frame `k` shows.
    pub fn frame(&self, k: usize) -> FrameView {
        let t = self.times[k];
        let (scale, ground_px) = self.scale();
        let panels = self
            .panels
            .iter()
            .enumerate()
            .map(|(p, clips)| {
                let figures: Vec<Figure> = clips.iter().map(|&c| self.figure(c, t)).collect();
                PanelView {
                    camera: Camera {
                        x0: (p as u32 * self.opts.width) as f32,
                        width: self.opts.width as f32,
                        scale,
                        center_x: figures[0].pelvis.x,
                        ground_px,
                    },
                    texts: clips.iter().map(|&c| self.text(c, t)).collect(),
                    figures,
                    time: format!("t = {t:.2} s"),
                    ground: self.rigs[clips[0]].ground(),
                }
            })
            .collect();
        FrameView { t, panels }
    }
}
