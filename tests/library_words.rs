//! The libraries name no CLI flag in what they say (issue 29): their refusals are typed
//! (`sim::Refusal`, `render::Refusal`) and the CLI words them with its flags (`crates/cli/src/words.rs`).
//! This scans the string literals of every library crate's sources (test modules left
//! out) for the flags `cpg-walk --help` lists.

mod common;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// Library crates: everything below the CLI (and the Python binding, its other front end).
const LIBRARIES: [&str; 11] = [
    "zml", "lanes", "muscle", "plant", "neuro", "optim", "sim", "study", "exec", "render", "report",
];

/// Literals that name a flag of ours and are not messages, each with why it may.
const ALLOWED: [(&str, &str, &str); 6] = [
    // sbatch's own options in the batch scripts (the CLI's flags of the same names pass
    // their values through).
    ("exec/src/slurm.rs", "--cpus-per-task", "an #SBATCH line"),
    ("exec/src/slurm.rs", "--partition", "an #SBATCH line"),
    ("exec/src/slurm.rs", "--account", "an #SBATCH line"),
    ("exec/src/slurm.rs", "--time", "an #SBATCH line"),
    // The command line of one task that the SLURM batch scripts run.
    (
        "study/src/executor.rs",
        "--threads",
        "argv of `cpg-walk task`",
    ),
    // The report's provenance table: the command that replays a result.
    (
        "study/src/html.rs",
        "--scenario",
        "a command shown in report.html",
    ),
];

/// Not done yet, each listed so that the test fails once it is gone and this list is stale:
/// none (render's `--fps`/`--from`/`--to` are `render::Refusal`s since issue 29's last part).
const NOT_YET: [(&str, &str); 0] = [];

/// Every `--flag` in the help of `cpg-walk` and of each of its commands.
fn cli_flags() -> BTreeSet<String> {
    let help = |args: &[&str]| {
        let o = common::bin().args(args).output().unwrap();
        assert!(o.status.success(), "{args:?}");
        String::from_utf8(o.stdout).unwrap()
    };
    let top = help(&["--help"]);
    let commands: Vec<String> = top
        .lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next().map(String::from))
        .filter(|c| c != "help")
        .collect();
    assert!(commands.len() >= 10, "{commands:?}");
    let mut flags = BTreeSet::new();
    for text in std::iter::once(top).chain(commands.iter().map(|c| help(&[c, "--help"]))) {
        flags.extend(flags_in(&text));
    }
    for f in ["--help", "--version"] {
        flags.remove(f);
    }
    assert!(
        flags.contains("--out") && flags.contains("--seeds"),
        "{flags:?}"
    );
    flags
}

/// The `--name` tokens of `text`.
fn flags_in(text: &str) -> Vec<String> {
    let b = text.as_bytes();
    let word = |c: u8| c.is_ascii_alphanumeric() || c == b'-' || c == b'_';
    let mut out = Vec::new();
    let mut i = 0;
    while i + 2 < b.len() {
        if b[i] == b'-'
            && b[i + 1] == b'-'
            && b[i + 2].is_ascii_lowercase()
            && (i == 0 || !word(b[i - 1]))
        {
            let mut j = i + 2;
            while j < b.len() && word(b[j]) {
                j += 1;
            }
            out.push(text[i..j].trim_end_matches('-').to_string());
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

/// The string literals of Rust source `src` (comments and char literals skipped; raw
/// strings and escapes read as written), with their 1-based lines.
fn literals(src: &str) -> Vec<(usize, String)> {
    let b = src.as_bytes();
    let (mut i, mut line) = (0, 1);
    let mut out = Vec::new();
    let count = |s: &[u8]| s.iter().filter(|&&c| c == b'\n').count();
    while i < b.len() {
        match b[i] {
            b'\n' => {
                line += 1;
                i += 1;
            }
            b'/' if b.get(i + 1) == Some(&b'/') => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
            }
            b'/' if b.get(i + 1) == Some(&b'*') => {
                let end = src[i + 2..].find("*/").map_or(b.len(), |e| i + 2 + e + 2);
                line += count(&b[i..end]);
                i = end;
            }
            b'\'' => {
                // A char literal ('x', '\n', '\'', '\u{..}'), else a lifetime.
                let end = if b.get(i + 1) == Some(&b'\\') {
                    src[i + 2..].find('\'').map(|e| i + 2 + e + 1)
                } else {
                    let c = src[i + 1..].chars().next().map_or(1, char::len_utf8);
                    (b.get(i + 1 + c) == Some(&b'\'')).then_some(i + 2 + c)
                };
                i = end.unwrap_or(i + 1);
            }
            b'r' if (b.get(i + 1) == Some(&b'"') || b.get(i + 1) == Some(&b'#'))
                && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_')) =>
            {
                let hashes = b[i + 1..].iter().take_while(|&&c| c == b'#').count();
                let open = i + 1 + hashes;
                if b.get(open) != Some(&b'"') {
                    i += 1;
                    continue;
                }
                let close = format!("\"{}", "#".repeat(hashes));
                let end = src[open + 1..]
                    .find(&close)
                    .map_or(b.len(), |e| open + 1 + e);
                out.push((line, src[open + 1..end].to_string()));
                line += count(&b[i..end]);
                i = (end + close.len()).min(b.len());
            }
            b'"' => {
                let start = i + 1;
                let mut j = start;
                while j < b.len() && b[j] != b'"' {
                    j += if b[j] == b'\\' { 2 } else { 1 };
                }
                out.push((line, src[start..j.min(b.len())].to_string()));
                line += count(&b[i..j.min(b.len())]);
                i = j + 1;
            }
            _ => i += 1,
        }
    }
    out
}

/// `src` without its test module (`#[cfg(test)]` then `mod …`, to the end of the file).
fn without_tests(src: &str) -> &str {
    let mut at = 0;
    let mut lines = src.split_inclusive('\n').peekable();
    while let Some(l) = lines.next() {
        if l.trim() == "#[cfg(test)]"
            && lines
                .peek()
                .is_some_and(|n| n.trim_start().starts_with("mod "))
        {
            return &src[..at];
        }
        at += l.len();
    }
    src
}

fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            sources(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs")
            && !matches!(
                p.file_name().and_then(|n| n.to_str()),
                Some("tests.rs" | "hostile_tests.rs")
            )
        {
            out.push(p);
        }
    }
}

#[test]
fn the_scanner_reads_literals_as_rust_does() {
    let src = "// \"--out\" in a comment\nlet c = '\"'; let l: &'a str = \"a --out b\";\n\
               /* \"--no\" */ let r = r#\"raw \"--seeds\" x\"#; let e = \"q\\\"--json\";\n\
               #[cfg(test)]\nmod tests { const X: &str = \"--out\"; }\n";
    let lits: Vec<(usize, String)> = literals(without_tests(src));
    let found: Vec<(usize, Vec<String>)> = lits
        .iter()
        .map(|(l, s)| (*l, flags_in(s)))
        .filter(|(_, f)| !f.is_empty())
        .collect();
    assert_eq!(
        found,
        [
            (2, vec!["--out".to_string()]),
            (3, vec!["--seeds".to_string()]),
            (3, vec!["--json".to_string()]),
        ]
    );
}

#[test]
fn library_messages_name_no_cli_flag() {
    let flags = cli_flags();
    let crates = common::root().join("crates");
    let mut found = BTreeSet::new();
    let mut bad = Vec::new();
    for krate in LIBRARIES {
        let mut files = Vec::new();
        sources(&crates.join(krate).join("src"), &mut files);
        files.sort();
        for f in files {
            let rel = f
                .strip_prefix(&crates)
                .unwrap()
                .to_string_lossy()
                .replace('\\', "/");
            let src = std::fs::read_to_string(&f).unwrap();
            for (line, lit) in literals(without_tests(&src)) {
                for flag in flags_in(&lit).into_iter().filter(|x| flags.contains(x)) {
                    let ok = ALLOWED.iter().any(|(p, x, _)| *p == rel && *x == flag)
                        || NOT_YET.iter().any(|(p, x)| *p == rel && *x == flag);
                    found.insert((rel.clone(), flag.clone()));
                    if !ok {
                        bad.push(format!("crates/{rel}:{line}: {flag} in \"{lit}\""));
                    }
                }
            }
        }
    }
    assert!(
        bad.is_empty(),
        "library literals naming CLI flags (type the error, word it in crates/cli/src/words.rs):\n{}",
        bad.join("\n")
    );
    for (p, x) in ALLOWED
        .iter()
        .map(|(p, x, _)| (p, x))
        .chain(NOT_YET.iter().map(|(p, x)| (p, x)))
    {
        assert!(
            found.contains(&(p.to_string(), x.to_string())),
            "{p}: {x} no longer named: drop it from this test's lists"
        );
    }
}
