//! Table III: gait velocity, step frequency and step length per controller and stage, next to the
//! study's published values and the normal ranges, plus the walk ratio (study §4, §5).

use crate::normative::Normative;
use crate::paper::{Paper, StudyValues};
use crate::spatiotemporal::Spatiotemporal;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// One row of our Table III.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Table3Row {
    /// Controller, e.g. `UBG`.
    pub controller: String,
    /// Stage as given by the trace.
    pub stage: String,
    /// Trace label.
    pub label: String,
    /// Our values over the analysed strides.
    pub ours: Spatiotemporal,
    /// Strides averaged.
    pub strides: usize,
    /// Whether the simulation fell.
    pub fell: bool,
}

const QUANTITIES: [(&str, &str, &str); 3] = [
    ("walking_speed", "Gait velocity", "m/s"),
    ("step_frequency", "Step freq.", "Hz"),
    ("step_length", "Step length", "m"),
];

fn ours_of(s: &Spatiotemporal, q: &str) -> f64 {
    match q {
        "walking_speed" => s.velocity_mps,
        "step_frequency" => s.step_frequency_hz,
        _ => s.step_length_m,
    }
}

fn study_of(s: &StudyValues, q: &str) -> f64 {
    match q {
        "walking_speed" => s.velocity_mps,
        "step_frequency" => s.step_frequency_hz,
        _ => s.step_length_m,
    }
}

/// Rows sorted like the study ([`Paper::controller_rank`]: the reflex gait, UBG, TLU, then
/// other controllers by name); within each, the paper's stage order (unknown stages last, by
/// name).
pub fn sort_rows(rows: &mut [Table3Row], paper: &Paper) {
    rows.sort_by(|a, b| {
        let key = |r: &Table3Row| {
            let c = r.controller.to_ascii_uppercase();
            (
                paper.controller_rank(&c),
                c,
                paper.stage_index(&r.stage).unwrap_or(usize::MAX),
                r.stage.clone(),
            )
        };
        key(a).cmp(&key(b))
    });
}

fn flag(v: f64, range: Option<(f64, f64)>) -> &'static str {
    match range {
        Some((lo, _)) if v < lo => " (low)",
        Some((_, hi)) if v > hi => " (high)",
        _ => "",
    }
}

fn f2(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.2}")
    } else {
        "n/a".into()
    }
}

/// Table III as Markdown.
pub fn table3_markdown(rows: &[Table3Row], norm: &Normative, paper: &Paper) -> String {
    let range = |q: &str| norm.range(q).map(|r| (r.min, r.max));
    let mut md = String::new();
    md.push_str("# Table III: spatiotemporal gait parameters\n\n");
    md.push_str(
        "*ours*: this run, over the analysed strides (heel strike to heel strike of one leg, \
         first 2 and last stride skipped when enough remain; for a CPG result only the strides \
         from 2 s after the hand-over to the CPG, the last one skipped: the CPG window, issue 26). \
         *study*: the published Table III of the reproduced study (reference values, not computed here). \
         Normal ranges: Finley & Cody (1970), as cited by the study. \
         (low)/(high): outside the normal range. \
         Walk ratio = step length / step frequency (m·s); the study's walk ratio is derived from its published numbers.\n\n",
    );
    md.push_str("| Controller | Stage | Gait velocity (m/s) ours | study | Step freq. (Hz) ours | study | Step length (m) ours | study | Walk ratio (m·s) ours | study | Strides | Fell |\n");
    md.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    let rng = |q: &str| range(q).map_or("n/a".to_string(), |(a, b)| format!("{a:.2}–{b:.2}"));
    let _ = writeln!(
        md,
        "| Normal ranges | | {} | | {} | | {} | | | | | |",
        rng("walking_speed"),
        rng("step_frequency"),
        rng("step_length")
    );
    for r in rows {
        let study = paper.published(&r.controller, &r.stage);
        let stage = paper.title(&r.stage);
        let _ = write!(md, "| {} | {} |", r.controller, stage);
        for (q, _, _) in QUANTITIES {
            let v = ours_of(&r.ours, q);
            let s = study.map_or("—".to_string(), |s| f2(study_of(&s, q)));
            let _ = write!(md, " {}{} | {} |", f2(v), flag(v, range(q)), s);
        }
        let swr = study.map_or("—".to_string(), |s| {
            f2(s.step_length_m / s.step_frequency_hz)
        });
        let _ = writeln!(
            md,
            " {} | {} | {} | {} |",
            f2(r.ours.walk_ratio_m_s),
            swr,
            r.strides,
            if r.fell { "yes" } else { "no" }
        );
    }
    md
}

/// Table III as tidy CSV: one line per row and quantity (velocity, step frequency, step length, walk ratio).
pub fn table3_csv(rows: &[Table3Row], norm: &Normative, paper: &Paper) -> String {
    let mut csv = String::from(
        "controller,stage,label,quantity,unit,ours,study_published,normal_min,normal_max,in_normal_range,strides,fell\n",
    );
    let num = |v: f64| {
        if v.is_finite() {
            format!("{v:.4}")
        } else {
            String::new()
        }
    };
    let quote = |s: &str| {
        if s.contains([',', '"']) {
            format!("\"{}\"", s.replace('"', "\"\""))
        } else {
            s.to_string()
        }
    };
    for r in rows {
        let study = paper.published(&r.controller, &r.stage);
        let mut line = |q: &str, unit: &str, ours: f64, st: Option<f64>| {
            let range = norm.range(q).map(|x| (x.min, x.max));
            let inr = range.map_or(String::new(), |(a, b)| (ours >= a && ours <= b).to_string());
            let _ = writeln!(
                csv,
                "{},{},{},{},{},{},{},{},{},{},{},{}",
                quote(&r.controller),
                quote(&r.stage),
                quote(&r.label),
                q,
                unit,
                num(ours),
                st.map_or(String::new(), num),
                range.map_or(String::new(), |x| num(x.0)),
                range.map_or(String::new(), |x| num(x.1)),
                inr,
                r.strides,
                r.fell
            );
        };
        for (q, _, unit) in QUANTITIES {
            line(q, unit, ours_of(&r.ours, q), study.map(|s| study_of(&s, q)));
        }
        line(
            "walk_ratio",
            "m*s",
            r.ours.walk_ratio_m_s,
            study.map(|s| s.step_length_m / s.step_frequency_hz),
        );
    }
    csv
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Table III as an HTML `<table id="table3">`: ours against the study per quantity, values
/// outside the normal range marked (class `out`, with "low"/"high").
pub fn table3_html(rows: &[Table3Row], norm: &Normative, paper: &Paper) -> String {
    let range = |q: &str| norm.range(q).map(|r| (r.min, r.max));
    let mut h = String::from("<table id=\"table3\">\n<thead><tr><th rowspan=\"2\">Controller</th><th rowspan=\"2\">Stage</th>");
    for (_, name, unit) in QUANTITIES {
        let _ = write!(h, "<th colspan=\"2\">{name} ({unit})</th>");
    }
    h.push_str("<th colspan=\"2\">Walk ratio (m·s)</th><th rowspan=\"2\">Strides</th><th rowspan=\"2\">Fell</th></tr>\n<tr>");
    for _ in 0..4 {
        h.push_str("<th>ours</th><th>study</th>");
    }
    h.push_str("</tr></thead>\n<tbody>\n<tr class=\"norm\"><td>Normal ranges</td><td>Finley &amp; Cody 1970</td>");
    for (q, _, _) in QUANTITIES {
        let r = range(q).map_or("n/a".to_string(), |(a, b)| format!("{a:.2}–{b:.2}"));
        let _ = write!(h, "<td colspan=\"2\">{r}</td>");
    }
    h.push_str("<td colspan=\"2\"></td><td></td><td></td></tr>\n");
    for r in rows {
        let study = paper.published(&r.controller, &r.stage);
        let stage = paper.title(&r.stage);
        let _ = write!(
            h,
            "<tr><td>{}</td><td>{}</td>",
            html_escape(&r.controller),
            html_escape(&stage)
        );
        for (q, _, _) in QUANTITIES {
            let v = ours_of(&r.ours, q);
            let fl = flag(v, range(q)).trim().trim_matches(['(', ')']);
            let s = study.map_or("—".to_string(), |s| f2(study_of(&s, q)));
            if fl.is_empty() {
                let _ = write!(h, "<td>{}</td><td class=\"study\">{s}</td>", f2(v));
            } else {
                let _ = write!(
                    h,
                    "<td class=\"out\">{} <small>{fl}</small></td><td class=\"study\">{s}</td>",
                    f2(v)
                );
            }
        }
        let swr = study.map_or("—".to_string(), |s| {
            f2(s.step_length_m / s.step_frequency_hz)
        });
        let _ = writeln!(
            h,
            "<td>{}</td><td class=\"study\">{swr}</td><td>{}</td><td>{}</td></tr>",
            f2(r.ours.walk_ratio_m_s),
            r.strides,
            if r.fell { "yes" } else { "no" }
        );
    }
    h.push_str("</tbody>\n</table>\n");
    h
}
