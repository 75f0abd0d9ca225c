//! A value that is not what its key needs, and the checks that say so:
//! what `validate` and the `[swarm]` generator share.

use std::fmt::Display;

/// A value that is not what its key needs.
#[derive(Clone, Debug, PartialEq)]
pub struct Invalid {
    /// Where in the file, e.g. `squads[0].target.speed`.
    pub key: String,
    /// The value as found.
    pub value: String,
    /// What was expected instead.
    pub expected: String,
}

pub(crate) type Check<T> = Result<T, Invalid>;

pub(crate) fn invalid<T>(
    key: impl Into<String>,
    value: impl Display,
    expected: impl Into<String>,
) -> Check<T> {
    Err(Invalid {
        key: key.into(),
        value: value.to_string(),
        expected: expected.into(),
    })
}

pub(crate) fn ensure(ok: bool, key: &str, value: impl Display, expected: &str) -> Check<()> {
    if ok {
        Ok(())
    } else {
        invalid(key, value, expected)
    }
}

pub(crate) fn positive(key: &str, v: f64) -> Check<f64> {
    ensure(v.is_finite() && v > 0.0, key, v, "a finite number > 0")?;
    Ok(v)
}

pub(crate) fn non_negative(key: &str, v: f64) -> Check<f64> {
    ensure(v.is_finite() && v >= 0.0, key, v, "a finite number >= 0")?;
    Ok(v)
}
