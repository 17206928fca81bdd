//! SCONE's ReflexController and its reflexes: MuscleReflex, DofReflex and
//! ConditionalMuscleReflex (scone-semantics.md §2.3–2.4).

use std::any::Any;

use crate::controller::{Controller, DelayUse, Location};
use crate::excitation::{Contribution, Excitations};
use crate::par::{check_keys, ParCtx};
use crate::sensors::{ModelInfo, SensorHistory, Side, Signal, Tap, TapMemo};
use zml::Node;

/// A muscle or DOF name resolved for a side: its index and the name used in parameter names.
pub(crate) struct Resolved {
    pub index: usize,
    pub par_name: String,
}

/// Resolves `text` (`tib_ant`, `tib_ant_o` = opposite side, or an exact name) for `loc`.
pub(crate) fn resolve(
    names: &[String],
    text: &str,
    loc: Location,
    at: &Node,
    what: &str,
) -> zml::Result<Resolved> {
    let (base, side, opposite) = match text.strip_suffix("_o") {
        Some(b) => (b, loc.side.map(Side::opposite), true),
        None => (text, loc.side, false),
    };
    let find = |n: &str| names.iter().position(|m| m == n);
    if let Some(s) = side {
        let full = format!("{base}{}", s.suffix());
        if let Some(i) = find(&full) {
            let par_name = if loc.symmetric {
                format!("{base}{}", if opposite { "_o" } else { "" })
            } else {
                full
            };
            return Ok(Resolved { index: i, par_name });
        }
    }
    if !opposite {
        if let Some(i) = find(text) {
            return Ok(Resolved {
                index: i,
                par_name: text.to_string(),
            });
        }
    }
    let side_txt = side
        .map(|s| format!(" on side `{}`", s.suffix()))
        .unwrap_or_default();
    Err(at.error(format!("unknown {what} `{text}`{side_txt}")))
}

/// Rectifier g(e) of a reflex term: e if negative values are allowed, else max(0, e).
#[inline]
fn g(e: f64, allow_neg: bool) -> f64 {
    if allow_neg {
        e
    } else {
        e.max(0.0)
    }
}

/// One gain/offset term K·g(X − X0) of a MuscleReflex.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Term {
    gain: f64,
    offset: f64,
    allow_neg: bool,
}

/// Suppression window of a ConditionalMuscleReflex: a DOF position range [rad].
#[derive(Clone, Copy, Debug, PartialEq)]
struct DofCondition {
    dof: usize,
    pos_min: f64,
    pos_max: f64,
}

/// u = C0 + Σ_X K_X·g_X(X_src(t − τ) − X0), X ∈ {L, V, F, S, A} (§2.4; the positive
/// part is taken before the gain).
#[derive(Clone, Debug, PartialEq)]
pub struct MuscleReflex {
    /// Target muscle index.
    pub target: usize,
    /// Source muscle index.
    pub source: usize,
    /// Sensor delay τ [s].
    pub delay: f64,
    /// Where the delay was written (the reflex block when it is not).
    delay_at: zml::Loc,
    l: Term,
    v: Term,
    f: Term,
    s: Term,
    a: Term,
    c0: f64,
    out_min: f64,
    out_max: f64,
    condition: Option<DofCondition>,
}

const MUSCLE_REFLEX_KEYS: [&str; 22] = [
    "target",
    "source",
    "delay",
    "KL",
    "L0",
    "KV",
    "V0",
    "KF",
    "F0",
    "KS",
    "S0",
    "KA",
    "A0",
    "C0",
    "allow_neg_L",
    "allow_neg_V",
    "allow_neg_F",
    "allow_neg_S",
    "allow_neg_A",
    "min_control_value",
    "max_control_value",
    "par_name",
];

impl MuscleReflex {
    /// Builds a `MuscleReflex` (or, with `conditional`, a `ConditionalMuscleReflex`) for `loc`.
    pub(crate) fn build(
        node: &Node,
        info: &ModelInfo,
        ctx: &mut ParCtx,
        loc: Location,
        conditional: bool,
    ) -> zml::Result<Self> {
        let mut keys = MUSCLE_REFLEX_KEYS.to_vec();
        if conditional {
            keys.extend(["dof", "pos_min", "pos_max"]);
        }
        check_keys(node, &keys)?;
        let tnode = node.req("target")?;
        let target = resolve(&info.muscle_names, tnode.text()?, loc, tnode, "muscle")?;
        let source = match node.get("source") {
            Some(s) => resolve(&info.muscle_names, s.text()?, loc, s, "muscle")?,
            None => resolve(&info.muscle_names, tnode.text()?, loc, tnode, "muscle")?,
        };
        let name = match node.opt_str("par_name")? {
            Some(p) => p.to_string(),
            None if source.index == target.index => target.par_name.clone(),
            None => format!("{}-{}", target.par_name, source.par_name),
        };
        let mark = ctx.push(&format!("{name}."));
        let r = Self::fields(node, ctx, target.index, source.index);
        ctx.pop(mark);
        let mut r = r?;
        if conditional {
            // Named `<T[-S]>-<dof>.pos_max`, created after the reflex fields (§2.3–2.4).
            let dnode = node.req("dof")?;
            let dof = resolve(&info.dof_names, dnode.text()?, loc, dnode, "dof")?;
            let mark = ctx.push(&format!("{name}-{}.", dof.par_name));
            let pos_max = ctx.get_opt(node, "pos_max", "pos_max", 1e12);
            let pos_min = pos_max
                .is_ok()
                .then(|| ctx.get_opt(node, "pos_min", "pos_min", -1e12));
            ctx.pop(mark);
            let (pos_max, pos_min) = (pos_max?, pos_min.unwrap_or(Ok(-1e12))?);
            r.condition = Some(DofCondition {
                dof: dof.index,
                pos_min,
                pos_max,
            });
        }
        Ok(r)
    }

    fn fields(node: &Node, ctx: &mut ParCtx, target: usize, source: usize) -> zml::Result<Self> {
        let flag = |key: &str, default: bool| node.opt_bool(key).map(|v| v.unwrap_or(default));
        // Creation order: delay, KL, L0, KV, V0, KF, F0, KS, S0, KA, A0, C0 (§2.3).
        let delay = ctx.get_opt(node, "delay", "delay", 0.0)?;
        let term = |ctx: &mut ParCtx,
                    k: &str,
                    o: &str,
                    o_default: f64,
                    allow: &str,
                    allow_default: bool|
         -> zml::Result<Term> {
            let gain = ctx.get_opt(node, k, k, 0.0)?;
            let offset = ctx.get_opt(node, o, o, o_default)?;
            Ok(Term {
                gain,
                offset,
                allow_neg: flag(allow, allow_default)?,
            })
        };
        let l = term(ctx, "KL", "L0", 1.0, "allow_neg_L", true)?;
        let v = term(ctx, "KV", "V0", 0.0, "allow_neg_V", false)?;
        let f = term(ctx, "KF", "F0", 0.0, "allow_neg_F", true)?;
        let s = term(ctx, "KS", "S0", 0.0, "allow_neg_S", false)?;
        let a = term(ctx, "KA", "A0", 0.0, "allow_neg_A", false)?;
        let c0 = ctx.get_opt(node, "C0", "C0", 0.0)?;
        let out_min = node
            .opt_f64("min_control_value")?
            .unwrap_or(f64::NEG_INFINITY);
        let out_max = node.opt_f64("max_control_value")?.unwrap_or(f64::INFINITY);
        if delay < 0.0 {
            return Err(node.req("delay")?.error("delay must be >= 0"));
        }
        Ok(MuscleReflex {
            target,
            source,
            delay,
            delay_at: node.get("delay").unwrap_or(node).loc.clone(),
            l,
            v,
            f,
            s,
            a,
            c0,
            out_min,
            out_max,
            condition: None,
        })
    }

    /// Whether the output depends on delayed sensor values (a reflex with only `C0`
    /// reads nothing, so its delay does not size the history).
    pub fn reads_sensors(&self) -> bool {
        self.condition.is_some()
            || [&self.l, &self.v, &self.f, &self.s, &self.a]
                .iter()
                .any(|t| t.gain != 0.0)
    }

    /// The reflex output [-] at the newest frame of `h`.
    pub fn output(&self, h: &SensorHistory) -> f64 {
        self.output_at(h, h.tap(self.delay))
    }

    /// [`MuscleReflex::output`] with `tap` = `h.tap(self.delay)`.
    fn output_at(&self, h: &SensorHistory, tap: Tap) -> f64 {
        if let Some(c) = self.condition {
            let pos = h.read(tap, Signal::DofPos(c.dof));
            let vel = h.read(tap, Signal::DofVel(c.dof));
            let violation = if pos > c.pos_max {
                pos - c.pos_max
            } else if pos < c.pos_min {
                pos - c.pos_min
            } else {
                0.0
            };
            // Suppressed while moving further out of range (sign-bit test, §2.4).
            if violation != 0.0 && violation.is_sign_negative() == vel.is_sign_negative() {
                return self.c0.clamp(self.out_min, self.out_max);
            }
        }
        let src = self.source;
        let mut u = self.c0;
        let mut add = |t: &Term, x: f64| u += t.gain * g(x - t.offset, t.allow_neg);
        let len = h.read(tap, Signal::FiberLength(src));
        let vel = h.read(tap, Signal::FiberVelocity(src));
        if self.l.gain != 0.0 {
            add(&self.l, len);
        }
        if self.v.gain != 0.0 {
            add(&self.v, vel);
        }
        if self.f.gain != 0.0 {
            add(&self.f, h.read(tap, Signal::Force(src)));
        }
        if self.s.gain != 0.0 {
            // Spindle: max(0, L + (65/200)·sgn(V)·√|V|).
            let spindle = (len + 65.0 / 200.0 * vel.signum() * vel.abs().sqrt()).max(0.0);
            add(&self.s, spindle);
        }
        if self.a.gain != 0.0 {
            add(&self.a, h.read(tap, Signal::Activation(src)));
        }
        u.clamp(self.out_min, self.out_max)
    }
}

/// u = C0 + clip(KP·(P0 − pos)) + clip(KV·(V0 − vel)), DOF values at t − τ (§2.4; the clip,
/// when negative values are not allowed, comes after the gain).
#[derive(Clone, Debug, PartialEq)]
pub struct DofReflex {
    /// Target muscle index.
    pub target: usize,
    /// Source DOF index.
    pub source: usize,
    /// Sensor delay τ [s].
    pub delay: f64,
    /// Where the delay was written (the reflex block when it is not).
    delay_at: zml::Loc,
    p0: f64,
    kp: f64,
    v0: f64,
    kv: f64,
    c0: f64,
    allow_neg_p: bool,
    allow_neg_v: bool,
    out_min: f64,
    out_max: f64,
}

impl DofReflex {
    pub(crate) fn build(
        node: &Node,
        info: &ModelInfo,
        ctx: &mut ParCtx,
        loc: Location,
    ) -> zml::Result<Self> {
        check_keys(
            node,
            &[
                "target",
                "source",
                "delay",
                "P0",
                "KP",
                "V0",
                "KV",
                "A0",
                "KA",
                "C0",
                "allow_neg_P",
                "allow_neg_V",
                "allow_neg_A",
                "min_control_value",
                "max_control_value",
                "par_name",
            ],
        )?;
        let tnode = node.req("target")?;
        let target = resolve(&info.muscle_names, tnode.text()?, loc, tnode, "muscle")?;
        let snode = node.req("source")?;
        let source = resolve(&info.dof_names, snode.text()?, loc, snode, "dof")?;
        let name = match node.opt_str("par_name")? {
            Some(p) => p.to_string(),
            None => format!("{}-{}", target.par_name, source.par_name),
        };
        let mark = ctx.push(&format!("{name}."));
        let r = (|| {
            // Creation order: delay, P0, KP, V0, KV, A0, KA, C0 (§2.3).
            let delay = ctx.get_opt(node, "delay", "delay", 0.0)?;
            let p0 = ctx.get_opt(node, "P0", "P0", 0.0)?;
            let kp = ctx.get_opt(node, "KP", "KP", 0.0)?;
            let v0 = ctx.get_opt(node, "V0", "V0", 0.0)?;
            let kv = ctx.get_opt(node, "KV", "KV", 0.0)?;
            let _a0 = ctx.get_opt(node, "A0", "A0", 0.0)?;
            let ka = ctx.get_opt(node, "KA", "KA", 0.0)?;
            if ka != 0.0 {
                return Err(node
                    .req("KA")?
                    .error("DOF acceleration is not among neuro's sensors; KA must be 0"));
            }
            let c0 = ctx.get_opt(node, "C0", "C0", 0.0)?;
            if delay < 0.0 {
                return Err(node.req("delay")?.error("delay must be >= 0"));
            }
            Ok(DofReflex {
                target: target.index,
                source: source.index,
                delay,
                delay_at: node.get("delay").unwrap_or(node).loc.clone(),
                p0,
                kp,
                v0,
                kv,
                c0,
                allow_neg_p: node.opt_bool("allow_neg_P")?.unwrap_or(true),
                allow_neg_v: node.opt_bool("allow_neg_V")?.unwrap_or(true),
                out_min: node
                    .opt_f64("min_control_value")?
                    .unwrap_or(f64::NEG_INFINITY),
                out_max: node.opt_f64("max_control_value")?.unwrap_or(f64::INFINITY),
            })
        })();
        ctx.pop(mark);
        r
    }

    /// The reflex output [-] at the newest frame of `h`.
    pub fn output(&self, h: &SensorHistory) -> f64 {
        self.output_at(h, h.tap(self.delay))
    }

    /// [`DofReflex::output`] with `tap` = `h.tap(self.delay)`.
    fn output_at(&self, h: &SensorHistory, tap: Tap) -> f64 {
        let pos = h.read(tap, Signal::DofPos(self.source));
        let vel = h.read(tap, Signal::DofVel(self.source));
        let clip = |u: f64, allow: bool| if allow { u } else { u.max(0.0) };
        let u = self.c0
            + clip(self.kp * (self.p0 - pos), self.allow_neg_p)
            + clip(self.kv * (self.v0 - vel), self.allow_neg_v);
        u.clamp(self.out_min, self.out_max)
    }
}

/// One reflex of a ReflexController.
#[derive(Clone, Debug, PartialEq)]
pub enum Reflex {
    Muscle(MuscleReflex),
    Dof(DofReflex),
}

impl Reflex {
    pub fn target(&self) -> usize {
        match self {
            Reflex::Muscle(r) => r.target,
            Reflex::Dof(r) => r.target,
        }
    }

    pub fn delay(&self) -> f64 {
        match self {
            Reflex::Muscle(r) => r.delay,
            Reflex::Dof(r) => r.delay,
        }
    }

    pub fn output(&self, h: &SensorHistory) -> f64 {
        self.output_at(h, h.tap(self.delay()))
    }

    /// [`Reflex::output`] with `tap` = `h.tap(self.delay())`.
    fn output_at(&self, h: &SensorHistory, tap: Tap) -> f64 {
        match self {
            Reflex::Muscle(r) => r.output_at(h, tap),
            Reflex::Dof(r) => r.output_at(h, tap),
        }
    }

    /// The delay this reflex reads with, if it reads any sensor.
    fn delay_use(&self) -> Option<DelayUse> {
        let (delay, at) = match self {
            Reflex::Muscle(r) if !r.reads_sensors() => return None,
            Reflex::Muscle(r) => (r.delay, &r.delay_at),
            Reflex::Dof(r) => (r.delay, &r.delay_at),
        };
        Some(DelayUse {
            delay,
            at: Some(at.clone()),
            field: "delay",
        })
    }
}

/// SCONE `ReflexController`: a list of reflexes whose outputs add to their targets.
#[derive(Clone, Debug, PartialEq)]
pub struct ReflexController {
    pub reflexes: Vec<Reflex>,
}

impl ReflexController {
    pub(crate) fn build(
        node: &Node,
        info: &ModelInfo,
        ctx: &mut ParCtx,
        loc: Location,
    ) -> zml::Result<Self> {
        const KEYS: [&str; 7] = [
            "symmetric",
            "dual_sided",
            "name",
            "MuscleReflex",
            "DofReflex",
            "ConditionalMuscleReflex",
            "Reflexes",
        ];
        check_keys(node, &KEYS)?;
        let symmetric = node.opt_bool("symmetric")?.unwrap_or(loc.symmetric);
        let dual_sided = node.opt_bool("dual_sided")?.unwrap_or(loc.side.is_none());
        let sides: Vec<Option<Side>> = match loc.side {
            Some(s) => vec![Some(s)],
            None if dual_sided => Side::SCONE_ORDER.iter().map(|&s| Some(s)).collect(),
            None => vec![None],
        };
        let mut reflexes = Vec::new();
        Self::add_reflexes(node, info, ctx, symmetric, &sides, &mut reflexes)?;
        Ok(ReflexController { reflexes })
    }

    fn add_reflexes(
        node: &Node,
        info: &ModelInfo,
        ctx: &mut ParCtx,
        symmetric: bool,
        sides: &[Option<Side>],
        out: &mut Vec<Reflex>,
    ) -> zml::Result<()> {
        for c in &node.children {
            let kind = c.key.as_str();
            if kind == "Reflexes" {
                check_keys(c, &["MuscleReflex", "DofReflex", "ConditionalMuscleReflex"])?;
                Self::add_reflexes(c, info, ctx, symmetric, sides, out)?;
                continue;
            }
            if !matches!(
                kind,
                "MuscleReflex" | "DofReflex" | "ConditionalMuscleReflex"
            ) {
                continue;
            }
            for &side in sides {
                let loc = Location { side, symmetric };
                out.push(match kind {
                    "DofReflex" => Reflex::Dof(DofReflex::build(c, info, ctx, loc)?),
                    k => Reflex::Muscle(MuscleReflex::build(
                        c,
                        info,
                        ctx,
                        loc,
                        k == "ConditionalMuscleReflex",
                    )?),
                });
            }
        }
        Ok(())
    }
}

impl Controller for ReflexController {
    fn update(&mut self, _t: f64, history: &SensorHistory, out: &mut Excitations) {
        let mut taps = TapMemo::default();
        for r in &self.reflexes {
            let tap = taps.get(history, r.delay());
            out.add(Contribution::Reflex, r.target(), r.output_at(history, tap));
        }
    }

    /// The longest delay of a reflex that reads a sensor.
    fn max_delay(&self) -> f64 {
        self.reflexes
            .iter()
            .filter_map(Reflex::delay_use)
            .map(|d| d.delay)
            .fold(0.0, f64::max)
    }

    fn delay_uses(&self, out: &mut Vec<DelayUse>) {
        out.extend(self.reflexes.iter().filter_map(Reflex::delay_use));
    }

    fn reset(&mut self) {}

    fn as_any(&self) -> &dyn Any {
        self
    }

    fn as_any_mut(&mut self) -> Option<&mut dyn Any> {
        Some(self)
    }
}
