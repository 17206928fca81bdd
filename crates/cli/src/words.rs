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

/// A failed `render` as the CLI prints it: render's refused frame rate or time window worded
/// with `--fps`, `--from` and `--to` (bad input, exit 2, as any other).
pub(crate) fn render_failure(e: study::RenderFailure) -> sim::Error {
    use render::{Refusal, WindowEnd};
    let r = match e {
        study::RenderFailure::Refused(r) => r,
        study::RenderFailure::Failed(e) => return e,
    };
    sim::Error::input(match r {
        Refusal::FrameRate { fps } => format!("--fps {fps}: must be > 0 and ≤ 100"),
        Refusal::NotFinite { end, t_s } => format!(
            "{} {t_s}: must be a finite time in seconds",
            match end {
                WindowEnd::From => "--from",
                WindowEnd::To => "--to",
            }
        ),
        Refusal::StartOutside {
            from_s,
            start_s,
            end_s,
        } => format!("--from {from_s} s: outside the recording ({start_s:.3}..{end_s:.3} s)"),
        Refusal::EndBeforeStart { from_s, to_s } => {
            format!("--to {to_s} s: must be after --from {from_s} s")
        }
        Refusal::TooManyFrames { frames, max } => {
            format!("{frames} frames: at most {max} (shorten --from/--to or lower --fps)")
        }
    })
}

/// The warning of a `--to` past the end of the recordings.
pub(crate) fn window_cut(c: &render::WindowCut) -> String {
    format!(
        "--to {} s: past the end of the recording; drawn to its last frame at {:.3} s",
        c.to_s, c.end_s
    )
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
        for (r, says) in [
            (
                render::Refusal::FrameRate { fps: 0.0 },
                "--fps 0: must be > 0",
            ),
            (
                render::Refusal::EndBeforeStart {
                    from_s: 5.0,
                    to_s: 4.0,
                },
                "--to 4 s: must be after --from 5 s",
            ),
            (
                render::Refusal::NotFinite {
                    end: render::WindowEnd::From,
                    t_s: f64::NAN,
                },
                "--from NaN: must be a finite time",
            ),
        ] {
            assert!(!r.to_string().contains("--"), "{r}");
            let e = render_failure(study::RenderFailure::Refused(r));
            assert!(e.is_input());
            assert!(describe(&e).contains(says), "{}", describe(&e));
        }
        assert!(!sim::Error::Interrupted.to_string().contains("--"));
    }
}
