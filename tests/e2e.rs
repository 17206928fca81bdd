//! End-to-end tests of the `cpg-walk` binary on a tiny scenario (`tests/data/tiny-gh2010.scone`:
//! GH2010M18 on H0918v3, 0.3 s, λ = 6).

mod common;

use common::{bin, process, root, tiny};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn optimize(out: &Path, extra: &[&str]) -> Value {
    let o = bin()
        .arg("optimize")
        .arg(tiny())
        .arg("--out")
        .arg(out)
        .args(extra)
        .arg("--json")
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "optimize failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap()
}

fn pars(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().to_string())
        .filter(|n| n.ends_with(".par"))
        .collect();
    v.sort();
    v
}

/// (topic → (schema name, schema encoding, message count)) of an MCAP file.
fn mcap_channels(path: &Path) -> BTreeMap<String, (String, String, usize)> {
    let buf = std::fs::read(path).unwrap();
    let mut out: BTreeMap<String, (String, String, usize)> = BTreeMap::new();
    for m in mcap::MessageStream::new(&buf).unwrap() {
        let m = m.unwrap();
        assert_eq!(m.channel.message_encoding, "json");
        let s = m
            .channel
            .schema
            .as_ref()
            .expect("every channel has a schema");
        let v: Value = serde_json::from_slice(&m.data).expect("JSON message");
        assert!(v.is_object());
        if let Some(ts) = v.get("timestamp") {
            let ns = ts["sec"].as_u64().unwrap() * 1_000_000_000 + ts["nsec"].as_u64().unwrap();
            assert_eq!(
                ns, m.log_time,
                "{}: timestamp field = log time",
                m.channel.topic
            );
        }
        let e =
            out.entry(m.channel.topic.clone())
                .or_insert((s.name.clone(), s.encoding.clone(), 0));
        assert_eq!(e.0, s.name, "one schema per topic");
        e.2 += 1;
    }
    out
}

#[test]
fn optimize_writes_results_folder_and_replay_reads_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let s = optimize(&out, &["--max-generations", "2", "--threads", "2"]);
    assert_eq!(s["generations"], 2);
    assert_eq!(s["evaluations"], 12);
    assert!(s["best_fitness"].as_f64().unwrap().is_finite());
    for f in [
        "config.scone",
        "checkpoint.json",
        "optimization.mcap",
        "model/H0918v3.hfd",
        "init/InitStateH0918Gait10ActA.zml",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let p = pars(&out);
    assert!(!p.is_empty() && p[0].starts_with("0000_"), "{p:?}");
    // The results folder's scenario is self-contained and valid.
    bin()
        .arg("check")
        .arg(out.join("config.scone"))
        .arg(out.join(&p[0]))
        .assert()
        .success();
    let ch = mcap_channels(&out.join("optimization.mcap"));
    assert_eq!(ch["/optimization/generation"].2, 2);
    assert_eq!(ch["/optimization/generation"].1, "jsonschema");
    assert_eq!(ch["/optimization/best_parameters"].2, 2);

    // Replay the folder (its best .par): fitness equals the optimizer's best.
    let mcap = dir.path().join("best.mcap");
    let o = bin()
        .arg("replay")
        .arg(&out)
        .arg("--out")
        .arg(&mcap)
        .arg("--json")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        r["fitness"].as_f64(),
        s["best_fitness"].as_f64(),
        "replay reproduces the optimizer's fitness"
    );
    for k in [
        "duration_s",
        "fell",
        "velocity_mps",
        "step_frequency_hz",
        "step_length_m",
        "cost_of_transport",
    ] {
        assert!(r.get(k).is_some(), "missing {k}");
    }
    let terms = r["measures"].as_object().unwrap();
    assert_eq!(terms.len(), 8, "{terms:?}");
    let sum: f64 = terms
        .values()
        .map(|t| t["weighted"].as_f64().unwrap())
        .sum();
    assert!(
        (sum - r["fitness"].as_f64().unwrap()).abs() < 1e-9,
        "terms add up to the fitness"
    );
    for t in terms.values() {
        assert!(t["value"].is_number() && t["weight"].is_number());
    }

    // The replay MCAP: channels, schemas and message counts.
    let ch = mcap_channels(&mcap);
    let steps = (r["duration_s"].as_f64().unwrap() / 0.005).round() as usize;
    for t in [
        "/dofs/position",
        "/dofs/velocity",
        "/muscles/excitation",
        "/muscles/activation",
        "/muscles/force",
        "/muscles/fiber_length_norm",
        "/muscles/cpg",
        "/muscles/reflex",
        "/muscles/vestibular",
        "/grf",
        "/gait/phase",
        "/controller",
    ] {
        assert_eq!(
            ch.get(t).map(|c| c.2),
            Some(steps),
            "{t}: one message per control step"
        );
        assert_eq!(ch[t].1, "jsonschema");
    }
    assert_eq!(ch["/tf"].0, "foxglove.FrameTransforms");
    assert_eq!(ch["/scene"].0, "foxglove.SceneUpdate");
    let scenes = ch["/scene"].2;
    assert!(
        (29..=31).contains(&scenes),
        "100 Hz scene over 0.3 s: {scenes}"
    );
    assert_eq!(ch["/tf"].2, scenes);
    assert_eq!(ch["/measures"].2, scenes);
    let buf = std::fs::read(&mcap).unwrap();
    let summary = mcap::Summary::read(&buf).unwrap().unwrap();
    let att: Vec<&str> = summary
        .attachment_indexes
        .iter()
        .map(|a| a.name.as_str())
        .collect();
    assert!(
        att.contains(&"scenario.scone")
            && att.contains(&"parameters.par")
            && att.contains(&"model.hfd"),
        "{att:?}"
    );
    assert!(summary.metadata_indexes.iter().any(|m| m.name == "replay"));
    assert!(summary
        .chunk_indexes
        .iter()
        .all(|c| c.compression == "zstd"));
    // The scene shows 7 segments, the ground, 4 contact spheres and the COM.
    for m in mcap::MessageStream::new(&buf).unwrap() {
        let m = m.unwrap();
        if m.channel.topic == "/scene" {
            let v: Value = serde_json::from_slice(&m.data).unwrap();
            let e = &v["entities"][0];
            assert_eq!(e["lines"].as_array().unwrap().len(), 8);
            assert_eq!(e["spheres"].as_array().unwrap().len(), 5);
            break;
        }
    }
}

#[test]
fn two_replays_are_identical_and_threads_do_not_matter() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    let b = dir.path().join("b");
    let sa = optimize(&a, &["--max-generations", "2", "--threads", "1"]);
    let sb = optimize(&b, &["--max-generations", "2", "--threads", "2"]);
    assert_eq!(sa["best_fitness"], sb["best_fitness"]);
    assert_eq!(pars(&a), pars(&b));
    for p in pars(&a) {
        assert_eq!(
            std::fs::read(a.join(&p)).unwrap(),
            std::fs::read(b.join(&p)).unwrap(),
            "{p}"
        );
    }
    let best = a.join(pars(&a).last().unwrap());
    let run = |out: &str| {
        let o = bin()
            .arg("replay")
            .arg(&best)
            .arg("--out")
            .arg(dir.path().join(out))
            .arg("--json")
            .output()
            .unwrap();
        assert!(o.status.success());
        o.stdout
    };
    let (r1, r2) = (run("1.mcap"), run("2.mcap"));
    assert_eq!(r1, r2, "identical summaries");
    assert_eq!(
        std::fs::read(dir.path().join("1.mcap")).unwrap(),
        std::fs::read(dir.path().join("2.mcap")).unwrap()
    );
}

#[test]
fn resume_continues_a_killed_run_exactly() {
    let dir = tempfile::tempdir().unwrap();
    // Killed run: started for many generations, SIGKILLed once a checkpoint exists.
    let killed = dir.path().join("killed");
    let mut child = process()
        .arg("optimize")
        .arg(tiny())
        .arg("--out")
        .arg(&killed)
        .args(["--max-generations", "100000", "--threads", "1"])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let ck = killed.join("checkpoint.json");
    let t0 = std::time::Instant::now();
    while !ck.exists() && t0.elapsed().as_secs() < 20 {
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let g_killed = optim::Cma::load_checkpoint(&ck).unwrap().generation();
    assert!(g_killed >= 1);
    let target = (g_killed + 3).to_string();
    // Reference: the same number of generations, uninterrupted.
    let full = dir.path().join("full");
    let sf = optimize(&full, &["--max-generations", &target]);
    let o = bin()
        .arg("optimize")
        .arg("--resume")
        .arg(&killed)
        .args(["--max-generations", &target, "--json"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let sr: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(sr["generations"], g_killed + 3);
    eprintln!("killed after {g_killed} generations, resumed to {target}");
    assert_eq!(
        sr["best_fitness"], sf["best_fitness"],
        "resumed run = uninterrupted run"
    );
    assert_eq!(
        std::fs::read(full.join("checkpoint.json")).unwrap(),
        std::fs::read(killed.join("checkpoint.json")).unwrap()
    );
    let ch = mcap_channels(&killed.join("optimization.mcap"));
    let logged = ch["/optimization/generation"].2 as u64;
    // Each generation's log chunk is flushed before its checkpoint is written.
    assert_eq!(
        logged,
        g_killed + 3,
        "earlier generations are kept in the log"
    );
}

#[cfg(unix)]
#[test]
fn ctrl_c_finishes_the_generation_and_exits_130() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("int");
    let mut child = process()
        .arg("optimize")
        .arg(tiny())
        .arg("--out")
        .arg(&out)
        .args(["--max-generations", "100000", "--threads", "1"])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    while !out.join("checkpoint.json").exists() && t0.elapsed().as_secs() < 20 {
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    let k = std::process::Command::new("kill")
        .arg("-INT")
        .arg(child.id().to_string())
        .status()
        .unwrap();
    assert!(k.success());
    let st = child.wait().unwrap();
    assert_eq!(st.code(), Some(130));
    // The log was closed properly (it has a summary) and the checkpoint is resumable.
    let buf = std::fs::read(out.join("optimization.mcap")).unwrap();
    assert!(mcap::Summary::read(&buf).unwrap().is_some());
    assert!(out.join("checkpoint.json").exists());
}

fn expect_bad(args: &[&str], needles: &[&str]) {
    let o = bin().args(args).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: `{n}` not in: {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn bad_files_and_usage_give_exit_2_with_useful_messages() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(tiny()).unwrap();
    let write = |name: &str, t: String| {
        let p = root()
            .join("tests/data")
            .join(format!("tmp-{}-{name}", std::process::id()));
        std::fs::write(&p, t).unwrap();
        p
    };
    // Unknown key in the model block.
    let p1 = write(
        "unknown-key.scone",
        text.replace(
            "initial_load = 1",
            "initial_load = 1\n\t\t\tinitial_lod = 1",
        ),
    );
    // Unknown measure type, and an unknown DOF in a DofMeasure.
    let p2 = write(
        "bad-measure.scone",
        text.replace("<< ../../models/measures/Grf14.scone >>", "FooMeasure { }"),
    );
    let p3 = write(
        "bad-dof.scone",
        text.replace(
            "<< ../../models/measures/Grf14.scone >>",
            "DofMeasure { dof = elbow_r }",
        ),
    );
    // An unknown muscle in a reflex.
    let p4 = write("bad-muscle.scone", text.replace("<< ../../models/controllers/ControllerGH2010M18.scone >>", "GaitStateController { ConditionalControllers { ConditionalController { states = \"EarlyStance\" ReflexController { MuscleReflex { target = biceps KF = 1 } } } } }"));
    // A NaN in a .par file, a malformed line.
    let par = dir.path().join("bad.par");
    std::fs::write(
        &par,
        "pelvis_tilt.offset 0.1 0 0.01\nknee_angle_r.offset nan 0 0.01\n",
    )
    .unwrap();
    struct Cleanup(Vec<PathBuf>);
    impl Drop for Cleanup {
        fn drop(&mut self) {
            for p in &self.0 {
                let _ = std::fs::remove_file(p);
            }
        }
    }
    let _cleanup = Cleanup(vec![p1.clone(), p2.clone(), p3.clone(), p4.clone()]);
    {
        expect_bad(&["check", p1.to_str().unwrap()], &[":15", "initial_lod"]);
        expect_bad(
            &[
                "optimize",
                p1.to_str().unwrap(),
                "--out",
                dir.path().join("x").to_str().unwrap(),
            ],
            &["initial_lod"],
        );
        expect_bad(&["check", p2.to_str().unwrap()], &["FooMeasure"]);
        expect_bad(&["check", p3.to_str().unwrap()], &["elbow_r"]);
        expect_bad(&["check", p4.to_str().unwrap()], &["biceps"]);
        expect_bad(&["check", par.to_str().unwrap()], &["bad.par:2", "value"]);
        expect_bad(
            &[
                "replay",
                par.to_str().unwrap(),
                "--scenario",
                tiny().to_str().unwrap(),
            ],
            &["bad.par:2"],
        );
        expect_bad(&["check", "no/such/file.scone"], &["no/such/file.scone"]);
        expect_bad(&["replay", "no/such/dir"], &["no/such/dir"]);
        expect_bad(&["optimize"], &["SCENARIO"]);
        expect_bad(&["frobnicate"], &[]);
        expect_bad(
            &["optimize", "--resume", dir.path().to_str().unwrap()],
            &["checkpoint"],
        );
        expect_bad(
            &[
                "optimize",
                tiny().to_str().unwrap(),
                "--init",
                par.to_str().unwrap(),
                "--out",
                dir.path().join("y").to_str().unwrap(),
            ],
            &["bad.par:2"],
        );
    }
}

#[test]
fn seed_and_init_flags_change_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let a = optimize(&dir.path().join("a"), &["--max-generations", "1"]);
    let b = optimize(
        &dir.path().join("b"),
        &["--max-generations", "1", "--seed", "99"],
    );
    assert_ne!(
        a["best_fitness"], b["best_fitness"],
        "another seed samples other points"
    );
    // --init: lock every parameter but the first (std 0) at a value of the first run's best.
    let base = std::fs::read_to_string(a["best_par"].as_str().unwrap()).unwrap();
    let mut lines = Vec::new();
    for (i, l) in base.lines().enumerate() {
        let f: Vec<&str> = l.split_whitespace().collect();
        let std = if i == 0 { "0.01" } else { "0" };
        lines.push(format!("{} {} {} {std}", f[0], f[1], f[1]));
    }
    let par = dir.path().join("init.par");
    std::fs::write(&par, lines.join("\n")).unwrap();
    let c = optimize(
        &dir.path().join("c"),
        &["--max-generations", "1", "--init", par.to_str().unwrap()],
    );
    let best = std::fs::read_to_string(c["best_par"].as_str().unwrap()).unwrap();
    assert_eq!(best.lines().count(), base.lines().count());
    for (l, m) in best.lines().zip(base.lines()).skip(1) {
        let x: Vec<&str> = l.split_whitespace().collect();
        let y: Vec<&str> = m.split_whitespace().collect();
        assert_eq!(x[0], y[0]);
        assert_eq!(x[1], y[1], "{} is locked by --init", x[0]);
        assert_eq!(x[3].parse::<f64>().unwrap(), 0.0, "{} has std 0", x[0]);
    }
}

#[test]
fn check_accepts_bundled_files_and_help_documents_flags() {
    bin()
        .args([
            "check",
            "models/gh2010-h0918v3.scone",
            "models/H0918v3.hfd",
            "models/init/InitStateH0918Gait10ActA.zml",
            "models/init/H0918GaitRS2Hfd4.par",
        ])
        .assert()
        .success();
    let o = bin().args(["optimize", "--help"]).output().unwrap();
    assert!(o.status.success());
    let h = String::from_utf8_lossy(&o.stdout);
    for f in [
        "--out",
        "--threads",
        "--seed",
        "--max-generations",
        "--resume",
        "--init",
        "--json",
    ] {
        assert!(h.contains(f), "optimize --help lacks {f}");
    }
    let o = bin().args(["replay", "--help"]).output().unwrap();
    let h = String::from_utf8_lossy(&o.stdout);
    for f in ["--scenario", "--out", "--json"] {
        assert!(h.contains(f), "replay --help lacks {f}");
    }
}

/// `replay X.par` without `--out` writes `X.par.mcap` beside its input (SCONE's habit), so
/// replaying a committed gait must leave nothing for git to track (issue 29).
#[test]
fn replays_default_log_beside_a_committed_par_is_ignored_by_git() {
    let dir = tempfile::tempdir().unwrap();
    let par = dir.path().join("gait.par");
    std::fs::copy(root().join("models/gh2010-h0918v3.par"), &par).unwrap();
    let o = bin()
        .arg("replay")
        .arg(&par)
        .arg("--scenario")
        .arg(tiny())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(dir.path().join("gait.par.mcap").is_file());
    for log in [
        "models/gh2010-h0918v3.par.mcap",
        "models/study/x.scone.mcap",
    ] {
        let git = std::process::Command::new("git")
            .current_dir(root())
            .args(["check-ignore", "-q", "--no-index", log])
            .status();
        match git.map(|s| s.code()) {
            Ok(Some(0)) => {}
            Ok(Some(1)) => panic!("{log} is not ignored by .gitignore"),
            other => {
                eprintln!("skipped the .gitignore half: no git checkout here ({other:?})");
                return;
            }
        }
    }
}

#[test]
fn replays_are_bit_identical_on_every_instruction_set() {
    // The step is compiled for AVX-512, AVX2 and plain x86-64 (`plant::step`'s dispatch);
    // forcing each one must give the same full-state log, byte for byte (on a CPU without
    // one, `CPG_WALK_SIMD` falls back to the best it has, which must match too).
    let dir = tempfile::tempdir().unwrap();
    let mut logs = Vec::new();
    for arch in ["scalar", "avx2", "avx512"] {
        let mcap = dir.path().join(format!("{arch}.mcap"));
        let o = bin()
            .env("CPG_WALK_SIMD", arch)
            .args([
                "replay",
                "models/gh2010-h0918v3.par",
                "--scenario",
                "models/gh2010-h0918v3.scone",
                "--json",
                "--out",
            ])
            .arg(&mcap)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        logs.push((arch, o.stdout, std::fs::read(&mcap).unwrap()));
    }
    let (a0, s0, m0) = &logs[0];
    assert!(m0.len() > 1_000_000, "a 20 s full-state log");
    for (a, s, m) in &logs[1..] {
        assert_eq!(s, s0, "summary {a} vs {a0}");
        assert!(m == m0, "MCAP log {a} differs from {a0}");
    }
}

#[test]
fn bench_reports_us_per_step_and_realtime_factor() {
    let o = bin()
        .args(["bench", "--json", "--duration", "0.2"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    let sims = v["simulation"].as_array().unwrap();
    assert!(sims.len() >= 2);
    for s in sims {
        assert!(s["us_per_step"].as_f64().unwrap() > 0.0, "{s}");
        assert!(s["realtime_factor"].as_f64().unwrap() > 0.0, "{s}");
        // On-CPU time (the thread's clock) cannot exceed the wall time of the same best run
        // by more than the clocks' granularity.
        let cpu = s["cpu_us_per_step"].as_f64().unwrap();
        assert!(
            cpu > 0.0 && cpu <= 1.05 * s["us_per_step"].as_f64().unwrap() + 0.05,
            "{s}"
        );
        // The OpenSim mode's rows (issue 30) run ModelOpenSim4's default integrator.
        let osim = s["name"].as_str().unwrap().contains("osim")
            || s["name"].as_str().unwrap().contains("OpenSim");
        let integrator = if osim {
            "semi_explicit_euler2"
        } else {
            "error_control"
        };
        assert_eq!(s["integrator"], integrator, "{s}");
    }
    let names: Vec<&str> = sims.iter().map(|s| s["name"].as_str().unwrap()).collect();
    assert!(
        names.contains(&"plant/osim_constant_excitation"),
        "{names:?}"
    );
    // The plant's integrator steps: each at most one control step (5 ms) long; the error
    // estimate rejects some.
    let p = &sims[0];
    let (acc, rej) = (
        p["accepted_steps"].as_u64().unwrap(),
        p["rejected_steps"].as_u64().unwrap(),
    );
    assert!(acc as f64 >= 200.0 / 5.0 && acc + rej > 0, "{p}");
    assert!(v["optimizer"][0]["us_per_generation"].as_f64().unwrap() > 0.0);
    expect_bad(&["bench", "--duration=-1"], &["duration"]);
    expect_bad(&["bench", "--repeat", "0"], &["repeat"]);
}

#[test]
fn bundled_cpg_scenario_optimizes_and_replays_from_its_folder() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cpg");
    let scn = root().join("models/cpg-ubg-h0918v3.scone");
    let o = bin()
        .arg("optimize")
        .arg(&scn)
        .args(["--max-generations", "1", "--json", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: Value = serde_json::from_slice(&o.stdout).unwrap();
    // The results folder holds its own copies of model, state and CPG network.
    for f in [
        "model/H0918v3.hfd",
        "init/InitStateH0918Gait10ActA.zml",
        "networks/ubg.zml",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    let mcap = dir.path().join("cpg.mcap");
    let o = bin()
        .arg("replay")
        .arg(&out)
        .arg("--out")
        .arg(&mcap)
        .arg("--json")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(r["fitness"], s["best_fitness"]);
    assert!(r["measures"]["Periodicity"]["value"].is_number());
    // Neuron states (u, f, y) are in the controller channel.
    let buf = std::fs::read(&mcap).unwrap();
    let mut seen = false;
    for m in mcap::MessageStream::new(&buf).unwrap() {
        let m = m.unwrap();
        if m.channel.topic == "/controller" {
            let v: Value = serde_json::from_slice(&m.data).unwrap();
            let keys: Vec<&String> = v.as_object().unwrap().keys().collect();
            assert!(
                keys.iter().any(|k| k.ends_with(".u")) && keys.iter().any(|k| k.ends_with(".y")),
                "{keys:?}"
            );
            seen = true;
            break;
        }
    }
    assert!(seen);
}

#[test]
fn scenario_overrides_for_optimize_replay_and_check() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ov");
    // sconecmd's `key.path=value`: λ = 4 instead of 6.
    let s = optimize(&out, &["--max-generations", "2", "CmaOptimizer.lambda=4"]);
    assert_eq!(s["evaluations"], 8);
    let config = std::fs::read_to_string(out.join("config.scone")).unwrap();
    assert!(
        config.contains("# Overrides: CmaOptimizer.lambda=4"),
        "{config}"
    );
    // Replay the folder with a shorter simulation.
    let o = bin()
        .arg("replay")
        .arg(&out)
        .arg("CmaOptimizer.SimulationObjective.max_duration=0.1")
        .arg("--out")
        .arg(dir.path().join("r.mcap"))
        .arg("--json")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(
        (r["duration_s"].as_f64().unwrap() - 0.1).abs() < 1e-9,
        "{r}"
    );
    // An override of a value that the scenario rejects, and of a block it lacks: exit 2.
    expect_bad(
        &[
            "check",
            tiny().to_str().unwrap(),
            "CmaOptimizer.SimulationObjective.max_duration=-1",
        ],
        &["max_duration", "must be > 0"],
    );
    expect_bad(
        &[
            "optimize",
            tiny().to_str().unwrap(),
            "CmaOptimizer.NoSuchObjective.max_duration=1",
            "--out",
            dir.path().join("x").to_str().unwrap(),
        ],
        &["NoSuchObjective"],
    );
}
