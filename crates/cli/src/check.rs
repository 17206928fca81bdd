//! `cpg-walk check FILE...`: validates model (`.hfd`), scenario / controller / measure
//! (`.scone`), state (`.zml`) and `.par` files. Each error names file, line and field.
//!
//! - A scenario is loaded completely: model, state, controller and measures are built
//!   and the parameter space registered.
//! - A controller or measure file alone is built against the bundled H0918v3 model.

use crate::error::CliError;
use crate::measures::{self, MuscleSample, StepInput};
use crate::optimize;
use std::path::{Path, PathBuf};

/// The bundled model used to check controller, measure and state files on their own.
pub fn default_model_path() -> PathBuf {
    let local = PathBuf::from("models/H0918v3.hfd");
    if local.exists() {
        return local;
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/H0918v3.hfd")
}

fn bad(e: impl std::fmt::Display) -> CliError {
    CliError::bad_input(e.to_string())
}

/// Validates one file; returns a one-line description of what it holds.
pub fn check_file(path: &Path) -> Result<String, CliError> {
    if !path.is_file() {
        return Err(CliError::bad_input(format!(
            "{}: no such file",
            path.display()
        )));
    }
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    match ext.as_str() {
        "hfd" => {
            let m = plant::Model::from_file(path).map_err(bad)?;
            Ok(format!(
                "model: {} DOFs, {} muscles, {} contacts, {:.2} kg",
                m.dofs.len(),
                m.num_muscles(),
                m.contacts.len(),
                m.total_mass()
            ))
        }
        "par" => {
            let par = optimize::read_par(path)?;
            Ok(format!("parameters: {}", par.entries.len()))
        }
        "scone" | "zml" => {
            let root = zml::parse_file(path).map_err(bad)?;
            let keys: Vec<&str> = root.children.iter().map(|c| c.key.as_str()).collect();
            if keys.iter().any(|k| k.ends_with("Optimizer")) {
                // Simulation and mimic objectives alike (`MimicObjective`, study §3.7.2).
                let (scn, problem) = optimize::load_problem(path)?;
                for w in &scn.warnings {
                    eprintln!("warning: {w}");
                }
                let n = problem.space().len();
                let free = optimize::initial_space(path)?
                    .iter()
                    .filter(|p| p.std > 0.0)
                    .count();
                return Ok(format!(
                    "scenario: {n} parameters, {free} free after its init files"
                ));
            }
            let model = plant::Model::from_file(default_model_path()).map_err(bad)?;
            if keys.iter().any(|k| neuro::CONTROLLER_KEYS.contains(k)) {
                let info = neuro::ModelInfo {
                    muscle_names: model.muscle_names(),
                    dof_names: model.dof_names(),
                    body_weight: model.body_weight(),
                };
                let mut sp = optim::SearchPoint::new();
                neuro::build_controller(&root, &info, &mut sp).map_err(bad)?;
                return Ok(format!(
                    "controller: {} parameters (checked against {})",
                    sp.len(),
                    default_model_path().display()
                ));
            }
            if keys.iter().any(|k| k.ends_with("Measure")) {
                let mm = measures::MeasureModel::from_plant(&model, 10.0);
                let q = vec![0.0; mm.dof_names.len()];
                let ms = vec![MuscleSample::default(); mm.muscles.len()];
                let inp = StepInput {
                    t: 0.0,
                    com_pos: [0.0, 1.0],
                    com_vel: [0.0; 2],
                    foot_pos: [[0.0; 2]; 2],
                    grf: [[0.0; 2]; 2],
                    dof_pos: &q,
                    dof_vel: &q,
                    limit_torque: &q,
                    muscles: &ms,
                };
                let mut n = 0;
                for c in root.children.iter().filter(|c| c.key.ends_with("Measure")) {
                    let m = measures::build(c, &mm, &inp).map_err(CliError::bad_input)?;
                    n += m
                        .terms(&measures::EndInfo {
                            t_end: 0.0,
                            fell: false,
                        })
                        .len();
                }
                return Ok(format!("measures: {n} terms"));
            }
            if keys
                .iter()
                .all(|k| ["values", "velocities", "activations"].contains(k))
                && !keys.is_empty()
            {
                plant::read_init_state(&model, path).map_err(bad)?;
                return Ok(format!(
                    "state: checked against {}",
                    default_model_path().display()
                ));
            }
            Err(CliError::bad_input(format!(
                "{}: not a scenario, controller, measure or state file (top-level keys: {})",
                path.display(),
                keys.join(", ")
            )))
        }
        _ => Err(CliError::bad_input(format!(
            "{}: unknown file type (expected .hfd, .scone, .zml or .par)",
            path.display()
        ))),
    }
}

pub fn run(files: &[PathBuf]) -> Result<(), CliError> {
    let mut failed = 0;
    for f in files {
        match check_file(f) {
            Ok(d) => println!("ok: {} ({d})", f.display()),
            Err(e) => {
                eprintln!("error: {e}");
                failed += 1;
            }
        }
    }
    if failed > 0 {
        return Err(CliError::bad_input(format!(
            "{failed} of {} files failed the check",
            files.len()
        )));
    }
    Ok(())
}
