//! A minimal CSV reader for the tidy normative files: header line, `,` separator, `"…"` quoting.

use crate::error::{ReportError, Result};

/// A parsed CSV table; `rows[i]` came from line `lines[i]` (1-based) of `file`.
pub(crate) struct Table {
    pub file: String,
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
    pub lines: Vec<usize>,
}

impl Table {
    /// Parses `text`; `file` names it in error messages.
    pub fn parse(text: &str, file: &str) -> Result<Table> {
        let mut header = None;
        let mut rows = Vec::new();
        let mut lines = Vec::new();
        for (i, raw) in text.lines().enumerate() {
            let line_no = i + 1;
            let line = raw.trim_end_matches('\r');
            if line.trim().is_empty() {
                continue;
            }
            let fields = split_line(line).map_err(|msg| ReportError::Csv {
                file: file.to_string(),
                line: line_no,
                msg,
            })?;
            match &header {
                None => header = Some(fields),
                Some(h) => {
                    let h: &Vec<String> = h;
                    if fields.len() != h.len() {
                        return Err(ReportError::Csv {
                            file: file.to_string(),
                            line: line_no,
                            msg: format!(
                                "{} field(s), the header has {} ({})",
                                fields.len(),
                                h.len(),
                                h.join(",")
                            ),
                        });
                    }
                    rows.push(fields);
                    lines.push(line_no);
                }
            }
        }
        let header = header.ok_or_else(|| ReportError::Csv {
            file: file.to_string(),
            line: 1,
            msg: "empty file, a header line is expected".into(),
        })?;
        Ok(Table {
            file: file.to_string(),
            header,
            rows,
            lines,
        })
    }

    /// Index of column `name`, or an error at the header line.
    pub fn column(&self, name: &str) -> Result<usize> {
        self.header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| ReportError::Csv {
                file: self.file.clone(),
                line: 1,
                msg: format!("no column `{name}` (header: {})", self.header.join(",")),
            })
    }

    /// Field `col` of row `row` as a finite number.
    pub fn number(&self, row: usize, col: usize) -> Result<f64> {
        let text = self.rows[row][col].trim();
        match text.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(ReportError::Csv {
                file: self.file.clone(),
                line: self.lines[row],
                msg: format!(
                    "column `{}`: `{}` is not a finite number",
                    self.header[col], text
                ),
            }),
        }
    }

    /// An error located at row `row`.
    pub fn error_at(&self, row: usize, msg: String) -> ReportError {
        ReportError::Csv {
            file: self.file.clone(),
            line: self.lines[row],
            msg,
        }
    }
}

fn split_line(line: &str) -> std::result::Result<Vec<String>, String> {
    let mut fields = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (quoted, c) {
            (true, '"') if chars.peek() == Some(&'"') => {
                chars.next();
                cur.push('"');
            }
            (true, '"') => quoted = false,
            (false, '"') if cur.is_empty() => quoted = true,
            (false, ',') => fields.push(std::mem::take(&mut cur)),
            (_, c) => cur.push(c),
        }
    }
    if quoted {
        return Err("unterminated quoted field".into());
    }
    fields.push(cur);
    Ok(fields)
}
