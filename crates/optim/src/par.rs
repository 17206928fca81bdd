//! SCONE `.par` files (`spot/search_point.cpp`, `docs/scone-semantics.md` §5.2): one
//! parameter per line, `name value mean std`, numbers with 8 significant digits; and
//! seeding a run from one, as SCONE's `init { file std_factor use_best_as_mean … }` (§4.1).

use crate::cma::GenerationReport;
use crate::error::{io, write_atomic, Error, Result};
use crate::params::ParInfo;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::Path;

/// Significant digits of the numbers in a `.par`.
pub const PAR_DIGITS: usize = 8;

/// One line of a `.par`. Units are those of the parameter.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParEntry {
    /// Full parameter name, e.g. `leg0_l.hamstrings.KL`.
    pub name: String,
    /// The value evaluated (e.g. the generation's best individual).
    pub value: f64,
    /// The CMA mean that produced it.
    pub mean: f64,
    /// The CMA std σ√C_ii of that parameter.
    pub std: f64,
}

/// The contents of a `.par` file, in file order.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ParFile {
    /// The parameters, in file order.
    pub entries: Vec<ParEntry>,
}

impl ParFile {
    /// Reads and parses `path`.
    pub fn read(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(io(path))?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parses `.par` text; `file` names it in errors (`file:line: …`).
    pub fn parse(text: &str, file: &str) -> Result<Self> {
        let mut entries = Vec::new();
        let mut seen: HashMap<String, usize> = HashMap::new();
        for (k, line) in text.lines().enumerate() {
            let err = |msg: String| Error::Par {
                file: file.to_string(),
                line: k + 1,
                msg,
            };
            let tokens: Vec<&str> = line.split_whitespace().collect();
            if tokens.is_empty() {
                continue;
            }
            if tokens.len() != 4 {
                return Err(err(format!(
                    "expected `name value mean std`, found {} field(s)",
                    tokens.len()
                )));
            }
            let num = |t: &str, col: &str| -> Result<f64> {
                t.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| {
                        err(format!(
                            "{col} `{t}` of `{}` is not a finite number",
                            tokens[0]
                        ))
                    })
            };
            let entry = ParEntry {
                name: tokens[0].to_string(),
                value: num(tokens[1], "value")?,
                mean: num(tokens[2], "mean")?,
                std: num(tokens[3], "std")?,
            };
            if entry.std < 0.0 {
                return Err(err(format!("std of `{}` is negative", entry.name)));
            }
            if let Some(prev) = seen.insert(entry.name.clone(), k + 1) {
                return Err(err(format!("`{}` repeats line {prev}", entry.name)));
            }
            entries.push(entry);
        }
        Ok(ParFile { entries })
    }

    /// SCONE's layout: name padded to the longest name, then TAB-terminated value,
    /// mean, std with 8 significant digits.
    pub fn to_text(&self) -> String {
        let width = self.entries.iter().map(|e| e.name.len()).max().unwrap_or(0);
        let mut out = String::new();
        for e in &self.entries {
            out.push_str(&format!(
                "{:<width$}\t{}\t{}\t{}\t\n",
                e.name,
                format_significant(e.value, PAR_DIGITS),
                format_significant(e.mean, PAR_DIGITS),
                format_significant(e.std, PAR_DIGITS)
            ));
        }
        out
    }

    /// Writes the file atomically (temp file + rename).
    pub fn write(&self, path: impl AsRef<Path>) -> Result<()> {
        write_atomic(path.as_ref(), self.to_text().as_bytes())
    }

    /// A `.par` from columns with one value per parameter of `infos`.
    pub fn from_columns(
        infos: &[ParInfo],
        values: &[f64],
        means: &[f64],
        stds: &[f64],
    ) -> Result<Self> {
        let n = infos.len();
        if values.len() != n || means.len() != n || stds.len() != n {
            return Err(Error::Usage(format!("par columns need {n} values each")));
        }
        let entries = (0..n)
            .map(|i| ParEntry {
                name: infos[i].name.clone(),
                value: values[i],
                mean: means[i],
                std: stds[i],
            })
            .collect();
        Ok(ParFile { entries })
    }

    /// SCONE's per-generation file: the generation's best, and the mean and std of the
    /// distribution that produced it (fixed parameters are left out).
    pub fn from_report(infos: &[ParInfo], report: &GenerationReport) -> Result<Self> {
        let mut par = Self::from_columns(infos, &report.best, &report.mean, &report.std)?;
        let keep: Vec<bool> = infos.iter().map(|p| p.std > 0.0).collect();
        let mut i = 0;
        par.entries.retain(|_| {
            i += 1;
            keep[i - 1]
        });
        Ok(par)
    }

    /// The entry called `name`.
    pub fn get(&self, name: &str) -> Option<&ParEntry> {
        self.entries.iter().find(|e| e.name == name)
    }

    /// The point a `.par` evaluates: each parameter's value column, or its mean when
    /// the file does not list it (SCONE: missing names keep their scenario mean).
    pub fn values_for(&self, infos: &[ParInfo]) -> Vec<f64> {
        let map: HashMap<&str, f64> = self
            .entries
            .iter()
            .map(|e| (e.name.as_str(), e.value))
            .collect();
        infos
            .iter()
            .map(|p| map.get(p.name.as_str()).copied().unwrap_or(p.mean))
            .collect()
    }
}

/// C++ `std::ostream` with `precision(digits)` (i.e. `%.{digits}g`): shortest of
/// fixed and scientific notation, trailing zeros removed.
pub fn format_significant(x: f64, digits: usize) -> String {
    let digits = digits.max(1);
    if x == 0.0 {
        return "0".into();
    }
    if !x.is_finite() {
        return format!("{x}");
    }
    let sci = format!("{:.*e}", digits - 1, x);
    let (mant, exp) = sci.split_once('e').unwrap_or((&sci, "0"));
    let exp: i32 = exp.parse().unwrap_or(0);
    if exp < -4 || exp >= digits as i32 {
        let sign = if exp < 0 { '-' } else { '+' };
        format!("{}e{sign}{:02}", strip_zeros(mant), exp.abs())
    } else {
        strip_zeros(&format!("{:.*}", (digits as i32 - 1 - exp) as usize, x)).to_string()
    }
}

fn strip_zeros(s: &str) -> &str {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        s
    }
}

/// How a `.par` seeds a run (SCONE's `init { … }` / `init_file_*`). Defaults: mean
/// column, the file's stds, factors 1, offsets 0, not locked.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParInit {
    /// Take the value (best) column as the new mean instead of the mean column.
    pub use_best_as_mean: bool,
    /// Take the std column (× `std_factor` + `std_offset`); if false and `std_factor`
    /// ≠ 1, the new std is `std_offset + std_factor·|mean|`.
    pub use_std: bool,
    /// Multiplies the std (dimensionless).
    pub std_factor: f64,
    /// Added to the std (parameter units).
    pub std_offset: f64,
    /// Multiplies the imported mean (dimensionless).
    pub value_factor: f64,
    /// Added to the imported mean (parameter units).
    pub value_offset: f64,
    /// Lock every listed parameter at its value column (std = 0, i.e. not free).
    pub locked: bool,
    /// Only names matching one of these patterns are imported (`*` = any run of
    /// characters, `?` = one; SCONE's `include`). Empty: all names.
    pub include: Vec<String>,
    /// Names matching one of these patterns are not imported (SCONE's `exclude`).
    pub exclude: Vec<String>,
}

impl Default for ParInit {
    fn default() -> Self {
        ParInit {
            use_best_as_mean: false,
            use_std: true,
            std_factor: 1.0,
            std_offset: 0.0,
            value_factor: 1.0,
            value_offset: 0.0,
            locked: false,
            include: Vec::new(),
            exclude: Vec::new(),
        }
    }
}

/// Wildcard match of a whole name: `*` matches any run of characters, `?` one.
pub fn matches_pattern(pattern: &str, name: &str) -> bool {
    let (p, n): (Vec<char>, Vec<char>) = (pattern.chars().collect(), name.chars().collect());
    // Greedy matching with backtracking to the last `*`.
    let (mut i, mut j, mut star, mut mark) = (0, 0, None, 0);
    while j < n.len() {
        if i < p.len() && (p[i] == '?' || p[i] == n[j]) {
            i += 1;
            j += 1;
        } else if i < p.len() && p[i] == '*' {
            star = Some(i);
            mark = j;
            i += 1;
        } else if let Some(si) = star {
            i = si + 1;
            mark += 1;
            j = mark;
        } else {
            return false;
        }
    }
    p[i..].iter().all(|&c| c == '*')
}

/// What [`apply_par`] did.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ParApplied {
    /// Parameters whose mean/std came from the file.
    pub matched: usize,
    /// Of those, parameters locked (std = 0: a std-0 line, or `locked`).
    pub locked: usize,
    /// Names in the file that match no parameter (skipped, as SCONE does).
    pub unknown: Vec<String>,
    /// Imported means moved back into their bounds (bounds are kept, as SCONE does).
    pub clamped: Vec<String>,
}

/// Seeds `infos` from `par` before a [`crate::Cma`] is built (SCONE
/// `objective_info::import_mean_std`): new mean = value_offset + value_factor·(mean
/// or value column), new std per [`ParInit`]; a std-0 line locks the parameter at its
/// value. Parameters missing from the file are unchanged.
pub fn apply_par(infos: &mut [ParInfo], par: &ParFile, init: &ParInit) -> Result<ParApplied> {
    let map: HashMap<&str, &ParEntry> = par.entries.iter().map(|e| (e.name.as_str(), e)).collect();
    let mut out = ParApplied::default();
    let known: HashMap<&str, ()> = infos.iter().map(|p| (p.name.as_str(), ())).collect();
    out.unknown = par
        .entries
        .iter()
        .filter(|e| !known.contains_key(e.name.as_str()))
        .map(|e| e.name.clone())
        .collect();
    let wanted = |name: &str| {
        (init.include.is_empty() || init.include.iter().any(|pat| matches_pattern(pat, name)))
            && !init.exclude.iter().any(|pat| matches_pattern(pat, name))
    };
    for p in infos.iter_mut() {
        let Some(e) = map.get(p.name.as_str()) else {
            continue;
        };
        if !wanted(&p.name) {
            continue;
        }
        out.matched += 1;
        let (mean, std) = if init.locked || e.std == 0.0 {
            (e.value, 0.0)
        } else {
            let base = if init.use_best_as_mean {
                e.value
            } else {
                e.mean
            };
            let mean = init.value_offset + init.value_factor * base;
            let std = if init.use_std {
                init.std_offset + init.std_factor * e.std
            } else if init.std_factor != 1.0 {
                init.std_offset + init.std_factor * mean.abs()
            } else {
                p.std
            };
            (mean, std)
        };
        if !(mean.is_finite() && std.is_finite() && std >= 0.0) {
            return Err(Error::Settings(format!(
                "`{}` from the .par: mean {mean}, std {std} is not usable",
                p.name
            )));
        }
        let clamped = mean.clamp(p.min, p.max);
        if clamped != mean {
            out.clamped.push(p.name.clone());
        }
        p.mean = clamped;
        p.std = std;
        if std == 0.0 {
            out.locked += 1;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wildcards() {
        assert!(matches_pattern("*.KL", "leg0_l.hamstrings.KL"));
        assert!(matches_pattern("leg?_l.*", "leg0_l.x"));
        assert!(matches_pattern("*", ""));
        assert!(matches_pattern("a*b*c", "axxbyyc"));
        assert!(!matches_pattern("*.KL", "leg0_l.KP"));
        assert!(!matches_pattern("a", "ab"));
        assert!(!matches_pattern("a*c", "ab"));
    }

    #[test]
    fn formats_like_cpp_precision_8() {
        let cases = [
            (-0.023923001, "-0.023923001"),
            (0.0010869563, "0.0010869563"),
            (1.0, "1"),
            (1e-5, "1e-05"),
            (1.5e-7, "1.5e-07"),
            (123456789.0, "1.2345679e+08"),
            (12345678.0, "12345678"),
            (0.1, "0.1"),
            (-2.5, "-2.5"),
            (9.999999951, "10"),
            (0.0001, "0.0001"),
        ];
        for (x, s) in cases {
            assert_eq!(format_significant(x, 8), s, "{x}");
        }
    }
}
