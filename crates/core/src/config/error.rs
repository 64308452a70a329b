//! Configuration errors that point at the file, line, column and field, like a compiler.

use crate::text::closest;
use std::fmt;
use std::ops::Range;

#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    pub file: String,
    pub line: usize,
    pub column: usize,
    pub field: Option<String>,
    pub message: String,
    /// The offending source line, for the caret display.
    pub source_line: Option<String>,
    pub hint: Option<String>,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}:{}: ", self.file, self.line, self.column)?;
        if let Some(field) = &self.field
            && !self.message.contains(&format!("`{field}`"))
        {
            write!(f, "field `{field}`: ")?;
        }
        write!(f, "{}", self.message)?;
        if let Some(src) = &self.source_line {
            let pad = " ".repeat(self.column.saturating_sub(1));
            write!(f, "\n  {:>4} | {src}\n       | {pad}^", self.line)?;
        }
        if let Some(hint) = &self.hint {
            write!(f, "\n  hint: {hint}")?;
        }
        Ok(())
    }
}

impl std::error::Error for ConfigError {}

/// 1-based line and column of a byte offset.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map(|l| l.chars().count()).unwrap_or(0) + 1;
    (line, col)
}

impl ConfigError {
    pub fn at(file: &str, text: &str, offset: usize, field: Option<String>, message: String) -> Self {
        let (line, column) = line_col(text, offset);
        let source_line = text.lines().nth(line - 1).map(str::to_owned);
        ConfigError { file: file.to_owned(), line, column, field, message, source_line, hint: None }
    }

    /// Turns a toml/serde error into one that names the field, even when serde only gave the
    /// span of the enclosing table (as it does inside internally tagged enums).
    pub fn from_toml(file: &str, text: &str, err: &toml::de::Error, known_fields: &[&str]) -> Self {
        Self::from_toml_in(file, text, err, known_fields, None)
    }

    /// As [`from_toml`](Self::from_toml), when the caller knows which table (`region`, a byte
    /// range of `text`) the error is in: serde reports errors inside internally tagged enums with
    /// the span of the whole array, so the caller finds the failing element itself.
    pub fn from_toml_in(
        file: &str,
        text: &str,
        err: &toml::de::Error,
        known_fields: &[&str],
        region: Option<Range<usize>>,
    ) -> Self {
        let message = err.message().trim().to_owned();
        let span = region.unwrap_or_else(|| err.span().unwrap_or(0..0));
        let named = backticked_after(&message, "unknown field")
            .or_else(|| backticked_after(&message, "missing field"))
            .or_else(|| backticked_after(&message, "duplicate key"));
        let mut offset = span.start;
        let mut field = None;
        if let Some(name) = &named {
            field = Some(name.clone());
            // Point at the key itself when it appears inside the reported span.
            if let Some(pos) = find_key(text, span.clone(), name) {
                offset = pos;
            }
        } else if let Some(pos) = find_value(text, span.clone(), &message) {
            // Inside internally tagged enums serde reports the whole table: point at the value.
            offset = pos;
            field = key_at(text, offset);
        } else if let Some(key) = key_at(text, offset) {
            field = Some(key);
        }
        let mut error = ConfigError::at(file, text, offset, field, message.clone());
        if message.starts_with("unknown field")
            && let Some(name) = &named
            && let Some(best) = closest(name, candidates(&message, known_fields))
        {
            error.hint = Some(format!("did you mean `{best}`?"));
        }
        error
    }
}

/// Fields a serde "expected one of" list names; falls back to the schema's known fields.
fn candidates<'a>(message: &'a str, known: &'a [&'a str]) -> Vec<&'a str> {
    let listed: Vec<&str> = message
        .split_once("expected")
        .map(|(_, rest)| rest.split('`').skip(1).step_by(2).collect())
        .unwrap_or_default();
    if listed.is_empty() { known.to_vec() } else { listed }
}

fn backticked_after(message: &str, prefix: &str) -> Option<String> {
    let rest = message.strip_prefix(prefix)?.trim_start();
    let rest = rest.strip_prefix('`')?;
    rest.split('`').next().map(str::to_owned)
}

/// Byte offset of `key =` (at the start of a line) within `range`, or anywhere after its start.
fn find_key(text: &str, range: Range<usize>, key: &str) -> Option<usize> {
    let mut offset = 0;
    let mut best = None;
    for line in text.split_inclusive('\n') {
        let trimmed = line.trim_start();
        let indent = line.len() - trimmed.len();
        let is_key = trimmed.strip_prefix(key).is_some_and(|r| r.trim_start().starts_with('=') || r.starts_with('.'));
        if is_key && offset + line.len() > range.start {
            if offset < range.end.max(range.start + 1) {
                return Some(offset + indent);
            }
            best.get_or_insert(offset + indent);
        }
        offset += line.len();
    }
    best
}

/// Finds the bad value a serde message quotes (`unknown variant `x``, `invalid type: string "x"`,
/// `invalid type: integer `3``) in the table that starts at `from`.
fn find_value(text: &str, region: Range<usize>, message: &str) -> Option<usize> {
    let from = region.start;
    let needle = if let Some(v) = backticked_after(message, "unknown variant") {
        format!("\"{v}\"")
    } else if let Some(rest) = message.strip_prefix("invalid type: string \"") {
        format!("\"{}\"", rest.split('"').next()?)
    } else if let Some(rest) = message.strip_prefix("invalid type: ") {
        let v = rest.split('`').nth(1)?;
        format!("= {v}")
    } else {
        return None;
    };
    let mut offset = 0;
    let mut in_table = false;
    for line in text.split_inclusive('\n') {
        let start = offset;
        offset += line.len();
        if start + line.len() <= from {
            continue;
        }
        if start >= region.end.max(from + 1) {
            break;
        }
        let trimmed = line.trim_start();
        if in_table && trimmed.starts_with('[') && !trimmed.starts_with("[\"") {
            break; // the next table: the value is not in this one
        }
        in_table = true;
        if trimmed.starts_with('#') {
            continue;
        }
        if let Some(pos) = line.find(&needle) {
            let pos = if needle.starts_with('=') { pos + 2 } else { pos };
            return Some(start + pos);
        }
    }
    None
}

/// The key of the `key = value` line containing `offset`.
fn key_at(text: &str, offset: usize) -> Option<String> {
    let (line, _) = line_col(text, offset);
    let src = text.lines().nth(line - 1)?;
    let (key, _) = src.split_once('=')?;
    let key = key.trim();
    (!key.is_empty() && !key.starts_with('[')).then(|| key.to_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_and_column_are_one_based() {
        let text = "a = 1\nbb = 2\n";
        assert_eq!(line_col(text, 0), (1, 1));
        assert_eq!(line_col(text, 6), (2, 1));
        assert_eq!(line_col(text, 9), (2, 4));
    }

    #[test]
    fn typos_get_a_suggestion() {
        assert_eq!(closest("cue_secnds", ["rounds", "cue_seconds", "cue_order"]), Some("cue_seconds"));
        assert_eq!(closest("zzzzzz", ["rounds"]), None);
    }
}
