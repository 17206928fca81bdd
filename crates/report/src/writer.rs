//! `write_report`: every table and figure of the study's §4 from a set of traces, into one folder.

use crate::error::{io_err, ReportError, Result};
use crate::figures::{write_fig4, write_fig5, Analysed};
use crate::normative::Normative;
use crate::paper::Paper;
use crate::spatiotemporal::spatiotemporal;
use crate::stride::{analyze_strides, StrideAnalysis, StrideOptions};
use crate::table3::{sort_rows, table3_csv, table3_markdown, Table3Row};
use crate::trace::GaitTrace;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Settings of [`write_report_with`]; `Default` gives the study's/SCONE Studio's choices.
#[derive(Debug, Clone, Default)]
pub struct ReportOptions {
    /// Stride selection and normalization (default: right leg, skip 2 + 1, 101 points).
    pub strides: StrideOptions,
    /// Folder laid out like `models/normative/` to read instead of the embedded copies.
    pub normative_dir: Option<PathBuf>,
    /// If true, a trace with too few strides is left out (with a warning) instead of failing
    /// the whole report. Default false.
    pub skip_unanalysable: bool,
    /// The reproduced study: stage names and order, published values (default: none).
    pub paper: Paper,
}

/// What [`write_report`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportFiles {
    /// `table3.md`.
    pub table3_md: PathBuf,
    /// `table3.csv`.
    pub table3_csv: PathBuf,
    /// Fig. 4-like SVGs (`fig4_<stage>.svg`, `fig4_<controller>-stages.svg`).
    pub fig4: Vec<PathBuf>,
    /// Fig. 5-like SVGs, one per trace (`fig5_<controller>-<stage>.svg`).
    pub fig5: Vec<PathBuf>,
    /// Stride-averaged curves per trace (`curves_<controller>-<stage>.csv`).
    pub curves: Vec<PathBuf>,
    /// `README.md` of the output folder (what each file holds, units and signs).
    pub readme: PathBuf,
    /// The rows of Table III, as written.
    pub rows: Vec<Table3Row>,
    /// Things left out (missing series, skipped traces), one line each.
    pub warnings: Vec<String>,
}

/// Writes Table III, Figs. 4–5 and the stride-averaged curves of `traces` into `out_dir`
/// (created if needed), with the embedded normative data and default options.
pub fn write_report(traces: &[GaitTrace], out_dir: &Path) -> Result<ReportFiles> {
    write_report_with(traces, out_dir, &ReportOptions::default())
}

/// [`write_report`] with explicit options.
pub fn write_report_with(
    traces: &[GaitTrace],
    out_dir: &Path,
    opts: &ReportOptions,
) -> Result<ReportFiles> {
    if traces.is_empty() {
        return Err(ReportError::NoTraces);
    }
    let norm = match &opts.normative_dir {
        Some(d) => Normative::load_dir(d)?,
        None => Normative::bundled()?,
    };
    let mut warnings = Vec::new();
    let mut analysed: Vec<(&GaitTrace, StrideAnalysis)> = Vec::new();
    for t in traces {
        match analyze_strides(t, &opts.strides) {
            Ok(s) => analysed.push((t, s)),
            Err(e @ ReportError::TooFewStrides { .. }) if opts.skip_unanalysable => {
                warnings.push(format!("left out: {e}"))
            }
            Err(e) => return Err(e),
        }
    }
    if analysed.is_empty() {
        return Err(ReportError::NoTraces);
    }
    std::fs::create_dir_all(out_dir).map_err(io_err(out_dir))?;
    let names = file_stems(&analysed);

    // Table III (+ walk ratio).
    let mut rows: Vec<Table3Row> = analysed.iter().map(|(t, s)| table3_row(t, s)).collect();
    sort_rows(&mut rows, &opts.paper);
    let table3_md = out_dir.join("table3.md");
    let table3_csv_path = out_dir.join("table3.csv");
    write(&table3_md, &table3_markdown(&rows, &norm, &opts.paper))?;
    write(&table3_csv_path, &table3_csv(&rows, &norm, &opts.paper))?;

    // Fig. 4: one figure per stage (controllers compared, as the study's Fig. 4 / App. B) and one
    // per controller with several stages (stages compared).
    let mut fig4 = Vec::new();
    let mut stages: Vec<&str> = analysed.iter().map(|(t, _)| t.stage.as_str()).collect();
    stages.sort_by_key(|s| {
        (
            opts.paper.stage_index(s).unwrap_or(usize::MAX),
            s.to_string(),
        )
    });
    stages.dedup();
    for stage in stages {
        let group: Vec<Analysed> = analysed
            .iter()
            .filter(|(t, _)| t.stage == stage)
            .map(|(t, s)| Analysed {
                trace: t,
                strides: s,
            })
            .collect();
        let title = opts.paper.title(stage);
        let path = out_dir.join(format!("fig4_{}.svg", slug(stage)));
        warnings.extend(write_fig4(
            &path,
            &format!("Kinematics, kinetics, GRF: {title}"),
            &group,
            &norm,
        )?);
        fig4.push(path);
    }
    let mut ctrls: Vec<&str> = analysed
        .iter()
        .map(|(t, _)| t.controller.as_str())
        .collect();
    ctrls.sort();
    ctrls.dedup();
    for ctrl in ctrls {
        let group: Vec<Analysed> = analysed
            .iter()
            .filter(|(t, _)| t.controller == ctrl)
            .map(|(t, s)| Analysed {
                trace: t,
                strides: s,
            })
            .collect();
        if group.len() < 2 {
            continue;
        }
        let path = out_dir.join(format!("fig4_{}-stages.svg", slug(ctrl)));
        warnings.extend(write_fig4(
            &path,
            &format!("Kinematics, kinetics, GRF: {ctrl}, all stages"),
            &group,
            &norm,
        )?);
        fig4.push(path);
    }

    // Fig. 5 and the curves, one per trace.
    let mut fig5 = Vec::new();
    let mut curves = Vec::new();
    for ((t, s), stem) in analysed.iter().zip(&names) {
        let a = Analysed {
            trace: t,
            strides: s,
        };
        let path = out_dir.join(format!("fig5_{stem}.svg"));
        warnings.extend(write_fig5(
            &path,
            &format!("Muscle excitations: {}", t.label),
            &a,
            &norm,
        )?);
        fig5.push(path);
        let path = out_dir.join(format!("curves_{stem}.csv"));
        write(&path, &curves_csv(t, s)?)?;
        curves.push(path);
    }

    let readme = out_dir.join("README.md");
    write(&readme, &readme_text(&analysed, &names, opts))?;
    Ok(ReportFiles {
        table3_md,
        table3_csv: table3_csv_path,
        fig4,
        fig5,
        curves,
        readme,
        rows,
        warnings,
    })
}

fn table3_row(t: &GaitTrace, s: &StrideAnalysis) -> Table3Row {
    Table3Row {
        controller: t.controller.clone(),
        stage: t.stage.clone(),
        label: t.label.clone(),
        ours: spatiotemporal(t, s),
        strides: s.strides.len(),
        fell: t.summary.fell,
    }
}

/// Table III's rows of `traces`, exactly as [`write_report_with`] computes them (sorted);
/// traces that cannot be analysed are left out, one line each in the second value.
pub fn table3_rows(
    traces: &[GaitTrace],
    opts: &StrideOptions,
    paper: &Paper,
) -> (Vec<Table3Row>, Vec<String>) {
    let mut rows = Vec::new();
    let mut left_out = Vec::new();
    for t in traces {
        match analyze_strides(t, opts) {
            Ok(s) => rows.push(table3_row(t, &s)),
            Err(e) => left_out.push(format!("{}: {e}", t.label)),
        }
    }
    sort_rows(&mut rows, paper);
    (rows, left_out)
}

fn write(path: &Path, text: &str) -> Result<()> {
    crate::error::write_atomic(path, text.as_bytes())
}

/// Lower-case ASCII letters, digits and `-` only.
pub fn slug(s: &str) -> String {
    let mut out = String::new();
    for c in s.chars() {
        if c.is_ascii_alphanumeric() {
            out.push(c.to_ascii_lowercase());
        } else if !out.ends_with('-') && !out.is_empty() {
            out.push('-');
        }
    }
    while out.ends_with('-') {
        out.pop();
    }
    if out.is_empty() {
        out.push_str("trace");
    }
    out
}

/// `<controller>-<stage>` per trace, made unique with `-2`, `-3`, … .
fn file_stems(a: &[(&GaitTrace, StrideAnalysis)]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for (t, _) in a {
        let base = format!("{}-{}", slug(&t.controller), slug(&t.stage));
        let mut name = base.clone();
        let mut k = 2;
        while out.contains(&name) {
            name = format!("{base}-{k}");
            k += 1;
        }
        out.push(name);
    }
    out
}

/// Stride means and SDs of every series of `t`, in trace units, one row per % gait cycle.
fn curves_csv(t: &GaitTrace, s: &StrideAnalysis) -> Result<String> {
    let mut cols: Vec<(String, Vec<f64>, Vec<f64>)> = Vec::new();
    for ser in t.dofs.iter().chain(&t.moments).chain(&t.grf) {
        let c = s.mean_curve(&t.time, &ser.values)?;
        cols.push((ser.name.clone(), c.mean, c.sd));
    }
    for m in &t.excitations {
        for (part, v) in [
            ("total", &m.total),
            ("cpg", &m.cpg),
            ("reflex", &m.reflex),
            ("vestibular", &m.vestibular),
        ] {
            if !v.is_empty() {
                let c = s.mean_curve(&t.time, v)?;
                cols.push((format!("{}.{part}", m.name), c.mean, c.sd));
            }
        }
    }
    let mut out = String::from("percent_gait_cycle");
    for (n, _, _) in &cols {
        let _ = write!(out, ",{n}.mean,{n}.sd");
    }
    out.push('\n');
    for (i, p) in s.percent.iter().enumerate() {
        let _ = write!(out, "{p}");
        for (_, m, sd) in &cols {
            let _ = write!(out, ",{:.6},{:.6}", m[i], sd[i]);
        }
        out.push('\n');
    }
    Ok(out)
}

fn readme_text(
    a: &[(&GaitTrace, StrideAnalysis)],
    names: &[String],
    opts: &ReportOptions,
) -> String {
    let o = &opts.strides;
    let mut r = String::from("# cpg-walk report\n\n");
    let _ = writeln!(
        r,
        "Strides: heel strike to heel strike of the {} leg, time-normalized to 0..100 % ({} points, \
         linear interpolation), mean ± SD over strides; the first {} and last {} strides are skipped \
         when at least {} remain (SCONE Studio's gait analysis).\n",
        crate::trace::side_name(o.side),
        o.points,
        o.skip_first,
        o.skip_last,
        o.min_strides
    );
    r.push_str(
        "- `table3.md`, `table3.csv`: gait velocity, step frequency, step length and walk ratio per controller \
         and stage, next to the study's published Table III and the Finley & Cody (1970) normal ranges.\n\
         - `fig4_<stage>.svg`, `fig4_<controller>-stages.svg`: hip, knee, ankle angle and pelvis tilt (deg), joint \
         moments (N·m/kg) and GRF (BW) vs % gait cycle; grey band = Falisse et al. (2019) mean ± 1 SD; dotted \
         vertical lines = mean toe-off. Knee drawn flexion positive (= −knee_angle); all other signs are the model's \
         coordinate signs (hip + flexion, ankle + dorsiflexion, pelvis + posterior tilt, moments + in the \
         coordinate's direction, GRF + up / + forward).\n\
         - `fig5_<controller>-<stage>.svg`: per muscle, total excitation (black), reflex (magenta dashed), CPG \
         (red dotted), vestibular (blue long-dashed); grey bars = Perry (1992) EMG on (primary timing; HAM = \
         biceps femoris long head).\n\
         - `curves_<controller>-<stage>.csv`: stride mean and SD of every series in trace units (dofs rad or m, \
         moments N·m/kg, GRF BW, excitations dimensionless).\n\n",
    );
    r.push_str(
        "| file stem | label | strides used | of | toe-off (% cycle) |\n|---|---|---|---|---|\n",
    );
    for ((t, s), n) in a.iter().zip(names) {
        let _ = writeln!(
            r,
            "| {n} | {} | {} | {} | {} |",
            t.label,
            s.strides.len(),
            s.total_strides,
            s.mean_toe_off_percent()
                .map_or("n/a".into(), |x| format!("{x:.1}"))
        );
    }
    r
}
