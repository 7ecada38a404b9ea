//! The scene document: where every key and value sits in the text, and the validation
//! context that turns a key path into a located [`SceneError`].
//!
//! Two passes over the text: `toml::de::DeTable` keeps the span of every key and value
//! (used to locate validation errors), and serde fills the typed `schema` structs (whose
//! own errors already carry spans).

use std::ops::Range;
use std::path::Path;

use toml::Spanned;
use toml::de::{DeTable, DeValue};

use crate::io::error::SceneError;

/// A step in a key path: a table key or an array index.
#[derive(Clone, Copy, Debug)]
pub enum Seg<'a> {
    K(&'a str),
    I(usize),
}
use Seg::{I, K};

/// Finds the span of the value at `path` (falling back to the nearest existing parent).
fn locate(doc: &Spanned<DeTable<'_>>, path: &[Seg]) -> Option<Range<usize>> {
    let mut span = None;
    let mut table: Option<&DeTable> = Some(doc.get_ref());
    let mut array: Option<&[Spanned<DeValue>]> = None;
    for seg in path {
        let value: &Spanned<DeValue> = match (seg, table, array) {
            (K(k), Some(t), _) => match t.iter().find(|(key, _)| key.get_ref() == k) {
                Some((_, v)) => v,
                None => return span,
            },
            (I(i), _, Some(a)) => match a.get(*i) {
                Some(v) => v,
                None => return span,
            },
            _ => return span,
        };
        span = Some(value.span());
        table = None;
        array = None;
        match value.get_ref() {
            DeValue::Table(t) => table = Some(t),
            DeValue::Array(a) => array = Some(a.as_ref()),
            _ => {}
        }
    }
    span
}

/// Context for validation: the file, its text and its span index.
pub(crate) struct Ctx<'a> {
    pub file: &'a Path,
    pub text: &'a str,
    pub doc: &'a Spanned<DeTable<'a>>,
}

impl Ctx<'_> {
    pub(crate) fn err(&self, path: &[Seg], msg: impl std::fmt::Display) -> SceneError {
        let key: Vec<String> = path
            .iter()
            .map(|s| match s {
                K(k) => k.to_string(),
                I(i) => format!("[{i}]"),
            })
            .collect();
        let key = key.join(".").replace(".[", "[");
        SceneError::at(self.file, self.text, locate(self.doc, path), format!("{key}: {msg}"))
    }

    /// `file:line:column: key` of a value, for messages about it made after loading.
    pub(crate) fn origin(&self, path: &[Seg]) -> String {
        let e = self.err(path, "");
        let key = e.message.trim_end_matches(": ").to_string();
        match e.line_col {
            Some((l, c)) => format!("{}:{l}:{c}: {key}", self.file.display()),
            None => format!("{}: {key}", self.file.display()),
        }
    }

    pub(crate) fn finite(&self, path: &[Seg], v: &[f64]) -> Result<(), SceneError> {
        if v.iter().all(|x| x.is_finite()) {
            Ok(())
        } else {
            Err(self.err(path, format!("expected finite numbers, found {v:?}")))
        }
    }

    pub(crate) fn non_negative(&self, path: &[Seg], v: &[f64]) -> Result<(), SceneError> {
        self.finite(path, v)?;
        if v.iter().all(|x| *x >= 0.0) {
            Ok(())
        } else {
            Err(self.err(path, format!("expected values >= 0, found {v:?}")))
        }
    }
}
