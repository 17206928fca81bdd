//! Matsuoka neurons (study Eqs. 1–3) in a network with signed weights, integrated with
//! classic RK4 at a fixed step, inputs held constant during the step (§3.6).

/// Parameters of one neuron (Eqs. 1–2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NeuronParams {
    /// Rise time constant τ_r [s].
    pub tau_r: f64,
    /// Adaptation time constant τ_a [s].
    pub tau_a: f64,
    /// Tonic input s_0 [-].
    pub s0: f64,
    /// Adaptation gain b [-].
    pub b: f64,
}

/// A weighted connection: `target` receives `weight · y_source` (negative = inhibition).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Synapse {
    pub target: usize,
    pub source: usize,
    /// w_ij [-].
    pub weight: f64,
}

/// Neurons and synapses, by neuron index.
#[derive(Clone, Debug, PartialEq)]
pub struct Network {
    /// Neuron names (e.g. `HF_r`).
    pub names: Vec<String>,
    pub neurons: Vec<NeuronParams>,
    pub synapses: Vec<Synapse>,
}

/// State (u, f) of every neuron.
#[derive(Clone, Debug, PartialEq)]
pub struct NetworkState {
    /// Membrane potentials u_i [-].
    pub u: Vec<f64>,
    /// Adaptation states f_i [-].
    pub f: Vec<f64>,
}

impl NetworkState {
    pub fn zeros(n: usize) -> Self {
        NetworkState {
            u: vec![0.0; n],
            f: vec![0.0; n],
        }
    }
}

/// Output y = max(0, u) (Eq. 3).
#[inline]
pub fn output(u: f64) -> f64 {
    u.max(0.0)
}

impl Network {
    pub fn len(&self) -> usize {
        self.neurons.len()
    }

    pub fn is_empty(&self) -> bool {
        self.neurons.is_empty()
    }

    /// Index of neuron `name`.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// (du/dt, df/dt) for state (u, f) and external input `feed` (Eqs. 1–2).
    pub fn derivatives(&self, u: &[f64], f: &[f64], feed: &[f64], du: &mut [f64], df: &mut [f64]) {
        for (i, p) in self.neurons.iter().enumerate() {
            du[i] = -u[i] + p.s0 - p.b * f[i] + feed[i];
        }
        for s in &self.synapses {
            du[s.target] += s.weight * output(u[s.source]);
        }
        for (i, p) in self.neurons.iter().enumerate() {
            du[i] /= p.tau_r;
            df[i] = (-f[i] + output(u[i])) / p.tau_a;
        }
    }
}

/// Preallocated RK4 stages.
#[derive(Clone, Debug)]
pub struct Rk4 {
    k: [Vec<f64>; 8],
    tu: Vec<f64>,
    tf: Vec<f64>,
}

impl Rk4 {
    pub fn new(n: usize) -> Self {
        Rk4 {
            k: std::array::from_fn(|_| vec![0.0; n]),
            tu: vec![0.0; n],
            tf: vec![0.0; n],
        }
    }

    /// Advances `state` by `h` [s] with `feed` held constant (classic RK4).
    pub fn step(&mut self, net: &Network, state: &mut NetworkState, feed: &[f64], h: f64) {
        let n = net.len();
        let [k1u, k1f, k2u, k2f, k3u, k3f, k4u, k4f] = &mut self.k;
        net.derivatives(&state.u, &state.f, feed, k1u, k1f);
        for i in 0..n {
            self.tu[i] = state.u[i] + 0.5 * h * k1u[i];
            self.tf[i] = state.f[i] + 0.5 * h * k1f[i];
        }
        net.derivatives(&self.tu, &self.tf, feed, k2u, k2f);
        for i in 0..n {
            self.tu[i] = state.u[i] + 0.5 * h * k2u[i];
            self.tf[i] = state.f[i] + 0.5 * h * k2f[i];
        }
        net.derivatives(&self.tu, &self.tf, feed, k3u, k3f);
        for i in 0..n {
            self.tu[i] = state.u[i] + h * k3u[i];
            self.tf[i] = state.f[i] + h * k3f[i];
        }
        net.derivatives(&self.tu, &self.tf, feed, k4u, k4f);
        for i in 0..n {
            state.u[i] += h / 6.0 * (k1u[i] + 2.0 * k2u[i] + 2.0 * k3u[i] + k4u[i]);
            state.f[i] += h / 6.0 * (k1f[i] + 2.0 * k2f[i] + 2.0 * k3f[i] + k4f[i]);
        }
    }
}

/// Matsuoka's oscillation condition for a half-centre with mutual inhibition weight −a:
/// 1 + τ_r/τ_a < a < 1 + b (equations.md §6.2).
pub fn half_centre_oscillates(tau_r: f64, tau_a: f64, a: f64, b: f64) -> bool {
    1.0 + tau_r / tau_a < a && a < 1.0 + b
}

/// Matsuoka's describing-function frequency estimate of a half-centre [Hz]:
/// ω = (1/τ_a)·√(((τ_r+τ_a)b − τ_r a)/(τ_r a)) (equations.md §6.2). None if the radicand ≤ 0.
pub fn half_centre_frequency(tau_r: f64, tau_a: f64, a: f64, b: f64) -> Option<f64> {
    let r = ((tau_r + tau_a) * b - tau_r * a) / (tau_r * a);
    (r > 0.0).then(|| r.sqrt() / tau_a / (2.0 * std::f64::consts::PI))
}

/// A two-neuron half-centre (`F`, `E`) with mutual inhibition −a and tonic input s0.
pub fn half_centre(p: NeuronParams, a: f64) -> Network {
    Network {
        names: vec!["F".into(), "E".into()],
        neurons: vec![p, p],
        synapses: vec![
            Synapse {
                target: 0,
                source: 1,
                weight: -a,
            },
            Synapse {
                target: 1,
                source: 0,
                weight: -a,
            },
        ],
    }
}
