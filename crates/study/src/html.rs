//! `report.html`, the report's page: the report crate's page with an animation of each
//! traced solution (re-simulated from its `.par` and drawn by the render crate) and the
//! provenance read from the folder's study summary (`study.json`, or the committed
//! `results/study-summary.json` of `models/study/`) and the scenarios.

use crate::animation::{record, render_err};
use crate::trace::{labels_for, report_err, LabelOverrides, TRACE_EXT};
use report::{HtmlReport, Media, ProvenanceRow, ReportFiles};
use serde_json::Value;
use sim::results::scenario_beside;
use sim::{Result, Scenario, Warning};
use std::path::{Path, PathBuf};

/// File name of the page in the report folder.
pub const HTML: &str = "report.html";
/// Seconds of walking each animation shows: the end of the run (steady gait, or the fall).
pub const ANIM_SECONDS: f64 = 5.0;

/// The `.par` a trace was made from (`<stem>.trace.json` → `<stem>.par`).
fn par_of(trace: &Path) -> Option<PathBuf> {
    let name = trace.file_name()?.to_str()?;
    let stem = name.strip_suffix(TRACE_EXT)?;
    let par = trace.with_file_name(format!("{stem}.par"));
    par.is_file().then_some(par)
}

/// The last [`ANIM_SECONDS`] of `par` as a GIF, with its caption.
fn animation(par: &Path, scn: &Path, warnings: &mut Vec<Warning>) -> Result<Media> {
    let label = labels_for(par, &LabelOverrides::default()).label;
    let r = record(par, scn, &label)?;
    warnings.extend(r.warnings);
    let (model, rec) = (r.model, r.recording);
    let end = rec.span().map_or(0.0, |s| s.1);
    let opts = render::Options {
        width: 320,
        height: 240,
        fps: 15.0,
        from: Some((end - ANIM_SECONDS).max(rec.span().map_or(0.0, |s| s.0))),
        ..Default::default()
    };
    let clips = [render::Clip {
        model: &model,
        recording: &rec,
    }];
    let bytes = render::render(&clips, &opts, render::Format::Gif).map_err(render_err)?;
    let s = &rec.summary;
    let caption = format!(
        "{label}: {}{} ({})",
        render::anim::summary_line(&rec),
        if s.fell {
            format!(", fell at {:.2} s", s.duration_s)
        } else {
            format!(", walks {:.0} s", s.duration_s)
        },
        par.file_name()
            .map_or(String::new(), |n| n.to_string_lossy().to_string())
    );
    Ok(Media {
        caption,
        mime: render::Format::Gif.mime().into(),
        bytes,
    })
}

fn f(v: &Value, k: &str) -> Option<f64> {
    v.get(k).and_then(Value::as_f64)
}

fn text(v: &Value, k: &str) -> Option<String> {
    v.get(k).and_then(|x| match x {
        Value::String(s) => Some(s.clone()),
        Value::Number(n) => Some(n.to_string()),
        Value::Bool(b) => Some(b.to_string()),
        _ => None,
    })
}

/// Budget of a scenario: `λ = 10, 400 generations` (what it asks for; SCONE's defaults where
/// it is silent are not guessed).
fn budget_of(scn: &Path) -> (Option<u64>, String) {
    match Scenario::load(scn) {
        Ok(s) => {
            let o = &s.optimizer;
            let mut b = Vec::new();
            if let Some(l) = o.lambda {
                b.push(format!("λ = {l}"));
            }
            b.push(format!("{} generations", o.max_generations));
            (Some(o.seed), b.join(", "))
        }
        Err(_) => (None, String::new()),
    }
}

/// One row per stage of a study summary (either layout), else none.
fn study_rows(dir: &Path) -> Vec<ProvenanceRow> {
    let Some((path, v)) = [
        dir.join("study.json"),
        dir.join("results/study-summary.json"),
    ]
    .into_iter()
    .find_map(|p| {
        let t = std::fs::read_to_string(&p).ok()?;
        Some((p, serde_json::from_str::<Value>(&t).ok()?))
    }) else {
        return Vec::new();
    };
    let command = text(&v, "command").unwrap_or_else(|| "cpg-walk study".into());
    let seed = v.get("seed").and_then(Value::as_u64);
    let mut rows = Vec::new();
    let mut push = |ctrl: &str, stage: &str, e: &Value| {
        let wall = match (f(e, "wall_time_s"), f(e, "full_wall_time_s")) {
            (Some(a), Some(b)) => Some(a + b),
            (a, b) => a.or(b),
        };
        let mut notes = Vec::new();
        for k in [
            "par",
            "selected_generation_par",
            "selected",
            "best_generation",
            "full_best_generation",
            "fitness",
            "best_fitness",
            "robust_switch_times",
            "free_parameters",
            "chosen_generation",
            "choice",
            "nested_in",
            "nested_ok",
            "published_attempt",
        ] {
            if let Some(x) = text(e, k) {
                notes.push(format!("{k} {x}"));
            }
        }
        let scn = text(e, "scenario")
            .map(|s| {
                let p = PathBuf::from(&s);
                if p.is_absolute() {
                    p
                } else {
                    dir.join(p)
                }
            })
            .filter(|p| p.is_file());
        let (scn_seed, budget) = scn.as_deref().map_or((None, String::new()), budget_of);
        rows.push(ProvenanceRow {
            what: format!("{} {stage}", ctrl.to_ascii_uppercase()),
            command: command.clone(),
            seed: seed.or(scn_seed),
            budget,
            wall_time_s: wall,
            notes: notes.join("; "),
        });
    };
    if let Some(stages) = v.get("stages").and_then(Value::as_array) {
        for e in stages {
            push(
                &text(e, "controller").unwrap_or_default(),
                &text(e, "stage").unwrap_or_default(),
                e,
            );
        }
    } else if let Some(c) = v.get("controllers").and_then(Value::as_object) {
        for (ctrl, stages) in c {
            for (stage, e) in stages.as_object().into_iter().flatten() {
                push(ctrl, stage, e);
            }
        }
    }
    if let Some(t) = f(&v, "total_wall_time_s") {
        rows.push(ProvenanceRow {
            what: "whole study".into(),
            command,
            seed,
            wall_time_s: Some(t),
            notes: path.display().to_string(),
            ..Default::default()
        });
    }
    rows
}

/// What the page left out, and what re-simulating its animations had to say.
#[derive(Clone, Debug, Default)]
pub struct PageNotes {
    /// One line per trace without an animation (no `.par` or scenario beside it).
    pub notes: Vec<String>,
    /// Warnings of the re-simulations (unknown parameters, an unstable simulation, …).
    pub warnings: Vec<Warning>,
}

/// How the page lists a CPG diagnostics table written at `path` (beside the page).
pub fn table_link(path: &Path, t: &report::CpgTable) -> report::TableLink {
    let name = path
        .file_name()
        .map_or(String::new(), |n| n.to_string_lossy().to_string());
    let failed: Vec<&str> = t
        .checks
        .iter()
        .filter(|c| !c.passed)
        .map(|c| c.name.as_str())
        .collect();
    let mut summary = if t.valid {
        "valid".to_string()
    } else {
        format!("invalid (failed: {})", failed.join(", "))
    };
    if let Some(s) = &t.switch {
        summary.push_str(&format!(
            "; periodic at the switch ({} s): {}",
            report::cpg_table::num(s.time_s),
            if s.periodic_at_switch { "yes" } else { "no" }
        ));
    }
    report::TableLink {
        caption: t.title.clone(),
        href: name,
        summary,
        markdown: report::cpg_markdown(t),
    }
}

/// Writes the page of the report in `files` (traces `traces` of folder `dir`) to `out`.
pub fn write(
    dir: &Path,
    traces: &[PathBuf],
    files: &ReportFiles,
    cpg_figures: &[PathBuf],
    cpg_tables: Vec<report::TableLink>,
    out: &Path,
) -> Result<PageNotes> {
    let title = format!(
        "cpg-walk report: {}",
        dir.canonicalize()
            .unwrap_or_else(|_| dir.to_path_buf())
            .file_name()
            .map_or("results".into(), |n| n.to_string_lossy().to_string())
    );
    let mut page = HtmlReport::from_files(title, files).map_err(report_err)?;
    for p in cpg_figures {
        let cap = p
            .file_stem()
            .map_or(String::new(), |s| s.to_string_lossy().to_string());
        page.cpg.push(
            Media::from_file(p, format!("CPG: {}", cap.trim_start_matches("cpg_")))
                .map_err(report_err)?,
        );
    }
    page.cpg_tables = cpg_tables;
    let mut warnings = Vec::new();
    let mut sim_warnings = Vec::new();
    page.provenance = study_rows(dir);
    // In Table III's order (`report::sort_rows`): the reflex gait, UBG, TLU; two-step, then
    // velocity steps 1–3.
    let paper = crate::spec::paper();
    let mut traces = traces.to_vec();
    traces.sort_by_key(|t| {
        let l = par_of(t).map(|p| labels_for(&p, &LabelOverrides::default()));
        let (c, s) = l.map_or((String::new(), String::new()), |l| (l.controller, l.stage));
        let ctrl = paper.controller_rank(&c);
        let stage = paper.stage_index(&s).unwrap_or(usize::MAX);
        (ctrl, c, stage, t.clone())
    });
    for t in &traces {
        let Some(par) = par_of(t) else {
            warnings.push(format!("{}: no .par beside it; no animation", t.display()));
            continue;
        };
        let Some(scn) = scenario_beside(&par) else {
            warnings.push(format!(
                "{}: no scenario beside it; no animation",
                par.display()
            ));
            continue;
        };
        page.animations
            .push(animation(&par, &scn, &mut sim_warnings)?);
        let (seed, budget) = budget_of(&scn);
        page.provenance.push(ProvenanceRow {
            what: labels_for(&par, &LabelOverrides::default()).label,
            command: format!(
                "cpg-walk replay {} --scenario {}",
                par.display(),
                scn.display()
            ),
            seed,
            budget,
            wall_time_s: None,
            notes: "re-simulated for the table, figures and animation".into(),
        });
    }
    page.notes.extend(warnings.iter().cloned());
    let norm = report::Normative::bundled().map_err(report_err)?;
    page.write(out, &norm, paper).map_err(report_err)?;
    Ok(PageNotes {
        notes: warnings,
        warnings: sim_warnings,
    })
}
