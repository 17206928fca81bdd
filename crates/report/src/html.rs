//! `report.html`: one self-contained page (every image inline as a `data:` URI, no script, no
//! external resource) with Table III against the study, the animations of each solution, the
//! Fig. 4/5-style figures and the provenance of the runs. It opens from disk with no server.
//!
//! The page takes already-encoded media ([`Media`]: GIF, SVG, PNG bytes), so this crate stays
//! free of the simulator; `cpg-walk report` renders the animations and gathers the provenance.

use crate::error::{io_err, ReportError, Result};
use crate::normative::Normative;
use crate::paper::Paper;
use crate::table3::{table3_html, Table3Row};
use crate::writer::ReportFiles;
use base64::Engine as _;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

/// One image for the page.
#[derive(Debug, Clone, PartialEq)]
pub struct Media {
    /// Caption under the image (plain text).
    pub caption: String,
    /// MIME type: `image/gif`, `image/svg+xml`, `image/png`.
    pub mime: String,
    /// The encoded file.
    pub bytes: Vec<u8>,
}

impl Media {
    /// An image read from `path` (MIME type by extension).
    pub fn from_file(path: &Path, caption: impl Into<String>) -> Result<Media> {
        let bytes = std::fs::read(path).map_err(io_err(path))?;
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        let mime = match ext.as_str() {
            "svg" => "image/svg+xml",
            "gif" => "image/gif",
            "png" => "image/png",
            _ => {
                return Err(ReportError::BadTrace {
                    label: path.display().to_string(),
                    msg: format!("`.{ext}` is not an image type the page embeds (svg, gif, png)"),
                })
            }
        };
        Ok(Media {
            caption: caption.into(),
            mime: mime.into(),
            bytes,
        })
    }

    fn data_uri(&self) -> String {
        format!(
            "data:{};base64,{}",
            self.mime,
            base64::engine::general_purpose::STANDARD.encode(&self.bytes)
        )
    }
}

/// A CPG diagnostics table (`cpg_<ctrl>-<stage>.md`, [`crate::cpg_table`]) as the page lists
/// it: a link to the file beside the page, a one-line verdict, and the table's text inline
/// (the page stays self-contained).
#[derive(Debug, Clone, PartialEq)]
pub struct TableLink {
    /// Caption (plain text).
    pub caption: String,
    /// The file's name, relative to the page.
    pub href: String,
    /// One line, e.g. the validity verdict and whether the CPG was periodic at the switch.
    pub summary: String,
    /// The Markdown text.
    pub markdown: String,
}

/// How one result was made.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ProvenanceRow {
    /// What the row is about (e.g. `UBG two-step`, `whole study`).
    pub what: String,
    /// The command that made it.
    pub command: String,
    /// Random seed, where known.
    pub seed: Option<u64>,
    /// Optimization budget (e.g. `λ = 10, 400 generations`), where known.
    pub budget: String,
    /// Wall time [s], where known.
    pub wall_time_s: Option<f64>,
    /// Anything else (selected generation, file).
    pub notes: String,
}

/// Everything the page shows.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct HtmlReport {
    /// Page title.
    pub title: String,
    /// Table III rows (as `write_report` computed them).
    pub rows: Vec<Table3Row>,
    /// Animations of the solutions.
    pub animations: Vec<Media>,
    /// Fig. 4-style figures.
    pub fig4: Vec<Media>,
    /// Fig. 5-style figures.
    pub fig5: Vec<Media>,
    /// CPG figures: every neuron in the gait beside a free run (issue 18).
    pub cpg: Vec<Media>,
    /// CPG diagnostics tables, one per CPG result (issue 18).
    pub cpg_tables: Vec<TableLink>,
    /// Provenance rows.
    pub provenance: Vec<ProvenanceRow>,
    /// Free-text lines shown under the provenance (warnings, what was left out).
    pub notes: Vec<String>,
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Caption of a figure file written by [`crate::write_report`] (`fig4_two-step.svg` →
/// `Fig. 4 (two-step)`).
fn figure_caption(path: &Path) -> String {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default();
    match stem.split_once('_') {
        Some((f, rest)) => {
            let n = f.trim_start_matches("fig");
            format!("Fig. {n}-style: {rest}")
        }
        None => stem,
    }
}

impl HtmlReport {
    /// A page with the rows and figures `write_report` wrote (figures read back from disk).
    pub fn from_files(title: impl Into<String>, files: &ReportFiles) -> Result<HtmlReport> {
        let read = |v: &[std::path::PathBuf]| -> Result<Vec<Media>> {
            v.iter()
                .map(|p| Media::from_file(p, figure_caption(p)))
                .collect()
        };
        Ok(HtmlReport {
            title: title.into(),
            rows: files.rows.clone(),
            fig4: read(&files.fig4)?,
            fig5: read(&files.fig5)?,
            notes: files.warnings.clone(),
            ..Default::default()
        })
    }

    /// The page as one HTML document.
    pub fn to_html(&self, norm: &Normative, paper: &Paper) -> String {
        let mut h = String::new();
        let title = esc(&self.title);
        let _ = write!(
            h,
            "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
             <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
             <title>{title}</title>\n<style>{CSS}</style>\n</head>\n<body>\n<h1>{title}</h1>\n"
        );
        h.push_str("<nav><a href=\"#table\">Table III</a> · <a href=\"#animations\">Animations</a> · <a href=\"#fig4\">Fig. 4</a> · <a href=\"#fig5\">Fig. 5</a> · ");
        if !self.cpg.is_empty() || !self.cpg_tables.is_empty() {
            h.push_str("<a href=\"#cpg\">CPG</a> · ");
        }
        h.push_str("<a href=\"#provenance\">Provenance</a></nav>\n");
        h.push_str("<section id=\"table\"><h2>Table III: spatiotemporal gait parameters</h2>\n");
        h.push_str(
            "<p><em>ours</em>: this run, over the analysed strides (heel strike to heel strike \
             of the right leg; the first 2 and the last stride skipped when enough remain). \
             <em>study</em>: the published Table III of the reproduced study (reference values, \
             not computed here). Values outside the Finley &amp; Cody (1970) normal ranges are \
             marked low/high.</p>\n",
        );
        h.push_str(&table3_html(&self.rows, norm, paper));
        h.push_str("</section>\n");
        gallery(
            &mut h,
            "animations",
            "Animations of the solutions",
            "Drawn by <code>cpg-walk render</code> from the model's own geometry; muscles \
             coloured by activation (blue 0 → red 1), ground reaction forces as green arrows \
             (0.5 m per body weight), the camera follows the pelvis.",
            &self.animations,
            "anim",
        );
        gallery(
            &mut h,
            "fig4",
            "Fig. 4-style: kinematics, kinetics and GRF",
            "Hip, knee, ankle angle and pelvis tilt (deg), joint moments (N·m/kg) and GRF (BW) \
             over the gait cycle; grey band: Falisse et al. (2019) mean ± 1 SD.",
            &self.fig4,
            "fig",
        );
        gallery(
            &mut h,
            "fig5",
            "Fig. 5-style: excitation sources",
            "Per muscle: total excitation, reflex, CPG and vestibular contributions; grey bars: \
             Perry (1992) EMG on-times.",
            &self.fig5,
            "fig",
        );
        // Only a report with a CPG result has the section (a reflex gait has no network).
        if !self.cpg.is_empty() || !self.cpg_tables.is_empty() {
            gallery(
                &mut h,
                "cpg",
                "CPG: every neuron in the gait and free-running",
                "Membrane state u of every neuron over the last two right-leg strides (stance \
             shaded), beside the same length of a feedback-free run from the network's initial \
             state: a neuron flat in the gait, or a network that comes to rest without feedback, \
             is not generating the rhythm.",
                &self.cpg,
                "fig",
            );
            // The gallery closed the section; the tables go inside it.
            if h.ends_with("</section>\n") {
                h.truncate(h.len() - "</section>\n".len());
            }
            if !self.cpg_tables.is_empty() {
                h.push_str("<h3>Diagnostics tables</h3>\n<p>Per neuron the amplitude and frequency in the gait and free-running, phase lags, Matsuoka's condition per half-centre, excitation shares, whether the entrained CPG was periodic at the switch (§3.7.3), and the validity rule's verdict.</p>\n<ul class=\"cpg-tables\">\n");
                for t in &self.cpg_tables {
                    let _ = writeln!(
                        h,
                        "<li><a href=\"{}\">{}</a>: {}<details><summary>table</summary><pre>{}</pre></details></li>",
                        esc(&t.href),
                        esc(&t.caption),
                        esc(&t.summary),
                        esc(&t.markdown)
                    );
                }
                h.push_str("</ul>\n");
            }
            h.push_str("</section>\n");
        }
        h.push_str("<section id=\"provenance\"><h2>Provenance</h2>\n");
        if self.provenance.is_empty() {
            h.push_str("<p>No provenance recorded with these results.</p>\n");
        } else {
            h.push_str("<table id=\"provenance-table\"><thead><tr><th>What</th><th>Command</th><th>Seed</th><th>Budget</th><th>Wall time</th><th>Notes</th></tr></thead><tbody>\n");
            for p in &self.provenance {
                let _ = writeln!(
                    h,
                    "<tr><td>{}</td><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                    esc(&p.what),
                    esc(&p.command),
                    p.seed.map_or("—".into(), |s| s.to_string()),
                    if p.budget.is_empty() { "—".into() } else { esc(&p.budget) },
                    p.wall_time_s.map_or("—".into(), wall),
                    esc(&p.notes)
                );
            }
            h.push_str("</tbody></table>\n");
        }
        if !self.notes.is_empty() {
            h.push_str("<ul class=\"notes\">\n");
            for n in &self.notes {
                let _ = writeln!(h, "<li>{}</li>", esc(n));
            }
            h.push_str("</ul>\n");
        }
        h.push_str("</section>\n<footer>Written by cpg-walk ");
        h.push_str(env!("CARGO_PKG_VERSION"));
        h.push_str(".</footer>\n</body>\n</html>\n");
        h
    }

    /// Writes the page to `path` atomically (a temporary file in the same folder, renamed).
    pub fn write(&self, path: &Path, norm: &Normative, paper: &Paper) -> Result<()> {
        let dir = path
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        std::fs::create_dir_all(dir).map_err(io_err(dir))?;
        let mut b = tempfile::Builder::new();
        #[cfg(unix)]
        {
            // Readable like any file the user writes (a temporary file is owner-only).
            use std::os::unix::fs::PermissionsExt;
            b.permissions(std::fs::Permissions::from_mode(0o644));
        }
        let mut tmp = b.tempfile_in(dir).map_err(io_err(dir))?;
        tmp.write_all(self.to_html(norm, paper).as_bytes())
            .map_err(io_err(path))?;
        tmp.persist(path).map_err(|e| ReportError::Io {
            path: path.to_path_buf(),
            source: e.error,
        })?;
        Ok(())
    }
}

fn wall(s: f64) -> String {
    if s >= 60.0 {
        format!("{:.1} min ({s:.0} s)", s / 60.0)
    } else {
        format!("{s:.1} s")
    }
}

fn gallery(h: &mut String, id: &str, title: &str, intro: &str, media: &[Media], class: &str) {
    let _ = writeln!(h, "<section id=\"{id}\"><h2>{title}</h2>\n<p>{intro}</p>");
    if media.is_empty() {
        h.push_str("<p class=\"none\">None in this report.</p>\n");
    }
    h.push_str("<div class=\"gallery\">\n");
    for m in media {
        let cap = esc(&m.caption);
        let _ = writeln!(
            h,
            "<figure class=\"{class}\"><img src=\"{}\" alt=\"{cap}\"><figcaption>{cap}</figcaption></figure>",
            m.data_uri()
        );
    }
    h.push_str("</div></section>\n");
}

const CSS: &str = "body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;margin:0 auto;max-width:1280px;padding:0 16px 32px;color:#222;background:#fff}\
h1{font-size:1.6em;margin:16px 0 4px}h2{font-size:1.25em;margin-top:28px;border-bottom:1px solid #ddd}\
nav{color:#666}nav a{color:#1a5fb4}\
table{border-collapse:collapse;font-size:.92em;margin:8px 0}th,td{border:1px solid #ccc;padding:3px 7px;text-align:right}\
th{background:#f2f2f2;text-align:center}td:first-child,td:nth-child(2){text-align:left}\
td.study{color:#666}td.out{background:#fff1e6}tr.norm td{background:#f7f7f7;font-style:italic}\
#provenance-table td{text-align:left}code{font-size:.9em}\
.gallery{display:flex;flex-wrap:wrap;gap:12px}figure{margin:0;border:1px solid #e2e2e2;padding:6px;background:#fff}\
figure.fig{flex:1 1 100%}figure.fig img{width:100%;height:auto}figure.anim img{display:block;max-width:100%;height:auto}\
figcaption{font-size:.85em;color:#444;margin-top:4px}footer{margin-top:32px;color:#888;font-size:.8em}";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cpg_section_lists_the_cpg_figures_and_only_when_there_are_some() {
        let norm = Normative::bundled().unwrap();
        let mut page = HtmlReport {
            title: "t".into(),
            ..Default::default()
        };
        let without = page.to_html(&norm, &Paper::default());
        assert!(!without.contains("id=\"cpg\"") && !without.contains("#cpg"));
        page.cpg.push(Media {
            caption: "CPG: tlu-two-step".into(),
            mime: "image/svg+xml".into(),
            bytes: b"<svg xmlns=\"http://www.w3.org/2000/svg\"/>".to_vec(),
        });
        let with = page.to_html(&norm, &Paper::default());
        assert!(with.contains("<section id=\"cpg\">") && with.contains("href=\"#cpg\""));
        assert!(with.contains("alt=\"CPG: tlu-two-step\""));
        assert!(!with.contains("cpg-tables"));
        page.cpg_tables.push(TableLink {
            caption: "CPG diagnostics: tlu-two-step".into(),
            href: "cpg_tlu-two-step.md".into(),
            summary: "valid; periodic at the switch (5 s): yes".into(),
            markdown: "| a | b<c |".into(),
        });
        let tables = page.to_html(&norm, &Paper::default());
        let sec = &tables[tables.find("<section id=\"cpg\">").unwrap()..];
        let sec = &sec[..sec.find("</section>").unwrap()];
        assert!(sec.contains("<a href=\"cpg_tlu-two-step.md\">CPG diagnostics: tlu-two-step</a>"));
        assert!(sec.contains("periodic at the switch (5 s): yes"));
        assert!(sec.contains("<pre>| a | b&lt;c |</pre>"));
        assert!(sec.contains("alt=\"CPG: tlu-two-step\""));
    }
}
