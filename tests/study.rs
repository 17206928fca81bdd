//! The study pipeline (issue 8): the mimic objective, `cpg-walk study --quick`, and the
//! free-parameter counts of the study's scenarios (Table II, §3.7.2, §3.8).

mod common;

use common::{bin, root};
use optim::{ParEntry, ParFile};
use serde_json::Value;
use sim::{MimicObjective, SimulationObjective};
use std::path::{Path, PathBuf};

fn study_dir() -> PathBuf {
    root().join("models/study")
}

fn optimize_json(scenario: &Path, out: &Path, threads: &str) -> Value {
    let o = bin()
        .args(["optimize", "--json", "--threads", threads, "--out"])
        .arg(out)
        .arg(scenario)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn mimic_objective_fits_and_improves_and_writes_weights() {
    let scn = root().join("tests/data/tiny-mimic.scone");
    let (s, m) = MimicObjective::load(&scn).unwrap();
    assert_eq!(s.optimizer.lambda, Some(6));
    // UBG, free = mimic: neuron dynamics 24 + coupling 12 + TA length offset (§3.7.2).
    assert_eq!(m.space.len(), 37);
    assert!(m.space.iter().all(|p| p.std > 0.0));
    // 2 s at 5 ms, one step lost to pairing sensors with the excitations computed from them.
    assert_eq!(m.frames.len(), m.targets.len());
    assert!((395..=400).contains(&m.frames.len()), "{}", m.frames.len());
    assert!(!m.reference.fell);
    // Reference stride frequency: half the reflex gait's step frequency.
    assert!((m.settings.reference_frequency - 0.5 * m.reference.step_frequency_hz).abs() < 1e-12);
    let means = m.means();
    let fit = m.fit(&means).unwrap();
    assert!(fit.rmse.is_finite() && fit.rmse > 0.0, "{}", fit.rmse);
    assert!(fit.cost >= fit.rmse);
    let f0 = m.evaluate(&means).unwrap();
    assert_eq!(f0, m.evaluate(&means).unwrap(), "deterministic");
    // Weights for every motor/reflex/vestibular term not in the space, each with a std > 0
    // (so that the full step's init leaves them free).
    let w = m.weight_entries(&means).unwrap();
    assert!(w.len() >= 40, "{}", w.len());
    assert!(w.iter().all(|e| e.std > 0.0 && e.value.is_finite()));
    assert!(w.iter().any(|e| e.name == "ST.hamstrings.Ib"));

    // A few generations of CMA-ES improve on the generation-0 best; threads do not matter.
    let tmp = tempfile::tempdir().unwrap();
    let a = optimize_json(&scn, &tmp.path().join("a"), "2");
    let best = a["best_fitness"].as_f64().unwrap();
    assert!(best.is_finite());
    let first = std::fs::read_dir(tmp.path().join("a"))
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().to_string())
        .filter(|n| n.starts_with("0000_"))
        .collect::<Vec<_>>();
    assert_eq!(first.len(), 1);
    let f_gen0: f64 = first[0]
        .trim_start_matches("0000_")
        .trim_end_matches(".par")
        .parse()
        .unwrap();
    assert!(best < f_gen0, "best {best} vs generation 0 {f_gen0}");
    let b = optimize_json(&scn, &tmp.path().join("b"), "1");
    let pa = PathBuf::from(a["best_par"].as_str().unwrap());
    let pb = PathBuf::from(b["best_par"].as_str().unwrap());
    assert_eq!(
        std::fs::read_to_string(&pa).unwrap(),
        std::fs::read_to_string(&pb).unwrap()
    );
    // The written .par holds the 37 optimized parameters and the fitted weights, which
    // reproduce the fit of its value column.
    let par = ParFile::read(&pa).unwrap();
    assert_eq!(par.entries.len(), 37 + w.len());
    let vals = par.values_for(&m.space);
    let fit = m.fit(&vals).unwrap();
    for (name, wt) in &fit.weights {
        let e = par.entries.iter().find(|e| &e.name == name);
        if m.space.iter().any(|p| &p.name == name) {
            continue;
        }
        let e = e.unwrap_or_else(|| panic!("{name} missing from the .par"));
        assert!((e.value - wt).abs() <= 1e-7 * wt.abs().max(1.0), "{name}");
    }
    assert!((fit.cost - best).abs() < 1e-9 * best.max(1.0));
}

#[test]
fn bad_mimic_scenario_exits_2_with_file_and_line() {
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("bad.scone");
    let text = std::fs::read_to_string(root().join("tests/data/tiny-mimic.scone"))
        .unwrap()
        .replace("duration = 2", "duration = -1")
        .replace("../../models", &root().join("models").display().to_string());
    std::fs::write(&p, text).unwrap();
    let o = bin()
        .args(["optimize", "--out"])
        .arg(tmp.path().join("o"))
        .arg(&p)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("bad.scone:") && err.contains("duration"),
        "{err}"
    );
}

/// Writes `<dir>/<name>` with every parameter of `space` (value = mean, the spec's std).
fn fake_par(dir: &Path, name: &str, space: &[optim::ParInfo]) {
    let par = ParFile {
        entries: space
            .iter()
            .map(|p| ParEntry {
                name: p.name.clone(),
                value: p.mean,
                mean: p.mean,
                std: p.std,
            })
            .collect(),
        ..ParFile::default()
    };
    par.write(dir.join(name)).unwrap();
}

#[test]
fn study_scenarios_have_the_papers_free_parameter_counts() {
    // Table II / §3.7.2 / §3.8: mimic, full, step 1–3.
    for (ctrl, counts) in [("ubg", [37, 83, 6, 24, 36]), ("tlu", [59, 105, 10, 40, 58])] {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path();
        let prefixes = vec![ctrl.to_string()];
        let prep = |stage: &str| {
            let dst = out.join(format!("{ctrl}-{stage}.scone"));
            study::prepare_scenario(
                &study_dir().join(format!("{ctrl}-{stage}.scone")),
                &dst,
                out,
                &prefixes,
                &[],
            )
            .unwrap();
            dst
        };
        let mimic = prep("mimic");
        let (_, m) = MimicObjective::load(&mimic).unwrap();
        assert_eq!(m.space.len(), counts[0], "{ctrl} mimic");
        // Stand-ins for the earlier stages' results, every parameter free.
        let full = prep("full");
        let space = SimulationObjective::load(&full, &[]).unwrap().space;
        fake_par(out, &format!("{ctrl}-mimic.par"), &space);
        fake_par(out, &format!("{ctrl}-two-step.par"), &space);
        // Issue 26: steps 1 and 2's results, s0 shifted by 0.125 from the two-step values,
        // which step 2 and step 3 warm-start from.
        let shifted: Vec<optim::ParInfo> = space
            .iter()
            .map(|p| {
                let mut p = p.clone();
                if p.name.ends_with(".s0") {
                    p.mean += 0.125;
                }
                p
            })
            .collect();
        fake_par(out, &format!("{ctrl}-step1.par"), &shifted);
        fake_par(out, &format!("{ctrl}-step2.par"), &shifted);
        assert_eq!(
            study::free_parameter_count(&full).unwrap(),
            counts[1],
            "{ctrl} full"
        );
        for (i, st) in ["step1", "step2", "step3"].iter().enumerate() {
            let p = prep(st);
            assert_eq!(
                study::free_parameter_count(&p).unwrap(),
                counts[2 + i],
                "{ctrl} {st}"
            );
            // Warm start (issue 26): steps 2 and 3 start step k's free set at step k's
            // result; the rest of their free set at the two-step values.
            let (scn, obj) = sim::load(&p, &[]).unwrap();
            let init = sim::objective::initial_space(&scn, obj.as_ref()).unwrap();
            for q in init.iter().filter(|q| q.std > 0.0) {
                let two = space.iter().find(|x| x.name == q.name).unwrap().mean;
                let want = if i > 0 && q.name.ends_with(".s0") {
                    two + 0.125
                } else {
                    two
                };
                // The .par file's digits round the shifted value.
                assert!(
                    (q.mean - want).abs() < 1e-9,
                    "{ctrl} {st} {}: {} vs {want}",
                    q.name,
                    q.mean
                );
            }
        }
        // The reflex controller stays locked at the reference gait's values.
        let (scn, obj) = sim::load(&full, &[]).unwrap();
        let init = sim::objective::initial_space(&scn, obj.as_ref()).unwrap();
        let gh = ParFile::read(root().join("models/gh2010-cadence-h0918v3.par")).unwrap();
        for e in &gh.entries {
            let p = init.iter().find(|p| p.name == e.name).unwrap();
            assert_eq!((p.mean, p.std), (e.value, 0.0), "{}", e.name);
        }
    }
}

#[test]
fn quick_study_runs_the_pipeline_and_resumes() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("study");
    let run = || {
        bin()
            .args(["study", "--quick", "--controller", "ubg", "--threads", "2"])
            .arg("--out")
            .arg(&out)
            .arg("--scenarios")
            .arg(study_dir())
            .output()
            .unwrap()
    };
    let o = run();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "ubg-mimic.par",
        "ubg-two-step.par",
        "ubg-two-step.scone",
        "ubg-step1.par",
        "ubg-step2.par",
        "ubg-step3.par",
        "ubg-step3.scone",
        "study.json",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let st: Value =
        serde_json::from_slice(&std::fs::read(out.join("study.json")).unwrap()).unwrap();
    let u = &st["controllers"]["ubg"];
    for s in study::PAPER.iter().map(study::Stage::name) {
        assert_eq!(u[s]["done"], Value::Bool(true), "{s}");
        assert!(u[s]["wall_time_s"].as_f64().unwrap() >= 0.0, "{s}");
    }
    for (s, n) in [
        ("mimic", 37),
        ("full", 83),
        ("step1", 6),
        ("step2", 24),
        ("step3", 36),
    ] {
        assert_eq!(u[s]["free_parameters"].as_u64(), Some(n), "{s}");
    }
    let r = &u["robustness"];
    assert_eq!(
        r["switch_times_s"].as_array().unwrap().len(),
        study::N_SWITCH
    );
    // `switch = periodic` (§3.7.3): every candidate's switch times start at its own switch
    // (quick mode: min = max = 0.5 s) and step by 0.5 s (§3.7.4).
    for c in r["candidates"].as_array().unwrap() {
        let t_p = c["switched_at_s"].as_f64().unwrap();
        assert!((t_p - 0.5).abs() < 0.01, "{c}");
        let times: Vec<f64> = c["switch_times_s"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t.as_f64().unwrap())
            .collect();
        assert_eq!(times, study::robustness::periodic_switch_times(t_p), "{c}");
    }
    let walking = r["walking"].as_u64().unwrap();
    assert!(walking <= study::N_SWITCH as u64);
    assert_eq!(
        r["robust"],
        Value::Bool(walking >= study::MIN_ROBUST as u64)
    );
    assert!(u["mimic"]["rmse"].as_f64().unwrap().is_finite());
    // The two-step .par is the robustness stage's choice, a full-step generation file.
    let sel = PathBuf::from(r["selected"].as_str().unwrap());
    assert_eq!(
        std::fs::read(&sel).unwrap(),
        std::fs::read(out.join("ubg-two-step.par")).unwrap()
    );
    // The mimic .par holds the weights and started the full step.
    let mp = ParFile::read(out.join("ubg-mimic.par")).unwrap();
    assert!(mp.entries.iter().any(|e| e.name == "ST.vasti.Ib"));
    // Velocity steps keep everything but their free set at the two-step values.
    let two = ParFile::read(out.join("ubg-two-step.par")).unwrap();
    let s1 = ParFile::read(out.join("ubg-step1.par")).unwrap();
    for e in &s1.entries {
        let t = two.entries.iter().find(|x| x.name == e.name).unwrap();
        if !e.name.ends_with(".s0") {
            assert_eq!(e.value, t.value, "{}", e.name);
        }
    }
    // Resume: everything is done, nothing changes.
    let before = std::fs::read(out.join("ubg-step3.par")).unwrap();
    let o = run();
    assert!(o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("ubg step3: done, skipped"), "{err}");
    assert_eq!(before, std::fs::read(out.join("ubg-step3.par")).unwrap());
    // An unfinished stage (not marked done) resumes from its run's checkpoint instead of
    // starting over: same generations, same result.
    let hist = out.join("runs/ubg-step3/history.txt");
    let h0 = std::fs::read_to_string(&hist).unwrap();
    let mut st = st;
    st["controllers"]["ubg"]["step3"] = serde_json::json!({});
    std::fs::write(out.join("study.json"), serde_json::to_vec(&st).unwrap()).unwrap();
    std::fs::remove_file(out.join("ubg-step3.par")).unwrap();
    let o = run();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("ubg step2: done, skipped"), "{err}");
    assert!(!err.contains("ubg step3: done, skipped"), "{err}");
    assert_eq!(before, std::fs::read(out.join("ubg-step3.par")).unwrap());
    assert_eq!(h0, std::fs::read_to_string(&hist).unwrap());
    let st: Value =
        serde_json::from_slice(&std::fs::read(out.join("study.json")).unwrap()).unwrap();
    assert_eq!(st["controllers"]["ubg"]["step3"]["done"], Value::Bool(true));
}

#[test]
fn study_with_unknown_controller_exits_2() {
    let tmp = tempfile::tempdir().unwrap();
    let o = bin()
        .args(["study", "--quick", "--controller", "xyz", "--out"])
        .arg(tmp.path())
        .arg("--scenarios")
        .arg(study_dir())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("xyz-mimic.scone"));
}

/// `cpg-walk study --quick --controller ubg` with `extra` arguments into `out`.
fn quick_ubg(out: &Path, extra: &[&str]) -> std::process::Output {
    bin()
        .args(["study", "--quick", "--controller", "ubg", "--threads", "2"])
        .args(extra)
        .arg("--out")
        .arg(out)
        .arg("--scenarios")
        .arg(study_dir())
        .output()
        .unwrap()
}

fn study_json(dir: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(dir.join("study.json")).unwrap()).unwrap()
}

/// Whether an attempt record `a` reaches the nested standing `n` with `margin` (issue 26,
/// `Standing::reaches`): at least its class (walks, valid, robust) and its velocity + margin.
fn reaches(a: &Value, n: &Value, margin: f64) -> bool {
    let class = |x: &Value| {
        let (w, v, r) = (x["walks"] == true, x["valid"] == true, x["robust"] == true);
        u8::from(w) + u8::from(w && v) + u8::from(w && v && r)
    };
    let (va, vn) = (
        a["velocity_mps"].as_f64().unwrap(),
        n["velocity_mps"].as_f64().unwrap(),
    );
    class(a) >= class(n) && va >= vn + margin
}

/// The seed of restart k (crates/study/src/restarts.rs), from the library.
fn restart_seed(base: u64, k: u32) -> u64 {
    study::restarts::restart_seed(base, k)
}

#[test]
fn quick_study_restarts_a_step_below_its_nested_step_and_resumes_the_restart() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("study");
    // A margin no gait reaches: step 2 and step 3 are always below their nested step.
    let args = ["--seed", "7", "--nested-margin", "1000"];
    let o = quick_ubg(&out, &args);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("ubg step3:") && err.contains("restart 2 (IPOP)"),
        "{err}"
    );
    let st = study_json(&out);
    let u = &st["controllers"]["ubg"];
    // Step 1 is nested in nothing: one attempt, no comparison.
    assert_eq!(u["step1"]["attempts"].as_array().unwrap().len(), 1);
    assert!(u["step1"].get("nested_ok").is_none());
    assert!(!out.join("runs/ubg-step1-restart1").exists());
    for (s, n) in [("step2", "step1"), ("step3", "step2")] {
        let r = &u[s];
        assert_eq!(r["nested_in"], n, "{s}");
        let at = r["attempts"].as_array().unwrap();
        assert_eq!(at.len(), 3, "{s}: the first attempt and 2 restarts");
        assert_eq!(r["nested_ok"], false, "{s}: reported as a failure");
        for (k, a) in at.iter().enumerate() {
            let folder = out.join("runs").join(if k == 0 {
                format!("ubg-{s}")
            } else {
                format!("ubg-{s}-restart{k}")
            });
            assert_eq!(
                std::fs::canonicalize(a["folder"].as_str().unwrap()).unwrap(),
                std::fs::canonicalize(&folder).unwrap()
            );
            assert!(folder.join("history.txt").is_file(), "{}", folder.display());
            // IPOP: λ doubles (quick mode's 4), the generations halve (2 → 1, 1).
            assert_eq!(a["lambda"], 4 << k, "{s} {k}");
            assert_eq!(a["max_generations"], [2, 1, 1][k], "{s} {k}");
            let seed = if k == 0 { 7 } else { restart_seed(7, k as u32) };
            assert_eq!(a["seed"], seed, "{s} {k}");
            assert!(!a["choice"].as_str().unwrap().is_empty());
            // The restart's config records its λ.
            let cfg = std::fs::read_to_string(folder.join("config.scone")).unwrap();
            assert!(cfg.contains(&format!("lambda = {}", 4 << k)), "{cfg}");
        }
        // Issue 26: no attempt reaches the nested step, so the step publishes the nested
        // step's own parameters, marked so (and still a failure against this margin).
        for a in at {
            assert_eq!(a["reaches_nested"], false, "{s}: {a}");
            assert!(!reaches(a, &r["nested"], 1000.0), "{s}: {a}");
            let c = &a["candidates"];
            assert!(c["tried"].as_u64().unwrap() >= 1, "{s}: {a}");
            assert_eq!(
                c["tried"],
                c["slower"].as_u64().unwrap() + c["failing_bars"].as_u64().unwrap(),
                "{s}: every candidate is below the nested step"
            );
        }
        assert_eq!(r["no_improvement"], true, "{s}");
        assert!(r.get("published_attempt").is_none(), "{s}");
        assert!(
            r["choice"]
                .as_str()
                .unwrap()
                .starts_with(&format!("no improvement over {n}: none of 3 attempts")),
            "{s}: {}",
            r["choice"]
        );
        assert_eq!(
            std::fs::read(out.join(format!("ubg-{n}.par"))).unwrap(),
            std::fs::read(out.join(format!("ubg-{s}.par"))).unwrap(),
            "{s} publishes {n}'s parameters"
        );
        assert_eq!(r["replay"]["fitness"], u[n]["replay"]["fitness"], "{s}");
        assert_eq!(r["run"], at[0]["folder"]);
    }
    // A killed study resumes the restart it was in: mark step 3 undone and take its last
    // restart away; it is re-run to the same bits (the seed is derived, not drawn).
    let s3 = u["step3"].clone();
    let r2 = out.join("runs/ubg-step3-restart2");
    let pars = |d: &Path| -> Vec<(String, Vec<u8>)> {
        let mut v: Vec<_> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "par"))
            .map(|p| {
                (
                    p.file_name().unwrap().to_string_lossy().to_string(),
                    std::fs::read(&p).unwrap(),
                )
            })
            .collect();
        v.sort();
        v
    };
    let before = pars(&r2);
    let published = std::fs::read(out.join("ubg-step3.par")).unwrap();
    let mut st2 = st.clone();
    st2["controllers"]["ubg"]["step3"] = serde_json::json!({});
    std::fs::write(out.join("study.json"), serde_json::to_vec(&st2).unwrap()).unwrap();
    std::fs::remove_dir_all(&r2).unwrap();
    let o = quick_ubg(&out, &args);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.success(), "{err}");
    assert!(err.contains("ubg step2: done, skipped"), "{err}");
    assert_eq!(before, pars(&r2));
    assert_eq!(published, std::fs::read(out.join("ubg-step3.par")).unwrap());
    let mut a = study_json(&out)["controllers"]["ubg"]["step3"].clone();
    let mut b = s3;
    for v in [&mut a, &mut b] {
        v.as_object_mut().unwrap().remove("wall_time_s");
    }
    assert_eq!(a, b);
}

#[test]
fn quick_study_does_not_restart_a_step_at_or_above_its_nested_step() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("study");
    // A margin every walking step meets against a walking nested step: only a step whose
    // class is lower (it falls where the nested one walks) restarts.
    let o = quick_ubg(&out, &["--nested-margin=-1000"]);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.success(), "{err}");
    let u = &study_json(&out)["controllers"]["ubg"];
    let mut unrestarted = 0;
    for s in ["step2", "step3"] {
        let at = u[s]["attempts"].as_array().unwrap();
        let first_ok = reaches(&at[0], &u[s]["nested"], -1000.0);
        assert_eq!(at[0]["reaches_nested"], first_ok, "{s}: {at:?}");
        // Restarted exactly when the first attempt was below the nested step.
        assert_eq!(at.len() == 1, first_ok, "{s}: {at:?}");
        assert_eq!(
            out.join(format!("runs/ubg-{s}-restart1")).exists(),
            !first_ok,
            "{s}"
        );
        if first_ok {
            unrestarted += 1;
            assert_eq!(u[s]["nested_ok"], true, "{s}");
            assert_eq!(u[s]["no_improvement"], false, "{s}");
            assert_eq!(u[s]["published_attempt"], 0);
            assert!(!err.contains(&format!("ubg {s}: best so far")), "{err}");
        }
    }
    assert!(
        unrestarted >= 1,
        "a step at or above its nested step restarted"
    );
    // Issue 18: each choice says which generation and why.
    for s in ["robustness", "step1", "step2", "step3"] {
        let why = u[s]["choice"].as_str().unwrap_or_default();
        // A restarted step names the published attempt first.
        let why = match why.split_once(": ") {
            Some((a, rest)) if a.starts_with("attempt ") => rest,
            _ => why,
        };
        if u[s]["no_improvement"] == true {
            // The nested step's parameters (issue 26), not a generation of this step.
            assert!(why.starts_with("no improvement over step"), "{s}: {why}");
            assert!(u[s].get("chosen_generation").is_none(), "{s}");
            continue;
        }
        assert!(
            why.starts_with("best: ")
                || why.starts_with("best fails: ")
                || why.starts_with("best is "),
            "{s}: {why}"
        );
        let sel = u[s]["selected"].as_str().unwrap();
        let g: u64 = Path::new(sel).file_name().unwrap().to_str().unwrap()[..4]
            .parse()
            .unwrap();
        assert_eq!(u[s]["chosen_generation"], g, "{s}");
    }
}

/// A study folder's results for comparison: every `.par` under it (relative path →
/// bytes), and `study.json` without wall times, its paths relative to the folder.
fn fingerprint(dir: &Path) -> (Vec<(String, Vec<u8>)>, Value) {
    fn walk(d: &Path, base: &Path, out: &mut Vec<(String, Vec<u8>)>) {
        for e in std::fs::read_dir(d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(&p, base, out);
            } else if p.extension().is_some_and(|x| x == "par") {
                let rel = p.strip_prefix(base).unwrap().to_string_lossy().to_string();
                out.push((rel, std::fs::read(&p).unwrap()));
            }
        }
    }
    let mut pars = Vec::new();
    walk(dir, dir, &mut pars);
    pars.sort();
    let canon = std::fs::canonicalize(dir).unwrap().display().to_string();
    fn strip(v: &mut Value, prefix: &str) {
        match v {
            Value::Object(m) => {
                for k in ["wall_time_s", "partial_wall_time_s", "total_wall_time_s"] {
                    m.remove(k);
                }
                m.values_mut().for_each(|x| strip(x, prefix));
            }
            Value::Array(a) => a.iter_mut().for_each(|x| strip(x, prefix)),
            Value::String(s) => *s = s.replace(prefix, "<study>"),
            _ => {}
        }
    }
    let mut st = study_json(dir);
    strip(&mut st, &canon);
    (pars, st)
}

#[test]
fn study_seeds_match_each_seed_alone_bit_for_bit_with_restarts_and_resume() {
    let tmp = tempfile::tempdir().unwrap();
    let many = tmp.path().join("many");
    let alone = tmp.path().join("alone");
    // Restarts forced (a margin no gait reaches) so that they are covered too.
    let margin = ["--nested-margin", "1000"];
    let o = quick_ubg(&many, &[&["--seeds", "1..2"][..], &margin].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = quick_ubg(&alone, &[&["--seed", "2"][..], &margin].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let seed2 = many.join("seed-2");
    assert!(seed2.join("runs/ubg-step3-restart2").is_dir());
    let (pm, sm) = fingerprint(&seed2);
    let (pa, sa) = fingerprint(&alone);
    assert_eq!(
        pm.iter().map(|p| &p.0).collect::<Vec<_>>(),
        pa.iter().map(|p| &p.0).collect::<Vec<_>>()
    );
    for ((name, a), (_, b)) in pm.iter().zip(&pa) {
        assert!(a == b, "{name} differs between --seeds 1..2 and --seed 2");
    }
    assert_eq!(sm["controllers"], sa["controllers"]);
    assert_eq!(sm["seed"], 2);
    // The two seeds differ.
    let (p1, _) = fingerprint(&many.join("seed-1"));
    assert_ne!(p1, pm);
    // Resume: a second run finds every task done and changes nothing.
    let o = quick_ubg(&many, &[&["--seeds", "1..2"][..], &margin].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(fingerprint(&seed2), (pm, sm));
}

/// `study --quick --seeds 1..2` then `report DIR` on the multi-seed folder (issue 13): the
/// aggregate over seeds in DIR, its cells the medians of the seeds' own values, written the
/// same twice; a broken seed `study.json` is an input error.
#[test]
fn quick_multi_seed_study_reports_the_aggregate() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("seeds");
    let o = bin()
        .args(["study", "--quick", "--seeds", "1..2", "--threads", "2"])
        .arg("--out")
        .arg(&out)
        .arg("--scenarios")
        .arg(study_dir())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = || bin().args(["report", "--json"]).arg(&out).output().unwrap();
    let o = report();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: Value = serde_json::from_slice(&o.stdout).unwrap();
    for f in [
        "table3-seeds.md",
        "table3-seeds.csv",
        "table3-seeds-per-seed.csv",
        "fig-seeds-velocity.svg",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    // `--out` to a folder that does not exist yet: created, the mechanism table included
    // (it is written before the aggregate, which used to create the folder).
    let elsewhere = tmp.path().join("not/yet");
    let o = bin()
        .args(["report"])
        .arg(&out)
        .arg("--out")
        .arg(&elsewhere)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["mechanism-seeds.md", "table3-seeds.md"] {
        assert!(elsewhere.join(f).is_file(), "{f} missing in --out");
    }
    // Issue 26: `aggregate` counts the robust results only, `all_results` every one.
    let a = &j["all_results"];
    assert_eq!(a["seeds"], serde_json::json!([1, 2]));
    // Quick gaits are too short to analyse: every value is the seed's replay summary, and
    // the UBG two-step cell is the median of the two seeds' robustness-stage replays.
    let v: Vec<f64> = [1, 2]
        .iter()
        .map(|s| {
            let st: Value = serde_json::from_slice(
                &std::fs::read(out.join(format!("seed-{s}/study.json"))).unwrap(),
            )
            .unwrap();
            st["controllers"]["ubg"]["robustness"]["replay"]["summary"]["velocity_mps"]
                .as_f64()
                .unwrap()
        })
        .collect();
    let cell = a["cells"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["controller"] == "UBG" && c["stage"] == "two-step")
        .unwrap();
    let med = cell["velocity"]["median"].as_f64().unwrap();
    assert!((med - 0.5 * (v[0] + v[1])).abs() < 1e-12, "{med} vs {v:?}");
    assert_eq!(cell["seeds"], serde_json::json!([1, 2]));
    let robust = j["aggregate"]["cells"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["controller"] == "UBG" && c["stage"] == "two-step")
        .unwrap();
    let per_seed = std::fs::read_to_string(out.join("table3-seeds.md")).unwrap();
    let not_robust = per_seed
        .lines()
        .filter(|l| l.starts_with("| 1 | UBG |") || l.starts_with("| 2 | UBG |"))
        .filter(|l| {
            l.split(" | ")
                .nth(2)
                .is_some_and(|c| c.contains("not robust"))
        })
        .count();
    assert_eq!(
        robust["seeds"].as_array().unwrap().len() + not_robust,
        2,
        "{robust} {per_seed}"
    );
    for c in a["claims"].as_array().unwrap() {
        let n = c["holds"].as_array().unwrap().len() + c["fails"].as_array().unwrap().len();
        assert!(n <= 2, "{c}");
    }
    // The CPG figure of every CPG result (issue 18), even where the quick gait is too
    // short for Table III; the mimic result has no scenario beside it, so no figure.
    for s in [1, 2] {
        let rep = out.join(format!("seed-{s}/report"));
        for (c, first) in [("ubg", "HF: gait"), ("tlu", "RGF: gait")] {
            for st in ["two-step", "step1", "step2", "step3"] {
                let f = rep.join(format!("cpg_{c}-{st}.svg"));
                let svg =
                    std::fs::read_to_string(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
                assert!(
                    svg.contains(first) && svg.contains("free run"),
                    "{}",
                    f.display()
                );
            }
        }
        assert!(!rep.join("cpg_ubg-mimic.svg").exists());
        // ... and its diagnostics table (issue 18), with the verdict and the switch check.
        for c in ["ubg", "tlu"] {
            for st in ["two-step", "step1", "step2", "step3"] {
                let f = rep.join(format!("cpg_{c}-{st}.md"));
                let md =
                    std::fs::read_to_string(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
                assert!(
                    md.contains("**Validity rule: ")
                        && md.contains("| Switch [s] | Periodic at switch")
                        // The quick switch at 0.5 s: no stride compared, not periodic.
                        && md.contains("| 0.5000 | no | 0 | 0 | — | — | — |"),
                    "{}",
                    f.display()
                );
            }
        }
        assert!(!rep.join("cpg_ubg-mimic.md").exists());
    }
    let md = std::fs::read(out.join("table3-seeds.md")).unwrap();
    assert!(report().status.success());
    assert_eq!(md, std::fs::read(out.join("table3-seeds.md")).unwrap());
    std::fs::write(out.join("seed-2/study.json"), "{\"controllers\": [}").unwrap();
    let o = report();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("seed-2") && err.contains("study.json"),
        "{err}"
    );
}

/// Issue 26: a committed seed folder replays bare, as a user would replay it (its scenario
/// beside each published `.par`), to the bits `study.json` recorded, and `cpg-walk report`
/// on it writes `report.html` with the mechanism section in each CPG table. The report runs
/// on a copy at the same depth (the scenarios' paths are relative), so the repository is
/// left as it is.
#[test]
fn committed_seed_folders_replay_bare_and_report() {
    let seeds = root().join("models/study/results/seeds");
    let seed = seeds.join("seed-3");
    let tmp = tempfile::tempdir().unwrap();
    let o = bin()
        .args(["replay", "--json", "--out"])
        .arg(tmp.path().join("x.mcap"))
        .arg(seed.join("ubg-two-step.par"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: Value = serde_json::from_slice(&o.stdout).unwrap();
    let state = study_json(&seed);
    let recorded = &state["controllers"]["ubg"]["robustness"]["replay"]["fitness"];
    assert_eq!(
        j["fitness"].as_f64().unwrap().to_bits(),
        recorded.as_f64().unwrap().to_bits()
    );
    // replay --json carries the mechanism (issue 26).
    let m = &j["cpg"]["mechanism"];
    assert_eq!(m["one_layer"], Value::Bool(true));
    assert_eq!(m["legs_oscillate"], Value::Bool(true));
    // The report, on a copy beside the seed folders.
    let copy = tempfile::Builder::new()
        .prefix(".test-seed-")
        .tempdir_in(&seeds)
        .unwrap();
    for e in std::fs::read_dir(&seed).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        if p.is_file()
            && (name.ends_with(".par") || name.ends_with(".scone") || name == "study.json")
        {
            std::fs::copy(&p, copy.path().join(&name)).unwrap();
        }
    }
    let o = bin().arg("report").arg(copy.path()).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = copy.path().join("report");
    assert!(report.join("report.html").is_file());
    let md = std::fs::read_to_string(report.join("cpg_tlu-two-step.md")).unwrap();
    assert!(
        md.contains("## Mechanism, feedback-free (issue 26)"),
        "{md}"
    );
    assert!(md.contains("| RGF_r / RGE_r | via InF/InE |"), "{md}");
}

/// Issue 26: a committed seed folder of the decoupled variant replays bare under the rule
/// it was selected by (its own `cpg-validity.zml`, `Decoupling { required = 1 }`), which
/// `replay --json` finds as the nearest, so the decoupling checks are part of the verdict
/// there and not in the study as written.
#[test]
fn the_decoupled_variant_s_results_are_judged_by_its_own_rule() {
    let tmp = tempfile::tempdir().unwrap();
    let replay = |par: &Path| -> Value {
        let o = bin()
            .args(["replay", "--json", "--out"])
            .arg(tmp.path().join("x.mcap"))
            .arg(par)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let names = |j: &Value| -> Vec<String> {
        j["cpg"]["checks"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c["name"].as_str().unwrap().to_string())
            .collect()
    };
    let seed = root().join("models/study/results/decoupled/seeds/seed-2");
    let j = replay(&seed.join("tlu-two-step.par"));
    let rule = j["cpg"]["rule_file"].as_str().unwrap();
    assert!(
        rule.ends_with("decoupled/seeds/seed-2/cpg-validity.zml"),
        "{rule}"
    );
    assert!(
        names(&j).iter().any(|n| n == "decoupling:legs"),
        "{}",
        j["cpg"]
    );
    let state = study_json(&seed);
    let rec = &state["controllers"]["tlu"]["robustness"]["replay"];
    assert_eq!(j["cpg"]["valid"], rec["valid"]);
    assert_eq!(
        j["fitness"].as_f64().unwrap().to_bits(),
        rec["fitness"].as_f64().unwrap().to_bits()
    );
    // The study as written measures decoupling but does not make it part of the verdict.
    let j = replay(&root().join("models/study/results/seeds/seed-2/tlu-two-step.par"));
    assert!(
        !names(&j).iter().any(|n| n.starts_with("decoupling")),
        "{}",
        j["cpg"]
    );
}

/// Issue 26: in the committed re-run no velocity step ends below the step nested in it, by
/// the definition (step k + 1's whole-replay velocity at least step k's − 0.005
/// m/s, in every seed, UBG and TLU and the decoupled TLU), and a step marked "no
/// improvement" publishes step k's parameters, byte for byte.
#[test]
fn committed_velocity_steps_are_not_below_their_nested_steps() {
    let results = root().join("models/study/results");
    let (mut compared, mut kept) = (0, 0);
    let mut below = Vec::new();
    for (folder, ctrls) in [
        ("seeds", &["ubg", "tlu"][..]),
        ("decoupled/seeds", &["tlu"][..]),
    ] {
        for seed in 1..=5 {
            let dir = results.join(folder).join(format!("seed-{seed}"));
            let st = study_json(&dir);
            for c in ctrls {
                let v = |k: u32| {
                    st["controllers"][c][format!("step{k}")]["replay"]["summary"]["velocity_mps"]
                        .as_f64()
                        .unwrap_or_else(|| panic!("{}: {c} step{k} has no replay", dir.display()))
                };
                for k in 1..=2 {
                    compared += 1;
                    let d = v(k + 1) - v(k);
                    if d < -study::restarts::NESTED_TOLERANCE_MPS {
                        below.push(format!("{folder} seed {seed} {c} step{} {d:+.3}", k + 1));
                    }
                    let rec = &st["controllers"][c][format!("step{}", k + 1)];
                    if rec["no_improvement"] == true {
                        kept += 1;
                        let par =
                            |k: u32| std::fs::read(dir.join(format!("{c}-step{k}.par"))).unwrap();
                        assert_eq!(par(k), par(k + 1), "{folder} seed {seed} {c} step{}", k + 1);
                    }
                }
            }
        }
    }
    assert_eq!(
        compared, 30,
        "5 seeds × (UBG, TLU, decoupled TLU) × 2 comparisons"
    );
    assert!(below.is_empty(), "nested failures: {below:?}");
    println!("{compared} comparisons, 0 nested failures, {kept} no improvement");
}
