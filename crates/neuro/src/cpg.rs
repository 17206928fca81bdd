//! The CPG controller of the study (§3.2–3.5): a UBG or TLU Matsuoka network read from a
//! data file, motor mapping per phase, IP type II entrainment, type II / Ib reflexes
//! (Eqs. 4–7) and vestibular feedback (Eqs. 8–11) with the delays of Table I.
//!
//! Block syntax (all keys optional except the network):
//! ```text
//! CpgController {
//!     network = networks/ubg.zml   # path relative to this file, or an inline `Network { … }`
//!     free = full                  # full | mimic | s0 | dynamics | coupling (Table II, §3.8)
//!     swing_reflexes = 5           # 5 (Table II) or 6 (Table I read literally: + VAS swing II)
//!     stance_threshold = 0.2       # stance while vertical GRF > 0.2 BW (§3.5)
//!     control_step = 0.005         # RK4 step [s] (§3.6)
//! }
//! ```
//! Network file (`models/networks/ubg.zml`, `tlu.zml`): a `Network { … }` block with
//! `entrain = <neuron>` (gets the IP type II signal in stance), `Neurons { N { tau_r tau_a
//! s0 b } … }` (once per leg), `Connections { T-S = w … }` (`S_o`: neuron S of the other
//! leg), optional `Initial { N_r = u0 … }`, `Motor { muscle = "N1 N2" … }`,
//! `l_off_tib_ant`, `theta_ref`, and `Stance { muscle { N = w  II = w  Ib = w  VES_ang = w
//! VES_vel = w } … }` / `Swing { … }`, with exactly the keys Table I gives the muscle.
//! Values are parameter specs (`~mean<min,max>`); which are free is chosen by `free`.
//!
//! Parameter names and creation order: per neuron `N.tau_r N.tau_a N.s0 N.b`; per
//! connection `T-S.w`; `tib_ant.l_off`; `theta_ref`; then per phase (`ST.`, `SW.`) and per
//! muscle in Table I order: motor weights `ST.<muscle>.<neuron>`, `ST.<muscle>.II`,
//! `ST.<muscle>.Ib`, `ST.<muscle>.VES_ang`, `ST.<muscle>.VES_vel`. One set for both legs.

use std::any::Any;
use std::path::PathBuf;

use crate::controller::Controller;
use crate::excitation::{Contribution, Excitations};
use crate::matsuoka::{output, Network, NetworkState, NeuronParams, Rk4, Synapse};
use crate::par::{check_keys, ParCtx};
use crate::periodicity::{periodicity, Periodicity, PeriodicitySettings};
use crate::sensors::{ModelInfo, SensorHistory, Side, Signal};
use zml::Node;

/// Vestibular delay [s] (Table I).
pub const VES_DELAY: f64 = 0.050;
/// Weight of the IP type II path into the CPG, fixed (§3.7.2).
pub const ENTRAIN_WEIGHT: f64 = 1.0;
/// l_off of the VAS swing type II pathway when it is enabled (`swing_reflexes = 6`) [-].
/// The study fixes GMAX/IP/GAS/SOL and optimizes TA only; VAS gets l_opt, the same
/// choice as for GAS and SOL.
pub const VAS_SWING_L_OFF: f64 = 1.0;

/// Which hip-muscle group a muscle's vestibular input follows (Eqs. 8–11).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Group {
    Flexor,
    Extensor,
    Neither,
}

/// Length offset of a type II pathway.
#[derive(Clone, Copy, Debug, PartialEq)]
enum LOff {
    Fixed(f64),
    Optimized,
    Absent,
}

/// One row of Table I (plus the study's fixed length offsets, §3.7.2).
struct Row {
    muscle: &'static str,
    group: Group,
    stance_ii: bool,
    stance_ib: bool,
    swing_ii: bool,
    stance_ves: bool,
    /// Ib & II delay [s].
    delay: f64,
    l_off: LOff,
}

const fn row(
    muscle: &'static str,
    group: Group,
    st: (bool, bool, bool),
    swing_ii: bool,
    delay: f64,
    l_off: LOff,
) -> Row {
    Row {
        muscle,
        group,
        stance_ves: st.0,
        stance_ii: st.1,
        stance_ib: st.2,
        swing_ii,
        delay,
        l_off,
    }
}

/// Table I: stance (VES, II, Ib), swing II, delay; no swing VES or Ib in the study.
const TABLE_I: [Row; 9] = [
    row(
        "glut_max",
        Group::Extensor,
        (true, false, false),
        true,
        0.010,
        LOff::Fixed(0.9),
    ),
    row(
        "iliopsoas",
        Group::Flexor,
        (true, true, false),
        true,
        IP_DELAY,
        LOff::Fixed(IP_L_OFF),
    ),
    row(
        "hamstrings",
        Group::Extensor,
        (true, false, true),
        false,
        0.015,
        LOff::Absent,
    ),
    row(
        "rect_fem",
        Group::Flexor,
        (true, false, false),
        false,
        0.010,
        LOff::Absent,
    ),
    row(
        "vasti",
        Group::Neither,
        (false, false, true),
        true,
        0.020,
        LOff::Fixed(VAS_SWING_L_OFF),
    ),
    row(
        "bifemsh",
        Group::Neither,
        (false, false, false),
        false,
        0.0,
        LOff::Absent,
    ),
    row(
        "gastroc",
        Group::Neither,
        (false, true, true),
        true,
        0.035,
        LOff::Fixed(1.0),
    ),
    row(
        "tib_ant",
        Group::Neither,
        (false, true, false),
        true,
        0.035,
        LOff::Optimized,
    ),
    row(
        "soleus",
        Group::Neither,
        (false, true, true),
        true,
        0.035,
        LOff::Fixed(1.0),
    ),
];

/// Most neurons per leg a network file may define (the study's TLU has 10).
pub const MAX_NEURONS_PER_LEG: usize = 100;

/// IP length offset [-] and Ib/II delay [s] (§3.7.2, Table I); also the entrainment path.
const IP_L_OFF: f64 = 0.9;
const IP_DELAY: f64 = 0.010;

/// The swing II pathway that Table II does not count (see `swing_reflexes`).
const OPTIONAL_SWING_II: &str = "vasti";
/// IP is the entrainment source (§3.4).
const ENTRAIN_MUSCLE: &str = "iliopsoas";

/// Which parameter groups are free (Table II; velocity steps of §3.8). Fixed parameters
/// are still requested by name (with their mean as a constant).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FreeSet {
    /// Everything (UBG 83, TLU 105).
    Full,
    /// Neuron dynamics, coupling and the TA length offset (UBG 37, TLU 59).
    Mimic,
    /// Tonic inputs s0 only (UBG 6, TLU 10).
    S0,
    /// s0, τ_r, τ_a, b (UBG 24, TLU 40).
    Dynamics,
    /// s0, τ_r, τ_a, b and w_ij (UBG 36, TLU 58).
    Coupling,
}

impl FreeSet {
    pub fn from_name(s: &str) -> Option<FreeSet> {
        Some(match s {
            "full" => FreeSet::Full,
            "mimic" => FreeSet::Mimic,
            "s0" => FreeSet::S0,
            "dynamics" => FreeSet::Dynamics,
            "coupling" => FreeSet::Coupling,
            _ => return None,
        })
    }

    fn frees(self, c: ParClass) -> bool {
        use ParClass::*;
        match self {
            FreeSet::Full => true,
            FreeSet::Mimic => matches!(c, Tonic | Dynamics | Coupling | LengthOffset),
            FreeSet::S0 => c == Tonic,
            FreeSet::Dynamics => matches!(c, Tonic | Dynamics),
            FreeSet::Coupling => matches!(c, Tonic | Dynamics | Coupling),
        }
    }
}

/// Parameter groups of Table II.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum ParClass {
    Tonic,
    Dynamics,
    Coupling,
    Feedback,
    Vestibular,
    Motor,
    LengthOffset,
    ReferenceAngle,
}

/// The signal a weight multiplies.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Basis {
    /// Output y of a network neuron (index into the network).
    Neuron(usize),
    /// Type II: max(0, l_norm(t − delay) − l_off) (Eq. 4).
    LengthII {
        muscle: usize,
        l_off: f64,
        delay: f64,
    },
    /// Type Ib: F_norm(t − delay) (Eq. 5).
    ForceIb { muscle: usize, delay: f64 },
    /// Eq. 8 (flexor) / Eq. 9 (extensor) before the weight.
    VesAngle { flexor: bool },
    /// Eq. 10 (flexor) / Eq. 11 (extensor) before the weight.
    VesVelocity { flexor: bool },
}

/// One weighted term of one muscle's excitation in one phase.
#[derive(Clone, Debug, PartialEq)]
pub struct Term {
    /// Name of the weight parameter (shared by both legs).
    pub name: String,
    /// Leg index (0 = right, 1 = left).
    pub leg: usize,
    /// Active in stance (true) or swing (false).
    pub stance: bool,
    /// Target muscle index.
    pub muscle: usize,
    /// Target muscle name without side suffix (a Table I row), e.g. `hamstrings`.
    pub muscle_base: &'static str,
    pub contribution: Contribution,
    pub basis: Basis,
    /// The weight [-].
    pub weight: f64,
    /// Bounds of the weight's parameter spec `<min,max>` [-] (±∞ for a plain number);
    /// the mimic fit (§3.7.2) keeps weights inside them.
    pub min: f64,
    pub max: f64,
}

/// The CPG controller.
pub struct CpgController {
    /// The network, both legs expanded (right leg first).
    pub network: Network,
    /// Current neuron state.
    pub state: NetworkState,
    initial: NetworkState,
    rk: Rk4,
    feed: Vec<f64>,
    /// RK4 and control step [s].
    pub dt: f64,
    t_last: Option<f64>,
    /// Stance while vertical GRF / BW > this [-].
    pub stance_threshold: f64,
    /// Current phase per leg (true = stance).
    pub stance: [bool; 2],
    /// Reference torso angle θ_ref [rad].
    pub theta_ref: f64,
    /// All excitation terms.
    pub terms: Vec<Term>,
    /// Per leg: (entrained neuron index, IP muscle index, IP l_off, IP delay).
    entrain: [(usize, usize, f64, f64); 2],
    /// Neurons per leg.
    pub neurons_per_leg: usize,
}

impl CpgController {
    /// Builds a `CpgController { … }` block; see the module doc for its keys.
    pub fn build(
        node: &Node,
        info: &ModelInfo,
        params: &mut dyn optim::Params,
    ) -> zml::Result<Self> {
        let mut ctx = ParCtx::new(params);
        Self::build_ctx(node, info, &mut ctx)
    }

    pub(crate) fn build_ctx(node: &Node, info: &ModelInfo, ctx: &mut ParCtx) -> zml::Result<Self> {
        check_keys(
            node,
            &[
                "name",
                "network",
                "Network",
                "free",
                "swing_reflexes",
                "stance_threshold",
                "control_step",
                "auto_std_factor",
                "auto_std_offset",
                "auto_std_minimum",
            ],
        )?;
        ctx.with_auto_std(node, |ctx| Self::build_inner(node, info, ctx))
    }

    fn build_inner(node: &Node, info: &ModelInfo, ctx: &mut ParCtx) -> zml::Result<Self> {
        let free = match node.get("free") {
            None => FreeSet::Full,
            Some(f) => FreeSet::from_name(f.text()?)
                .ok_or_else(|| f.error("expected full, mimic, s0, dynamics or coupling"))?,
        };
        let six = match node.get("swing_reflexes") {
            None => false,
            Some(n) => match n.text()? {
                "5" => false,
                "6" => true,
                t => return Err(n.error(format!("`{t}`: expected 5 or 6"))),
            },
        };
        let stance_threshold = node.opt_f64("stance_threshold")?.unwrap_or(0.2);
        let dt = node.opt_f64("control_step")?.unwrap_or(0.005);
        if let Err(e) = crate::timing::check_step(dt) {
            return Err(node.req("control_step")?.error(e));
        }
        let owned;
        let net_node: &Node = match (node.get("Network"), node.get("network")) {
            (Some(n), None) => n,
            (None, Some(p)) => {
                owned = load_network_file(p)?;
                &owned
            }
            (Some(n), Some(_)) => {
                return Err(n.error("give either `network = path` or a `Network { … }` block"))
            }
            (None, None) => return Err(node.req("network").unwrap_err()),
        };
        let mut b = NetBuilder { ctx, free, info };
        b.build(net_node, six, stance_threshold, dt)
    }

    /// Runs the network alone (no feedback) from its initial state for `duration` [s];
    /// returns each neuron's membrane state u per control step.
    pub fn free_run(&self, duration: f64) -> Vec<Vec<f64>> {
        self.free_run_of(&self.network, duration)
    }

    /// [`Self::free_run`] of `net`, a variant of this controller's network (same neurons,
    /// e.g. with synapses cut or tonic inputs scaled: [`crate::mechanism`]), from this
    /// controller's initial state.
    pub fn free_run_of(&self, net: &Network, duration: f64) -> Vec<Vec<f64>> {
        let n_steps = if duration > 0.0 {
            (duration / self.dt).round() as usize
        } else {
            0
        };
        let mut state = self.initial.clone();
        let mut rk = Rk4::new(net.len());
        let feed = vec![0.0; net.len()];
        let mut out = vec![Vec::with_capacity(n_steps); net.len()];
        for _ in 0..n_steps {
            rk.step(net, &mut state, &feed, self.dt);
            for (o, u) in out.iter_mut().zip(&state.u) {
                o.push(*u);
            }
        }
        out
    }

    /// The entrained neuron (H-F / RG-F, §3.4) of each leg: index into `network`
    /// (0 = right, 1 = left).
    pub fn entrained_neurons(&self) -> [usize; 2] {
        [self.entrain[0].0, self.entrain[1].0]
    }

    /// Sets the weight of every term whose parameter is called `name`; returns how many.
    pub fn set_weight(&mut self, name: &str, w: f64) -> usize {
        let mut n = 0;
        for t in self.terms.iter_mut().filter(|t| t.name == name) {
            t.weight = w;
            n += 1;
        }
        n
    }

    /// The periodicity measure (§3.7.1) of a feedback-free run of `duration` [s].
    pub fn periodicity(&self, duration: f64, settings: &PeriodicitySettings) -> Periodicity {
        periodicity(&self.free_run(duration), self.dt, settings)
    }

    /// The unweighted basis signal of every term (same order as `terms`), for the
    /// least-squares weights of the mimic step (Eqs. 12–14). Allocation-free.
    pub fn basis_values(&self, h: &SensorHistory, out: &mut [f64]) {
        let (e, w) = self.vestibular_errors(h);
        for (o, term) in out.iter_mut().zip(&self.terms) {
            *o = self.basis(term.basis, h, e, w);
        }
    }

    fn vestibular_errors(&self, h: &SensorHistory) -> (f64, f64) {
        (
            h.delayed(Signal::TorsoAngle, VES_DELAY) - self.theta_ref,
            h.delayed(Signal::TorsoAngularVelocity, VES_DELAY),
        )
    }

    #[inline]
    fn basis(&self, b: Basis, h: &SensorHistory, e: f64, w: f64) -> f64 {
        match b {
            Basis::Neuron(i) => output(self.state.u[i]),
            Basis::LengthII {
                muscle,
                l_off,
                delay,
            } => (h.delayed(Signal::FiberLength(muscle), delay) - l_off).max(0.0),
            Basis::ForceIb { muscle, delay } => h.delayed(Signal::Force(muscle), delay),
            // Eqs. 8–9: flexors max(θ − θ_ref, 0), extensors |min(θ − θ_ref, 0)|.
            Basis::VesAngle { flexor: true } => e.max(0.0),
            Basis::VesAngle { flexor: false } => (-e).max(0.0),
            // Eqs. 10–11.
            Basis::VesVelocity { flexor: true } => w.max(0.0),
            Basis::VesVelocity { flexor: false } => (-w).max(0.0),
        }
    }
}

impl Controller for CpgController {
    fn update(&mut self, t: f64, h: &SensorHistory, out: &mut Excitations) {
        // Phase per leg: stance while vertical GRF > threshold·BW (§3.5).
        for i in 0..2 {
            self.stance[i] = h.current(Signal::LegGrfY(i)) > self.stance_threshold;
        }
        // Entrainment: IP type II into H-F / RG-F of the stance leg, weight 1 (§3.4).
        self.feed.iter_mut().for_each(|f| *f = 0.0);
        for i in 0..2 {
            let (neuron, ip, l_off, delay) = self.entrain[i];
            if self.stance[i] {
                self.feed[neuron] +=
                    ENTRAIN_WEIGHT * (h.delayed(Signal::FiberLength(ip), delay) - l_off).max(0.0);
            }
        }
        // Advance the network to t in RK4 steps of dt, feed held (§3.6).
        if let Some(tl) = self.t_last {
            let n = ((t - tl) / self.dt).round();
            if n > 0.0 {
                for _ in 0..(n as usize).min(100_000) {
                    self.rk
                        .step(&self.network, &mut self.state, &self.feed, self.dt);
                }
            }
        }
        self.t_last = Some(t);
        let (e, w) = self.vestibular_errors(h);
        for term in &self.terms {
            if self.stance[term.leg] == term.stance {
                let x = self.basis(term.basis, h, e, w);
                out.add(term.contribution, term.muscle, term.weight * x);
            }
        }
    }

    fn max_delay(&self) -> f64 {
        let d = self.terms.iter().map(|t| match t.basis {
            Basis::LengthII { delay, .. } | Basis::ForceIb { delay, .. } => delay,
            Basis::VesAngle { .. } | Basis::VesVelocity { .. } => VES_DELAY,
            Basis::Neuron(_) => 0.0,
        });
        d.chain(self.entrain.iter().map(|e| e.3))
            .fold(0.0, f64::max)
    }

    /// `cpg.<neuron>.u`, `.f`, `.y` per neuron, then `cpg.<leg>.stance` (1 = stance).
    fn channel_names(&self) -> Vec<String> {
        let mut v = Vec::with_capacity(3 * self.network.len() + 2);
        for n in &self.network.names {
            v.extend(["u", "f", "y"].iter().map(|x| format!("cpg.{n}.{x}")));
        }
        v.extend((0..2).map(|i| format!("cpg.{}.stance", Side::from_index(i).leg_name())));
        v
    }

    fn channel_values(&self, out: &mut [f64]) {
        let n = self.network.len();
        let values = (0..n)
            .flat_map(|i| [self.state.u[i], self.state.f[i], output(self.state.u[i])])
            .chain((0..2).map(|i| if self.stance[i] { 1.0 } else { 0.0 }));
        for (o, v) in out.iter_mut().zip(values) {
            *o = v;
        }
    }

    fn reset(&mut self) {
        self.state = self.initial.clone();
        self.t_last = None;
        self.stance = [false; 2];
    }

    fn as_any(&self) -> &dyn Any {
        self
    }

    fn as_any_mut(&mut self) -> Option<&mut dyn Any> {
        Some(self)
    }
}

/// Reads `network = path` beside the file that names it ([`zml::Node::beside`]; through a
/// scenario, `sim` has already inlined the networks it finds by the full path rule).
fn load_network_file(p: &Node) -> zml::Result<Node> {
    let text = p.text()?;
    // A node of no file (built from text with an empty name) has no folder: `text` as is.
    let path = p.beside(text).unwrap_or_else(|| PathBuf::from(text));
    if !path.exists() {
        return Err(p.error(format!("network file `{text}` not found")));
    }
    let root = zml::parse_file(&path)?;
    network_block(&root).cloned()
}

/// The one `Network { … }` block of a network file; anything else in the file is an
/// error (it would be silently ignored).
pub(crate) fn network_block(root: &Node) -> zml::Result<&Node> {
    if let Some(c) = root.children.iter().find(|c| c.key != "Network") {
        return Err(c.error("unknown top-level block (a network file holds one `Network { … }`)"));
    }
    root.check_unique(&[])?;
    root.get("Network").ok_or_else(|| {
        root.error(format!(
            "`{}` holds no `Network {{ … }}` block",
            root.loc.file.display()
        ))
    })
}

struct NetBuilder<'c, 'p, 'i> {
    ctx: &'c mut ParCtx<'p>,
    free: FreeSet,
    info: &'i ModelInfo,
}

impl NetBuilder<'_, '_, '_> {
    fn par(&mut self, at: &Node, name: &str, class: ParClass) -> zml::Result<f64> {
        let spec = at.text()?;
        if self.free.frees(class) {
            self.ctx.get_spec(at, name, spec)
        } else {
            self.ctx.get_fixed(at, name, spec)
        }
    }

    /// `<min,max>` of the spec written at `at` (±∞ when it is a plain number or a reference).
    fn bounds(&self, at: &Node) -> zml::Result<(f64, f64)> {
        Ok(
            match optim::parse_spec(at.text()?, self.ctx.auto).map_err(|e| at.error(e))? {
                optim::Spec::Free { min, max, .. } => (min, max),
                _ => (f64::NEG_INFINITY, f64::INFINITY),
            },
        )
    }

    fn muscle(&self, at: &Node, base: &str, side: Side) -> zml::Result<usize> {
        let full = format!("{base}{}", side.suffix());
        self.info
            .muscle_index(&full)
            .ok_or_else(|| at.error(format!("unknown muscle `{full}`")))
    }

    fn build(
        &mut self,
        net: &Node,
        six: bool,
        stance_threshold: f64,
        dt: f64,
    ) -> zml::Result<CpgController> {
        check_keys(
            net,
            &[
                "name",
                "entrain",
                "Neurons",
                "Connections",
                "Initial",
                "Motor",
                "l_off_tib_ant",
                "theta_ref",
                "Stance",
                "Swing",
            ],
        )?;
        // Neurons (one parameter set for both legs): τ_r, τ_a, s0, b.
        let neurons_node = net.req("Neurons")?;
        let mut names: Vec<String> = Vec::new();
        let mut params: Vec<NeuronParams> = Vec::new();
        if neurons_node.children.len() > MAX_NEURONS_PER_LEG {
            return Err(
                neurons_node.error(format!("more than {MAX_NEURONS_PER_LEG} neurons per leg"))
            );
        }
        for n in &neurons_node.children {
            if names.contains(&n.key) {
                return Err(n.error("duplicate neuron"));
            }
            check_keys(n, &["tau_r", "tau_a", "s0", "b"])?;
            let key = n.key.clone();
            let tau_r = self.par(n.req("tau_r")?, &format!("{key}.tau_r"), ParClass::Dynamics)?;
            let tau_a = self.par(n.req("tau_a")?, &format!("{key}.tau_a"), ParClass::Dynamics)?;
            let s0 = self.par(n.req("s0")?, &format!("{key}.s0"), ParClass::Tonic)?;
            let b = self.par(n.req("b")?, &format!("{key}.b"), ParClass::Dynamics)?;
            if !(tau_r > 0.0 && tau_a > 0.0) {
                return Err(n.error(format!(
                    "time constants must be > 0 (tau_r = {tau_r}, tau_a = {tau_a})"
                )));
            }
            names.push(key);
            params.push(NeuronParams {
                tau_r,
                tau_a,
                s0,
                b,
            });
        }
        let m = names.len();
        if m == 0 {
            return Err(neurons_node.error("no neurons"));
        }
        let idx = |name: &str| names.iter().position(|n| n == name);
        // Connections `T-S = w`; `S_o` = the same neuron of the other leg.
        let mut synapses = Vec::new();
        if let Some(conns) = net.get("Connections") {
            conns.check_unique(&[])?;
            for c in &conns.children {
                let (t, s) = c
                    .key
                    .split_once('-')
                    .ok_or_else(|| c.error("expected `target-source`"))?;
                let (s, other) = match s.strip_suffix("_o") {
                    Some(b) => (b, true),
                    None => (s, false),
                };
                let ti = idx(t).ok_or_else(|| c.error(format!("unknown neuron `{t}`")))?;
                let si = idx(s).ok_or_else(|| c.error(format!("unknown neuron `{s}`")))?;
                let w = self.par(c, &format!("{}.w", c.key), ParClass::Coupling)?;
                for leg in 0..2 {
                    let src_leg = if other { 1 - leg } else { leg };
                    synapses.push(Synapse {
                        target: leg * m + ti,
                        source: src_leg * m + si,
                        weight: w,
                    });
                }
            }
        }
        let expanded: Vec<String> = (0..2)
            .flat_map(|leg| {
                names
                    .iter()
                    .map(move |n| format!("{n}{}", Side::from_index(leg).suffix()))
            })
            .collect();
        let network = Network {
            names: expanded,
            neurons: [params.clone(), params].concat(),
            synapses,
        };
        // Initial membrane states by expanded name (others 0).
        let mut initial = NetworkState::zeros(2 * m);
        if let Some(init) = net.get("Initial") {
            for c in &init.children {
                let i = network
                    .index(&c.key)
                    .ok_or_else(|| c.error(format!("unknown neuron `{}`", c.key)))?;
                initial.u[i] = c.as_f64()?;
            }
        }
        let entrain_node = net.req("entrain")?;
        let entrain_neuron = idx(entrain_node.text()?).ok_or_else(|| {
            entrain_node.error(format!(
                "unknown neuron `{}`",
                entrain_node.text().unwrap_or("")
            ))
        })?;
        // Length offset of TA and reference torso angle (Table II: one each).
        let ta_l_off = self.par(
            net.req("l_off_tib_ant")?,
            "tib_ant.l_off",
            ParClass::LengthOffset,
        )?;
        let theta_ref = self.par(net.req("theta_ref")?, "theta_ref", ParClass::ReferenceAngle)?;
        // Motor mapping: muscle = "N1 N2" (same neurons in both phases).
        let motor_node = net.req("Motor")?;
        let mut motor: Vec<(&'static str, Vec<usize>)> = Vec::new();
        for c in &motor_node.children {
            let row = TABLE_I
                .iter()
                .find(|r| r.muscle == c.key)
                .ok_or_else(|| c.error("not a muscle of Table I"))?;
            let mut list = Vec::new();
            for n in c.text()?.split_whitespace() {
                list.push(idx(n).ok_or_else(|| c.error(format!("unknown neuron `{n}`")))?);
            }
            motor.push((row.muscle, list));
        }
        let mut terms = Vec::new();
        for (stance, key, prefix) in [(true, "Stance", "ST."), (false, "Swing", "SW.")] {
            let phase = net.req(key)?;
            phase.check_unique(&[])?;
            for c in &phase.children {
                if !TABLE_I.iter().any(|r| r.muscle == c.key) {
                    return Err(c.error("not a muscle of Table I"));
                }
            }
            for row in &TABLE_I {
                let neurons: &[usize] = motor
                    .iter()
                    .find(|(mm, _)| *mm == row.muscle)
                    .map(|(_, l)| l.as_slice())
                    .unwrap_or(&[]);
                let ii = if stance {
                    row.stance_ii
                } else {
                    row.swing_ii && (six || row.muscle != OPTIONAL_SWING_II)
                };
                let ib = stance && row.stance_ib;
                let ves = stance && row.stance_ves;
                if neurons.is_empty() && !ii && !ib && !ves {
                    continue;
                }
                let mnode = phase.req(row.muscle)?;
                let mut known: Vec<&str> = neurons.iter().map(|&k| names[k].as_str()).collect();
                known.extend(["II", "Ib", "VES_ang", "VES_vel"]);
                check_keys(mnode, &known)?;
                let muscle_ix = [
                    self.muscle(mnode, row.muscle, Side::Right)?,
                    self.muscle(mnode, row.muscle, Side::Left)?,
                ];
                let mut add = |name: String,
                               class: ParClass,
                               at: &Node,
                               mk: &dyn Fn(usize) -> (Contribution, Basis)|
                 -> zml::Result<()> {
                    let w = self.par(at, &name, class)?;
                    let (min, max) = self.bounds(at)?;
                    for (leg, &muscle) in muscle_ix.iter().enumerate() {
                        let (contribution, basis) = mk(leg);
                        terms.push(Term {
                            name: name.clone(),
                            leg,
                            stance,
                            muscle,
                            muscle_base: row.muscle,
                            contribution,
                            basis,
                            weight: w,
                            min,
                            max,
                        });
                    }
                    Ok(())
                };
                for &k in neurons {
                    let at = mnode.req(&names[k])?;
                    add(
                        format!("{prefix}{}.{}", row.muscle, names[k]),
                        ParClass::Motor,
                        at,
                        &|leg| (Contribution::Motor, Basis::Neuron(leg * m + k)),
                    )?;
                }
                if ii {
                    let l_off = match row.l_off {
                        LOff::Fixed(v) => v,
                        LOff::Optimized => ta_l_off,
                        LOff::Absent => {
                            return Err(mnode.error("no length offset for this type II pathway"))
                        }
                    };
                    add(
                        format!("{prefix}{}.II", row.muscle),
                        ParClass::Feedback,
                        mnode.req("II")?,
                        &|leg| {
                            (
                                Contribution::Reflex,
                                Basis::LengthII {
                                    muscle: muscle_ix[leg],
                                    l_off,
                                    delay: row.delay,
                                },
                            )
                        },
                    )?;
                }
                if ib {
                    add(
                        format!("{prefix}{}.Ib", row.muscle),
                        ParClass::Feedback,
                        mnode.req("Ib")?,
                        &|leg| {
                            (
                                Contribution::Reflex,
                                Basis::ForceIb {
                                    muscle: muscle_ix[leg],
                                    delay: row.delay,
                                },
                            )
                        },
                    )?;
                }
                if ves {
                    let flexor = row.group == Group::Flexor;
                    add(
                        format!("{prefix}{}.VES_ang", row.muscle),
                        ParClass::Vestibular,
                        mnode.req("VES_ang")?,
                        &|_| (Contribution::Vestibular, Basis::VesAngle { flexor }),
                    )?;
                    add(
                        format!("{prefix}{}.VES_vel", row.muscle),
                        ParClass::Vestibular,
                        mnode.req("VES_vel")?,
                        &|_| (Contribution::Vestibular, Basis::VesVelocity { flexor }),
                    )?;
                }
            }
        }
        let entrain = [
            (
                entrain_neuron,
                self.muscle(entrain_node, ENTRAIN_MUSCLE, Side::Right)?,
                IP_L_OFF,
                IP_DELAY,
            ),
            (
                m + entrain_neuron,
                self.muscle(entrain_node, ENTRAIN_MUSCLE, Side::Left)?,
                IP_L_OFF,
                IP_DELAY,
            ),
        ];
        let n = network.len();
        Ok(CpgController {
            state: initial.clone(),
            initial,
            rk: Rk4::new(n),
            feed: vec![0.0; n],
            network,
            dt,
            t_last: None,
            stance_threshold,
            stance: [false; 2],
            theta_ref,
            terms,
            entrain,
            neurons_per_leg: m,
        })
    }
}
