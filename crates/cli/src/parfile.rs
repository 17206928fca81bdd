//! SCONE `.par` files (`docs/scone-semantics.md` §5.2): one parameter per line,
//! `name value mean std`, numbers with 8 significant digits.

use crate::error::CliError;
use std::path::Path;

/// One line of a `.par` file.
#[derive(Clone, Debug, PartialEq)]
pub struct ParLine {
    pub name: String,
    /// The value an evaluation uses.
    pub value: f64,
    /// The distribution mean that produced it (= value if the file has two columns).
    pub mean: f64,
    /// σ√C_ii (0 if the file has two columns: the parameter is then locked).
    pub std: f64,
}

/// Formats a number with 8 significant digits (SCONE's `.par` precision).
pub fn fmt8(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let s = format!("{:.*e}", 7, v);
    // Re-parse to drop trailing zeros: f64 → shortest round-trip of the rounded value.
    let r: f64 = s.parse().unwrap_or(v);
    format!("{r}")
}

/// Rounds to 8 significant digits.
pub fn round8(v: f64) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    format!("{:.*e}", 7, v).parse().unwrap_or(v)
}

/// Writes `lines` in SCONE's layout (names padded to the longest).
pub fn to_text(lines: &[ParLine]) -> String {
    let w = lines.iter().map(|l| l.name.len()).max().unwrap_or(0);
    let mut s = String::new();
    for l in lines {
        s.push_str(&format!(
            "{:<w$}\t{}\t{}\t{}\t\n",
            l.name,
            fmt8(l.value),
            fmt8(l.mean),
            fmt8(l.std)
        ));
    }
    s
}

/// Parses a `.par` file. Errors name the file and line.
pub fn parse(text: &str, path: &Path) -> Result<Vec<ParLine>, CliError> {
    let mut out: Vec<ParLine> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let at = || format!("{}:{}", path.display(), i + 1);
        let t = line.split('#').next().unwrap_or("").trim();
        if t.is_empty() {
            continue;
        }
        let f: Vec<&str> = t.split_whitespace().collect();
        if f.len() != 2 && f.len() != 4 {
            return Err(CliError::bad_input(format!(
                "{}: expected `name value mean std` (or `name value`), got {} fields",
                at(),
                f.len()
            )));
        }
        let num = |s: &str, what: &str| -> Result<f64, CliError> {
            zml::parse_f64(s).ok_or_else(|| {
                CliError::bad_input(format!(
                    "{}: field `{}` of `{}`: `{s}` is not a finite number",
                    at(),
                    what,
                    f[0]
                ))
            })
        };
        let value = num(f[1], "value")?;
        let (mean, std) = if f.len() == 4 {
            (num(f[2], "mean")?, num(f[3], "std")?)
        } else {
            (value, 0.0)
        };
        if std < 0.0 {
            return Err(CliError::bad_input(format!(
                "{}: field `std` of `{}`: must be >= 0",
                at(),
                f[0]
            )));
        }
        if out.iter().any(|l| l.name == f[0]) {
            return Err(CliError::bad_input(format!(
                "{}: parameter `{}` given twice",
                at(),
                f[0]
            )));
        }
        out.push(ParLine {
            name: f[0].to_string(),
            value,
            mean,
            std,
        });
    }
    Ok(out)
}

/// Reads and parses a `.par` file.
pub fn read(path: &Path) -> Result<Vec<ParLine>, CliError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| CliError::bad_input(format!("{}: {e}", path.display())))?;
    parse(&text, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_precision() {
        let lines = vec![
            ParLine {
                name: "a.KL".into(),
                value: 1.234567891234,
                mean: 1.2,
                std: 0.1,
            },
            ParLine {
                name: "pelvis_tilt.offset".into(),
                value: -0.023923001,
                mean: -0.02207726,
                std: 0.0010869563,
            },
        ];
        let t = to_text(&lines);
        let back = parse(&t, Path::new("x.par")).unwrap();
        assert_eq!(back[0].value, 1.2345679);
        assert_eq!(back[1], lines[1]);
        assert_eq!(round8(123456789.0), 123456790.0);
    }

    #[test]
    fn bundled_par_parses_and_errors_name_line() {
        let p =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/init/H0918GaitRS2Hfd4.par");
        let l = read(&p).unwrap();
        assert_eq!(l.len(), 53);
        let e = parse("a 1 2 3\nb 1 x 3\n", Path::new("y.par")).unwrap_err();
        assert!(
            e.to_string().contains("y.par:2") && e.to_string().contains("mean"),
            "{e}"
        );
        assert_eq!(e.exit_code(), 2);
        assert!(parse("a 1 2\n", Path::new("y.par")).is_err());
        assert!(parse("a nan 2 3\n", Path::new("y.par")).is_err());
    }
}
