//! The CPG figure of issue 18: every neuron of the network over two strides of the gait,
//! right-leg stance shaded, beside the same length of the feedback-free run, so that a
//! neuron that is flat while walking, or a network that comes to rest without feedback,
//! shows at a glance.
//!
//! Layout: one row per neuron of a leg (network order), two columns: *gait* (the last two
//! complete right-leg strides, heel strike to heel strike; stance of the right leg shaded
//! grey, of the left leg hatched light) and *free run* (the last two stride lengths of the
//! feedback-free run). Right leg solid, left leg dashed; membrane state u, with the output
//! threshold u = 0 (y = max(0, u)) dotted.

use crate::error::Result;
use crate::figures::{e, plot_err, tick, y_range};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// What the figure draws; filled by the simulator from a CPG record and a free run.
#[derive(Debug, Clone, PartialEq)]
pub struct CpgFigure {
    /// Neuron names of one leg without side suffix, in network order (e.g. `RGF`).
    pub neurons: Vec<String>,
    /// Gait: times [s], u per neuron per leg (`gait[leg][neuron][k]`, leg 0 = right),
    /// stance per leg per step.
    pub gait_t: Vec<f64>,
    pub gait: [Vec<Vec<f64>>; 2],
    pub stance: [Vec<bool>; 2],
    /// Free run: control step [s] and u per leg per neuron per step.
    pub free_dt: f64,
    pub free: [Vec<Vec<f64>>; 2],
}

/// The window [i0, i1) of the last two complete right-leg strides (stance onset to
/// stance onset), or the whole record when fewer than three onsets exist.
pub fn two_strides(stance: &[bool]) -> (usize, usize) {
    let onsets: Vec<usize> = (1..stance.len())
        .filter(|&k| stance[k] && !stance[k - 1])
        .collect();
    match onsets.len() {
        n if n >= 3 => (onsets[n - 3], onsets[n - 1]),
        _ => (0, stance.len()),
    }
}

const RIGHT: RGBColor = RGBColor(214, 39, 40);
const LEFT: RGBColor = RGBColor(31, 119, 180);

/// Writes the figure as SVG.
pub fn write_cpg_figure(path: &Path, title: &str, f: &CpgFigure) -> Result<()> {
    let err = plot_err(path);
    let m = f.neurons.len();
    if m == 0 {
        return Err(err("no neurons".into()));
    }
    let n = f.gait_t.len();
    let ok = f
        .gait
        .iter()
        .all(|l| l.len() == m && l.iter().all(|v| v.len() == n))
        && f.stance.iter().all(|s| s.len() == n)
        && f.free.iter().all(|l| l.len() == m)
        && f.free_dt > 0.0;
    if !ok || n < 2 {
        return Err(err("inconsistent CPG figure data".into()));
    }
    let (i0, i1) = two_strides(&f.stance[0]);
    let span = f.gait_t[i1 - 1] - f.gait_t[i0];
    let free_len = f.free[0][0].len();
    let k_span = ((span / f.free_dt).round() as usize).clamp(1, free_len.max(1));
    let j0 = free_len.saturating_sub(k_span);
    // Drawn into memory, then written atomically.
    let mut svg = String::new();
    draw(&mut svg, title, f, (i0, i1), span, j0, m).map_err(&err)?;
    crate::error::write_atomic(path, svg.as_bytes())
}

fn draw(
    svg: &mut String,
    title: &str,
    f: &CpgFigure,
    (i0, i1): (usize, usize),
    span: f64,
    j0: usize,
    m: usize,
) -> std::result::Result<(), String> {
    let root = SVGBackend::with_string(svg, (1400, 120 + 170 * m as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(e)?;
    let (top, body) = root.split_vertically(70);
    top.draw(&Text::new(
        title.to_string(),
        (20, 12),
        ("sans-serif", 20).into_font(),
    ))
    .map_err(e)?;
    top.draw(&Text::new(
        format!(
            "u per neuron: right leg solid red, left leg dashed blue; dotted: u = 0 (output threshold). \
             Left: gait, last two right-leg strides ({span:.2} s), right stance grey, left stance light. \
             Right: feedback-free run, last {span:.2} s."
        ),
        (20, 42),
        ("sans-serif", 13).into_font(),
    ))
    .map_err(e)?;
    let cells = body.split_evenly((m, 2));
    for (r, name) in f.neurons.iter().enumerate() {
        let gait: [&[f64]; 2] = [&f.gait[0][r][i0..i1], &f.gait[1][r][i0..i1]];
        let free: [&[f64]; 2] = [
            &f.free[0][r][j0.min(f.free[0][r].len())..],
            &f.free[1][r][j0.min(f.free[1][r].len())..],
        ];
        // One y range per row, so that gait and free run compare directly.
        let (lo, hi) = y_range(
            gait.iter()
                .chain(free.iter())
                .flat_map(|s| s.iter().copied())
                .chain([0.0]),
        );
        let t: Vec<f64> = f.gait_t[i0..i1].iter().map(|t| t - f.gait_t[i0]).collect();
        let stance: [&[bool]; 2] = [&f.stance[0][i0..i1], &f.stance[1][i0..i1]];
        panel(
            &cells[2 * r],
            &format!("{name}: gait"),
            &t,
            gait,
            Some(stance),
            (lo, hi),
        )?;
        let tf: Vec<f64> = (0..free[0].len()).map(|k| k as f64 * f.free_dt).collect();
        panel(
            &cells[2 * r + 1],
            &format!("{name}: free run"),
            &tf,
            free,
            None,
            (lo, hi),
        )?;
    }
    root.present().map_err(e)?;
    Ok(())
}

fn panel(
    area: &DrawingArea<SVGBackend, Shift>,
    caption: &str,
    t: &[f64],
    u: [&[f64]; 2],
    stance: Option<[&[bool]; 2]>,
    (lo, hi): (f64, f64),
) -> std::result::Result<(), String> {
    let t1 = t.last().copied().unwrap_or(1.0).max(1e-3);
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 14))
        .margin(6)
        .margin_right(20)
        .x_label_area_size(26)
        .y_label_area_size(50)
        .build_cartesian_2d(0f64..t1, lo..hi)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_desc("u (-)")
        .max_light_lines(0)
        .x_labels(6)
        .y_labels(4)
        .x_label_formatter(&|x| format!("{x:.1}"))
        .y_label_formatter(&tick)
        .draw()
        .map_err(e)?;
    if let Some(st) = stance {
        // Right stance grey (full height), left stance light blue along the top.
        for (leg, col, y0) in [
            (0, RGBColor(215, 215, 215), lo),
            (1, RGBColor(200, 220, 240), lo + 0.85 * (hi - lo)),
        ] {
            let mut k = 0;
            while k < t.len() {
                if st[leg][k] {
                    let a = k;
                    while k < t.len() && st[leg][k] {
                        k += 1;
                    }
                    let b = t[k.min(t.len() - 1)];
                    chart
                        .draw_series(std::iter::once(Rectangle::new(
                            [(t[a], y0), (b, hi)],
                            col.mix(0.6).filled(),
                        )))
                        .map_err(e)?;
                } else {
                    k += 1;
                }
            }
        }
    }
    chart
        .draw_series(DashedLineSeries::new(
            vec![(0.0, 0.0), (t1, 0.0)],
            2,
            3,
            RGBColor(90, 90, 90).stroke_width(1),
        ))
        .map_err(e)?;
    chart
        .draw_series(LineSeries::new(
            t.iter().copied().zip(u[0].iter().copied()),
            RIGHT.stroke_width(2),
        ))
        .map_err(e)?;
    chart
        .draw_series(DashedLineSeries::new(
            t.iter().copied().zip(u[1].iter().copied()),
            6,
            4,
            LEFT.stroke_width(2),
        ))
        .map_err(e)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn figure() -> CpgFigure {
        let dt = 0.005;
        let n = 2000;
        let t: Vec<f64> = (0..n).map(|k| k as f64 * dt).collect();
        let wave = |ph: f64| -> Vec<f64> {
            t.iter()
                .map(|t| (std::f64::consts::TAU * (0.8 * t + ph)).sin())
                .collect()
        };
        let stance =
            |ph: f64| -> Vec<bool> { t.iter().map(|t| (0.8 * t + ph).fract() < 0.6).collect() };
        CpgFigure {
            neurons: vec!["RGF".into(), "RGE".into()],
            gait_t: t.clone(),
            gait: [
                vec![wave(0.0), vec![0.27; n]],
                vec![wave(0.5), vec![0.27; n]],
            ],
            stance: [stance(0.0), stance(0.5)],
            free_dt: dt,
            free: [vec![wave(0.1), wave(0.6)], vec![wave(0.6), wave(0.1)]],
        }
    }

    #[test]
    fn writes_an_svg_with_every_neuron_in_gait_and_free_run() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("cpg.svg");
        write_cpg_figure(&p, "TLU two-step", &figure()).unwrap();
        let svg = std::fs::read_to_string(&p).unwrap();
        for s in [
            "RGF: gait",
            "RGF: free run",
            "RGE: gait",
            "RGE: free run",
            "TLU two-step",
        ] {
            assert!(svg.contains(s), "{s}");
        }
        // Two strides of 1.25 s (a stance at the first sample is not an onset).
        let (i0, i1) = two_strides(&figure().stance[0]);
        assert!(((i1 - i0) as f64 * 0.005 - 2.5).abs() < 0.011, "{i0} {i1}");
    }

    #[test]
    fn inconsistent_data_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let mut f = figure();
        f.gait[1].pop();
        assert!(write_cpg_figure(&dir.path().join("x.svg"), "x", &f).is_err());
        let mut f = figure();
        f.neurons.clear();
        assert!(write_cpg_figure(&dir.path().join("x.svg"), "x", &f).is_err());
    }
}
