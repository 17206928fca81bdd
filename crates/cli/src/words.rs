//! The library's typed refusals worded with this CLI's flags (the library names none): what
//! the CLI prints for them.

/// An error as the CLI prints it after `error: `: the library's typed refusals worded with
/// this CLI's flags (the library names none).
pub(crate) fn describe(e: &sim::Error) -> String {
    use sim::{OutputProblem, Refusal};
    let r = match e {
        sim::Error::Interrupted => {
            return "interrupted: checkpoint written; continue with --resume".into()
        }
        sim::Error::Refused(r) => r,
        sim::Error::ExecutorUnavailable { executor, why } => {
            return format!("--executor {executor}: {why}")
        }
        e => return e.to_string(),
    };
    match r {
        Refusal::FolderHoldsRun { dir } => format!(
            "{}: already holds a run (use --resume {}, another --out, or --start-over to set the old run aside)",
            dir.display(),
            dir.display()
        ),
        Refusal::FolderInUse { dir, holder } => format!(
            "{}: results folder in use by another run ({holder}); wait for it to end, or use another --out",
            dir.display()
        ),
        Refusal::DamagedRunInfo { path, why } => format!(
            "{}: damaged run settings: {why} (pass --start-over to begin a new run in the folder, keeping the old files aside)",
            path.display()
        ),
        Refusal::RunInfoMissing { path } => format!(
            "{}: missing beside the checkpoint (damaged folder); pass --start-over with the scenario and --out to begin again, keeping the old files aside",
            path.display()
        ),
        Refusal::DamagedCheckpoint { why } => format!(
            "{why} (damaged checkpoint; pass --start-over with the scenario and --out to begin again, keeping the old files aside)"
        ),
        Refusal::InitMissing { path } => format!("{}: --init: no such file", path.display()),
        Refusal::TooManyThreads {
            threads,
            max,
            per_core,
            cores,
        } => format!(
            "--threads {threads}: at most {max} ({per_core} per core, {cores} cores); 0 means all cores"
        ),
        Refusal::ReplayOutput { path, why } => format!(
            "{}: {}",
            path.display(),
            match why {
                OutputProblem::Folder => "--out is a folder; give a file name",
                OutputProblem::Input =>
                    "--out would overwrite an input of the replay; choose another file",
                OutputProblem::ResultsFile =>
                    "--out would overwrite a results-folder or scenario file; give a new `.mcap` file",
            }
        ),
        Refusal::NoScenario { par, config } => format!(
            "{}: no {config} or same-name .scone beside the .par; give --scenario FILE",
            par.display()
        ),
        Refusal::BenchDuration { seconds } => format!("--duration {seconds}: must be > 0 [s]"),
        Refusal::BenchRepeats => "--repeat 0: must be ≥ 1".into(),
        Refusal::Seeds { text, why } => format!("--seeds `{text}`: {why}"),
        Refusal::NoStageScenario {
            path,
            controller,
            stage,
        } => format!(
            "{}: no such scenario (controller `{controller}`, stage `{stage}`; see --scenarios)",
            path.display()
        ),
        Refusal::HoldsOther { path, what } => {
            format!("{}: holds {what}; use another --out", path.display())
        }
        Refusal::TraceDuration { seconds } => {
            format!("--max-duration {seconds}: must be a finite number of seconds > 0")
        }
        Refusal::PlanChanged { jobs, planned } => format!(
            "the battery now has {jobs} jobs, the plan {planned}: plan it again (another --out)"
        ),
    }
}

/// The note of a scenario picked by the `.par`'s name, with the flag that picks another.
pub(crate) fn scenario_note(n: &sim::results::ScenarioNote) -> String {
    format!(
        "scenario: {} (same name as the .par; --scenario FILE for another)",
        n.scenario.display()
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use sim::Refusal;
    use std::path::PathBuf;

    #[test]
    fn refusals_name_flags_here_and_not_in_the_library() {
        let dir = PathBuf::from("out");
        let cases = [
            (Refusal::FolderHoldsRun { dir: dir.clone() }, "--resume out"),
            (
                Refusal::DamagedRunInfo {
                    path: dir.join("run.json"),
                    why: "no `seed`".into(),
                },
                "--start-over",
            ),
            (
                Refusal::TooManyThreads {
                    threads: 9,
                    max: 8,
                    per_core: 4,
                    cores: 2,
                },
                "--threads 9",
            ),
            (Refusal::BenchRepeats, "--repeat 0"),
        ];
        for (r, flag) in cases {
            let lib = r.to_string();
            assert!(!lib.contains("--"), "{lib}");
            let e = sim::Error::from(r);
            assert!(e.is_input());
            assert!(describe(&e).contains(flag), "{}", describe(&e));
        }
        assert!(describe(&sim::Error::Interrupted).ends_with("continue with --resume"));
        assert!(!sim::Error::Interrupted.to_string().contains("--"));
    }
}
