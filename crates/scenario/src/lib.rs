//! Scenario files for formica.
//!
//! Two stages: [`schema`] is the TOML exactly as written (unknown keys
//! rejected, types checked by serde, with line and column), [`validate`]
//! turns it into the core's [`formica_core::config::SimConfig`] with every
//! value checked and every default filled in. Every key is documented in
//! `docs/scenario.md`.

pub mod family;
mod invalid;
pub mod limits;
pub mod output;
pub mod schema;
pub mod swarm;
pub mod validate;

use std::path::Path;

pub use invalid::number;
pub use validate::{Invalid, Scenario};

/// Why a scenario could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("{file}: cannot read: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    /// Malformed TOML, an unknown key, or a value of the wrong type.
    #[error("{file}: {message}")]
    Parse { file: String, message: String },
    /// A value out of its range or inconsistent with another.
    #[error("{file}: {key} = {value}: expected {expected}", key = .invalid.key, value = .invalid.value, expected = .invalid.expected)]
    Invalid { file: String, invalid: Invalid },
}

/// Reads and validates the scenario file at `path`.
pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
    let file = path.display().to_string();
    let text = limits::read_text(path, limits::FILE_BYTES).map_err(|source| ScenarioError::Io {
        file: file.clone(),
        source,
    })?;
    let stem = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("scenario");
    parse(&text, &file, stem)
}

/// Validates scenario `text` with its top-level `seed` replaced by `seed`
/// (so that random spawns are drawn from the new seed).
pub fn parse_with_seed(
    text: &str,
    file: &str,
    name: &str,
    seed: u64,
) -> Result<Scenario, ScenarioError> {
    // Parse as written first, so that a bad file reports its own lines.
    parse(text, file, name)?;
    let mut doc: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| ScenarioError::Parse {
            file: file.to_string(),
            message: e.to_string(),
        })?;
    let seed = i64::try_from(seed).map_err(|_| ScenarioError::Invalid {
        file: file.to_string(),
        invalid: Invalid {
            key: "seed".into(),
            value: seed.to_string(),
            expected: format!("an integer from 0 to {}", i64::MAX),
        },
    })?;
    doc.insert("seed".into(), toml::Value::Integer(seed));
    parse(&doc.to_string(), file, name)
}

/// Validates scenario `text`; `file` names it in messages, `name` is the
/// scenario's name when the text gives none.
pub fn parse(text: &str, file: &str, name: &str) -> Result<Scenario, ScenarioError> {
    let raw = read(text, file)?;
    validate::validate(raw, name).map_err(|invalid| ScenarioError::Invalid {
        file: file.to_string(),
        invalid,
    })
}

/// `text` as written ([`schema`]), its types checked.
fn read(text: &str, file: &str) -> Result<schema::File, ScenarioError> {
    if let Ok(doc) = text.parse::<toml::Table>() {
        tables_are_tables(&doc).map_err(|invalid| ScenarioError::Invalid {
            file: file.to_string(),
            invalid,
        })?;
    }
    toml::from_str(text).map_err(|e| ScenarioError::Parse {
        file: file.to_string(),
        message: with_suggestion(e.to_string().trim_end()),
    })
}

/// A scenario read once and set up again for any seed (its random spawns
/// drawn afresh) without reading its text again: what a batch of
/// learning environments resets from. [`Reseedable::config`] with seed
/// `s` is `parse_with_seed(text, …, s)`'s configuration.
#[derive(Clone, Debug)]
pub struct Reseedable {
    raw: schema::File,
    file: String,
    name: String,
}

impl Reseedable {
    /// Reads and validates `text` (as [`parse`]), and keeps what it read.
    pub fn parse(
        text: &str,
        file: &str,
        name: &str,
    ) -> Result<(Reseedable, Scenario), ScenarioError> {
        let raw = read(text, file)?;
        let sc =
            validate::validate(raw.clone(), name).map_err(|invalid| ScenarioError::Invalid {
                file: file.to_string(),
                invalid,
            })?;
        let me = Reseedable {
            raw,
            file: file.to_string(),
            name: name.to_string(),
        };
        Ok((me, sc))
    }

    /// The scenario's configuration with `seed`.
    pub fn config(&self, seed: u64) -> Result<formica_core::config::SimConfig, ScenarioError> {
        let invalid = |invalid| ScenarioError::Invalid {
            file: self.file.clone(),
            invalid,
        };
        if i64::try_from(seed).is_err() {
            return Err(invalid(Invalid {
                key: "seed".into(),
                value: seed.to_string(),
                expected: format!("an integer from 0 to {}", i64::MAX),
            }));
        }
        let mut raw = self.raw.clone();
        raw.seed = seed;
        validate::build(raw, &self.name)
            .map(|sc| sc.config)
            .map_err(invalid)
    }
}

/// Every key whose schema is a table holds a table (and every list of
/// tables, tables): serde would read a table from an array by position,
/// `sim = [1, 2]` as dt 1 and duration 2.
fn tables_are_tables(doc: &toml::Table) -> Result<(), Invalid> {
    use toml::Value;
    fn kind(v: &Value) -> &'static str {
        match v {
            Value::String(_) => "a string",
            Value::Integer(_) => "an integer",
            Value::Float(_) => "a number",
            Value::Boolean(_) => "a boolean",
            Value::Datetime(_) => "a date",
            Value::Array(_) => "an array",
            Value::Table(_) => "a table",
        }
    }
    fn table<'a>(
        t: &'a toml::Table,
        key: &str,
        at: &str,
    ) -> Result<Option<&'a toml::Table>, Invalid> {
        match t.get(key) {
            None => Ok(None),
            Some(Value::Table(inner)) => Ok(Some(inner)),
            Some(v) => Err(Invalid {
                key: format!("{at}{key}"),
                value: kind(v).into(),
                expected: "a table".into(),
            }),
        }
    }
    fn tables<'a>(
        t: &'a toml::Table,
        key: &str,
        at: &str,
    ) -> Result<Vec<&'a toml::Table>, Invalid> {
        let bad = |v: &Value, k: String| Invalid {
            key: k,
            value: kind(v).into(),
            expected: "a table".into(),
        };
        match t.get(key) {
            None => Ok(Vec::new()),
            Some(Value::Array(list)) => (list.iter().enumerate())
                .map(|(i, v)| {
                    v.as_table()
                        .ok_or_else(|| bad(v, format!("{at}{key}[{i}]")))
                })
                .collect(),
            Some(v) => Err(Invalid {
                key: format!("{at}{key}"),
                value: kind(v).into(),
                expected: "an array of tables".into(),
            }),
        }
    }
    for key in [
        "sim",
        "crossing",
        "safety",
        "swarm",
        "recovery",
        "noise",
        "navigation",
    ] {
        table(doc, key, "")?;
    }
    if let Some(r) = table(doc, "robot", "")? {
        table(r, "sensor", "robot.")?;
    }
    if let Some(m) = table(doc, "method", "")? {
        table(m, "gains", "method.")?;
    }
    if let Some(e) = table(doc, "expect", "")? {
        tables(e, "shape", "expect.")?;
    }
    tables(doc, "obstacles", "")?;
    tables(doc, "faults", "")?;
    for (i, sq) in tables(doc, "squads", "")?.into_iter().enumerate() {
        let at = format!("squads[{i}].");
        table(sq, "spawn", &at)?;
        table(sq, "target", &at)?;
        tables(sq, "formations", &at)?;
        tables(sq, "schedule", &at)?;
    }
    Ok(())
}

/// Levenshtein distance, for "did you mean".
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != *cb))
                .min(row[j] + 1)
                .min(row[j + 1] + 1);
            prev = cur;
        }
    }
    row[b.len()]
}

/// Adds "did you mean `x`?" to serde's "unknown field `y`, expected one
/// of `a`, `b`" when one of the expected keys is close.
fn with_suggestion(message: &str) -> String {
    let Some(start) = message.find("unknown field `") else {
        return message.to_string();
    };
    let rest = &message[start + 15..];
    let Some(end) = rest.find('`') else {
        return message.to_string();
    };
    let bad = &rest[..end];
    let expected: Vec<&str> = rest[end + 1..].split('`').skip(1).step_by(2).collect();
    match expected.iter().min_by_key(|k| edit_distance(bad, k)) {
        Some(best) if edit_distance(bad, best) <= 2.max(bad.len() / 3) => {
            format!("{message}\ndid you mean `{best}`?")
        }
        _ => message.to_string(),
    }
}

/// The paper's scenario, built in: what `formica run` runs with no file.
pub const PAPER_SIX_ROBOTS: &str = include_str!("../../../scenarios/paper-six-robots.toml");

/// The fuzz target: parse and validate `text`, and if it is a scenario of
/// a size a short run can afford, run a few steps. It must never panic,
/// whatever `text` is; `fuzz/` drives it with cargo-fuzz, the test suite
/// with seeded mutations of the included scenarios.
pub fn exercise(text: &str) {
    let Ok(sc) = parse(text, "fuzz.toml", "fuzz") else {
        return;
    };
    let robots: usize = sc.config.squads.iter().map(|s| s.start.len()).sum();
    if robots > 2_000 {
        return;
    }
    let mut sim = formica_core::simulation::Simulation::new(sc.config);
    for _ in 0..40 {
        if sim.done() {
            break;
        }
        sim.step();
    }
    let _ = sim.summary();
}
