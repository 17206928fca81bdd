//! Wang et al. 2012 metabolic rate per muscle, exactly as SCONE's `EffortMeasure::GetWang2012`
//! (equations.md §5, scone-semantics.md §3.3), plus muscle mass and fiber-type ratios.

use std::f64::consts::FRAC_PI_2;

use crate::output::MuscleOutput;
use crate::params::{strip_side, MuscleParams};

/// SCONE `specific_tension` σ default \[Pa\].
pub const SPECIFIC_TENSION: f64 = 0.25e6;
/// SCONE `muscle_density` ρ default [kg/m³].
pub const MUSCLE_DENSITY: f64 = 1059.7;
/// SCONE `default_muscle_slow_twitch_ratio` [-].
pub const DEFAULT_SLOW_TWITCH_RATIO: f64 = 0.5;
/// Wang 2012 basal rate [W/kg of body mass]; a whole-body term, added once by the measure.
pub const WANG2012_BASAL_RATE: f64 = 1.51;

/// Muscle mass \[kg\] = (F_max/σ)·ρ·l_opt with SCONE's default σ and ρ.
pub fn muscle_mass(params: &MuscleParams) -> f64 {
    muscle_mass_with(params, SPECIFIC_TENSION, MUSCLE_DENSITY)
}

/// Muscle mass \[kg\] = (F_max/σ)·ρ·l_opt for specific tension σ \[Pa\] and density ρ [kg/m³].
pub fn muscle_mass_with(params: &MuscleParams, specific_tension: f64, density: f64) -> f64 {
    params.max_isometric_force / specific_tension * density * params.optimal_fiber_length
}

/// Basal rate \[W\] = 1.51 W/kg × body mass \[kg\].
pub fn wang2012_basal_rate(body_mass: f64) -> f64 {
    WANG2012_BASAL_RATE * body_mass
}

/// The four Wang 2012 terms of one muscle \[W\]; `total` is their sum (no basal term).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Wang2012Rate {
    /// Activation heat Ȧ = m(40 r sin(πu/2) + 133(1 − r)(1 − cos(πu/2))) \[W\].
    pub activation: f64,
    /// Maintenance heat Ṁ = m g(l̃)(74 r sin(πa/2) + 111(1 − r)(1 − cos(πa/2))) \[W\].
    pub maintenance: f64,
    /// Shortening heat Ṡ = max(0, 0.25 F_MTU (−v_CE)) \[W\] (MTU force, fiber velocity).
    pub shortening: f64,
    /// Positive mechanical work Ẇ = max(0, F_active (−v_CE)) \[W\].
    pub mechanical_work: f64,
    /// Ȧ + Ṁ + Ṡ + Ẇ \[W\].
    pub total: f64,
}

impl Wang2012Rate {
    /// Activation plus maintenance heat \[W\].
    pub fn activation_maintenance(&self) -> f64 {
        self.activation + self.maintenance
    }
}

/// Maintenance-heat length factor g(l̃): 0.5 below 0.5, l̃ below 1, 3 − 2l̃ below 1.5, else 0
/// (SCONE's strict `<` comparisons).
#[inline]
pub fn wang2012_length_factor(l_norm: f64) -> f64 {
    if l_norm < 0.5 {
        0.5
    } else if l_norm < 1.0 {
        l_norm
    } else if l_norm < 1.5 {
        -2.0 * l_norm + 3.0
    } else {
        0.0
    }
}

/// Wang 2012 rate \[W\] for a muscle of `mass` \[kg\] and slow-twitch ratio `r` [-], from the
/// step's outputs (clamped excitation u, activation a, l̃, v_CE [m/s], F_MTU, F_active).
#[inline]
pub fn wang2012_rate_with(mass: f64, r: f64, out: &MuscleOutput) -> Wang2012Rate {
    let u = lanes::sincos1(FRAC_PI_2 * out.excitation);
    let a = lanes::sincos1(FRAC_PI_2 * out.activation);
    wang2012_rate_sc(mass, r, out, u, a)
}

/// [`wang2012_rate_with`] given (sin, cos) of π/2·u and of π/2·a.
#[inline]
fn wang2012_rate_sc(
    mass: f64,
    r: f64,
    out: &MuscleOutput,
    (su, cu): (f64, f64),
    (sa, ca): (f64, f64),
) -> Wang2012Rate {
    let fa = 40.0 * r * su + 133.0 * (1.0 - r) * (1.0 - cu);
    let fm = 74.0 * r * sa + 111.0 * (1.0 - r) * (1.0 - ca);
    let g = wang2012_length_factor(out.fiber_length_norm);
    let v = out.fiber_velocity;
    let activation = mass * fa;
    let maintenance = mass * g * fm;
    let shortening = (0.25 * out.tendon_force * -v).max(0.0);
    let mechanical_work = (out.active_fiber_force * -v).max(0.0);
    Wang2012Rate {
        activation,
        maintenance,
        shortening,
        mechanical_work,
        total: activation + maintenance + shortening + mechanical_work,
    }
}

/// Wang 2012 rate \[W\] with SCONE's defaults: mass from σ = 0.25 MPa, ρ = 1059.7 kg/m³, and the
/// default slow-twitch ratio 0.5 (no `MuscleProperties` in the scenarios).
pub fn wang2012_rate(params: &MuscleParams, out: &MuscleOutput) -> Wang2012Rate {
    wang2012_rate_with(muscle_mass(params), DEFAULT_SLOW_TWITCH_RATIO, out)
}

/// Per-muscle slow-twitch ratios, as SCONE's `EffortMeasure::SetSlowTwitchRatios`: every muscle
/// gets `default`, unless one `MuscleProperties { muscle = <pattern> slow_twitch_ratio = r }`
/// entry matches its name. Patterns are `;`-separated globs (`*`, `?`).
#[derive(Clone, Debug, PartialEq)]
pub struct FiberRatios {
    /// Ratio for muscles no entry matches [-] (`default_muscle_slow_twitch_ratio`).
    pub default: f64,
    /// (pattern, slow-twitch ratio [-]) pairs in file order.
    pub entries: Vec<(String, f64)>,
    /// Also match the name without side suffix (`use_symmetric_fiber_ratios`, default true), so
    /// `muscle = soleus` applies to `soleus_r` and `soleus_l`.
    pub symmetric: bool,
}

impl Default for FiberRatios {
    fn default() -> Self {
        FiberRatios {
            default: DEFAULT_SLOW_TWITCH_RATIO,
            entries: Vec::new(),
            symmetric: true,
        }
    }
}

impl FiberRatios {
    /// Checks every ratio is in [0, 1] (SCONE asserts the same).
    pub fn validate(&self) -> Result<(), String> {
        let bad = |r: f64| !(0.0..=1.0).contains(&r);
        if bad(self.default) {
            return Err(format!(
                "default slow_twitch_ratio must be in [0, 1], got {}",
                self.default
            ));
        }
        for (p, r) in &self.entries {
            if bad(*r) {
                return Err(format!(
                    "slow_twitch_ratio for `{p}` must be in [0, 1], got {r}"
                ));
            }
        }
        Ok(())
    }

    /// Ratio for one muscle name; more than one matching entry is an error, as in SCONE.
    pub fn ratio_for(&self, muscle_name: &str) -> Result<f64, String> {
        let base = strip_side(muscle_name);
        let mut found: Option<f64> = None;
        for (pattern, r) in &self.entries {
            let hit = pattern_match(pattern, muscle_name)
                || (self.symmetric && pattern_match(pattern, base));
            if hit {
                if found.is_some() {
                    return Err(format!(
                        "muscle `{muscle_name}`: multiple MuscleProperties entries match"
                    ));
                }
                found = Some(*r);
            }
        }
        Ok(found.unwrap_or(self.default))
    }
}

/// `;`-separated glob list match (xo::pattern_matcher semantics: `*` any run, `?` one char).
fn pattern_match(patterns: &str, name: &str) -> bool {
    patterns
        .split(';')
        .map(str::trim)
        .filter(|p| !p.is_empty())
        .any(|p| glob(p.as_bytes(), name.as_bytes()))
}

fn glob(p: &[u8], s: &[u8]) -> bool {
    match (p.first(), s.first()) {
        (None, None) => true,
        (Some(b'*'), _) => glob(&p[1..], s) || (!s.is_empty() && glob(p, &s[1..])),
        (Some(b'?'), Some(_)) => glob(&p[1..], &s[1..]),
        (Some(a), Some(b)) if a == b => glob(&p[1..], &s[1..]),
        _ => false,
    }
}

/// Precomputed Wang 2012 constants of one muscle (mass and ratio), for the per-step loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Wang2012Muscle {
    /// Muscle mass \[kg\].
    pub mass: f64,
    /// Slow-twitch fiber ratio [-].
    pub slow_twitch_ratio: f64,
}

impl Wang2012Muscle {
    /// Mass from σ \[Pa\] and ρ [kg/m³], ratio from `ratios`.
    pub fn new(
        params: &MuscleParams,
        ratios: &FiberRatios,
        specific_tension: f64,
        density: f64,
    ) -> Result<Self, String> {
        if !(specific_tension.is_finite() && specific_tension > 0.0) {
            return Err(format!(
                "specific_tension must be > 0, got {specific_tension}"
            ));
        }
        if !(density.is_finite() && density > 0.0) {
            return Err(format!("muscle_density must be > 0, got {density}"));
        }
        Ok(Wang2012Muscle {
            mass: muscle_mass_with(params, specific_tension, density),
            slow_twitch_ratio: ratios.ratio_for(&params.name)?,
        })
    }

    /// This step's rate \[W\].
    #[inline]
    pub fn rate(&self, out: &MuscleOutput) -> Wang2012Rate {
        wang2012_rate_with(self.mass, self.slow_twitch_ratio, out)
    }
}

/// Whole-model Wang 2012 rate [W] as `GetWang2012`: 1.51 W/kg × `body_mass` [kg] plus the sum of
/// the muscle terms; `muscles` and `outputs` pair up by index.
pub fn wang2012_model_rate(
    body_mass: f64,
    muscles: &[Wang2012Muscle],
    outputs: &[MuscleOutput],
) -> f64 {
    // The sines and cosines of a block of muscles in one SIMD call (the same bits as
    // `Wang2012Muscle::rate`'s, `lanes::sincos1`), the sum in muscle order as there.
    const BLOCK: usize = 32;
    let arch = lanes::best_arch();
    let mut sum = 0.0;
    for (ms, os) in muscles.chunks(BLOCK).zip(outputs.chunks(BLOCK)) {
        let n = ms.len().min(os.len());
        let mut x = [0.0; lanes::padded(2 * BLOCK)];
        let (mut sn, mut cs) = (
            [0.0; lanes::padded(2 * BLOCK)],
            [0.0; lanes::padded(2 * BLOCK)],
        );
        for (i, o) in os[..n].iter().enumerate() {
            (x[i], x[n + i]) = (FRAC_PI_2 * o.excitation, FRAC_PI_2 * o.activation);
        }
        let w = lanes::padded(2 * n);
        lanes::sincos(arch, &x[..w], &mut sn[..w], &mut cs[..w]);
        for (i, (m, o)) in ms[..n].iter().zip(&os[..n]).enumerate() {
            let (u, a) = ((sn[i], cs[i]), (sn[n + i], cs[n + i]));
            sum += wang2012_rate_sc(m.mass, m.slow_twitch_ratio, o, u, a).total;
        }
    }
    wang2012_basal_rate(body_mass) + sum
}

#[cfg(test)]
mod tests {
    use super::*;

    fn soleus() -> MuscleParams {
        // H0918v3 soleus.
        MuscleParams::new("soleus_r", 3549.0, 0.044, 0.248, 0.4939)
    }

    #[test]
    fn muscle_mass_matches_scone_table() {
        // scone-semantics.md §3.3, S21 H0918 values: hamstrings 1.1985 kg, soleus 0.7522 kg.
        let ham = MuscleParams::new("hamstrings_r", 2594.0, 0.109, 0.31, 0.0);
        assert!(
            (muscle_mass(&ham) - 1.1985).abs() < 1e-4,
            "{}",
            muscle_mass(&ham)
        );
        let sol = MuscleParams::new("soleus_r", 3549.0, 0.050, 0.25, 0.4363);
        assert!((muscle_mass(&sol) - 0.7522).abs() < 1e-4);
    }

    #[test]
    fn hand_computed_wang2012_case() {
        // H0918v3 soleus: m = 3549/0.25e6 · 1059.7 · 0.044 = 0.661914... kg.
        let p = soleus();
        let m = 3549.0 / 0.25e6 * 1059.7 * 0.044;
        assert!((muscle_mass(&p) - m).abs() < 1e-12);
        // u = 1, a = 1, l̃ = 1 (g = 1), shortening at 0.2 m/s, F_MTU = 1000 N, F_active = 1200 N.
        let out = MuscleOutput {
            excitation: 1.0,
            activation: 1.0,
            fiber_length_norm: 1.0,
            fiber_velocity: -0.2,
            tendon_force: 1000.0,
            active_fiber_force: 1200.0,
            ..Default::default()
        };
        let w = wang2012_rate(&p, &out);
        // r = 0.5: f_A = 40·0.5·1 + 133·0.5·(1 − 0) = 86.5 W/kg → Ȧ = 57.2556 W.
        assert!((w.activation - 86.5 * m).abs() < 1e-9, "{}", w.activation);
        assert!((w.activation - 57.2556).abs() < 1e-3);
        // f_M = 74·0.5 + 111·0.5 = 92.5 W/kg, g = 1 → Ṁ = 61.2270 W.
        assert!((w.maintenance - 92.5 * m).abs() < 1e-9);
        // Ṡ = 0.25·1000·0.2 = 50 W; Ẇ = 1200·0.2 = 240 W.
        assert!((w.shortening - 50.0).abs() < 1e-12);
        assert!((w.mechanical_work - 240.0).abs() < 1e-12);
        assert!((w.total - (86.5 * m + 92.5 * m + 290.0)).abs() < 1e-9);
        // Whole model: basal 1.51 W/kg · 74.5314 kg = 112.5424 W plus this muscle twice.
        let wm = Wang2012Muscle::new(
            &p,
            &FiberRatios::default(),
            SPECIFIC_TENSION,
            MUSCLE_DENSITY,
        )
        .unwrap();
        let e = wang2012_model_rate(74.5314, &[wm, wm], &[out, out]);
        assert!((e - (1.51 * 74.5314 + 2.0 * w.total)).abs() < 1e-9);
    }

    #[test]
    fn model_rate_is_the_muscle_rates_summed_in_order_bit_for_bit() {
        // The batched sines (one SIMD call per 32 muscles) against one muscle at a time, for
        // fewer than a block, exactly one, and more (the second block's sum continues the first).
        let p = soleus();
        let ratios = FiberRatios::default();
        let wm = Wang2012Muscle::new(&p, &ratios, SPECIFIC_TENSION, MUSCLE_DENSITY).unwrap();
        for n in [0, 1, 18, 32, 45] {
            let outs: Vec<MuscleOutput> = (0..n)
                .map(|i| MuscleOutput {
                    excitation: (i as f64 * 0.137).fract(),
                    activation: (i as f64 * 0.291 + 0.05).fract(),
                    fiber_length_norm: 0.4 + 0.03 * i as f64,
                    fiber_velocity: -0.3 + 0.02 * i as f64,
                    tendon_force: 300.0 + i as f64,
                    active_fiber_force: 250.0,
                    ..Default::default()
                })
                .collect();
            let ms = vec![wm; n];
            let one_by_one: f64 = outs.iter().map(|o| wm.rate(o).total).sum();
            let want = wang2012_basal_rate(74.5) + one_by_one;
            let got = wang2012_model_rate(74.5, &ms, &outs);
            assert_eq!(
                got.to_bits(),
                want.to_bits(),
                "{n} muscles: {got} vs {want}"
            );
        }
        // And the per-muscle sines are libm's to an ulp (the rate differs from a libm rate by
        // rounding only).
        let out = MuscleOutput {
            excitation: 0.3,
            activation: 0.7,
            ..Default::default()
        };
        let (su, cu) = (FRAC_PI_2 * 0.3f64).sin_cos();
        let (sa, ca) = (FRAC_PI_2 * 0.7f64).sin_cos();
        let r = 0.5;
        let libm = 40.0 * r * su + 133.0 * (1.0 - r) * (1.0 - cu);
        let libm_m = 74.0 * r * sa + 111.0 * (1.0 - r) * (1.0 - ca);
        let w = wang2012_rate_with(1.0, r, &out);
        assert!((w.activation - libm).abs() <= 4.0 * f64::EPSILON * libm);
        assert!((w.maintenance - 0.5 * libm_m).abs() <= 4.0 * f64::EPSILON * libm_m);
    }

    #[test]
    fn zero_velocity_means_zero_work_and_rates_non_negative() {
        let p = soleus();
        for i in 0..=20 {
            for j in 0..=20 {
                for &v in &[-1.0, 0.0, 0.5] {
                    let out = MuscleOutput {
                        excitation: i as f64 / 20.0,
                        activation: j as f64 / 20.0,
                        fiber_length_norm: 0.3 + 0.07 * j as f64,
                        fiber_velocity: v,
                        tendon_force: 500.0,
                        active_fiber_force: 400.0,
                        ..Default::default()
                    };
                    let w = wang2012_rate(&p, &out);
                    assert!(w.activation >= 0.0 && w.maintenance >= 0.0);
                    assert!(w.shortening >= 0.0 && w.mechanical_work >= 0.0);
                    if v >= 0.0 {
                        // No lengthening heat and no negative work in Wang 2012 as SCONE has it.
                        assert_eq!(w.shortening, 0.0);
                        assert_eq!(w.mechanical_work, 0.0);
                    }
                }
            }
        }
    }

    #[test]
    fn length_factor_pieces() {
        assert_eq!(wang2012_length_factor(0.2), 0.5);
        assert_eq!(wang2012_length_factor(0.5), 0.5);
        assert_eq!(wang2012_length_factor(0.8), 0.8);
        assert_eq!(wang2012_length_factor(1.0), 1.0);
        assert!((wang2012_length_factor(1.25) - 0.5).abs() < 1e-15);
        assert_eq!(wang2012_length_factor(1.5), 0.0);
    }

    #[test]
    fn fiber_ratio_lookup() {
        let fr = FiberRatios {
            entries: vec![("soleus".into(), 0.8), ("gastroc_*;tib_ant_l".into(), 0.6)],
            ..Default::default()
        };
        assert_eq!(fr.ratio_for("soleus_r").unwrap(), 0.8);
        assert_eq!(fr.ratio_for("soleus_l").unwrap(), 0.8);
        assert_eq!(fr.ratio_for("gastroc_l").unwrap(), 0.6);
        assert_eq!(fr.ratio_for("tib_ant_l").unwrap(), 0.6);
        // Only the muscle name is stripped, not the pattern: `tib_ant_r` keeps the default.
        assert_eq!(fr.ratio_for("tib_ant_r").unwrap(), 0.5);
        assert_eq!(fr.ratio_for("vasti_r").unwrap(), 0.5);
        let strict = FiberRatios {
            symmetric: false,
            ..fr.clone()
        };
        assert_eq!(strict.ratio_for("soleus_r").unwrap(), 0.5);
        let dup = FiberRatios {
            entries: vec![("sol*".into(), 0.8), ("soleus".into(), 0.7)],
            ..Default::default()
        };
        assert!(dup.ratio_for("soleus_r").is_err());
        let bad = FiberRatios {
            entries: vec![("x".into(), 1.2)],
            ..Default::default()
        };
        assert!(bad.validate().is_err());
    }
}
