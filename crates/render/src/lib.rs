//! render: animations of recorded gaits, drawn from the model's own `.hfd` geometry.
//!
//! A simulation fills a [`Recording`] (one [`Sample`] of `q`, activations and GRF per control
//! step, [`Recording::push`] takes plant's `State`/`Data`); [`render`] draws one or more
//! [`Clip`]s (model + recording) as an animated GIF, an animated SVG, or a PNG still:
//! - bodies (joint to joint, feet around their contact spheres), contact spheres, centres of mass;
//! - each muscle's path, coloured by its activation (blue 0 → red 1, with a colour bar);
//! - ground reaction forces as arrows from the centre of pressure (0.5 m per body weight);
//! - the time and the gait summary (velocity, step frequency, step length), a fall if any;
//! - a camera that follows the pelvis over a striped ground with a label every metre;
//! - several clips side by side ([`Layout::SideBySide`]) or overlaid ([`Layout::Overlay`]).
//!
//! | module | contents |
//! |---|---|
//! | [`record`] | [`Recording`], [`Sample`], [`Summary`] |
//! | [`scene`] | [`scene::Rig`]: the model's parts in world coordinates for a sample |
//! | [`anim`] | [`Options`], [`Layout`], [`Clip`], [`anim::Plan`]: frame times, panels, cameras, text |
//! | `raster`, `gif_out`, `svg_out` | tiny-skia drawing, GIF (fixed palette, changed rectangles), SMIL SVG |
//!
//! MP4 is not written: no pure-Rust H.264 encoder with real compression is maintained on
//! crates.io (see [`Format`]).

pub mod anim;
mod error;
mod gif_out;
mod raster;
pub mod record;
pub mod scene;
pub mod style;
mod svg_out;

pub use anim::{Clip, Layout, Options};
pub use error::{Refusal, RenderError, Result, WindowCut, WindowEnd};
pub use record::{Recording, Sample, Summary};

use std::path::Path;

/// Output formats, chosen by file extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// Animated GIF (`.gif`), loops forever.
    Gif,
    /// Animated SVG with SMIL animations (`.svg`), loops forever.
    Svg,
    /// The first frame as a PNG (`.png`).
    Png,
}

impl Format {
    /// The format of `path` by its extension (case-insensitive).
    pub fn from_path(path: &Path) -> Result<Format> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        match ext.as_str() {
            "gif" => Ok(Format::Gif),
            "svg" => Ok(Format::Svg),
            "png" => Ok(Format::Png),
            "mp4" | "m4v" | "mov" | "webm" => Err(RenderError::Unsupported(format!(
                "{}: video files are not written (no maintained pure-Rust encoder); use .gif or .svg",
                path.display()
            ))),
            _ => Err(RenderError::Unsupported(format!(
                "{}: unknown output format `.{ext}`; use .gif, .svg or .png",
                path.display()
            ))),
        }
    }

    /// The MIME type of the encoded bytes.
    pub fn mime(self) -> &'static str {
        match self {
            Format::Gif => "image/gif",
            Format::Svg => "image/svg+xml",
            Format::Png => "image/png",
        }
    }
}

/// Draws `clips` with `opts` and returns the encoded file.
pub fn render(clips: &[Clip], opts: &Options, format: Format) -> Result<Vec<u8>> {
    let plan = anim::Plan::new(clips, opts)?;
    match format {
        Format::Gif => gif_out::encode(&plan),
        Format::Svg => svg_out::encode(&plan).map(String::into_bytes),
        Format::Png => {
            let (w, h) = plan.size;
            let mut pm = tiny_skia::Pixmap::new(w, h)
                .ok_or_else(|| RenderError::BadOption(format!("{w}×{h} px picture")))?;
            raster::paint_frame(&mut pm, &plan.frame(0));
            pm.encode_png()
                .map_err(|e| RenderError::Encode(format!("PNG: {e}")))
        }
    }
}

/// The first frame of `clips` with `opts` as raw RGB bytes (row-major, `height × width × 3`),
/// for callers that show or learn from pixels (Gymnasium's `render_mode="rgb_array"`).
pub fn first_frame_rgb(clips: &[Clip], opts: &Options) -> Result<(u32, u32, Vec<u8>)> {
    let plan = anim::Plan::new(clips, opts)?;
    let (w, h) = plan.size;
    let mut pm = tiny_skia::Pixmap::new(w, h)
        .ok_or_else(|| RenderError::BadOption(format!("{w}×{h} px picture")))?;
    raster::paint_frame(&mut pm, &plan.frame(0));
    // The pixmap is opaque (painted over a filled background): dropping alpha loses nothing.
    let rgb = pm
        .data()
        .chunks_exact(4)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect();
    Ok((w, h, rgb))
}

/// Number of frames `render` draws for `clips` and `opts` (after validation).
pub fn frame_count(clips: &[Clip], opts: &Options) -> Result<usize> {
    Ok(anim::Plan::new(clips, opts)?.times.len())
}

/// What `render` will tell about `opts`' time window: its end cut to the recordings' (a
/// `to` past it), if it was.
pub fn window_cut(clips: &[Clip], opts: &Options) -> Result<Option<WindowCut>> {
    Ok(anim::Plan::new(clips, opts)?.cut)
}

#[cfg(test)]
mod tests {
    use super::*;
    use plant::Model;

    fn model() -> Model {
        Model::from_file(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../models/H0918v3.hfd"
        ))
        .unwrap()
    }

    /// A made-up 2 s "walk": the pelvis moves forward at 1 m/s, the hips swing at 1 Hz, the
    /// activations ramp, the right foot carries one body weight.
    fn walk(m: &Model, label: &str, fell: bool) -> Recording {
        let mut r = Recording::new(label);
        let (hr, hl) = (
            m.dof_index("hip_flexion_r").unwrap(),
            m.dof_index("hip_flexion_l").unwrap(),
        );
        let (tx, ty) = (
            m.dof_index("pelvis_tx").unwrap(),
            m.dof_index("pelvis_ty").unwrap(),
        );
        for k in 0..=400 {
            let t = k as f64 * 0.005;
            let mut q = [0.0; plant::NDOF];
            q[tx] = t;
            q[ty] = 0.95;
            let ph = 2.0 * std::f64::consts::PI * t;
            q[hr] = 0.4 * ph.sin();
            q[hl] = -0.4 * ph.sin();
            r.samples.push(Sample {
                t,
                q,
                activation: (0..m.num_muscles())
                    .map(|i| (t / 2.0 + i as f64 / 18.0) % 1.0)
                    .collect(),
                grf: [[0.0, m.body_weight()], [0.0, 0.0]],
                cop: [[t, 0.0], [t, 0.0]],
            });
        }
        r.summary = Summary {
            velocity_mps: 1.0,
            step_frequency_hz: 2.0,
            step_length_m: 0.5,
            duration_s: 2.0,
            fell,
        };
        r
    }

    #[test]
    fn gif_decodes_with_one_frame_per_tick_and_moves() {
        let m = model();
        let r = walk(&m, "test", false);
        let clips = [Clip {
            model: &m,
            recording: &r,
        }];
        let opts = Options {
            width: 200,
            height: 150,
            fps: 20.0,
            ..Default::default()
        };
        let bytes = render(&clips, &opts, Format::Gif).unwrap();
        let mut o = gif::DecodeOptions::new();
        o.set_color_output(gif::ColorOutput::RGBA);
        let mut d = o.read_info(&bytes[..]).unwrap();
        assert_eq!((d.width(), d.height()), (200, 150));
        let (mut n, mut total_cs, mut partial) = (0, 0u32, 0);
        while let Some(f) = d.read_next_frame().unwrap() {
            n += 1;
            total_cs += f.delay as u32;
            if (f.width, f.height) != (200, 150) {
                partial += 1;
            }
        }
        // 0..2 s at 20 fps, both ends: 41 frames; identical frames would merge, none do here
        // (the figure moves).
        assert_eq!(n, 41);
        assert_eq!(total_cs, 205);
        assert!(
            partial >= 40,
            "only {partial} frames stored as changed rectangles"
        );
    }

    #[test]
    fn svg_animates_every_part_and_png_is_a_png() {
        let m = model();
        let (a, b) = (walk(&m, "A & B", false), walk(&m, "C", true));
        let clips = [
            Clip {
                model: &m,
                recording: &a,
            },
            Clip {
                model: &m,
                recording: &b,
            },
        ];
        let opts = Options {
            fps: 10.0,
            ..Default::default()
        };
        let svg = String::from_utf8(render(&clips, &opts, Format::Svg).unwrap()).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        // 2 panels × 18 muscles, each with animated points and colour.
        assert_eq!(svg.matches(r#"stroke-linejoin="round""#).count(), 36);
        assert!(svg.matches(r#"attributeName="points""#).count() >= 36);
        assert!(svg.contains("A &amp; B") && svg.contains("fell at 2.00 s"));
        assert_eq!(svg.matches("<svg").count(), 3);
        let png = render(&clips, &opts, Format::Png).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        let over = Options {
            layout: Layout::Overlay,
            ..opts
        };
        let svg1 = String::from_utf8(render(&clips, &over, Format::Svg).unwrap()).unwrap();
        assert_eq!(svg1.matches("<svg").count(), 2);
        assert!(svg1.contains("C (faded)"));
    }

    #[test]
    fn bad_options_are_errors_not_panics() {
        let m = model();
        let r = walk(&m, "w", false);
        let clips = [Clip {
            model: &m,
            recording: &r,
        }];
        let bad = |o: Options| render(&clips, &o, Format::Gif).unwrap_err().to_string();
        let refused = |o: Options| match render(&clips, &o, Format::Gif) {
            Err(RenderError::Refused(r)) => r,
            other => panic!("{o:?}: {:?}", other.map(|b| b.len())),
        };
        let d = Options::default;
        assert_eq!(
            refused(Options { fps: 0.0, ..d() }),
            Refusal::FrameRate { fps: 0.0 }
        );
        assert!(matches!(
            refused(Options {
                fps: f64::NAN,
                ..d()
            }),
            Refusal::FrameRate { fps } if fps.is_nan()
        ));
        let (start, end) = r.span().unwrap();
        assert_eq!(
            refused(Options {
                from: Some(5.0),
                ..d()
            }),
            Refusal::StartOutside {
                from_s: 5.0,
                start_s: start,
                end_s: end
            }
        );
        assert_eq!(
            refused(Options {
                from: Some(1.0),
                to: Some(0.5),
                ..d()
            }),
            Refusal::EndBeforeStart {
                from_s: 1.0,
                to_s: 0.5
            }
        );
        assert_eq!(
            refused(Options {
                to: Some(f64::INFINITY),
                ..d()
            }),
            Refusal::NotFinite {
                end: WindowEnd::To,
                t_s: f64::INFINITY
            }
        );
        // 2000 s at 100 frames per second: more than MAX_FRAMES.
        let mut long = r.clone();
        long.samples.last_mut().unwrap().t = start + 2000.0;
        let long_clips = [Clip {
            model: &m,
            recording: &long,
        }];
        assert!(matches!(
            anim::Plan::new(&long_clips, &Options { fps: 100.0, ..d() }),
            Err(RenderError::Refused(Refusal::TooManyFrames { frames, max }))
                if frames == 200_001.0 && max == anim::MAX_FRAMES
        ));
        // The library's text names no caller's option.
        assert!(!Refusal::FrameRate { fps: 0.0 }.to_string().contains("--"));
        assert!(bad(Options { width: 10, ..d() }).contains("width"));
        // Before the first frame (a start of 0): from the first frame. Past the end: to the
        // last frame, with the cut told.
        let o = Options {
            from: Some(start - 1.0),
            to: Some(end + 100.0),
            ..d()
        };
        let p = anim::Plan::new(&clips, &o).unwrap();
        assert_eq!(p.times[0], start);
        assert!(*p.times.last().unwrap() <= end + 1e-9);
        assert_eq!(
            window_cut(&clips, &o).unwrap(),
            Some(WindowCut {
                to_s: end + 100.0,
                end_s: end
            })
        );
        assert_eq!(window_cut(&clips, &d()).unwrap(), None);
        assert!(bad(Options {
            width: 1 << 20,
            ..d()
        })
        .contains("width"));
        let empty = Recording::new("none");
        let e = render(
            &[Clip {
                model: &m,
                recording: &empty,
            }],
            &d(),
            Format::Gif,
        );
        assert!(matches!(e, Err(RenderError::Empty(_))));
        let mut short = r.clone();
        short.samples[3].activation.pop();
        let e = render(
            &[Clip {
                model: &m,
                recording: &short,
            }],
            &d(),
            Format::Svg,
        );
        assert!(e.unwrap_err().to_string().contains("activations"));
        assert!(render(&[], &d(), Format::Gif).is_err());
        assert!(Format::from_path(Path::new("a.mp4")).is_err());
        assert_eq!(Format::from_path(Path::new("a.GIF")).unwrap(), Format::Gif);
    }
}
