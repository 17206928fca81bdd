//! The study's last stage, also `cpg-walk report`: trace every result of a folder that has
//! no trace yet, then write Table III and Figs. 4–5 from all traces ([`report`] crate), and
//! `report.html` with an animation of each solution ([`crate::html`]), and for each CPG
//! result its figure and diagnostics table ([`crate::cpg_figure`]).

use crate::trace::{
    default_trace_path, labels_for, report_err, save, trace_par, LabelOverrides, TRACE_EXT,
};
use report::{GaitTrace, ReportError, ReportFiles};
use sim::results::{is_generation_par, scenario_beside, ResultsDir};
use sim::{Error, Result, Warning};
use std::path::{Path, PathBuf};

/// What a report wrote.
#[derive(Clone, Debug)]
pub struct ReportOutcome {
    /// Traces written now (for `.par` files that had none).
    pub traced: Vec<PathBuf>,
    /// Every trace the report read.
    pub traces: Vec<PathBuf>,
    /// The report folder.
    pub out: PathBuf,
    pub files: ReportFiles,
    /// CPG figures (`cpg_<ctrl>-<stage>.svg`), one per CPG result with a scenario beside it.
    pub cpg_figures: Vec<PathBuf>,
    /// CPG diagnostics tables (`cpg_<ctrl>-<stage>.md`), one per CPG result with a scenario
    /// beside it.
    pub cpg_tables: Vec<PathBuf>,
    /// The page (`report.html`).
    pub html: PathBuf,
    /// Traces the page has no animation of (no `.par` or scenario beside them), one line each.
    pub page_notes: Vec<String>,
    /// `.par` files left untraced (no scenario beside them), and the warnings of tracing and
    /// of re-simulating the animations.
    pub trace_warnings: Vec<Warning>,
}

/// The `.par` files of `dir` that a report traces: every `.par` that is not an optimizer
/// generation file, plus the best generation file (a results folder has one per improvement).
fn report_pars(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut pars: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| Error::input_in(dir, e.to_string()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "par"))
        .collect();
    pars.sort();
    let has_generations = pars.iter().any(|p| is_generation_par(p));
    let mut out: Vec<PathBuf> = pars
        .iter()
        .filter(|p| !is_generation_par(p))
        .cloned()
        .collect();
    if has_generations {
        out.push(ResultsDir::new(dir).best_par()?);
        out.sort();
    }
    Ok(out)
}

/// Traces the `.par` files of `dir` that have no trace (`on_trace(par, scenario)` is called
/// before each), then writes the report into `out` (default `dir/report`).
pub fn write_report(
    dir: &Path,
    out: Option<&Path>,
    mut on_trace: impl FnMut(&Path, &Path),
) -> Result<ReportOutcome> {
    if !dir.is_dir() {
        return Err(Error::input_in(
            dir,
            "not a folder (give the folder with the .trace.json / .par files)",
        ));
    }
    // 1. Trace every .par without a trace.
    let mut traced = Vec::new();
    let mut trace_warnings = Vec::new();
    for par in report_pars(dir)? {
        let tpath = default_trace_path(&par);
        if tpath.exists() {
            continue;
        }
        let Some(scn) = scenario_beside(&par) else {
            trace_warnings.push(Warning::in_file(
                &par,
                format!(
                    "no {} or {} beside it; not traced",
                    par.with_extension("scone")
                        .file_name()
                        .map_or(String::new(), |n| n.to_string_lossy().to_string()),
                    ResultsDir::CONFIG
                ),
            ));
            continue;
        };
        let labels = labels_for(&par, &LabelOverrides::default());
        on_trace(&par, &scn);
        let t = trace_par(&par, &scn, &labels, None)?;
        trace_warnings.extend(t.warnings);
        save(&t.trace, &tpath)?;
        traced.push(tpath);
    }
    let out = out.map_or_else(|| dir.join("report"), Path::to_path_buf);
    // 2. The CPG figure and diagnostics table of every CPG result (issue 18): neurons in the
    // gait and free-running; before Table III, so that a CPG gait too short to analyse still
    // shows its network. The rule is the study's (`cpg-validity.zml` in the folder or above it), else
    // the default that `replay --json` applies.
    let mut cpg_figures = Vec::new();
    let mut cpg_tables = Vec::new();
    let mut cpg_links = Vec::new();
    let rule = crate::robustness::validity_rule_above(dir)?.unwrap_or_default();
    for par in report_pars(dir)? {
        let Some(scn) = scenario_beside(&par) else {
            continue;
        };
        let Some(res) = crate::cpg_figure::cpg_result_of(&par, &scn, &[], &rule)? else {
            continue;
        };
        let stem = par
            .file_stem()
            .map_or(String::new(), |s| s.to_string_lossy().to_string());
        let labels = labels_for(&par, &LabelOverrides::default());
        std::fs::create_dir_all(&out).map_err(Error::io(&out))?;
        let slug = report::writer::slug(&stem);
        if let Some(fig) = &res.figure {
            let path = out.join(format!("cpg_{slug}.svg"));
            match report::write_cpg_figure(&path, &format!("CPG neurons: {}", labels.label), fig) {
                Ok(()) => cpg_figures.push(path),
                Err(e) => {
                    trace_warnings.push(Warning::in_file(&par, format!("no CPG figure: {e}")))
                }
            }
        }
        let table = crate::cpg_figure::cpg_table_of(
            &res.report,
            &format!("CPG diagnostics: {} ({})", labels.label, stem),
        );
        let path = out.join(format!("cpg_{slug}.md"));
        report::write_cpg_table(&path, &table).map_err(report_err)?;
        cpg_links.push(crate::html::table_link(&path, &table));
        cpg_tables.push(path);
    }
    // 3. Load every trace and write the report.
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| Error::input_in(dir, e.to_string()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.to_string_lossy().ends_with(TRACE_EXT))
        .collect();
    paths.sort();
    if paths.is_empty() {
        return Err(Error::input_in(
            dir,
            format!("no *{TRACE_EXT} files and no .par file with a scenario beside it"),
        ));
    }
    let traces: Vec<GaitTrace> = paths
        .iter()
        .map(|p| GaitTrace::load_json(p).map_err(report_err))
        .collect::<Result<_>>()?;
    let opts = report::ReportOptions {
        skip_unanalysable: true,
        paper: crate::spec::paper().clone(),
        ..Default::default()
    };
    let files = match report::write_report_with(&traces, &out, &opts) {
        Err(ReportError::NoTraces) => {
            // Every trace was left out: say why for each.
            let why: Vec<String> = traces
                .iter()
                .zip(&paths)
                .filter_map(|(t, p)| {
                    report::analyze_strides(t, &opts.strides)
                        .err()
                        .map(|e| format!("{}: {e}", p.display()))
                })
                .collect();
            return Err(Error::runtime(format!(
                "no trace in {} can be analysed:\n  {}",
                dir.display(),
                why.join("\n  ")
            )));
        }
        r => r.map_err(report_err)?,
    };
    // 4. report.html: the table, figures, an animation of each solution, provenance.
    let html = out.join(crate::html::HTML);
    let page = crate::html::write(dir, &paths, &files, &cpg_figures, cpg_links, &html)?;
    trace_warnings.extend(page.warnings);
    Ok(ReportOutcome {
        traced,
        traces: paths,
        out,
        files,
        cpg_figures,
        cpg_tables,
        html,
        page_notes: page.notes,
        trace_warnings,
    })
}
