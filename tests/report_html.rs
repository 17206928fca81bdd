//! `cpg-walk report` on the committed study solutions writes `report.html`, and the page opens
//! from disk in a real headless Chromium (Debian's package, installed by
//! `scripts/ensure-chromium.sh` when missing; skipped with its reason where it cannot be):
//! Table III has every solution, every figure and animation decodes, no console error.

use assert_cmd::Command;
use serde_json::Value;
use std::path::{Path, PathBuf};

#[path = "../crates/report/tests/support/chromium.rs"]
mod chromium;

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).unwrap();
        }
    }
}

/// A study folder as `cpg-walk study` leaves it: the eight final solutions, each with its
/// scenario beside it, and the study summary; in a copy of `models/` so that the scenarios'
/// relative includes resolve.
fn study_folder(tmp: &Path) -> PathBuf {
    let root = chromium::root();
    copy_dir(&root.join("models"), &tmp.join("models"));
    let study = tmp.join("models/study");
    for c in ["ubg", "tlu"] {
        std::fs::copy(
            study.join(format!("{c}-full.scone")),
            study.join(format!("{c}-two-step.scone")),
        )
        .unwrap();
        // The mimic stage is not a gait result: its scenario goes, so that `report` does not
        // trace it, but its `.par` stays, the full stage's `init` file (read as SCONE reads it).
        std::fs::remove_file(study.join(format!("{c}-mimic.scone"))).unwrap();
    }
    std::fs::copy(
        study.join("results/study-summary.json"),
        study.join("study.json"),
    )
    .unwrap();
    study
}

#[test]
fn report_html_of_the_study_opens_in_headless_chromium() {
    let tmp = tempfile::tempdir().unwrap();
    let study = study_folder(tmp.path());
    let out_dir = tmp.path().join("report");
    let o = Command::cargo_bin("cpg-walk")
        .unwrap()
        .arg("report")
        .arg(&study)
        .arg("--out")
        .arg(&out_dir)
        .arg("--json")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: Value = serde_json::from_slice(&o.stdout).unwrap();
    let html = PathBuf::from(j["html"].as_str().unwrap());
    assert_eq!(html, out_dir.join("report.html"));
    let text = std::fs::read_to_string(&html).unwrap();
    let n_anim = text.matches("<figure class=\"anim\">").count();
    assert_eq!(n_anim, 8, "one animation per final solution");
    // Issue 18: a CPG figure for every CPG solution whose CPG drove (the gait reached the
    // scenarios' switch at 5 s), in its own section.
    let cpg = j["cpg_figures"].as_array().unwrap();
    let mut drove = 0;
    for c in ["ubg", "tlu"] {
        for st in ["two-step", "step1", "step2", "step3"] {
            let t: Value = serde_json::from_slice(
                &std::fs::read(study.join(format!("{c}-{st}.trace.json"))).unwrap(),
            )
            .unwrap();
            let dur = t["summary"]["duration_s"].as_f64().unwrap();
            let fig = out_dir.join(format!("cpg_{c}-{st}.svg"));
            assert_eq!(fig.is_file(), dur > 5.0, "{} ({dur} s)", fig.display());
            drove += usize::from(dur > 5.0);
        }
    }
    assert_eq!(cpg.len(), drove, "{cpg:?}");
    assert_eq!(text.matches("alt=\"CPG: ").count(), drove);
    // ... and its diagnostics table, listed in `report --json` and in the CPG section.
    let tables = j["cpg_tables"].as_array().unwrap();
    assert_eq!(tables.len(), drove, "{tables:?}");
    for t in tables {
        let p = PathBuf::from(t.as_str().unwrap());
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        assert!(
            name.starts_with("cpg_") && name.ends_with(".md") && p.is_file(),
            "{name}"
        );
        assert!(
            text.contains(&format!("<a href=\"{name}\">")),
            "{name} not listed"
        );
    }
    // The TLU two-step table holds what `replay --json` says of the switch at 5 s.
    let tlu = out_dir.join("cpg_tlu-two-step.md");
    if tlu.is_file() {
        let o = Command::cargo_bin("cpg-walk")
            .unwrap()
            .arg("replay")
            .arg(study.join("tlu-two-step.par"))
            .arg("--out")
            .arg(tmp.path().join("tlu.mcap"))
            .arg("--json")
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let r: Value = serde_json::from_slice(&o.stdout).unwrap();
        let sw = &r["cpg"]["switch"];
        let num = |v: &Value| report::cpg_table::num(v.as_f64().unwrap());
        let row = format!(
            "| {} | {} | {} | {} | {} | {} | {} |",
            num(&sw["time_s"]),
            if sw["periodic_at_switch"] == true {
                "yes"
            } else {
                "no"
            },
            sw["strides_checked"],
            sw["converged_in_a_row"],
            sw["worst_neuron"].as_str().unwrap(),
            num(&sw["worst_deviation"]),
            num(&sw["worst_period_change"])
        );
        let md = std::fs::read_to_string(&tlu).unwrap();
        assert!(md.contains(&row), "{row} not in\n{md}");
        assert!(md.contains(&format!(
            "| {} | {} | {} |",
            num(&r["cpg"]["free_frequency_hz"]),
            num(&r["cpg"]["entrained_frequency_hz"]),
            num(&r["cpg"]["stride_frequency_hz"])
        )));
    }
    assert_eq!(text.contains("<section id=\"cpg\">"), drove > 0);
    if drove < 8 {
        eprintln!("only {drove} of 8 committed CPG solutions reach the switch at 5 s: {drove} CPG figures");
    }
    // The report quotes the command that made the committed study (its provenance).
    let summary: Value = serde_json::from_str(
        &std::fs::read_to_string(chromium::root().join("models/study/results/study-summary.json"))
            .unwrap(),
    )
    .unwrap();
    let command = summary["command"].as_str().unwrap();
    let escaped = command
        .replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;");
    assert!(
        text.contains(command) || text.contains(&escaped),
        "the report does not quote the study's command `{command}`"
    );
    assert!(!text.contains("<script") && !text.contains("src=\"http"));
    let chrome = match chromium::ensure() {
        Ok(p) => p,
        Err(why) => {
            eprintln!("skipped the browser part: no headless Chromium: {why}");
            return;
        }
    };
    let probe = "({ rows: [...document.querySelectorAll('#table3 tbody tr')].map(r => r.cells[0].textContent + ' ' + r.cells[1].textContent), \
                  provenance: document.querySelectorAll('#provenance-table tbody tr').length })";
    let c = chromium::check_page(&chrome, &html, 1280, probe).unwrap();
    assert!(c.errors.is_empty(), "browser errors: {:#?}", c.errors);
    let n_img = text.matches("<img").count();
    assert_eq!(c.images.len(), n_img);
    let bad: Vec<&Value> = c.images.iter().filter(|i| i["ok"] != true).collect();
    assert!(bad.is_empty(), "images that did not decode: {bad:?}");
    assert_eq!(
        c.images
            .iter()
            .filter(|i| i["width"] == 320 && i["height"] == 240)
            .count(),
        8
    );
    let rows: Vec<&str> = c.probe["rows"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(rows.len(), 1 + 8, "{rows:?}");
    for r in ["UBG Two-step optimization", "TLU Velocity control step 3"] {
        assert!(rows.contains(&r), "{r} not in {rows:?}");
    }
    assert!(c.probe["provenance"].as_u64().unwrap() >= 8);
    let (w, h, ink) = chromium::png_coverage(&c.screenshot);
    let shot = Path::new(env!("CARGO_TARGET_TMPDIR")).join("study-report-screenshot.png");
    std::fs::write(&shot, &c.screenshot).unwrap();
    eprintln!(
        "study report.html: {:.1} MB, {n_img} images decoded, loaded in {:.2} s; screenshot {w}×{h} px, {:.1} % inked → {}",
        std::fs::metadata(&html).unwrap().len() as f64 / 1e6,
        c.load_s,
        100.0 * ink,
        shot.display()
    );
    assert!(h > 3000 && ink > 0.05, "{w}×{h}, {ink:.3} inked");
}

fn render_cmd(args: &[&str]) -> std::process::Output {
    Command::cargo_bin("cpg-walk")
        .unwrap()
        .current_dir(chromium::root())
        .arg("render")
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn render_draws_the_committed_gaits_and_rejects_bad_input() {
    let tmp = tempfile::tempdir().unwrap();
    let gif = tmp.path().join("a.gif");
    let base = [
        "models/gh2010-h0918v3.par",
        "--scenario",
        "models/gh2010-h0918v3.scone",
        "--from",
        "5",
        "--to",
        "7",
        "--fps",
        "10",
        "--json",
    ];
    let o = render_cmd(&[&base[..], &["--out", gif.to_str().unwrap()]].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["frames"], 21);
    let bytes = std::fs::read(&gif).unwrap();
    assert_eq!(&bytes[..6], b"GIF89a");
    // 480 × 360 logical screen.
    assert_eq!(u16::from_le_bytes([bytes[6], bytes[7]]), 480);
    assert_eq!(u16::from_le_bytes([bytes[8], bytes[9]]), 360);
    assert_eq!(j["clips"][0]["fell"], false);
    // Side by side with the UBG two-step: two panels.
    let svg = tmp.path().join("b.svg");
    let o = render_cmd(
        &[
            &base[..],
            &[
                "--compare",
                "models/study/ubg-two-step.par",
                "--compare-scenario",
                "models/study/ubg-full.scone",
                "--out",
                svg.to_str().unwrap(),
            ],
        ]
        .concat(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"960\""));
    assert!(text.contains("GH2010 reflex") && text.contains("UBG two-step"));
    // Bad input: exit 2, a message naming the flag or file, nothing written.
    for (extra, says) in [
        (vec!["--out", "x.mp4"], "x.mp4"),
        (vec!["--fps", "0", "--out", "y.gif"], "--fps 0: must be > 0"),
        (
            vec!["--from", "50", "--out", "y.gif"],
            "--from 50 s: outside the recording",
        ),
        (vec!["--width", "10", "--out", "y.gif"], "width 10 px"),
        (
            vec!["--from", "5", "--to", "4", "--out", "y.gif"],
            "--to 4 s: must be after --from 5 s",
        ),
    ] {
        let args: Vec<&str> = base[..3].iter().copied().chain(extra).collect();
        let o = render_cmd(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
    // A `--to` past the end: drawn to the last frame, with a warning naming the flag.
    let png = tmp.path().join("c.png");
    let args: Vec<&str> = base[..3]
        .iter()
        .copied()
        .chain(["--to", "1000", "--fps", "1", "--out", png.to_str().unwrap()])
        .collect();
    let o = render_cmd(&args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains(
            "warning: --to 1000 s: past the end of the recording; drawn to its last frame at"
        ),
        "{err}"
    );
    let o = render_cmd(&["no/such.par", "--out", "z.gif"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!chromium::root().join("y.gif").exists() && !chromium::root().join("z.gif").exists());
}
