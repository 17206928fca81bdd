//! Tokenizer and recursive-descent parser for ZML.

use crate::{Error, Loc, Node, Result};
use std::path::{Path, PathBuf};
use std::sync::Arc;

#[derive(Clone, Debug, PartialEq)]
enum Tok {
    Word(String),
    Quoted(String),
    Eq,
    Open,
    Close,
    OpenArr,
    CloseArr,
    Include(String),
}

struct Token {
    tok: Tok,
    line: u32,
}

fn tokenize(src: &str, file: &Arc<PathBuf>) -> Result<Vec<Token>> {
    let b = src.as_bytes();
    let mut i = 0;
    let mut line = 1u32;
    let mut out = Vec::new();
    let loc = |line| Loc {
        file: file.clone(),
        line,
    };
    while i < b.len() {
        let c = b[i];
        match c {
            b'\n' => {
                line += 1;
                i += 1;
            }
            b' ' | b'\t' | b'\r' | 0x0b => i += 1,
            b'#' => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
            }
            b'/' if b.get(i + 1) == Some(&b'/') => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
            }
            b'/' if b.get(i + 1) == Some(&b'*') => {
                let start = line;
                i += 2;
                loop {
                    if i + 1 >= b.len() {
                        return Err(Error::at(&loc(start), None, "unterminated `/*` comment"));
                    }
                    if b[i] == b'*' && b[i + 1] == b'/' {
                        i += 2;
                        break;
                    }
                    if b[i] == b'\n' {
                        line += 1;
                    }
                    i += 1;
                }
            }
            b'=' => {
                out.push(Token { tok: Tok::Eq, line });
                i += 1;
            }
            b':' if b.get(i + 1).is_none_or(|c| c.is_ascii_whitespace()) => {
                out.push(Token { tok: Tok::Eq, line });
                i += 1;
            }
            b'{' => {
                out.push(Token {
                    tok: Tok::Open,
                    line,
                });
                i += 1;
            }
            b'}' => {
                out.push(Token {
                    tok: Tok::Close,
                    line,
                });
                i += 1;
            }
            b'[' => {
                out.push(Token {
                    tok: Tok::OpenArr,
                    line,
                });
                i += 1;
            }
            b']' => {
                out.push(Token {
                    tok: Tok::CloseArr,
                    line,
                });
                i += 1;
            }
            b'<' if b.get(i + 1) == Some(&b'<') => {
                let start = line;
                let rest = &src[i + 2..];
                let end = rest
                    .find(">>")
                    .ok_or_else(|| Error::at(&loc(start), None, "unterminated `<<` include"))?;
                let path = rest[..end].trim();
                if path.contains('\n') || path.is_empty() {
                    return Err(Error::at(
                        &loc(start),
                        None,
                        "malformed `<< file >>` include",
                    ));
                }
                out.push(Token {
                    tok: Tok::Include(path.to_string()),
                    line,
                });
                i += 2 + end + 2;
            }
            b'"' | b'\'' => {
                let start = line;
                let q = c;
                let mut j = i + 1;
                while j < b.len() && b[j] != q {
                    if b[j] == b'\n' {
                        line += 1;
                    }
                    j += 1;
                }
                if j >= b.len() {
                    return Err(Error::at(&loc(start), None, "unterminated quoted string"));
                }
                out.push(Token {
                    tok: Tok::Quoted(src[i + 1..j].to_string()),
                    line: start,
                });
                i = j + 1;
            }
            _ => {
                let mut j = i;
                while j < b.len() {
                    let d = b[j];
                    let stop = d.is_ascii_whitespace()
                        || matches!(d, b'=' | b'{' | b'}' | b'[' | b']' | b'#')
                        || (d == b':' && b.get(j + 1).is_none_or(|c| c.is_ascii_whitespace()));
                    if stop {
                        break;
                    }
                    j += 1;
                }
                out.push(Token {
                    tok: Tok::Word(src[i..j].to_string()),
                    line,
                });
                i = j;
            }
        }
    }
    Ok(out)
}

/// A scope of `$variables`; inner blocks see outer definitions.
type Scope = Vec<(String, Node)>;

struct Parser<'a> {
    toks: Vec<Token>,
    pos: usize,
    file: Arc<PathBuf>,
    dir: PathBuf,
    scopes: &'a mut Vec<Scope>,
    depth: usize,
}

const MAX_INCLUDE_DEPTH: usize = 32;

/// Parses a ZML file, resolving includes relative to its folder.
pub fn parse_file(path: impl AsRef<Path>) -> Result<Node> {
    let mut scopes = vec![Scope::new()];
    parse_file_scoped(path.as_ref(), &mut scopes, 0, None)
}

fn parse_file_scoped(
    path: &Path,
    scopes: &mut Vec<Scope>,
    depth: usize,
    from: Option<&Loc>,
) -> Result<Node> {
    let src = std::fs::read_to_string(path).map_err(|e| {
        let msg = format!("cannot read `{}`: {e}", path.display());
        match from {
            Some(l) => Error::at(l, None, msg),
            None => Error::new(msg),
        }
    })?;
    parse_src(&src, path, scopes, depth)
}

/// Parses ZML text; `path` names the source in errors and anchors includes.
pub fn parse_str(src: &str, path: impl AsRef<Path>) -> Result<Node> {
    let mut scopes = vec![Scope::new()];
    parse_src(src, path.as_ref(), &mut scopes, 0)
}

fn parse_src(src: &str, path: &Path, scopes: &mut Vec<Scope>, depth: usize) -> Result<Node> {
    let file = Arc::new(path.to_path_buf());
    let toks = tokenize(src, &file)?;
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let mut root = Node::root(path);
    let mut p = Parser {
        toks,
        pos: 0,
        file,
        dir,
        scopes,
        depth,
    };
    root.children = p.block(None, false)?;
    Ok(root)
}

impl Parser<'_> {
    fn loc(&self, line: u32) -> Loc {
        Loc {
            file: self.file.clone(),
            line,
        }
    }

    fn last_line(&self) -> u32 {
        self.toks.last().map_or(1, |t| t.line)
    }

    fn next(&mut self) -> Option<(Tok, u32)> {
        let t = self.toks.get(self.pos)?;
        self.pos += 1;
        Some((t.tok.clone(), t.line))
    }

    fn peek(&self) -> Option<&Tok> {
        self.toks.get(self.pos).map(|t| &t.tok)
    }

    fn lookup(&self, name: &str, line: u32) -> Result<Node> {
        for s in self.scopes.iter().rev() {
            if let Some((_, n)) = s.iter().rev().find(|(k, _)| k == name) {
                return Ok(n.clone());
            }
        }
        Err(Error::at(
            &self.loc(line),
            None,
            format!("undefined variable `${name}`"),
        ))
    }

    /// Substitutes `${name}` occurrences inside a value text.
    fn inline_vars(&self, text: &str, line: u32) -> Result<String> {
        let mut out = String::new();
        let mut rest = text;
        while let Some(s) = rest.find("${") {
            out.push_str(&rest[..s]);
            let e = rest[s..].find('}').ok_or_else(|| {
                Error::at(
                    &self.loc(line),
                    None,
                    format!("unterminated `${{` in `{text}`"),
                )
            })?;
            let name = &rest[s + 2..s + e];
            let v = self.lookup(name, line)?;
            out.push_str(v.value.as_deref().unwrap_or(""));
            rest = &rest[s + e + 1..];
        }
        out.push_str(rest);
        Ok(out)
    }

    /// Parses items until `}` / `]` (when `close` is given) or end of file.
    fn block(&mut self, close: Option<(Tok, u32)>, array: bool) -> Result<Vec<Node>> {
        self.scopes.push(Scope::new());
        let r = self.block_inner(close, array);
        self.scopes.pop();
        r
    }

    fn block_inner(&mut self, close: Option<(Tok, u32)>, array: bool) -> Result<Vec<Node>> {
        let mut out = Vec::new();
        loop {
            let Some((tok, line)) = self.next() else {
                return match close {
                    Some((t, l)) => Err(Error::at(
                        &self.loc(l),
                        None,
                        format!(
                            "`{}` opened here is never closed",
                            if t == Tok::Close { "{" } else { "[" }
                        ),
                    )),
                    None => Ok(out),
                };
            };
            match tok {
                Tok::Close | Tok::CloseArr => {
                    let want = close.as_ref().map(|c| &c.0);
                    if want == Some(&tok) {
                        return Ok(out);
                    }
                    return Err(Error::at(
                        &self.loc(line),
                        None,
                        format!("unexpected `{}`", tok_str(&tok)),
                    ));
                }
                Tok::Include(rel) => {
                    if self.depth >= MAX_INCLUDE_DEPTH {
                        return Err(Error::at(
                            &self.loc(line),
                            None,
                            "includes nested too deep (cycle?)",
                        ));
                    }
                    let path = self.dir.join(&rel);
                    let loc = self.loc(line);
                    let inc = parse_file_scoped(&path, self.scopes, self.depth + 1, Some(&loc))?;
                    out.extend(inc.children);
                }
                Tok::Eq => return Err(Error::at(&self.loc(line), None, "`=` without a key")),
                Tok::Open | Tok::OpenArr if array => {
                    let is_arr = tok == Tok::OpenArr;
                    let children = self.block(
                        Some((if is_arr { Tok::CloseArr } else { Tok::Close }, line)),
                        is_arr,
                    )?;
                    out.push(Node {
                        key: String::new(),
                        value: None,
                        children,
                        is_array: is_arr,
                        loc: self.loc(line),
                    });
                }
                Tok::Open | Tok::OpenArr => {
                    return Err(Error::at(
                        &self.loc(line),
                        None,
                        format!("`{}` without a key", tok_str(&tok)),
                    ));
                }
                Tok::Word(w) | Tok::Quoted(w) if array => {
                    let node = self.value_node(String::new(), &w, line)?;
                    out.push(node);
                }
                Tok::Word(key) | Tok::Quoted(key) => {
                    let node = self.keyed(key, line)?;
                    if let Some(name) = node.key.strip_prefix('$') {
                        let name = name.to_string();
                        self.scopes.last_mut().expect("scope").push((name, node));
                    } else {
                        out.push(node);
                    }
                }
            }
        }
    }

    /// A value token `text` at `line`, with `$var` substitution.
    fn value_node(&self, key: String, text: &str, line: u32) -> Result<Node> {
        if let Some(name) = text.strip_prefix('$').filter(|n| !n.starts_with('{')) {
            let mut n = self.lookup(name, line)?;
            n.key = key;
            n.loc = self.loc(line);
            return Ok(n);
        }
        if text.starts_with('@') {
            return Err(Error::at(
                &self.loc(line),
                None,
                format!("node references (`{text}`) are not supported"),
            ));
        }
        let value = self.inline_vars(text, line)?;
        Ok(Node {
            key,
            value: Some(value),
            children: vec![],
            is_array: false,
            loc: self.loc(line),
        })
    }

    /// After a key: `= value [block]`, `{ … }` or `[ … ]`.
    fn keyed(&mut self, key: String, line: u32) -> Result<Node> {
        let mut node = Node {
            key: key.clone(),
            value: None,
            children: vec![],
            is_array: false,
            loc: self.loc(line),
        };
        match self.next() {
            Some((Tok::Eq, l)) => match self.next() {
                Some((Tok::Word(v) | Tok::Quoted(v), vl)) => {
                    node = self.value_node(key, &v, vl)?;
                    node.loc = self.loc(line);
                    if matches!(self.peek(), Some(Tok::Open | Tok::OpenArr)) {
                        let (t, bl) = self.next().expect("peeked");
                        let arr = t == Tok::OpenArr;
                        node.is_array = arr;
                        node.children = self.block(
                            Some((if arr { Tok::CloseArr } else { Tok::Close }, bl)),
                            arr,
                        )?;
                    }
                }
                Some((t @ (Tok::Open | Tok::OpenArr), bl)) => {
                    let arr = t == Tok::OpenArr;
                    node.is_array = arr;
                    node.children = self.block(
                        Some((if arr { Tok::CloseArr } else { Tok::Close }, bl)),
                        arr,
                    )?;
                }
                Some((t, tl)) => {
                    return Err(Error::at(
                        &self.loc(tl),
                        Some(&key),
                        format!("expected a value, got `{}`", tok_str(&t)),
                    ))
                }
                None => {
                    return Err(Error::at(
                        &self.loc(l),
                        Some(&key),
                        "expected a value, got end of file",
                    ))
                }
            },
            Some((Tok::Open, bl)) => node.children = self.block(Some((Tok::Close, bl)), false)?,
            Some((Tok::OpenArr, bl)) => {
                node.is_array = true;
                node.children = self.block(Some((Tok::CloseArr, bl)), true)?;
            }
            Some((t, tl)) => {
                return Err(Error::at(
                    &self.loc(tl),
                    Some(&key),
                    format!("expected `=`, `{{` or `[` after key, got `{}`", tok_str(&t)),
                ))
            }
            None => {
                return Err(Error::at(
                    &self.loc(self.last_line()),
                    Some(&key),
                    "expected `=`, `{` or `[` after key",
                ))
            }
        }
        Ok(node)
    }
}

fn tok_str(t: &Tok) -> String {
    match t {
        Tok::Word(w) | Tok::Quoted(w) => w.clone(),
        Tok::Eq => "=".into(),
        Tok::Open => "{".into(),
        Tok::Close => "}".into(),
        Tok::OpenArr => "[".into(),
        Tok::CloseArr => "]".into(),
        Tok::Include(p) => format!("<< {p} >>"),
    }
}
