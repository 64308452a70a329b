//! A TOML file as parsed, with the byte span of every key and value. Errors found after
//! deserialising (range checks, cross-field rules) point at the exact key this way, also inside
//! `[[stages.first]]` arrays and inline tables, where scanning the text for a header cannot; and
//! every number in the file is checked to be finite before anything uses it.

use super::ConfigError;
use std::ops::Range;
use toml::Spanned;
use toml::de::{DeTable, DeValue};

/// One step of a path into the document: a key of a table, or an element of an array.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Seg<'a> {
    Key(&'a str),
    Index(usize),
}

impl<'a> From<&'a str> for Seg<'a> {
    fn from(k: &'a str) -> Self {
        Seg::Key(k)
    }
}

impl From<usize> for Seg<'_> {
    fn from(i: usize) -> Self {
        Seg::Index(i)
    }
}

/// A path such as `stages[2].first[0].rounds`.
#[macro_export]
macro_rules! toml_path {
    ($($seg:expr),* $(,)?) => { [$($crate::config::doc::Seg::from($seg)),*] };
}

pub struct Doc<'a> {
    pub file: &'a str,
    pub text: &'a str,
    /// `None` when the text does not parse (the deserialiser's error says why).
    root: Option<Spanned<DeTable<'a>>>,
}

enum Node<'d, 'a> {
    Table(&'d DeTable<'a>),
    Value(&'d Spanned<DeValue<'a>>),
}

impl<'a> Doc<'a> {
    pub fn parse(file: &'a str, text: &'a str) -> Doc<'a> {
        Doc { file, text, root: DeTable::parse(text).ok() }
    }

    /// The spans of the deepest part of `path` that exists: `(key span, value span)` of its
    /// last element (an array element has no key span).
    fn walk(&self, path: &[Seg]) -> Option<(Option<Range<usize>>, Range<usize>)> {
        let root = self.root.as_ref()?;
        let mut node = Node::Table(root.get_ref());
        let mut found = (None, root.span());
        for seg in path {
            let next = match (&node, seg) {
                (Node::Table(t), Seg::Key(k)) => t.get_key_value(*k).map(|(key, v)| (Some(key.span()), v)),
                (Node::Value(v), Seg::Key(k)) => match v.get_ref() {
                    DeValue::Table(t) => t.get_key_value(*k).map(|(key, v)| (Some(key.span()), v)),
                    _ => None,
                },
                (Node::Value(v), Seg::Index(i)) => match v.get_ref() {
                    DeValue::Array(a) => a.get(*i).map(|v| (None, v)),
                    _ => None,
                },
                (Node::Table(_), Seg::Index(_)) => None,
            };
            let Some((key, value)) = next else { break };
            found = (key, value.span());
            node = Node::Value(value);
        }
        Some(found)
    }

    /// Byte offset to report a problem with `path` at: its key where it is written, else the
    /// nearest enclosing table or element that is (a default value has no place of its own).
    pub fn offset(&self, path: &[Seg]) -> usize {
        match self.walk(path) {
            Some((Some(key), _)) => key.start,
            Some((None, value)) => value.start,
            None => 0,
        }
    }

    /// Byte range of the value at `path` (or of the deepest part of it that exists), with
    /// everything written inside it: an `[[array]]` element's own span is only its header.
    pub fn region(&self, path: &[Seg]) -> Option<Range<usize>> {
        fn extent(v: &Spanned<DeValue>, r: &mut Range<usize>) {
            let s = v.span();
            r.start = r.start.min(s.start);
            r.end = r.end.max(s.end);
            match v.get_ref() {
                DeValue::Array(a) => a.iter().for_each(|e| extent(e, r)),
                DeValue::Table(t) => t.iter().for_each(|(k, e)| {
                    r.end = r.end.max(k.span().end);
                    extent(e, r)
                }),
                _ => {}
            }
        }
        let (_, span) = self.walk(path)?;
        let node = self.node(path);
        let mut r = span;
        if let Some(v) = node {
            extent(v, &mut r);
        }
        Some(r)
    }

    /// The value at exactly `path`, if it is written.
    fn node(&self, path: &[Seg]) -> Option<&Spanned<DeValue<'a>>> {
        let root = self.root.as_ref()?;
        let (first, rest) = path.split_first()?;
        let Seg::Key(k) = first else { return None };
        let mut v = root.get_ref().get(*k)?;
        for seg in rest {
            v = match (v.get_ref(), seg) {
                (DeValue::Table(t), Seg::Key(k)) => t.get(*k)?,
                (DeValue::Array(a), Seg::Index(i)) => a.get(*i)?,
                _ => return None,
            };
        }
        Some(v)
    }

    /// An error about `path`, pointing at it; the field is the path's last key.
    pub fn error(&self, path: &[Seg], message: impl Into<String>) -> ConfigError {
        let field = path.iter().rev().find_map(|s| match s {
            Seg::Key(k) => Some((*k).to_owned()),
            Seg::Index(_) => None,
        });
        ConfigError::at(self.file, self.text, self.offset(path), field, message.into())
    }

    /// The first number that is not finite (`nan`, `inf`, or too large for an f64): no
    /// setting of orthotact means anything at either, and a NaN written to session.json
    /// becomes `null`, which nothing can read back.
    pub fn check_finite(&self) -> Result<(), ConfigError> {
        fn visit(doc: &Doc, key: &str, v: &Spanned<DeValue>, key_at: Option<usize>) -> Result<(), ConfigError> {
            match v.get_ref() {
                DeValue::Float(f) => {
                    let x: f64 = f.as_str().parse().unwrap_or(f64::NAN);
                    if !x.is_finite() {
                        let offset = key_at.unwrap_or(v.span().start);
                        let message = format!("`{key}` is {}: every number must be finite", f.as_str());
                        let mut e = ConfigError::at(doc.file, doc.text, offset, Some(key.to_owned()), message);
                        e.hint = Some("write the value as a plain number".into());
                        return Err(e);
                    }
                }
                DeValue::Array(a) => {
                    for e in a {
                        visit(doc, key, e, None)?;
                    }
                }
                DeValue::Table(t) => {
                    for (k, v) in t.iter() {
                        visit(doc, k.get_ref(), v, Some(k.span().start))?;
                    }
                }
                _ => {}
            }
            Ok(())
        }
        let Some(root) = &self.root else { return Ok(()) };
        for (k, v) in root.get_ref().iter() {
            visit(self, k.get_ref(), v, Some(k.span().start))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::line_col;

    fn at(doc: &Doc, path: &[Seg]) -> (usize, usize) {
        line_col(doc.text, doc.offset(path))
    }

    #[test]
    fn paths_reach_keys_inside_arrays_of_tables_and_inline_tables() {
        let text = "description = \"x\"\n[[stages]]\ntype = \"iterate\"\niterations = 2\n\
                    [[stages.first]]\ntype = \"break\"\nseconds = 1\n[[stages.first]]\ntype = \"collect\"\nrounds = 0\n\
                    [[stages]]\ntype = \"break\"\nopts = { seconds = 3, deep = { x = 1 } }\n";
        let doc = Doc::parse("p.toml", text);
        assert_eq!(at(&doc, &crate::toml_path!("stages", 0, "first", 1, "rounds")), (10, 1));
        assert_eq!(at(&doc, &crate::toml_path!("stages", 0, "iterations")), (4, 1));
        assert_eq!(at(&doc, &crate::toml_path!("stages", 1, "opts", "deep", "x")), (13, 32));
        // A key that is not written points at its table.
        assert_eq!(at(&doc, &crate::toml_path!("stages", 0, "first", 0, "message")).0, 5);
        assert_eq!(
            doc.error(&crate::toml_path!("stages", 1, "opts", "seconds"), "m").field.as_deref(),
            Some("seconds")
        );
    }

    #[test]
    fn non_finite_numbers_are_found_wherever_they_are() {
        for (text, line) in [
            ("a = 1.0\nb = nan\n", 2),
            ("[x]\ny = [1.0, -inf]\n", 2),
            ("[[s]]\nt = { u = +inf }\n", 2),
            ("big = 1e400\n", 1),
        ] {
            let err = Doc::parse("f.toml", text).check_finite().unwrap_err();
            assert_eq!(err.line, line, "{text:?}: {err}");
            assert!(err.message.contains("must be finite"), "{err}");
        }
        assert!(Doc::parse("f.toml", "a = 1e300\nb = -0.5\nc = 'nan'\n# inf\n").check_finite().is_ok());
    }
}
