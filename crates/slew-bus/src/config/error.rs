//! What can be wrong with a configuration file, always named by its key.
//!
//! A key is the dotted TOML path of the value, with array indices: `playback.rate_hz`,
//! `plant.truth.modes[1].zeta`, `demo.commands[2].method`. Errors of the TOML schema (an unknown
//! key, a value of the wrong type, a missing key, an unknown name) carry toml's span, which
//! [`key_at`] turns back into that path; errors of a value's range are raised with it.

use std::path::PathBuf;

use slew_model::ModelError;
use slew_solver::SolveError;
use toml::de::{DeTable, DeValue};

/// Errors reading or validating a bus configuration.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    /// The text is not TOML at all.
    #[error("{file}: not valid TOML (line {line}): {message}")]
    Syntax {
        file: String,
        line: usize,
        message: String,
    },
    /// The value at `key` is not accepted.
    #[error("{file}: {key}: {error}")]
    Key {
        file: String,
        key: String,
        error: KeyError,
    },
    /// The environment's `ROS_DOMAIN_ID` is not a domain id.
    #[error("ROS_DOMAIN_ID = {value:?} is not accepted: expected a domain id 0..=232")]
    DomainId { value: String },
}

impl ConfigError {
    /// The dotted key of the offending value, when the error is about one.
    pub fn key(&self) -> Option<&str> {
        match self {
            ConfigError::Key { key, .. } => Some(key),
            _ => None,
        }
    }

    /// The same error, reported against `file`.
    pub(crate) fn in_file(self, name: &str) -> ConfigError {
        match self {
            ConfigError::Syntax { line, message, .. } => ConfigError::Syntax {
                file: name.to_string(),
                line,
                message,
            },
            ConfigError::Key { key, error, .. } => ConfigError::Key {
                file: name.to_string(),
                key,
                error,
            },
            other => other,
        }
    }
}

/// What is wrong with the value at one key.
#[derive(Debug, thiserror::Error)]
pub enum KeyError {
    /// Rejected by the TOML schema: an unknown key (misspelt), a value of the wrong type, an
    /// unknown name of a choice, a missing key; `message` is serde's, which lists what is
    /// accepted.
    #[error("{message} (line {line})")]
    Schema { line: usize, message: String },
    /// A value out of its range.
    #[error("{value} is not accepted: expected {accepted}")]
    Range { value: String, accepted: String },
    /// A system table that describes no realizable model.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// Problem options the solver refuses.
    #[error(transparent)]
    Problem(#[from] SolveError),
}

/// A [`KeyError`] at its key, before the file is known.
pub(crate) fn at(key: impl Into<String>, error: KeyError) -> ConfigError {
    ConfigError::Key {
        file: String::new(),
        key: key.into(),
        error,
    }
}

/// The range error for `value` at `key`, naming what is `accepted`.
pub(crate) fn range(
    key: impl Into<String>,
    value: impl std::fmt::Debug,
    accepted: &str,
) -> ConfigError {
    at(
        key,
        KeyError::Range {
            value: format!("{value:?}"),
            accepted: accepted.to_string(),
        },
    )
}

/// `Ok` if `ok`, else [`range`].
pub(crate) fn ensure(
    ok: bool,
    key: impl Into<String>,
    value: impl std::fmt::Debug,
    accepted: &str,
) -> Result<(), ConfigError> {
    if ok {
        Ok(())
    } else {
        Err(range(key, value, accepted))
    }
}

/// A toml deserialization error of `text` as a [`ConfigError`] naming the key it is at.
pub(crate) fn from_toml(text: &str, e: &toml::de::Error) -> ConfigError {
    let message = e.message().replace('\n', " ");
    let start = e.span().map_or(0, |s| s.start);
    let line = text[..start.min(text.len())].matches('\n').count() + 1;
    match DeTable::parse(text) {
        Err(_) => ConfigError::Syntax {
            file: String::new(),
            line,
            message,
        },
        Ok(doc) => {
            let key = e
                .span()
                .and_then(|s| key_in_table(doc.get_ref(), s.start))
                .unwrap_or_default();
            at(key, KeyError::Schema { line, message })
        }
    }
}

/// The dotted key of the innermost entry of `table` whose key or value spans byte `at`.
///
/// toml gives a `[header]` table the span of its header only, so the search goes down every
/// entry rather than only those whose span holds `at`.
fn key_in_table(table: &DeTable, at: usize) -> Option<String> {
    table.iter().find_map(|(k, v)| {
        let name = k.get_ref().to_string();
        if let Some(inner) = key_in_value(v.get_ref(), at) {
            return Some(join(&name, &inner));
        }
        (spans(&k.span(), at) || spans(&v.span(), at)).then_some(name)
    })
}

fn key_in_value(value: &DeValue, at: usize) -> Option<String> {
    match value {
        DeValue::Table(t) => key_in_table(t, at),
        DeValue::Array(items) => items
            .iter()
            .enumerate()
            .find_map(|(i, item)| match key_in_value(item.get_ref(), at) {
                Some(inner) => Some(join(&format!("[{i}]"), &inner)),
                None => spans(&item.span(), at).then(|| format!("[{i}]")),
            }),
        _ => None,
    }
}

fn spans(s: &std::ops::Range<usize>, at: usize) -> bool {
    s.start <= at && at < s.end.max(s.start + 1)
}

fn join(outer: &str, inner: &str) -> String {
    if inner.starts_with('[') {
        format!("{outer}{inner}")
    } else {
        format!("{outer}.{inner}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_found_from_spans() {
        let text = "[plant]\nrate_hz = 5.0\n[plant.truth]\nmodes = [\n { hz = 1.0, zeta = 0.1 },\n { hz = 2.0, zeta = 0.2 },\n]\n[[demo.commands]]\nname = \"a\"\n";
        let doc = DeTable::parse(text).unwrap();
        let find = |needle: &str| key_in_table(doc.get_ref(), text.find(needle).unwrap());
        assert_eq!(find("0.2").as_deref(), Some("plant.truth.modes[1].zeta"));
        assert_eq!(find("rate_hz").as_deref(), Some("plant.rate_hz"));
        assert_eq!(find("{ hz = 2").as_deref(), Some("plant.truth.modes[1]"));
        assert_eq!(find("\"a\"").as_deref(), Some("demo.commands[0].name"));
        assert_eq!(find("[plant]").as_deref(), Some("plant"));
    }
}
