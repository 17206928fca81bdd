//! The study's stages, as data: for each controller, the stages run in order, each one an
//! optimization of the scenario `<ctrl>-<stage>.scone` or the robustness check of an earlier
//! stage's run (§3.7–3.8). [`PAPER`] is the study's own pipeline.

use sim::overrides::{for_every_block, Override};
use zml::Node;

/// What a stage's result is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Publish {
    /// Nothing beyond the run (its best is replayed for the record).
    Nothing,
    /// The run's best as `<ctrl>-<stage>.par`, with the mimic fit's figures (§3.7.2).
    MimicBest,
    /// The run's newest best that walks the whole duration as `<ctrl>-<stage>.par`, with its
    /// scenario beside it (the Gait term with an unreachable speed can rank a late fall above
    /// a slower gait that walks).
    NewestWalking,
}

/// One stage of the pipeline.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// Optimize `<ctrl>-<name>.scone` in `runs/<ctrl>-<name>/`.
    Optimize {
        name: &'static str,
        publish: Publish,
        /// The stage whose search space this one's contains (issue 13): this stage's
        /// published result must not end below that stage's, else it is restarted
        /// ([`crate::restarts`]). The executor runs it after that stage.
        nested_in: Option<&'static str>,
    },
    /// Re-simulate the run of stage `of` with [`crate::robustness::N_SWITCH`] switch times
    /// (§3.7.4) and publish the chosen `.par` as `<ctrl>-<publish_as>.par`.
    Robustness {
        name: &'static str,
        of: &'static str,
        publish_as: &'static str,
    },
}

impl Stage {
    /// The stage's name (its key in `study.json`).
    pub fn name(&self) -> &'static str {
        match self {
            Stage::Optimize { name, .. } | Stage::Robustness { name, .. } => name,
        }
    }

    /// The name of the result it publishes as `<ctrl>-<name>.par` (a reported stage's name,
    /// [`paper`]), if any.
    pub fn publishes(&self) -> Option<&'static str> {
        match *self {
            Stage::Optimize {
                publish: Publish::Nothing,
                ..
            } => None,
            Stage::Optimize { name, .. } => Some(name),
            Stage::Robustness { publish_as, .. } => Some(publish_as),
        }
    }
}

/// The pipeline stage whose `study.json` record holds the result published as
/// `<ctrl>-<name>.par` (`two-step` → `robustness`, `step1` → `step1`; None for a stage the
/// pipeline does not run, such as the reflex gait).
pub fn record_of(name: &str) -> Option<&'static str> {
    PAPER
        .iter()
        .find(|s| s.publishes() == Some(name))
        .map(Stage::name)
}

/// The study as the report sees it (`models/study/paper.json`: the controllers, the
/// reported stages with their labels, the published Table III and the claims, keyed by
/// stage name), with each stage's `nested_in` taken from [`PAPER`].
pub fn paper() -> &'static report::Paper {
    static PAPER_DATA: std::sync::OnceLock<report::Paper> = std::sync::OnceLock::new();
    PAPER_DATA.get_or_init(|| {
        // Embedded at build time; `tests::the_paper_data_is_read` reads it.
        let mut p = report::Paper::from_json(
            include_str!("../../../models/study/paper.json"),
            "models/study/paper.json",
        )
        .expect("models/study/paper.json is a paper description");
        for st in &mut p.stages {
            st.nested_in = PAPER
                .iter()
                .find(|s| s.publishes() == Some(&st.name))
                .and_then(|s| match s {
                    Stage::Optimize { nested_in, .. } => *nested_in,
                    Stage::Robustness { .. } => None,
                })
                .and_then(|n| PAPER.iter().find(|s| s.name() == n)?.publishes())
                .map(String::from);
        }
        p
    })
}

/// The study's pipeline (§3.7–3.8): mimic, full, robustness over 10 switch times (the
/// choice is the two-step solution), three velocity-control steps. Step 3 frees a superset
/// of step 2's parameters (`exclude` adds `*.w`), step 2 of step 1's (`*.tau_r;*.tau_a;*.b`),
/// so each is `nested_in` the smaller one.
pub const PAPER: [Stage; 6] = [
    Stage::Optimize {
        name: "mimic",
        publish: Publish::MimicBest,
        nested_in: None,
    },
    Stage::Optimize {
        name: "full",
        publish: Publish::Nothing,
        nested_in: None,
    },
    Stage::Robustness {
        name: "robustness",
        of: "full",
        publish_as: "two-step",
    },
    Stage::Optimize {
        name: "step1",
        publish: Publish::NewestWalking,
        nested_in: None,
    },
    Stage::Optimize {
        name: "step2",
        publish: Publish::NewestWalking,
        nested_in: Some("step1"),
    },
    Stage::Optimize {
        name: "step3",
        publish: Publish::NewestWalking,
        nested_in: Some("step2"),
    },
];

/// Quick-mode settings (tests): every stage cut to 2 generations of λ = 4, simulations to
/// 1.5 s with the switch at 0.5 s ([`QUICK_SWITCH_S`]), the periodicity run to 6 s, the
/// mimic's reference to 2 s.
pub const QUICK: &[(&str, &str, &str)] = &[
    ("CmaOptimizer", "max_generations", "2"),
    ("CmaOptimizer", "lambda", "4"),
    ("SimulationObjective", "max_duration", "1.5"),
    // The feedback-free CPG run must exceed the periodicity transient.
    ("PeriodicityMeasure", "duration", "6"),
    (sim::mimic::KEY, "duration", "2"),
    (sim::mimic::KEY, "fit_from", "0.5"),
];

/// Earlier-generation `.par` files the robustness check tries in quick mode.
pub const QUICK_CANDIDATES: usize = 2;

/// The quick-mode overrides of a scenario tree: each [`QUICK`] setting wherever its block
/// occurs.
pub fn quick_overrides(root: &Node) -> Vec<Override> {
    let mut o: Vec<Override> = QUICK
        .iter()
        .flat_map(|(block, key, value)| for_every_block(root, block, key, value))
        .collect();
    // The switch at QUICK_SWITCH_S: `switch_time` of a fixed switch; min and max switch
    // time of a periodic one (equal, with `if_not_periodic = switch`: they switch then).
    let t = QUICK_SWITCH_S.to_string();
    for sw in for_every_block(root, "SwitchController", "switch_time", &t) {
        let block = &sw.path[..sw.path.len() - 1];
        let periodic = node_at(root, block)
            .and_then(|n| neuro::SwitchSettings::from_node(n).ok())
            .is_some_and(|s| matches!(s.rule, neuro::SwitchRule::Periodic { .. }));
        if periodic {
            o.extend(crate::robustness::pin_periodic_switch(
                &block.join("."),
                QUICK_SWITCH_S,
            ));
        } else {
            o.push(sw);
        }
    }
    o
}

/// Switch time of quick mode [s].
pub const QUICK_SWITCH_S: f64 = 0.5;

/// The block at `path` below `root` (the first of equal-keyed siblings, as overrides).
fn node_at<'a>(root: &'a Node, path: &[String]) -> Option<&'a Node> {
    path.iter()
        .try_fold(root, |n, k| n.children.iter().find(|c| &c.key == k))
}

/// One scenario setting of a [`Variant`] or [`Preset`]: `key = value` in every `block` of
/// the scenarios of `stages` (all optimization stages when empty), applied when the study
/// writes its copy of the scenario (listed in its `# Overrides:` header).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Setting {
    pub stages: &'static [&'static str],
    pub block: &'static str,
    pub key: &'static str,
    pub value: &'static str,
}

/// A variant of the study (issue 26): its own results folder, the controllers it runs, the
/// scenario settings that make it, and the overrides of the validity rule it is judged by
/// (`cpg-validity.zml`, written as applied into the study folder).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Variant {
    pub name: &'static str,
    pub about: &'static str,
    /// Controllers it runs unless others are given.
    pub controllers: &'static [&'static str],
    pub settings: &'static [Setting],
    /// (override path in `cpg-validity.zml`, value).
    pub validity: &'static [(&'static str, &'static str)],
}

/// Weight of the decoupling penalty in the decoupled variant's mimic stage [-]. Evidence
/// (30 generations of `tlu-mimic` from the network file, seed 123): W = 0 ends at cost
/// 0.067 with both legs silent alone and f moving against the RG drive (elasticity −0.57);
/// W = 1 at 0.155, legs oscillating alone, RG f elasticity 0.026, the fit (cost − W ×
/// penalty ≈ 0.08) nearly W = 0's; W = 10 at 1.145, legs oscillating, elasticity 0.002 and
/// the fit 2.5 × worse (f 0.79 Hz against 0.87). So 1: a leg silent alone costs 15 fits.
pub const DECOUPLING_WEIGHT_MIMIC: &str = "1";

/// Weight of the decoupling penalty in the decoupled variant's full stage [-]: 1, as in
/// the mimic stage. Evidence (issue 26, same seeds, config and budget): at 10 (the
/// Periodicity term's weight, chosen by scale) the full stage of seeds 1 and 4 stopped on
/// `min_progress` at gen ~112 at a falling gait; at 1 both found walking 20 s gaits
/// (fitness 2.02 / 1.65). The 5-seed comparison is in `models/study/results/decoupled/`.
pub const DECOUPLING_WEIGHT_FULL: &str = "1";

/// The study's variants. `decoupled`: the TLU built as the study's (issue 26), the
/// decoupling requirement as a cost in the mimic and full stages and as part of the
/// validity rule's verdict in every selection.
pub const VARIANTS: &[Variant] = &[Variant {
    name: "decoupled",
    about: "the TLU with the decoupling requirement: penalty in the mimic and full stages, \
            Decoupling required by the validity rule",
    controllers: &["tlu"],
    settings: &[
        Setting {
            stages: &["mimic"],
            block: sim::mimic::KEY,
            key: "decoupling_weight",
            value: DECOUPLING_WEIGHT_MIMIC,
        },
        Setting {
            stages: &["full"],
            block: "PeriodicityMeasure",
            key: "decoupling_weight",
            value: DECOUPLING_WEIGHT_FULL,
        },
    ],
    validity: &[("CpgValidity.Decoupling.required", "1")],
}];

/// A budget preset (issue 26): scenario settings of λ, `min_progress` windows and
/// generation caps. `local` is the scenarios' own budgets (README "Budget": the 5-seed
/// run of all three controllers on 2 cores); `cluster` is larger where the local run's
/// evidence says a stage stopped before converging.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Preset {
    pub name: &'static str,
    pub about: &'static str,
    pub settings: &'static [Setting],
}

const fn budget(
    stages: &'static [&'static str],
    key: &'static str,
    value: &'static str,
) -> Setting {
    Setting {
        stages,
        block: "CmaOptimizer",
        key,
        value,
    }
}

/// The presets; the first is the default.
pub const PRESETS: &[Preset] = &[
    Preset {
        name: "local",
        about: "the scenarios' own budgets: λ 10; windows mimic/full 100, steps 50; caps \
                mimic/full 400, steps 100/150/200",
        settings: &[],
    },
    Preset {
        name: "cluster",
        about: "for a cluster run (the SLURM executor): λ 20 in the full stage and the steps; windows full \
                300, steps 100; caps full 1500, steps 300/400/500",
        settings: &[
            budget(&["full", "step1", "step2", "step3"], "lambda", "20"),
            budget(&["full"], "min_progress_samples", "300"),
            budget(&["full"], "max_generations", "1500"),
            budget(&["step1", "step2", "step3"], "min_progress_samples", "100"),
            budget(&["step1"], "max_generations", "300"),
            budget(&["step2"], "max_generations", "400"),
            budget(&["step3"], "max_generations", "500"),
        ],
    },
];

/// The variant named `name` (an input error naming the known ones).
pub fn variant(name: &str) -> sim::Result<&'static Variant> {
    VARIANTS.iter().find(|v| v.name == name).ok_or_else(|| {
        let known: Vec<&str> = VARIANTS.iter().map(|v| v.name).collect();
        sim::Error::input(format!(
            "study: no variant `{name}` (known: {})",
            known.join(", ")
        ))
    })
}

/// The preset named `name` (an input error naming the known ones).
pub fn preset(name: &str) -> sim::Result<&'static Preset> {
    PRESETS.iter().find(|p| p.name == name).ok_or_else(|| {
        let known: Vec<&str> = PRESETS.iter().map(|p| p.name).collect();
        sim::Error::input(format!(
            "study: no preset `{name}` (known: {})",
            known.join(", ")
        ))
    })
}

/// The overrides of `settings` for stage `stage` of the scenario tree `root`: an input
/// error when a setting meant for this stage finds no block to set.
pub fn stage_overrides(
    root: &Node,
    stage: &str,
    settings: &[Setting],
) -> sim::Result<Vec<Override>> {
    let mut o = Vec::new();
    for s in settings
        .iter()
        .filter(|s| s.stages.is_empty() || s.stages.contains(&stage))
    {
        let found = for_every_block(root, s.block, s.key, s.value);
        if found.is_empty() {
            return Err(sim::Error::input(format!(
                "study: stage `{stage}` has no `{}` block to set `{}` in",
                s.block, s.key
            )));
        }
        o.extend(found);
    }
    Ok(o)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario(stem: &str) -> Node {
        zml::parse_file(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join(format!("../../models/study/{stem}.scone")),
        )
        .unwrap()
    }

    /// The paper's data: every reported stage is published by a pipeline stage (but the
    /// reflex gait), the nesting of the velocity steps comes from [`PAPER`], and the values
    /// read are the paper's (bit for bit the decimal numbers).
    #[test]
    fn the_paper_data_is_read() {
        let p = paper();
        let names: Vec<&str> = p.stages.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(names, ["reflex", "two-step", "step1", "step2", "step3"]);
        for st in &p.stages {
            assert_eq!(
                record_of(&st.name).is_none(),
                st.name == "reflex",
                "{}",
                st.name
            );
        }
        assert_eq!(record_of("two-step"), Some("robustness"));
        assert_eq!(record_of("full"), None);
        let nested: Vec<Option<&str>> = p.stages.iter().map(|s| s.nested_in.as_deref()).collect();
        assert_eq!(nested, [None, None, None, Some("step1"), Some("step2")]);
        assert_eq!(p.published("UBG", "two-step").unwrap().velocity_mps, 1.04);
        assert_eq!(p.published("tlu", "step3").unwrap().step_length_m, 0.86);
        let gh = p.published("GH2010", "h0918v3").unwrap();
        assert_eq!(
            (gh.velocity_mps, gh.step_frequency_hz, gh.step_length_m),
            (1.07, 1.79, 0.60)
        );
        assert_eq!(p.claims.len(), 5);
        // Every claim names only known controllers and stages.
        for c in &p.claims {
            for t in c.all.iter().flat_map(|x| [&x.greater, &x.than]) {
                assert!(p.controllers.contains(&t.controller), "{}", c.text);
                assert!(p.named(&t.stage).is_some(), "{}", c.text);
                assert!(
                    t.over.as_ref().is_none_or(|o| p.named(o).is_some()),
                    "{}",
                    c.text
                );
            }
        }
    }

    /// Issue 26: the decoupled variant sets the penalty in the TLU's mimic and full
    /// scenarios only, and a setting whose block a stage lacks is an error, not a no-op.
    #[test]
    fn the_decoupled_variant_sets_the_penalty_in_mimic_and_full_only() {
        let v = variant("decoupled").unwrap();
        assert_eq!(v.controllers, ["tlu"]);
        let o = stage_overrides(&scenario("tlu-mimic"), "mimic", v.settings).unwrap();
        assert_eq!(
            o.iter().map(Override::to_string).collect::<Vec<_>>(),
            ["CmaOptimizer.MimicObjective.decoupling_weight=1"]
        );
        let o = stage_overrides(&scenario("tlu-full"), "full", v.settings).unwrap();
        assert_eq!(o.len(), 1);
        assert!(o[0]
            .to_string()
            .ends_with("PeriodicityMeasure.decoupling_weight=1"));
        assert!(stage_overrides(&scenario("tlu-step1"), "step1", v.settings)
            .unwrap()
            .is_empty());
        let wrong = [Setting {
            stages: &["step1"],
            block: sim::mimic::KEY,
            key: "decoupling_weight",
            value: "1",
        }];
        let e = stage_overrides(&scenario("tlu-step1"), "step1", &wrong).unwrap_err();
        assert!(e.to_string().contains("no `MimicObjective` block"), "{e}");
        assert!(variant("nope")
            .unwrap_err()
            .to_string()
            .contains("decoupled"));
    }

    /// The presets: `local` changes nothing; `cluster` raises λ, windows and caps of the
    /// stages it names, and every one of its settings finds its block.
    #[test]
    fn presets_local_is_the_scenarios_budgets_and_cluster_raises_them() {
        assert!(preset("local").unwrap().settings.is_empty());
        let c = preset("cluster").unwrap();
        for (ctrl, stage) in [("ubg", "full"), ("tlu", "step3"), ("tlu", "mimic")] {
            let o =
                stage_overrides(&scenario(&format!("{ctrl}-{stage}")), stage, c.settings).unwrap();
            let text: Vec<String> = o.iter().map(Override::to_string).collect();
            if stage == "mimic" {
                assert!(text.is_empty(), "{text:?}");
            } else {
                assert!(
                    text.contains(&"CmaOptimizer.lambda=20".to_string()),
                    "{text:?}"
                );
            }
        }
        assert!(preset("huge").is_err());
    }
}
