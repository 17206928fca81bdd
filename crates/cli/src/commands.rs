//! The commands: flags → library calls → printing.

use crate::progress::Progress;
use crate::{
    BenchArgs, CheckArgs, CompareArgs, ExecutorArg, OptimizeArgs, RenderArgs, ReplayArgs,
    ReportArgs, RobustnessArgs, StudyArgs, TraceArgs,
};
use serde_json::{json, Value};
use sim::{Error, Override, Result, RunSettings, Warning};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use study::trace::{default_trace_path, labels_for, save, trace_json, trace_par, LabelOverrides};

fn warn(ws: &[Warning]) {
    for w in ws {
        eprintln!("warning: {w}");
    }
}

pub fn overrides(words: &[String]) -> Result<Vec<Override>> {
    words
        .iter()
        .map(|w| Override::parse(w).map_err(Error::from))
        .collect()
}

/// A bundled file under `models/`, from the working folder or the source tree.
fn bundled(name: &str) -> PathBuf {
    let local = Path::new("models").join(name);
    if local.exists() {
        return local;
    }
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../models")
        .join(name)
}

/// `cpg-walk optimize`.
pub fn optimize(a: OptimizeArgs, cancel: &AtomicBool) -> Result<()> {
    let settings = RunSettings {
        threads: a.threads.unwrap_or(0),
        seed: a.seed,
        max_generations: a.max_generations,
        init: a.init,
        start_over: a.start_over,
    };
    let mut run = match &a.resume {
        Some(dir) => sim::OptimizationRun::resume(dir, &settings)?,
        None => {
            let s = a
                .scenario
                .ok_or_else(|| Error::input("optimize: no SCENARIO given"))?;
            let out = a.out.unwrap_or_else(|| {
                PathBuf::from("results").join(
                    s.file_stem()
                        .map(|x| x.to_string_lossy().to_string())
                        .unwrap_or_default(),
                )
            });
            sim::OptimizationRun::create(&s, &overrides(&a.overrides)?, &out, &settings)?
        }
    };
    warn(run.warnings());
    let mut p = Progress::default();
    let outcome = run.run(cancel, |e| p.event(e))?;
    p.finish(&outcome, a.json);
    outcome.into_result().map(|_| ())
}

/// `cpg-walk compare`.
pub fn compare(a: CompareArgs) -> Result<()> {
    use sim::sto::{Group, Storage};
    let run = Storage::read(&a.run)?;
    let reference = Storage::read(&a.reference)?;
    let mut thresholds = Vec::new();
    for t in &a.threshold {
        let bad = |m: String| Error::input(format!("--threshold {t}: {m}"));
        let (g, v) = t
            .split_once('=')
            .ok_or_else(|| bad("expected GROUP=VALUE".into()))?;
        let g: Group = g.trim().parse().map_err(bad)?;
        let v: f64 = v
            .trim()
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite() && *v >= 0.0)
            .ok_or_else(|| bad("the value must be a number ≥ 0".into()))?;
        thresholds.push((g, v / g.display_unit().1));
    }
    let c = sim::sto::compare(
        &run,
        &a.run,
        &reference,
        &a.reference,
        &sim::sto::CompareOptions {
            from: a.from,
            to: a.to,
            thresholds,
        },
    )?;
    if a.json {
        println!("{}", c.to_json());
        return Ok(());
    }
    println!(
        "{} against {}: {:.3}–{:.3} s, {} rows",
        a.run.display(),
        a.reference.display(),
        c.from,
        c.to,
        c.samples
    );
    println!(
        "  {:<16} {:>4} {:>10} {:>10}  {:<28} {:>10}  first over threshold",
        "group", "n", "rms", "max", "(channel @ s)", "threshold"
    );
    for g in &c.groups {
        let (unit, k) = g.group.display_unit();
        let first = match &g.first_exceeds {
            Some((t, ch)) => format!("{t:.3} s ({ch})"),
            None => "never".to_string(),
        };
        println!(
            "  {:<16} {:>4} {:>10.4} {:>10.4}  {:<28} {:>10}  {first}",
            g.group.name(),
            g.channels.len(),
            g.rms * k,
            g.max * k,
            format!("{} @ {:.3}", g.max_channel, g.max_time),
            format!("{} {unit}", g.threshold * k),
        );
    }
    for g in &c.missing {
        println!("  {:<16} not in {}", g.name(), a.run.display());
    }
    Ok(())
}

/// `cpg-walk replay`. Ctrl-C (or SIGTERM) stops it; the file at the output is then left
/// as it was (exit 130).
pub fn replay(a: ReplayArgs, cancel: std::sync::Arc<AtomicBool>) -> Result<()> {
    if let Some(i) = a.sto_interval {
        if !(i >= 0.0 && i.is_finite()) {
            return Err(Error::input(format!("--sto-interval {i}: must be ≥ 0 [s]")));
        }
    }
    // Issue 26: the CPG verdict by the study's rule found as the report finds it, the
    // nearest `cpg-validity.zml` at or above the result's folder (else the defaults).
    let dir = if a.par_or_dir.is_dir() {
        a.par_or_dir.clone()
    } else {
        a.par_or_dir
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_default()
    };
    let rule_file = study::robustness::validity_file_above(&dir);
    let rule = study::robustness::validity_rule_above(&dir)?;
    let r = sim::replay::replay(&sim::replay::ReplayOptions {
        rule,
        par_or_dir: a.par_or_dir,
        scenario: a.scenario,
        overrides: overrides(&a.overrides)?,
        out: a.out,
        cancel: Some(cancel),
        sto: a.sto,
        sto_interval: a.sto_interval,
    });
    let r = match r {
        Err(Error::Interrupted) => {
            eprintln!("interrupted: replay stopped; nothing was written");
            std::process::exit(130);
        }
        r => r?,
    };
    if let Some(n) = &r.note {
        eprintln!("{}", crate::words::scenario_note(n));
    }
    warn(&r.warnings);
    if let Some(p) = &r.sto {
        eprintln!("storage: {}", p.display());
    }
    let ev = &r.evaluation;
    if a.json {
        let mut j = ev.summary_json();
        if let Some(c) = &r.cpg {
            j["cpg"] = sim::cpg::cpg_json(c);
            j["cpg"]["rule_file"] = match &rule_file {
                Some(f) => json!(f.display().to_string()),
                None => json!(null),
            };
        }
        println!("{j}");
        return stalled(ev);
    }
    println!(
        "fitness {:.6}  ({} → {})",
        ev.fitness,
        r.par.display(),
        r.out.display()
    );
    for t in &ev.terms {
        println!(
            "  {:<32} value {:>12.6}  weight {:>8}  weighted {:>12.6}",
            t.name, t.value, t.weight, t.weighted
        );
    }
    println!("  {}", ev.summary);
    if let Some(c) = &r.cpg {
        let d = &c.diagnostics;
        println!(
            "  CPG: {}; free {:.3} Hz, entrained {:.3} Hz, stride {:.3} Hz",
            if c.validity.valid {
                "valid"
            } else {
                "NOT valid"
            },
            d.free_frequency,
            d.entrained_frequency,
            d.stride_frequency
        );
        for f in c.validity.failures() {
            println!("    fails {}: {}", f.name, f.detail);
        }
        if let Some(s) = &c.switch {
            println!(
                "  switch at {:.3} s: entrained CPG {}periodic ({} of {} strides converged in a row, {} compared)",
                s.time_s,
                if s.periodic_at_switch { "" } else { "NOT " },
                s.converged_in_a_row,
                s.strides,
                s.strides_checked
            );
        }
    }
    stalled(ev)
}

/// A replay whose integration stalled failed (exit 1), after its summary was printed.
fn stalled(ev: &sim::Evaluation) -> Result<()> {
    match (&ev.error, ev.failed) {
        (Some(e), true) => Err(Error::runtime(e.clone())),
        _ => Ok(()),
    }
}

/// `cpg-walk render`.
pub fn render(a: RenderArgs) -> Result<()> {
    if a.compare_scenario.len() > a.compare.len() {
        return Err(Error::input(format!(
            "{} --compare-scenario for {} --compare",
            a.compare_scenario.len(),
            a.compare.len()
        )));
    }
    let d = render::Options::default();
    let options = render::Options {
        width: a.width.unwrap_or(d.width),
        height: a.height.unwrap_or(d.height),
        fps: a.fps.unwrap_or(d.fps),
        from: a.from,
        to: a.to,
        layout: if a.overlay {
            render::Layout::Overlay
        } else {
            render::Layout::SideBySide
        },
        ..d
    };
    let compare = a
        .compare
        .iter()
        .enumerate()
        .map(|(i, c)| (c.clone(), a.compare_scenario.get(i).cloned()))
        .collect();
    let r = study::render_results(&study::RenderRequest {
        par_or_dir: a.par_or_dir,
        scenario: a.scenario,
        out: a.out,
        compare,
        options,
    })
    .map_err(crate::words::render_failure)?;
    for c in &r.clips {
        warn(&c.warnings);
    }
    if let Some(c) = &r.cut {
        eprintln!("warning: {}", crate::words::window_cut(c));
    }
    if a.json {
        println!(
            "{}",
            json!({
                "out": r.out.display().to_string(),
                "format": format!("{:?}", r.format).to_ascii_lowercase(),
                "frames": r.frames,
                "bytes": r.bytes,
                "simulate_s": r.simulate_s,
                "render_s": r.render_s,
                "clips": r.clips.iter().map(|c| json!({
                    "label": c.recording.label,
                    "duration_s": c.recording.summary.duration_s,
                    "fell": c.recording.summary.fell,
                    "velocity_mps": c.recording.summary.velocity_mps,
                })).collect::<Vec<_>>(),
            })
        );
        return Ok(());
    }
    for c in &r.clips {
        let s = &c.recording.summary;
        println!(
            "  {:<24} {}{}",
            c.recording.label,
            render::anim::summary_line(&c.recording),
            if s.fell {
                format!("  fell at {:.2} s", s.duration_s)
            } else {
                String::new()
            }
        );
    }
    println!(
        "wrote {} ({} frames, {:.0} kB): simulated in {:.2} s, drawn and encoded in {:.2} s",
        r.out.display(),
        r.frames,
        r.bytes as f64 / 1000.0,
        r.simulate_s,
        r.render_s
    );
    Ok(())
}

/// `cpg-walk check`: every file is checked; words `key=value` that name no file are
/// overrides for the scenarios among them.
pub fn check(a: CheckArgs) -> Result<()> {
    let (words, files): (Vec<PathBuf>, Vec<PathBuf>) = a
        .files
        .into_iter()
        .partition(|f| !f.exists() && f.to_str().is_some_and(Override::looks_like));
    let words: Vec<String> = words
        .iter()
        .map(|w| w.to_string_lossy().to_string())
        .collect();
    let ov = overrides(&words)?;
    let model = bundled("H0918v3.hfd");
    let mut failed = 0;
    let is_par = |f: &Path| f.extension().is_some_and(|e| e.eq_ignore_ascii_case("par"));
    for f in &files {
        let r = match &a.scenario {
            Some(scn) if is_par(f) => sim::check::check_par_for(f, scn, &ov),
            _ => sim::check::check_file(f, &ov, &model),
        };
        match r {
            Ok(c) => {
                warn(&c.warnings);
                println!("ok: {} ({})", f.display(), c.description);
            }
            Err(e) => {
                eprintln!("error: {}", crate::words::describe(&e));
                failed += 1;
            }
        }
    }
    if failed > 0 {
        return Err(Error::input(format!(
            "{failed} of {} files failed the check",
            files.len()
        )));
    }
    Ok(())
}

/// `cpg-walk bench`.
pub fn bench(a: BenchArgs) -> Result<()> {
    // The default scenario runs its committed walking gait (a falling gait would time only
    // the steps before the fall); another scenario runs at its parameter means.
    let (scenario, par) = match &a.scenario {
        Some(s) => (s.clone(), None),
        None => (
            bundled("gh2010-h0918v3.scone"),
            Some(bundled("gh2010-h0918v3.par")),
        ),
    };
    let r = sim::bench::run(&scenario, par.as_deref(), a.duration, a.repeat)?;
    // The OpenSim mode (issue 30): SCONE's OpenSim example with its published gait.
    let osim_scenario = bundled("opensim/Gait2D - H0918 - OpenSim4.scone");
    let osim = sim::bench::opensim(
        &osim_scenario,
        Some(&bundled("opensim/init/H0918GaitRS2Osim4.par")),
        a.duration,
        a.repeat,
    )?;
    let osim_name = osim_scenario
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default();
    let tp = match a.throughput_generations {
        0 => None,
        g => Some(sim::bench::optimization_throughput(
            &scenario,
            par.as_deref(),
            g,
            &a.throughput_threads,
        )?),
    };
    let tp_json = |t: &sim::bench::Throughput| {
        t.runs
            .iter()
            .enumerate()
            .map(|(i, run)| {
                let mut v = json!(run);
                v["name"] = json!("optim/throughput");
                v["efficiency"] = json!(t.efficiency(i));
                v
            })
            .collect::<Vec<_>>()
    };
    let (p, o) = (&r.plant, &r.objective);
    if a.json {
        let out = json!({
            "simulation": [
                {
                    "name": "plant/constant_excitation",
                    "us_per_step": p.us_per_step,
                    "cpu_us_per_step": r.plant_cpu_us_per_step,
                    "integrator": r.integrator,
                    "realtime_factor": p.realtime_factor,
                    "steps": p.steps,
                    "substep_s": p.substep_s,
                    "simulated_s": p.simulated_s,
                    "non_finite": p.non_finite,
                    "accepted_steps": p.accepted_steps,
                    "rejected_steps": p.rejected_steps,
                    "simd": r.simd,
                    "stages_us": {
                        "kinematics": r.stages.kinematics_us,
                        "passive_forces": r.stages.passive_forces_us,
                        "muscle_paths": r.stages.muscle_paths_us,
                        "muscle_forces": r.stages.muscle_forces_us,
                        "mass_matrix": r.stages.mass_matrix_us,
                        "solve": r.stages.solve_us,
                        "integration": r.stages.integration_us,
                        "outputs_per_control_step": r.stages.outputs_us,
                        "sum_per_step": r.stages.per_step_us(r.substeps),
                    },
                },
                {
                    "name": format!("objective/{}", r.name),
                    "us_per_step": o.us_per_step,
                    "cpu_us_per_step": o.cpu_us_per_step,
                    "integrator": r.integrator,
                    "us_per_control_step": o.us_per_control_step,
                    "realtime_factor": o.realtime_factor,
                    "simulated_s": o.simulated_s,
                    "fell": o.fell,
                    "fitness": o.fitness,
                },
                {
                    "name": "plant/osim_constant_excitation",
                    "us_per_step": osim.us_per_simulated_ms,
                    "cpu_us_per_step": osim.cpu_us_per_simulated_ms,
                    "integrator": "semi_explicit_euler2",
                    "realtime_factor": osim.realtime_factor,
                    "simulated_s": osim.simulated_s,
                    "non_finite": osim.non_finite,
                    "accepted_steps": osim.accepted_steps,
                    "rejected_steps": osim.rejected_steps,
                    "evaluations": osim.evaluations,
                },
                {
                    "name": format!("objective/{osim_name}"),
                    "us_per_step": osim.objective.us_per_step,
                    "cpu_us_per_step": osim.objective.cpu_us_per_step,
                    "integrator": "semi_explicit_euler2",
                    "us_per_control_step": osim.objective.us_per_control_step,
                    "realtime_factor": osim.objective.realtime_factor,
                    "simulated_s": osim.objective.simulated_s,
                    "fell": osim.objective.fell,
                    "fitness": osim.objective.fitness,
                }
            ],
            "optimizer": r.cma_update.iter().map(|c| json!({
                "name": "optim/update",
                "n": c.n,
                "lambda": c.lambda,
                "us_per_generation": c.us_per_generation,
                "us_per_eigendecomposition": c.us_per_eigendecomposition,
            })).chain(std::iter::once(json!({
                "name": "optim/ellipsoid10",
                "evaluations_per_second": r.ellipsoid.evaluations_per_second,
                "median_evaluations": r.ellipsoid.median_evaluations,
            }))).chain(tp.iter().flat_map(tp_json)).collect::<Vec<_>>()
        });
        println!("{out}");
        return Ok(());
    }
    println!(
        "plant/constant_excitation: {:.2} µs per simulated ms ({:.2} on-CPU), {:.1}× real time ({:.2} s simulated, {}, {})",
        p.us_per_step, r.plant_cpu_us_per_step, p.realtime_factor, p.simulated_s, r.integrator, r.simd
    );
    let st = &r.stages;
    println!(
        "  stages [µs/call]: kinematics {:.3}, passive forces {:.3}, muscle paths {:.3}, muscle forces {:.3}, mass matrix {:.3}, solve {:.3}, integration {:.3}, outputs {:.3} (per control step); sum {:.3} per substep",
        st.kinematics_us,
        st.passive_forces_us,
        st.muscle_paths_us,
        st.muscle_forces_us,
        st.mass_matrix_us,
        st.solve_us,
        st.integration_us,
        st.outputs_us,
        st.per_step_us(r.substeps)
    );
    println!(
        "objective/{}: {:.2} µs per simulated ms ({:.2} on-CPU; {:.1} µs/control step), {:.1}× real time ({:.2} s simulated{})",
        r.name,
        o.us_per_step,
        o.cpu_us_per_step,
        o.us_per_control_step,
        o.realtime_factor,
        o.simulated_s,
        if o.fell { ", fell" } else { "" }
    );
    println!(
        "plant/osim_constant_excitation: {:.2} µs per simulated ms ({:.2} on-CPU), {:.1}× real time ({:.2} s simulated{}, semi_explicit_euler2: {} steps, {} rejected, {} evaluations)",
        osim.us_per_simulated_ms,
        osim.cpu_us_per_simulated_ms,
        osim.realtime_factor,
        osim.simulated_s,
        if osim.non_finite { ", non-finite" } else { "" },
        osim.accepted_steps,
        osim.rejected_steps,
        osim.evaluations
    );
    let oo = &osim.objective;
    println!(
        "objective/{osim_name}: {:.2} µs per simulated ms ({:.2} on-CPU; {:.1} µs/control step), {:.1}× real time ({:.2} s simulated{})",
        oo.us_per_step,
        oo.cpu_us_per_step,
        oo.us_per_control_step,
        oo.realtime_factor,
        oo.simulated_s,
        if oo.fell { ", fell" } else { "" }
    );
    for c in &r.cma_update {
        println!(
            "optim/update: n = {}, λ = {}: {:.1} µs/generation",
            c.n, c.lambda, c.us_per_generation
        );
    }
    println!(
        "optim/ellipsoid10: {:.0} evaluations/s (median {} evaluations to 1e-8)",
        r.ellipsoid.evaluations_per_second, r.ellipsoid.median_evaluations
    );
    if let Some(t) = &tp {
        for (i, run) in t.runs.iter().enumerate() {
            println!(
                "optim/throughput: {} thread(s), {} generations: {:.1} evaluations/s ({:.1} simulated s per wall s), efficiency {:.0} %; evaluating {:.2} s (ideal {:.2} s, work {:.2} s), serial {:.3} s",
                run.threads,
                run.generations,
                run.evaluations_per_s,
                run.simulated_s / run.wall_s,
                100.0 * t.efficiency(i),
                run.evaluating_s,
                run.ideal_evaluating_s,
                run.evaluation_sum_s,
                run.serial_s
            );
        }
    }
    Ok(())
}

/// `cpg-walk trace`.
pub fn trace(a: TraceArgs) -> Result<()> {
    let (par, scn, note) = sim::results::locate_noted(&a.par_or_dir, a.scenario.as_deref())?;
    if let Some(n) = &note {
        eprintln!("{}", crate::words::scenario_note(n));
    }
    let labels = labels_for(
        &par,
        &LabelOverrides {
            label: a.label,
            controller: a.controller,
            stage: a.stage,
        },
    );
    let t = trace_par(&par, &scn, &labels, a.max_duration)?;
    warn(&t.warnings);
    let out = a.out.unwrap_or_else(|| default_trace_path(&par));
    save(&t.trace, &out)?;
    let trace = &t.trace;
    if a.json {
        println!("{}", trace_json(&out, trace, &t.evaluation));
        return Ok(());
    }
    let s = &trace.summary;
    println!("{}  ({} → {})", trace.label, par.display(), out.display());
    println!(
        "  {} samples, {} heel strikes, {} toe-offs; duration {:.3} s{}  velocity {:.3} m/s  step frequency {:.3} Hz  step length {:.3} m",
        trace.time.len(),
        trace.heel_strikes.len(),
        trace.toe_offs.len(),
        s.duration_s,
        if s.fell { " (fell)" } else { "" },
        s.velocity_mps,
        s.step_frequency_hz,
        s.step_length_m
    );
    Ok(())
}

pub fn tracing(par: &Path, scn: &Path) {
    eprintln!("tracing {} with {} …", par.display(), scn.display());
}

/// Prints a report's outcome (as `cpg-walk report` does).
pub fn print_report(r: &study::ReportOutcome, as_json: bool) {
    warn(&r.trace_warnings);
    // A trace without its `.par` (made by `cpg-walk trace`) has no animation: a note, not a
    // warning about the report's figures.
    for n in &r.page_notes {
        eprintln!("note: {n}");
    }
    let f = &r.files;
    if as_json {
        let s =
            |v: &[PathBuf]| -> Vec<String> { v.iter().map(|p| p.display().to_string()).collect() };
        let mut warnings: Vec<String> = r.trace_warnings.iter().map(|w| w.to_string()).collect();
        warnings.extend(f.warnings.iter().cloned());
        let j = json!({
            "traced": s(&r.traced),
            "traces": s(&r.traces),
            "out": r.out.display().to_string(),
            "table3_md": f.table3_md.display().to_string(),
            "table3_csv": f.table3_csv.display().to_string(),
            "fig4": s(&f.fig4),
            "fig5": s(&f.fig5),
            "curves": s(&f.curves),
            "readme": f.readme.display().to_string(),
            "cpg_figures": s(&r.cpg_figures),
            "cpg_tables": s(&r.cpg_tables),
            "html": r.html.display().to_string(),
            "rows": serde_json::to_value(&f.rows).unwrap_or(Value::Null),
            "warnings": warnings,
        });
        println!("{j}");
        return;
    }
    for w in &f.warnings {
        eprintln!("warning: {w}");
    }
    for p in &r.traced {
        println!("traced  {}", p.display());
    }
    let written = [&f.table3_md, &f.table3_csv]
        .into_iter()
        .chain(&f.fig4)
        .chain(&f.fig5)
        .chain(&f.curves)
        .chain(&r.cpg_figures)
        .chain(&r.cpg_tables)
        .chain([&f.readme, &r.html]);
    for p in written {
        println!("wrote   {}", p.display());
    }
    for r in &f.rows {
        println!(
            "  {:<24} {:>2} strides{}  velocity {:.3} m/s  step frequency {:.3} Hz  step length {:.3} m  walk ratio {:.3} m·s",
            r.label,
            r.strides,
            if r.fell { " (fell)" } else { "" },
            r.ours.velocity_mps,
            r.ours.step_frequency_hz,
            r.ours.step_length_m,
            r.ours.walk_ratio_m_s
        );
    }
}

/// `cpg-walk report`.
pub fn report(a: ReportArgs) -> Result<()> {
    let r = study::write_report(&a.dir, a.out.as_deref(), tracing)?;
    print_report(&r, a.json);
    Ok(())
}

/// `cpg-walk report` of a multi-seed study folder (`study --seeds`): per-seed reports where
/// missing, then the aggregate over seeds in DIR.
pub fn report_seeds(a: ReportArgs) -> Result<()> {
    let o = study::seeds::write_seeds_report(&a.dir, a.out.as_deref(), tracing)?;
    // Issue 27: the battery per seed, where scripts/study-battery.sh has run it.
    let battery = study::battery_seeds::write_battery_seeds(&a.dir, a.out.as_deref())?;
    for (_, r) in &o.per_seed {
        print_report(r, false);
    }
    for n in &o.notes {
        eprintln!("warning: {n}");
    }
    let f = &o.files;
    if a.json {
        let j = json!({
            "seeds": o.seeds.iter().map(|(s, p)| json!({"seed": s, "folder": p.display().to_string()})).collect::<Vec<_>>(),
            "table3_seeds_md": f.table_md.display().to_string(),
            "table3_seeds_csv": f.table_csv.display().to_string(),
            "per_seed_csv": f.per_seed_csv.display().to_string(),
            "figure": f.figure.display().to_string(),
            "table3_seeds_all_results_csv": f.all_results_csv.display().to_string(),
            "aggregate": serde_json::to_value(&f.aggregate).unwrap_or(Value::Null),
            "all_results": serde_json::to_value(&f.all_results).unwrap_or(Value::Null),
            "battery_seeds_md": battery.as_ref().map(|p| p.display().to_string()),
            "warnings": o.notes,
        });
        println!("{j}");
        return Ok(());
    }
    for p in f.paths().into_iter().chain(battery.as_deref()) {
        println!("wrote   {}", p.display());
    }
    for (label, a) in [
        ("the robust results", &f.aggregate),
        ("every published result", &f.all_results),
    ] {
        println!("claims over {label}:");
        for c in &a.claims {
            println!("  {}: {} of {}", c.text.trim_start(), c.k(), c.n());
        }
    }
    Ok(())
}

/// `cpg-walk study`.
pub fn study(a: StudyArgs, cancel: &AtomicBool) -> Result<()> {
    let controllers = study_controllers(&a)?;
    let mut o = study::StudyOptions::paper(a.out, a.scenarios, controllers);
    o.variant = a.variant;
    o.preset = a.preset;
    o.settings()?;
    o.threads = a.threads.unwrap_or(0);
    o.seed = a.seed;
    o.quick = a.quick;
    o.nested_margin_mps = a.nested_margin;
    let mut p = Progress::default();
    let outcome = study::run(&o, cancel, |e| study_event(&mut p, e))?;
    match &outcome.report {
        Ok(r) => print_report(r, false),
        Err(e) => eprintln!("warning: report: {e}"),
    }
    Ok(())
}

/// The study's controllers: those given, else the variant's, else ubg and tlu (an error
/// for an unknown variant or preset).
pub fn study_controllers(a: &StudyArgs) -> Result<Vec<String>> {
    if let Some(p) = &a.preset {
        study::spec::preset(p)?;
    }
    let variant = a.variant.as_deref().map(study::spec::variant).transpose()?;
    Ok(if !a.controllers.is_empty() {
        a.controllers.clone()
    } else if let Some(v) = variant {
        v.controllers.iter().map(|c| c.to_string()).collect()
    } else {
        vec!["ubg".into(), "tlu".into()]
    })
}

/// Prints one event of the study pipeline.
pub fn study_event(p: &mut Progress, e: study::StudyEvent) {
    use study::StudyEvent as E;
    match e {
        E::Skipped { controller, stage } => {
            eprintln!("study: {controller} {stage}: done, skipped")
        }
        E::Started { controller, stage } => eprintln!("study: {controller} {stage} …"),
        E::Run(e) => p.event(e),
        E::RunFinished(o) => p.finish(o, false),
        E::Robustness {
            controller,
            par,
            walking,
        } => eprintln!(
            "study: {controller} robustness: {} walks with {walking}/{} switch times",
            par.file_name().unwrap_or_default().to_string_lossy(),
            study::N_SWITCH
        ),
        E::Restart {
            controller,
            stage,
            restart,
            best,
            nested,
        } => eprintln!(
            "study: {controller} {stage}: best so far ({}) is below the nested step's ({}); \
             restart {restart} (IPOP)",
            best.describe(),
            nested.describe()
        ),
        E::Finished {
            controller,
            stage,
            wall_time_s,
        } => eprintln!("study: {controller} {stage}: {wall_time_s:.1} s"),
        E::AllDone { session_s, total_s } => eprintln!(
            "study: all stages done ({session_s:.1} s this session, {total_s:.1} s in all); report …"
        ),
        E::Tracing { par, scenario } => tracing(par, scenario),
    }
}

/// `cpg-walk robustness`.
pub fn robustness(a: RobustnessArgs) -> Result<()> {
    let threads = sim::run::validate_threads(a.threads.unwrap_or(0))?;
    let threads = if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    };
    let (par, scenario) = sim::results::locate(&a.par_or_dir, a.scenario.as_deref())?;
    let battery = match &a.battery {
        Some(f) => study::battery::Battery::load(f)?,
        None => study::battery::standard()?,
    };
    let ov = overrides(&a.overrides)?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| par.parent().unwrap_or(Path::new(".")).join("robustness"));
    let t0 = std::time::Instant::now();
    let opts = study::battery::BatteryOptions {
        par: &par,
        scenario: &scenario,
        overrides: &ov,
        battery: &battery,
        threads,
    };
    let r = match a.exec.executor {
        ExecutorArg::Local if a.exec.dry_run => {
            return Err(Error::input(
                "--dry-run writes SLURM batch scripts: use it with --executor slurm",
            ))
        }
        ExecutorArg::Local => study::battery::run_battery(&opts)?,
        ExecutorArg::Slurm => {
            let prepared = study::battery::prepare(&opts)?;
            let abs = |p: &Path| p.canonicalize().map_err(Error::io(p));
            let bp = study::battery::BatteryPlan {
                par: abs(&par)?,
                scenario: abs(&scenario)?,
                overrides: a.overrides.clone(),
                battery: a.battery.as_deref().map(abs).transpose()?,
                jobs: prepared.jobs(),
            };
            let dir = crate::cluster::absolute_dir(&out.join("slurm-run"))?;
            let rp = study::executor::RunPlan::battery(bp, &dir)?;
            let cancel = crate::interrupt_flag();
            if !crate::cluster::execute(&rp, &a.exec, Some(1), &cancel)? {
                return Ok(());
            }
            eprintln!(
                "waiting for {} battery tasks (`cpg-walk status {}`) …",
                prepared.jobs(),
                dir.display()
            );
            let outputs = rp
                .wait_done(std::time::Duration::from_millis(500), &cancel)?
                .iter()
                .map(study::battery::BatteryPlan::output)
                .collect::<Result<Vec<_>>>()?;
            prepared.assemble(outputs)?
        }
    };
    let wall = t0.elapsed().as_secs_f64();
    let files = r.write(&out)?;
    if a.json {
        let mut j = serde_json::to_value(&r).map_err(|e| Error::runtime(e.to_string()))?;
        j["wall_s"] = json!(wall);
        j["threads"] = json!(threads);
        println!("{j}");
    } else {
        print!("{}", r.markdown());
        println!(
            "{} simulations in {wall:.1} s {}; wrote {}",
            r.simulations,
            match a.exec.executor {
                ExecutorArg::Local => format!("on {threads} threads"),
                ExecutorArg::Slurm => "as SLURM tasks".to_string(),
            },
            files
                .iter()
                .map(|f| f.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    Ok(())
}
