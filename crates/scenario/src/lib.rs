//! Scenario files for formica.
//!
//! Two stages: [`schema`] is the TOML exactly as written (unknown keys
//! rejected, types checked by serde, with line and column), [`validate`]
//! turns it into the core's [`formica_core::config::SimConfig`] with every
//! value checked and every default filled in. Every key is documented in
//! `docs/scenario.md`.

pub mod family;
pub mod schema;
pub mod swarm;
pub mod validate;

use std::path::Path;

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
    let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
        file: file.clone(),
        source,
    })?;
    let stem = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("scenario");
    parse(&text, &file, stem)
}

/// Validates scenario `text`; `file` names it in messages, `name` is the
/// scenario's name when the text gives none.
pub fn parse(text: &str, file: &str, name: &str) -> Result<Scenario, ScenarioError> {
    let raw: schema::File = toml::from_str(text).map_err(|e| ScenarioError::Parse {
        file: file.to_string(),
        message: e.to_string().trim_end().to_string(),
    })?;
    validate::validate(raw, name).map_err(|invalid| ScenarioError::Invalid {
        file: file.to_string(),
        invalid,
    })
}

/// The paper's scenario, built in: what `formica run` runs with no file.
pub const PAPER_SIX_ROBOTS: &str = include_str!("../../../scenarios/paper-six-robots.toml");
