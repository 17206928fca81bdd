//! `cpg-walk optimize`: CMA-ES (`optim::Cma` ask/tell) over a scenario's parameter space,
//! evaluations on a rayon pool, and a SCONE-style results folder:
//!
//! - `config.scone` (the scenario with includes inlined, paths rewritten to the copied
//!   `model`/`state`/`init` files beside it),
//! - `NNNN_<fitness>.par` whenever the all-time best improves,
//! - `checkpoint.json` after every generation (`--resume DIR` continues from it),
//! - `optimization.mcap`: one `/optimization/generation` message per generation.

use crate::error::{io, CliError};
use crate::log::{self, McapLog};
use crate::objective::Objective;
use crate::scenario::Scenario;
use optim::{Cma, CmaSettings, ParFile, ParInfo, ParInit, StopSettings};
use rayon::prelude::*;
use serde_json::json;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// Options of one run (the CLI flags).
#[derive(Clone, Debug, Default)]
pub struct Options {
    pub scenario: Option<PathBuf>,
    pub out: Option<PathBuf>,
    pub threads: Option<usize>,
    pub seed: Option<u64>,
    pub max_generations: Option<u64>,
    pub resume: Option<PathBuf>,
    pub init: Option<PathBuf>,
    pub json: bool,
}

/// Name of the scenario copy in a results folder.
pub const CONFIG: &str = "config.scone";
/// Name of the checkpoint in a results folder.
pub const CHECKPOINT: &str = "checkpoint.json";
/// Name of the optimization log in a results folder.
pub const MCAP: &str = "optimization.mcap";
/// Run settings kept beside the checkpoint (so `--resume` needs no flags).
pub const RUN: &str = "run.json";

/// Plain progress line every this many generations when stderr is not a terminal.
const PLAIN_EVERY: u64 = 10;

#[derive(serde::Serialize, serde::Deserialize, Clone, Debug)]
struct RunInfo {
    max_generations: Option<u64>,
    seed: u64,
    best_fitness: Option<f64>,
    /// Last written .par file.
    best_file: Option<String>,
}

/// Keys whose values name files, and the results sub-folder their copies go to.
const FILE_KEYS: &[(&str, &str)] = &[
    ("model_file", "model"),
    ("state_init_file", "init"),
    ("init_file", "init"),
    ("file", "init"),
    ("network", "networks"),
    ("script_file", "scripts"),
];

/// Copies `src` to `out/<sub>/<name>` and returns that relative path.
fn copy_resource(src: &Path, out: &Path, sub: &str) -> Result<String, CliError> {
    let name = src
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_else(|| "file".into());
    let dst_rel = format!("{sub}/{name}");
    let dst = out.join(&dst_rel);
    std::fs::create_dir_all(out.join(sub)).map_err(|e| io(&dst, e))?;
    // read + write (not copy): the copy must not inherit a read-only mode.
    let bytes =
        std::fs::read(src).map_err(|e| CliError::bad_input(format!("{}: {e}", src.display())))?;
    std::fs::write(&dst, bytes).map_err(|e| io(&dst, e))?;
    Ok(dst_rel)
}

/// Rewrites every file reference in the tree to a copy inside `out`. A path is resolved
/// against the folder of the file the node was written in, then the scenario's folder.
fn localize(node: &mut zml::Node, scn: &Scenario, out: &Path) -> Result<(), CliError> {
    if let (Some((_, sub)), Some(v)) = (FILE_KEYS.iter().find(|(k, _)| *k == node.key), &node.value)
    {
        let own = node.loc.file.parent().map(|d| d.join(v));
        let src = match own {
            Some(p) if p.is_file() => Some(p),
            _ => Some(scn.resolve(v)).filter(|p| p.is_file()),
        };
        if let Some(src) = src {
            node.value = Some(copy_resource(&src, out, sub)?);
        }
    }
    for c in node.children.iter_mut() {
        localize(c, scn, out)?;
    }
    Ok(())
}

/// Writes `config.scone` and copies the referenced files into `out`.
fn write_config(scn: &Scenario, out: &Path) -> Result<(), CliError> {
    let mut root = scn.root.clone();
    localize(&mut root, scn, out)?;
    let p = out.join(CONFIG);
    let text = format!(
        "# Scenario {} with includes inlined (cpg-walk)\n{}",
        scn.path.display(),
        root.to_zml()
    );
    std::fs::write(&p, text).map_err(|e| io(&p, e))
}

/// A `.par` error (malformed file, unreadable file, unusable import) as bad input (exit 2);
/// the message names the file and line.
pub fn par_err(e: optim::Error) -> CliError {
    CliError::bad_input(e.to_string())
}

/// Reads a `.par` file (SCONE's `name value mean std` lines, §5.2).
pub fn read_par(path: &Path) -> Result<ParFile, CliError> {
    ParFile::read(path).map_err(par_err)
}

fn gen_par_name(generation: u64, fitness: f64) -> String {
    format!(
        "{generation:04}_{:.3}.par",
        fitness.clamp(-999_999.999, 999_999.999)
    )
}

fn cma_err(e: optim::Error) -> CliError {
    CliError::runtime(e.to_string())
}

/// Runs `optimize`. Returns the process exit status it should have (0 or 130).
pub fn run(o: &Options) -> Result<(), CliError> {
    let resume = o.resume.is_some();
    let (scn_path, out) = match &o.resume {
        Some(dir) => {
            if !dir.join(CHECKPOINT).exists() {
                return Err(CliError::bad_input(format!(
                    "{}: no {CHECKPOINT} to resume from",
                    dir.display()
                )));
            }
            (dir.join(CONFIG), dir.clone())
        }
        None => {
            let s = o
                .scenario
                .clone()
                .ok_or_else(|| CliError::bad_input("optimize: no SCENARIO given"))?;
            let out = o.out.clone().unwrap_or_else(|| {
                PathBuf::from("results").join(
                    s.file_stem()
                        .map(|x| x.to_string_lossy().to_string())
                        .unwrap_or_default(),
                )
            });
            (s, out)
        }
    };
    let (scn, objective) = load_problem(&scn_path)?;
    for w in &scn.warnings {
        eprintln!("warning: {w}");
    }
    let n_free = objective.space().iter().filter(|p| p.std > 0.0).count();
    if n_free == 0 {
        return Err(CliError::bad_input(format!(
            "{}: the scenario has no free parameter",
            scn.path.display()
        )));
    }

    let prev_run: Option<RunInfo> = if resume {
        std::fs::read(out.join(RUN))
            .ok()
            .and_then(|b| serde_json::from_slice(&b).ok())
    } else {
        None
    };
    let max_generations = o
        .max_generations
        .or(prev_run.as_ref().and_then(|r| r.max_generations))
        .or(scn.optimizer.max_generations)
        .unwrap_or(100_000);
    let seed = o
        .seed
        .or(prev_run.as_ref().map(|r| r.seed))
        .unwrap_or_else(|| scn.seed());

    let mut cma = if resume {
        let c = Cma::load_checkpoint(out.join(CHECKPOINT))
            .map_err(|e| CliError::bad_input(e.to_string()))?;
        if c.infos()
            .iter()
            .map(|p| &p.name)
            .ne(objective.space().iter().map(|p| &p.name))
        {
            return Err(CliError::bad_input(format!(
                "{}: the checkpoint's parameters do not match {}",
                out.join(CHECKPOINT).display(),
                scn_path.display()
            )));
        }
        c
    } else {
        if out.join(CHECKPOINT).exists() {
            return Err(CliError::bad_input(format!(
                "{}: already holds a run (use --resume {0} or another --out)",
                out.display()
            )));
        }
        std::fs::create_dir_all(&out).map_err(|e| io(&out, e))?;
        let mut infos = objective.space().to_vec();
        // SCONE `init` blocks (or `--init PAR`) seed the parameter means and stds (§4.1).
        let inits = match &o.init {
            Some(p) => vec![(ParInit::default(), p.clone())],
            None => scenario_inits(&scn),
        };
        apply_inits(&mut infos, &inits)?;
        write_config(&scn, &out)?;
        let mut stop = StopSettings::scone();
        stop.max_generations = None; // enforced here, so that --resume may extend a run
        stop.min_progress = Some(scn.optimizer.min_progress.unwrap_or(1e-5));
        stop.min_progress_samples = scn
            .optimizer
            .min_progress_samples
            .or(scn.optimizer.window_size)
            .unwrap_or(500) as usize;
        if let Some(e) = scn.optimizer.flat_fitness_epsilon {
            stop.flat_fitness_epsilon = Some(e);
        }
        stop.target_fitness = scn.optimizer.target_fitness;
        // SCONE `max_errors` (default 0): more failed evaluations in a generation stop the run.
        stop.max_failures = match scn.optimizer.max_errors {
            None => Some(0),
            Some(v) if v >= 0 => Some(v as usize),
            Some(_) => None,
        };
        let settings = CmaSettings {
            lambda: scn.optimizer.lambda.filter(|&l| l >= 2),
            seed,
            active: false, // SCONE's CMA has no negative weights (§4.2)
            round_digits: Some(8),
            stop,
            ..CmaSettings::default()
        };
        Cma::new(&infos, settings)
            .map_err(|e| CliError::bad_input(format!("{}: {e}", scn.path.display())))?
    };

    let threads = o.threads.unwrap_or(0);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| CliError::runtime(format!("thread pool: {e}")))?;

    // The optimization log; on resume, the earlier generations are copied over first.
    let mcap_path = out.join(MCAP);
    // The log being written is `optimization.mcap.tmp` until the run ends; a killed run
    // leaves only that, so resume reads it first.
    let tmp_path = out.join("optimization.mcap.tmp");
    let old = if resume {
        std::fs::read(&tmp_path)
            .or_else(|_| std::fs::read(&mcap_path))
            .ok()
    } else {
        None
    };
    let mut mlog = McapLog::create(&tmp_path)?;
    let gen_fields: Vec<String> = [
        "generation",
        "best",
        "median",
        "worst",
        "best_so_far",
        "sigma",
        "evaluations",
        "failures",
        "wall_time_s",
    ]
    .map(String::from)
    .to_vec();
    let gen_ch = log::FieldsChannel::new(
        &mut mlog,
        "/optimization/generation",
        "cpg_walk.Generation",
        gen_fields,
        "fitness [-], sigma [-], count, wall time [s]",
    )?;
    let names: Vec<String> = cma.infos().iter().map(|p| p.name.clone()).collect();
    let par_ch = log::FieldsChannel::new(
        &mut mlog,
        "/optimization/best_parameters",
        "cpg_walk.Parameters",
        names.clone(),
        "parameter units",
    )?;
    if let Some(buf) = &old {
        copy_messages(
            buf,
            &mut mlog,
            &[&gen_ch.channel, &par_ch.channel],
            cma.generation(),
        )?;
    }
    mlog.metadata(
        "optimization",
        [
            ("scenario".to_string(), scn_path.display().to_string()),
            ("seed".to_string(), seed.to_string()),
            ("lambda".to_string(), cma.lambda().to_string()),
            ("parameters".to_string(), names.len().to_string()),
            (
                "time".to_string(),
                "log time = generation index × 1 s".to_string(),
            ),
        ]
        .into_iter()
        .collect(),
    )?;
    mlog.attach(CONFIG, "text/plain", scn.to_zml().as_bytes())?;

    let interrupted = interrupt_flag();

    let tty = std::io::stderr().is_terminal();
    let bar = if tty {
        let b = indicatif::ProgressBar::new(max_generations);
        b.set_style(
            indicatif::ProgressStyle::with_template("{bar:30} gen {pos}/{len} {msg} ETA {eta}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b.set_position(cma.generation());
        Some(b)
    } else {
        None
    };

    let mut run_info = prev_run.unwrap_or(RunInfo {
        max_generations: None,
        seed,
        best_fitness: None,
        best_file: None,
    });
    run_info.max_generations = Some(max_generations);
    // The checkpoint is the truth (run.json is written after it and may lag one generation).
    run_info.best_fitness = cma.best().map(|b| b.fitness);
    if let Some(b) = cma.best() {
        let f = gen_par_name(b.generation, b.fitness);
        if out.join(&f).exists() {
            run_info.best_file = Some(f);
        }
    }
    let start = Instant::now();
    let mut stop_reason = String::from("max_generations");
    let mut warned_eval_error = false;
    while cma.generation() < max_generations {
        if cma.is_stopped() {
            stop_reason = cma
                .stop_reason()
                .map(|r| format!("{r:?}"))
                .unwrap_or_default();
            break;
        }
        let pop: Vec<Vec<f64>> = cma.ask().iter().map(|c| c.evaluated.clone()).collect();
        let results: Vec<Result<f64, CliError>> =
            pool.install(|| pop.par_iter().map(|x| objective.fitness(x)).collect());
        // The scenario was validated at the parameter means; an error now depends on the
        // sample (e.g. a build that rejects an extreme value): a failed evaluation, scored
        // as the worst fitness by the optimizer, reported once.
        let mut fit = Vec::with_capacity(results.len());
        for r in results {
            match r {
                Ok(f) => fit.push(f),
                Err(e) => {
                    if !warned_eval_error {
                        eprintln!("warning: evaluation failed (scored as the worst fitness): {e}");
                        warned_eval_error = true;
                    }
                    fit.push(f64::NAN);
                }
            }
        }
        cma.tell(&fit).map_err(cma_err)?;
        let rep = cma.last_generation().expect("told").clone();
        let best = cma.best().expect("told").clone();
        let g = rep.generation;
        let t_ns = g * 1_000_000_000;
        let improved = run_info.best_fitness.is_none_or(|b| best.fitness < b);
        if improved {
            let fname = gen_par_name(g, best.fitness);
            let mut par = ParFile::from_columns(cma.infos(), &best.point, &rep.mean, &rep.std)
                .map_err(|e| CliError::runtime(e.to_string()))?;
            par.entries
                .extend(objective.extra_par_entries(&best.point)?);
            par.write(out.join(&fname))
                .map_err(|e| CliError::runtime(e.to_string()))?;
            run_info.best_fitness = Some(best.fitness);
            run_info.best_file = Some(fname);
        }
        gen_ch.write(
            &mut mlog,
            t_ns,
            &[
                g as f64,
                rep.best_fitness,
                rep.median_fitness,
                rep.worst_fitness,
                best.fitness,
                rep.sigma,
                cma.evaluations() as f64,
                rep.failures as f64,
                start.elapsed().as_secs_f64(),
            ],
        )?;
        par_ch.write(&mut mlog, t_ns, &best.point)?;
        mlog.flush()?;
        append_history(&out, g, &rep, best.fitness, &cma)?;
        cma.save_checkpoint(out.join(CHECKPOINT)).map_err(cma_err)?;
        let rp = out.join(RUN);
        let rp_tmp = out.join("run.json.tmp");
        std::fs::write(
            &rp_tmp,
            serde_json::to_vec_pretty(&run_info).expect("plain data"),
        )
        .map_err(|e| io(&rp_tmp, e))?;
        std::fs::rename(&rp_tmp, &rp).map_err(|e| io(&rp, e))?;
        let msg = format!(
            "best {:.4} median {:.4} σ {:.4}",
            best.fitness, rep.median_fitness, rep.sigma
        );
        match &bar {
            Some(b) => {
                b.set_position(g + 1);
                b.set_message(msg);
            }
            None => {
                if g == 0 || (g + 1) % PLAIN_EVERY == 0 || g + 1 == max_generations {
                    eprintln!("gen {:>5}  {msg}  evals {}", g + 1, cma.evaluations());
                }
            }
        }
        if interrupted.load(Ordering::SeqCst) {
            stop_reason = "interrupted".into();
            break;
        }
    }
    if cma.is_stopped() && stop_reason == "max_generations" && cma.generation() < max_generations {
        stop_reason = cma
            .stop_reason()
            .map(|r| format!("{r:?}"))
            .unwrap_or_default();
    }
    if let Some(b) = &bar {
        b.finish();
    }
    mlog.metadata(
        "result",
        [("stop_reason".to_string(), stop_reason.clone())]
            .into_iter()
            .collect(),
    )?;
    mlog.finish()?;
    std::fs::rename(&tmp_path, &mcap_path).map_err(|e| io(&mcap_path, e))?;

    let best = cma.best().cloned();
    let summary = json!({
        "out": out.display().to_string(),
        "generations": cma.generation(),
        "evaluations": cma.evaluations(),
        "best_fitness": best.as_ref().map(|b| b.fitness),
        "best_par": run_info.best_file.as_ref().map(|f| out.join(f).display().to_string()),
        "stop_reason": stop_reason,
        "wall_time_s": start.elapsed().as_secs_f64(),
    });
    if o.json {
        println!("{summary}");
    } else {
        eprintln!(
            "done: {} generations, best {} ({}), stop: {stop_reason}",
            cma.generation(),
            best.map(|b| format!("{:.4}", b.fitness))
                .unwrap_or_default(),
            run_info.best_file.unwrap_or_default()
        );
    }
    if let Some(optim::StopReason::TooManyFailures { failures }) = cma.stop_reason() {
        return Err(CliError::runtime(format!(
            "{failures} evaluations of generation {} failed (more than the scenario's max_errors)",
            cma.generation().saturating_sub(1)
        )));
    }
    if interrupted.load(Ordering::SeqCst) {
        return Err(CliError::interrupted(
            "interrupted: checkpoint written; continue with --resume",
        ));
    }
    Ok(())
}

/// What a scenario optimizes: a simulation, or the mimic fit of the study's first step.
pub enum Problem {
    Simulation(Box<Objective>),
    Mimic(Box<crate::mimic::MimicObjective>),
}

impl Problem {
    /// The parameter space, in creation order.
    pub fn space(&self) -> &[optim::ParInfo] {
        match self {
            Problem::Simulation(o) => &o.space,
            Problem::Mimic(m) => &m.space,
        }
    }

    /// The fitness of one point (lower is better).
    pub fn fitness(&self, x: &[f64]) -> Result<f64, CliError> {
        match self {
            Problem::Simulation(o) => o.evaluate(x).map(|e| e.fitness),
            Problem::Mimic(m) => m.evaluate(x),
        }
    }

    /// Entries a best `.par` gets beyond the space: the mimic's least-squares weights.
    pub fn extra_par_entries(&self, x: &[f64]) -> Result<Vec<optim::ParEntry>, CliError> {
        match self {
            Problem::Simulation(_) => Ok(Vec::new()),
            Problem::Mimic(m) => m.weight_entries(x),
        }
    }
}

/// Loads a scenario and what it optimizes (a `MimicObjective` or a `SimulationObjective`).
/// The scenario's SCONE `init` blocks, then its legacy `init_file` (§4.1), in that order.
pub fn scenario_inits(scn: &Scenario) -> Vec<(ParInit, PathBuf)> {
    let mut v: Vec<(ParInit, PathBuf)> = scn
        .optimizer
        .init
        .iter()
        .map(|i| (i.par_init(), scn.resolve(&i.file)))
        .collect();
    if let (Some(f), true) = (
        &scn.optimizer.init_file,
        scn.optimizer.use_init_file.unwrap_or(true),
    ) {
        v.push((
            ParInit {
                std_factor: scn.optimizer.init_file_std_factor.unwrap_or(1.0),
                std_offset: scn.optimizer.init_file_std_offset.unwrap_or(0.0),
                use_std: scn.optimizer.use_init_file_std.unwrap_or(true),
                use_best_as_mean: scn.optimizer.use_init_file_best_as_mean.unwrap_or(false),
                ..ParInit::default()
            },
            scn.resolve(f),
        ));
    }
    v
}

/// Seeds the parameter means and stds of `infos` from `inits`, in order (SCONE §4.1).
pub fn apply_inits(infos: &mut [ParInfo], inits: &[(ParInit, PathBuf)]) -> Result<(), CliError> {
    for (init, path) in inits {
        let par = read_par(path)?;
        optim::apply_par(infos, &par, init)
            .map_err(|e| CliError::bad_input(format!("{}: {}", path.display(), par_err(e))))?;
    }
    Ok(())
}

/// The parameter space a scenario's optimization starts from: registered by the
/// objective, then seeded by the scenario's `init` blocks.
pub fn initial_space(path: &Path) -> Result<Vec<ParInfo>, CliError> {
    let (scn, problem) = load_problem(path)?;
    let mut infos = problem.space().to_vec();
    apply_inits(&mut infos, &scenario_inits(&scn))?;
    Ok(infos)
}

pub fn load_problem(path: &Path) -> Result<(Scenario, Problem), CliError> {
    let root = zml::parse_file(path).map_err(|e| CliError::bad_input(e.to_string()))?;
    if crate::mimic::is_mimic(&root) {
        let (scn, m) = crate::mimic::from_root(path, root)?;
        return Ok((scn, Problem::Mimic(Box::new(m))));
    }
    let scn = Scenario::from_root(path, root)?;
    let o = Objective::new(scn.clone())?;
    Ok((scn, Problem::Simulation(Box::new(o))))
}

/// The process's Ctrl-C flag: the handler is registered once, so that every run of one
/// process (the stages of `cpg-walk study`, tests) sees the interrupt.
pub fn interrupt_flag() -> Arc<AtomicBool> {
    static FLAG: std::sync::OnceLock<Arc<AtomicBool>> = std::sync::OnceLock::new();
    FLAG.get_or_init(|| {
        let f = Arc::new(AtomicBool::new(false));
        let g = f.clone();
        // Another handler already registered (e.g. by a host program) is not worth failing for.
        let _ = ctrlc::set_handler(move || g.store(true, Ordering::SeqCst));
        f
    })
    .clone()
}

/// Name of SCONE's per-generation text log in a results folder.
pub const HISTORY: &str = "history.txt";

/// Appends one row to `history.txt` (SCONE columns plus σ and evaluations); on resume, rows
/// of generations not covered by the checkpoint are dropped first.
fn append_history(
    out: &Path,
    g: u64,
    rep: &optim::GenerationReport,
    best_so_far: f64,
    cma: &Cma,
) -> Result<(), CliError> {
    use std::io::Write;
    let p = out.join(HISTORY);
    let mut text = std::fs::read_to_string(&p).unwrap_or_default();
    if text.is_empty() {
        text.push_str("generation\tbest_fitness\tmedian_fitness\tpredicted_fitness\tfitness_progress\tbest_so_far\tsigma\tevaluations\n");
    }
    // Keep the header and the rows of earlier generations only.
    let keep: Vec<&str> = text
        .lines()
        .filter(|l| {
            l.split('\t')
                .next()
                .and_then(|x| x.parse::<u64>().ok())
                .is_none_or(|x| x < g)
        })
        .collect();
    // SCONE's predicted fitness and progress (empty until the progress window is full).
    let (predicted, progress) = cma
        .progress()
        .map(|p| (p.predicted.to_string(), p.progress.to_string()))
        .unwrap_or_default();
    let mut s = keep.join("\n");
    s.push('\n');
    s.push_str(&format!(
        "{g}\t{}\t{}\t{predicted}\t{progress}\t{}\t{}\t{}\n",
        rep.best_fitness,
        rep.median_fitness,
        best_so_far,
        rep.sigma,
        cma.evaluations()
    ));
    let mut f = std::fs::File::create(&p).map_err(|e| io(&p, e))?;
    f.write_all(s.as_bytes()).map_err(|e| io(&p, e))
}

/// Copies the messages of generations < `upto` from an earlier optimization log.
fn copy_messages(
    buf: &[u8],
    log: &mut McapLog,
    chans: &[&log::Channel],
    upto: u64,
) -> Result<(), CliError> {
    let Ok(stream) = mcap::MessageStream::new(buf) else {
        return Ok(());
    };
    for m in stream {
        // A killed run's log ends in an unfinished chunk: keep what could be read.
        let Ok(m) = m else { break };
        if m.log_time >= upto * 1_000_000_000 {
            continue;
        }
        if let Some(ch) = chans.iter().find(|c| c.topic == m.channel.topic) {
            let v: serde_json::Value =
                serde_json::from_slice(&m.data).map_err(|e| CliError::runtime(e.to_string()))?;
            log.write(ch, m.log_time, &v)?;
        }
    }
    Ok(())
}

/// The best `.par` of a results folder: the lowest `<fitness>` of the `NNNN_<fitness>.par`
/// files (the latest generation on ties, as a file is only written on improvement); other
/// `.par` files only when there is no such file (lexicographically last).
pub fn best_par(dir: &Path) -> Result<PathBuf, CliError> {
    let mut pars: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| CliError::bad_input(format!("{}: {e}", dir.display())))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "par"))
        .collect();
    pars.sort();
    let scored = |p: &PathBuf| -> Option<(u64, f64)> {
        let stem = p.file_stem()?.to_str()?;
        let (g, f) = stem.split_once('_')?;
        Some((g.parse().ok()?, f.parse().ok()?))
    };
    let best = pars
        .iter()
        .filter_map(|p| scored(p).map(|(g, f)| (f, g, p)))
        .min_by(|a, b| a.0.total_cmp(&b.0).then(b.1.cmp(&a.1)))
        .map(|(_, _, p)| p.clone());
    best.or_else(|| pars.pop()).ok_or_else(|| {
        CliError::bad_input(format!("{}: no .par file in results folder", dir.display()))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::InitConfig;
    use optim::ParInfo;

    fn info(name: &str, mean: f64, std: f64) -> ParInfo {
        ParInfo {
            name: name.into(),
            mean,
            std,
            min: -10.0,
            max: 10.0,
        }
    }

    #[test]
    fn init_import_follows_scone() {
        let par = ParFile::parse("a 1 2 0.5\nb 3 4 0\nunknown 3 4 1\n", "x.par").unwrap();
        let mut infos = vec![
            info("a", 0.0, 0.1),
            info("b", 0.0, 0.1),
            info("c", 7.0, 0.1),
        ];
        let mut init = InitConfig {
            file: "x".into(),
            std_factor: 2.0,
            std_offset: 0.0,
            use_std: true,
            value_factor: 1.0,
            value_offset: 0.0,
            use_best_as_mean: true,
            locked: false,
            include: None,
            exclude: None,
        };
        let applied = optim::apply_par(&mut infos, &par, &init.par_init()).unwrap();
        assert_eq!(applied.unknown, vec!["unknown"]);
        assert_eq!((infos[0].mean, infos[0].std), (1.0, 1.0));
        assert_eq!(
            (infos[1].mean, infos[1].std),
            (3.0, 0.0),
            "std 0 locks at the value"
        );
        assert_eq!((infos[2].mean, infos[2].std), (7.0, 0.1));
        init.use_best_as_mean = false;
        init.exclude = Some("a".into());
        let mut infos2 = vec![info("a", 0.0, 0.1)];
        optim::apply_par(&mut infos2, &par, &init.par_init()).unwrap();
        assert_eq!(infos2[0].mean, 0.0);
        init.exclude = None;
        init.include = Some("".into());
        optim::apply_par(&mut infos2, &par, &init.par_init()).unwrap();
        assert_eq!(infos2[0].mean, 0.0, "an empty include list imports nothing");
        init.include = Some("x;a".into());
        optim::apply_par(&mut infos2, &par, &init.par_init()).unwrap();
        assert_eq!((infos2[0].mean, infos2[0].std), (2.0, 1.0));
    }

    #[test]
    fn written_par_has_8_digits_and_reads_back() {
        let infos = vec![info("a.KL", 0.0, 0.1), info("pelvis_tilt.offset", 0.0, 0.1)];
        let par = ParFile::from_columns(
            &infos,
            &[1.234567891234, -0.023923001],
            &[1.2, -0.02207726],
            &[0.1, 0.0010869563],
        )
        .unwrap();
        let back = ParFile::parse(&par.to_text(), "x.par").unwrap();
        assert_eq!(back.entries[0].value, 1.2345679);
        assert_eq!(back.entries[1], par.entries[1]);
        let big = ParFile::from_columns(&infos[..1], &[123456789.0], &[0.0], &[0.0]).unwrap();
        let back = ParFile::parse(&big.to_text(), "x.par").unwrap();
        assert_eq!(back.entries[0].value, 123456790.0);
    }

    #[test]
    fn bundled_par_parses_and_errors_name_line() {
        let p =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/init/H0918GaitRS2Hfd4.par");
        assert_eq!(read_par(&p).unwrap().entries.len(), 53);
        let parse = |t: &str| ParFile::parse(t, "y.par").map_err(par_err);
        let e = parse("a 1 2 3\nb 1 x 3\n").unwrap_err();
        assert!(
            e.to_string().contains("y.par:2") && e.to_string().contains("mean"),
            "{e}"
        );
        assert_eq!(e.exit_code(), 2);
        assert_eq!(parse("a 1 2\n").unwrap_err().exit_code(), 2);
        assert_eq!(parse("a nan 2 3\n").unwrap_err().exit_code(), 2);
        let e = read_par(Path::new("no/such.par")).unwrap_err();
        assert!(e.to_string().contains("no/such.par"), "{e}");
        assert_eq!(e.exit_code(), 2);
    }

    #[test]
    fn par_names() {
        assert_eq!(gen_par_name(3, 12.34567), "0003_12.346.par");
        assert_eq!(gen_par_name(12345, 1e9), "12345_999999.999.par");
    }
}
