//! The reproduced study as data the caller hands over: its controllers, the stages the
//! report knows (name, label, whether Table III over seeds has it, its controller), the
//! published Table III and the paper's claims keyed by stage name. `report` has no stage or
//! controller of its own; `study` reads `models/study/paper.json` into a [`Paper`].

use crate::error::{ReportError, Result};
use serde::{Deserialize, Serialize};

/// One stage the report knows.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReportStage {
    /// Its name: the `<stage>` of its result files `<ctrl>-<stage>.par` and its key in the
    /// tables (`two-step`, `step1`).
    pub name: String,
    /// The study's row name (`Two-step optimization`).
    pub label: String,
    /// The short form of column heads and the velocity gains (`two-step`, `step 1`).
    pub short: String,
    /// Whether it is a row of Table III over seeds and a column of its per-seed table (the
    /// reflex gait the study starts from is not).
    pub table3: bool,
    /// The one controller whose stage it is (the reflex gait: `GH2010`); None: every
    /// controller of the study has it.
    #[serde(default)]
    pub controller: Option<String>,
    /// Other words that name it at the start of a stage string (`gh2010`).
    #[serde(default)]
    pub also: Vec<String>,
    /// The stage whose search space this one's contains (study §3.8): its nested check
    /// compares the two. Filled by the pipeline (`study::spec::PAPER`), not the data file.
    #[serde(default)]
    pub nested_in: Option<String>,
}

/// One published row of the study's Table III (reference values, copied from the paper).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyValues {
    /// Controller, e.g. `UBG`.
    pub controller: String,
    /// Stage name ([`ReportStage::name`]).
    pub stage: String,
    /// Gait velocity [m/s].
    pub velocity_mps: f64,
    /// Step frequency [Hz].
    pub step_frequency_hz: f64,
    /// Step length [m].
    pub step_length_m: f64,
}

/// A quantity of a stage's gait.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Quantity {
    /// Gait velocity [m/s].
    Velocity,
    /// Step frequency [Hz].
    StepFrequency,
    /// Step length [m].
    StepLength,
    /// Walk ratio = step length / step frequency [m·s].
    WalkRatio,
}

/// A number a claim compares: `quantity` of `controller` at `stage`; with `over`, its gain
/// over stage `over` (stage − over), and with `relative` that gain divided by the value at
/// `over`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Term {
    pub controller: String,
    pub stage: String,
    pub quantity: Quantity,
    #[serde(default)]
    pub over: Option<String>,
    #[serde(default)]
    pub relative: bool,
}

/// `greater` > `than`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Comparison {
    pub greater: Term,
    pub than: Term,
}

/// A claim of the study: it holds for a seed when every comparison does.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClaimSpec {
    /// As printed (a leading `  of which:` marks a half of the claim above).
    pub text: String,
    pub all: Vec<Comparison>,
}

impl Term {
    /// Its value, given `value(controller, stage, quantity)`; None when a stage is missing.
    pub fn eval(&self, value: &dyn Fn(&str, &str, Quantity) -> Option<f64>) -> Option<f64> {
        let at = value(&self.controller, &self.stage, self.quantity)?;
        let Some(over) = &self.over else {
            return Some(at);
        };
        let base = value(&self.controller, over, self.quantity)?;
        Some(if self.relative {
            (at - base) / base
        } else {
            at - base
        })
    }
}

impl ClaimSpec {
    /// Whether it holds; None when a stage any comparison needs is missing.
    pub fn test(&self, value: &dyn Fn(&str, &str, Quantity) -> Option<f64>) -> Option<bool> {
        let each: Option<Vec<bool>> = self
            .all
            .iter()
            .map(|c| Some(c.greater.eval(value)? > c.than.eval(value)?))
            .collect();
        Some(each?.into_iter().all(|b| b))
    }
}

/// The study the report reproduces. `Default` is none: no stage has a label, no published
/// values, no claims.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Paper {
    /// The study's controllers, in its order (`UBG`, `TLU`): rows are sorted so, and the
    /// claims count the seeds that have all of them.
    pub controllers: Vec<String>,
    /// The stages, in the study's row order.
    pub stages: Vec<ReportStage>,
    /// The stage the velocity gains are measured from (`two-step`).
    #[serde(default)]
    pub gains_over: Option<String>,
    /// The published Table III (and the reflex gait's values).
    pub published: Vec<StudyValues>,
    pub claims: Vec<ClaimSpec>,
}

/// Lower-case ASCII letters and digits of `s`.
fn squash(s: &str) -> String {
    s.chars()
        .filter(|c| c.is_ascii_alphanumeric())
        .map(|c| c.to_ascii_lowercase())
        .collect()
}

impl Paper {
    /// A paper from its JSON text (`name`: the file, for errors, which give line and column).
    pub fn from_json(text: &str, name: &str) -> Result<Paper> {
        serde_json::from_str(text).map_err(|e| ReportError::Json {
            path: name.into(),
            msg: format!("not a paper description: {e}"),
        })
    }

    /// The index of the stage a stage string names, case and punctuation ignored: a name
    /// that ends in a digit at the end of the string (`tlu-step2`, `velocity control step
    /// 3` → `step2`, `step3`), any other name, or one of its other words, at the start
    /// (`Two-step optimization` → `two-step`, `gh2010-h0918v3` → `reflex`).
    pub fn stage_index(&self, stage: &str) -> Option<usize> {
        let s = squash(stage);
        self.stages.iter().position(|st| {
            let name = squash(&st.name);
            if name.ends_with(|c: char| c.is_ascii_digit()) {
                s.ends_with(&name)
            } else {
                std::iter::once(name)
                    .chain(st.also.iter().map(|a| squash(a)))
                    .any(|w| !w.is_empty() && s.starts_with(&w))
            }
        })
    }

    /// The stage a stage string names ([`Paper::stage_index`]).
    pub fn stage(&self, stage: &str) -> Option<&ReportStage> {
        self.stage_index(stage).map(|i| &self.stages[i])
    }

    /// The stage named exactly `name`.
    pub fn named(&self, name: &str) -> Option<&ReportStage> {
        self.stages.iter().find(|s| s.name == name)
    }

    /// The study's row name of a stage string, else the string as given.
    pub fn title(&self, stage: &str) -> String {
        self.stage(stage)
            .map_or_else(|| stage.to_string(), |s| s.label.clone())
    }

    /// The stages of Table III over seeds, in order.
    pub fn table3_stages(&self) -> impl Iterator<Item = &ReportStage> {
        self.stages.iter().filter(|s| s.table3)
    }

    /// A controller's place in the study's order: the controllers of single-controller
    /// stages first (the reflex gait, `GH2010`), then [`Paper::controllers`]; others after
    /// (ASCII case ignored).
    pub fn controller_rank(&self, controller: &str) -> usize {
        self.stages
            .iter()
            .filter_map(|s| s.controller.as_deref())
            .chain(self.controllers.iter().map(String::as_str))
            .position(|c| c.eq_ignore_ascii_case(controller.trim()))
            .unwrap_or(self.stages.len() + self.controllers.len())
    }

    /// The study's published values for a controller and stage string, if it has that row. A
    /// single-controller stage's values serve its controller at any stage and any controller
    /// at that stage (the reflex gait: `GH2010` or stage `reflex`).
    pub fn published(&self, controller: &str, stage: &str) -> Option<&StudyValues> {
        let c = controller.trim();
        let st = self.stage(stage);
        let own = self.stages.iter().find(|s| {
            s.controller
                .as_deref()
                .is_some_and(|x| x.eq_ignore_ascii_case(c))
        });
        if let Some(s) = own.or(st.filter(|s| s.controller.is_some())) {
            let sc = s.controller.as_deref().unwrap_or_default();
            return self
                .published
                .iter()
                .find(|r| r.stage == s.name && r.controller.eq_ignore_ascii_case(sc));
        }
        let st = st?;
        self.published
            .iter()
            .find(|r| r.stage == st.name && r.controller.eq_ignore_ascii_case(c))
    }
}
