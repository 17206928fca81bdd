//! Named parameters with SCONE's `mean~std<min,max>` syntax (spot `par_info.cpp`,
//! `docs/scone-semantics.md` §4.1), and the search point that model builders
//! query while they are constructed.

use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// One free parameter. Units are those of the quantity it sets.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParInfo {
    /// Full name, e.g. `leg0_l.hamstrings.KL` (prefixes joined with `.`).
    pub name: String,
    /// Initial mean of the search distribution (parameter units).
    pub mean: f64,
    /// Initial std (parameter units); 0 means fixed (not free) in a [`crate::Cma`] run.
    pub std: f64,
    /// Lower bound (parameter units; ±[`DEFAULT_BOUND`] when none is written).
    pub min: f64,
    /// Upper bound (parameter units).
    pub max: f64,
}

/// How a std is chosen when only `~x` is written (SCONE's `auto_std_*`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AutoStd {
    /// std = factor·|mean| + offset (dimensionless).
    pub factor: f64,
    /// Added to the std (parameter units).
    pub offset: f64,
    /// Smallest automatic std (parameter units).
    pub minimum: f64,
}

impl Default for AutoStd {
    fn default() -> Self {
        AutoStd {
            factor: 0.1,
            offset: 0.0,
            minimum: 0.01,
        }
    }
}

/// Default bounds when none are written.
pub const DEFAULT_BOUND: f64 = 1e12;

/// What a parameter text means.
#[derive(Clone, Debug, PartialEq)]
pub enum Spec {
    /// A plain number: a constant, not a parameter.
    Const(f64),
    /// A free parameter (its name is filled in by the caller).
    Free {
        mean: f64,
        std: f64,
        min: f64,
        max: f64,
    },
    /// A value starting with a letter: a reference to another parameter's name.
    Ref(String),
}

/// Parses `1.0~0.01<0,2>`, `~1.1<-10,10>`, `<0,1>`, `-0.105`, `name`.
pub fn parse_spec(text: &str, auto: AutoStd) -> Result<Spec, String> {
    let t = text.trim();
    if t.is_empty() {
        return Err("empty parameter value".into());
    }
    if t.starts_with(|c: char| c.is_ascii_alphabetic() || c == '_') {
        return Ok(Spec::Ref(t.to_string()));
    }
    let bad = |what: &str| format!("`{text}`: {what}");
    let num = |s: &str| -> Result<f64, String> {
        s.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| bad(&format!("`{s}` is not a finite number")))
    };
    // Split off the bounds part: first of '<', '[', '('.
    let (head, bounds) = match t.find(['<', '[', '(']) {
        Some(i) => {
            let close = match &t[i..i + 1] {
                "<" => '>',
                "[" => ']',
                _ => ')',
            };
            let inner = t[i + 1..]
                .strip_suffix(close)
                .ok_or_else(|| bad("unterminated bounds"))?;
            let (a, b) = inner
                .split_once(',')
                .ok_or_else(|| bad("bounds need `min,max`"))?;
            (&t[..i], Some((num(a)?, num(b)?)))
        }
        None => (t, None),
    };
    let (mean_s, std_s) = match head.split_once('~') {
        Some((m, s)) => (m, Some(s)),
        None => (head, None),
    };
    let mut mean = if mean_s.trim().is_empty() {
        None
    } else {
        Some(num(mean_s)?)
    };
    let mut std = std_s.map(num).transpose()?;
    if std.is_none() && bounds.is_none() {
        return match mean {
            Some(m) => Ok(Spec::Const(m)),
            None => Err(bad("no value")),
        };
    }
    if mean.is_none() && std.is_some() && std_s.is_some() {
        // `~x`: x is the mean; the std is automatic.
        let x = std.take().expect("some");
        mean = Some(x);
        std = Some((auto.factor * x.abs() + auto.offset).max(auto.minimum));
    }
    let (min, max) = bounds.unwrap_or((-DEFAULT_BOUND, DEFAULT_BOUND));
    if bounds.is_some() && min >= max {
        return Err(bad("min must be below max"));
    }
    let mean = match mean {
        Some(m) => m,
        None if bounds.is_some() => 0.5 * (min + max),
        None => return Err(bad("no mean")),
    };
    let std = match std {
        Some(s) => s,
        None if bounds.is_some() => 0.25 * (max - min),
        None => return Err(bad("no std")),
    };
    if std < 0.0 {
        return Err(bad("std must be >= 0"));
    }
    if mean < min || mean > max {
        return Err(bad("mean lies outside the bounds"));
    }
    if std == 0.0 {
        return Ok(Spec::Const(mean));
    }
    Ok(Spec::Free {
        mean,
        std,
        min,
        max,
    })
}

/// A parameter written as text, as a builder asks for it before parsing the text
/// ([`Params::compiled`]); the full name is `prefix` + `name`.
#[derive(Clone, Copy, Debug)]
pub struct Request<'a> {
    pub prefix: &'a str,
    pub name: &'a str,
    /// The spec as written (`~1<0,2>`, `0.5`, `other.KL`).
    pub text: &'a str,
    /// The `auto_std_*` the text is parsed with.
    pub auto: AutoStd,
    /// The parameter is fixed at its mean (a free spec read as a constant).
    pub fixed: bool,
}

impl Request<'_> {
    /// The spec this request stands for (what [`Params::get`] is then given).
    pub fn spec(&self) -> Result<Spec, String> {
        let s = parse_spec(self.text, self.auto)?;
        Ok(match s {
            Spec::Free { mean, .. } if self.fixed => Spec::Const(mean),
            s => s,
        })
    }

    pub(crate) fn is(&self, full: &str) -> bool {
        full.len() == self.prefix.len() + self.name.len()
            && full.starts_with(self.prefix)
            && full.ends_with(self.name)
    }
}

/// What model builders ask for parameters (SCONE's `Params`). The spec is already parsed
/// (with the builder's own `auto_std_*`), so it is never formatted back to text.
pub trait Params {
    /// The value of the parameter `name` written as `spec`: a constant, the
    /// search point's value for a known name, or a newly registered parameter.
    fn get(&mut self, name: &str, spec: &Spec) -> Result<f64, String>;

    /// The value of `req` when this point resolved it at load ([`crate::Compiled`]):
    /// then the builder neither parses the text nor calls [`Params::get`]. `None`: parse
    /// it ([`Request::spec`]) and call [`Params::get`].
    fn compiled(&mut self, _req: &Request) -> Option<f64> {
        None
    }
}

/// A parameter space and one point in it. Builders call [`Params::get`]; on
/// first sight a free parameter is registered with its mean as value.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct SearchPoint {
    /// The registered free parameters, in creation order.
    pub infos: Vec<ParInfo>,
    /// One value per parameter of `infos` (parameter units).
    pub values: Vec<f64>,
    /// Name → index into `infos` (the first of a name), kept by this type's methods so that
    /// a build looks each name up once instead of scanning `infos` (n²/2 comparisons per
    /// build). Trusted only while it covers `infos` entirely (a parameter pushed onto the
    /// public fields directly makes the point scan again); rename none in place.
    #[serde(skip)]
    index: HashMap<String, usize>,
}

impl SearchPoint {
    pub fn new() -> Self {
        Self::default()
    }

    /// A point of `infos` at `values` (same order).
    pub fn with_values(infos: Vec<ParInfo>, values: Vec<f64>) -> Self {
        assert_eq!(infos.len(), values.len(), "one value per parameter");
        let mut index = HashMap::with_capacity(infos.len());
        for (i, p) in infos.iter().enumerate() {
            index.entry(p.name.clone()).or_insert(i);
        }
        SearchPoint {
            infos,
            values,
            index,
        }
    }

    pub fn index_of(&self, name: &str) -> Option<usize> {
        if self.index.len() == self.infos.len() {
            match self.index.get(name) {
                Some(&i) if self.infos.get(i).is_some_and(|p| p.name == name) => return Some(i),
                None => return None,
                Some(_) => {}
            }
        }
        self.infos.iter().position(|p| p.name == name)
    }

    pub fn value(&self, name: &str) -> Option<f64> {
        self.index_of(name).map(|i| self.values[i])
    }

    pub fn len(&self) -> usize {
        self.infos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.infos.is_empty()
    }

    /// [`Params::get`] with the spec written as text (parsed with the default auto std).
    pub fn get_text(&mut self, name: &str, spec: &str) -> Result<f64, String> {
        let s = parse_spec(spec, AutoStd::default())?;
        self.get(name, &s)
    }
}

impl Params for SearchPoint {
    fn get(&mut self, name: &str, spec: &Spec) -> Result<f64, String> {
        if let Some(i) = self.index_of(name) {
            return Ok(self.values[i]);
        }
        match spec {
            Spec::Const(v) => Ok(*v),
            &Spec::Free {
                mean,
                std,
                min,
                max,
            } => {
                if self.index.len() == self.infos.len() {
                    self.index.insert(name.to_string(), self.infos.len());
                }
                self.infos.push(ParInfo {
                    name: name.to_string(),
                    mean,
                    std,
                    min,
                    max,
                });
                self.values.push(mean);
                Ok(mean)
            }
            Spec::Ref(r) => self
                .value(r)
                .ok_or_else(|| format!("`{r}` refers to unknown parameter `{r}`")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_found_by_index_and_by_scan_alike() {
        let mut sp = SearchPoint::new();
        let free = parse_spec("~1<0,2>", AutoStd::default()).unwrap();
        for n in ["a", "b", "c"] {
            sp.get(n, &free).unwrap();
        }
        let mut x = SearchPoint::with_values(sp.infos.clone(), vec![0.5, 0.6, 0.7]);
        assert_eq!(x.get("b", &free), Ok(0.6));
        assert_eq!(x.index_of("c"), Some(2));
        assert_eq!(x.index_of("d"), None);
        // A parameter pushed behind the index's back: the scan answers.
        let mut d = x.infos[0].clone();
        d.name = "d".into();
        x.infos.push(d);
        x.values.push(0.9);
        assert_eq!(x.index_of("d"), Some(3));
        assert_eq!(x.get("d", &free), Ok(0.9));
        // A point read back from JSON has no index and scans.
        let back: SearchPoint = serde_json::from_str(&serde_json::to_string(&sp).unwrap()).unwrap();
        assert_eq!(back.index_of("c"), Some(2));
    }

    fn free(t: &str) -> (f64, f64, f64, f64) {
        match parse_spec(t, AutoStd::default()).unwrap() {
            Spec::Free {
                mean,
                std,
                min,
                max,
            } => (mean, std, min, max),
            s => panic!("{t}: {s:?}"),
        }
    }

    #[test]
    fn scone_table_examples() {
        let (m, s, lo, hi) = free("~1.1<-10,10>");
        assert_eq!((m, lo, hi), (1.1, -10.0, 10.0));
        assert!((s - 0.11).abs() < 1e-15);
        assert_eq!(free("1.0~0.01<0,2>"), (1.0, 0.01, 0.0, 2.0));
        assert_eq!(free("~0.09<-1,1>"), (0.09, 0.01, -1.0, 1.0));
        let (m, s, lo, hi) = free("~0.1<0.001,1>");
        assert_eq!((m, lo, hi), (0.1, 0.001, 1.0));
        assert!((s - 0.01).abs() < 1e-15);
        assert_eq!(free("0~0.01<-0.5,0.5>"), (0.0, 0.01, -0.5, 0.5));
        assert_eq!(free("<0,2>"), (1.0, 0.5, 0.0, 2.0));
        assert_eq!(free("[0,2]").2, 0.0);
        assert_eq!(free("1~0.5"), (1.0, 0.5, -DEFAULT_BOUND, DEFAULT_BOUND));
        assert_eq!(
            parse_spec("-0.105", AutoStd::default()),
            Ok(Spec::Const(-0.105))
        );
        assert_eq!(parse_spec("2~0", AutoStd::default()), Ok(Spec::Const(2.0)));
        assert_eq!(
            parse_spec("other.KL", AutoStd::default()),
            Ok(Spec::Ref("other.KL".into()))
        );
    }

    #[test]
    fn bad_specs() {
        for t in [
            "",
            "~x",
            "3~0.1<5,10>",
            "1~0.1<2,1>",
            "1~0.1<0,2",
            "1~-1",
            "1e999~1",
            "~1<0;2>",
        ] {
            assert!(parse_spec(t, AutoStd::default()).is_err(), "{t}");
        }
    }

    #[test]
    fn search_point_registers_and_shares() {
        let mut p = SearchPoint::new();
        assert_eq!(p.get_text("a.KL", "~1.1<-10,10>").unwrap(), 1.1);
        assert_eq!(p.get_text("a.C0", "0.5").unwrap(), 0.5);
        assert_eq!(
            p.get_text("a.KL", "~9<-10,10>").unwrap(),
            1.1,
            "same name is shared"
        );
        assert_eq!(p.len(), 1);
        let mut q = SearchPoint::with_values(p.infos.clone(), vec![2.5]);
        assert_eq!(q.get_text("a.KL", "~1.1<-10,10>").unwrap(), 2.5);
        assert_eq!(q.get("b", &Spec::Ref("a.KL".into())).unwrap(), 2.5);
        assert!(q.get_text("c", "nope").is_err());
    }
}
