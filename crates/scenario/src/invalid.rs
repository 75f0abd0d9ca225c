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

/// The largest magnitude any number of a scenario may have: every
/// product of a few of them that the core forms stays finite (a
/// formation spaced at 1e300 m squared to infinity).
pub const LARGEST: f64 = 1e9;

/// `v` as a message shows it: in full up to the largest allowed, in
/// exponent form beyond (1e300, not three hundred digits).
pub fn number(v: f64) -> String {
    if v.abs() < LARGEST * 10.0 || !v.is_finite() {
        v.to_string()
    } else {
        format!("{v:e}")
    }
}

/// A point `[x, y]` (or a pose `[x, y, θ]`) as a file writes it, its
/// numbers as [`number`] shows them.
pub(crate) fn point_text(p: &[f64]) -> String {
    let n: Vec<String> = p.iter().map(|&x| number(x)).collect();
    format!("[{}]", n.join(", "))
}

/// A list of points as a file writes it, the first eight and a count of
/// the rest.
pub(crate) fn points_text(pts: &[[f64; 2]]) -> String {
    let shown: Vec<String> = pts.iter().take(8).map(|p| point_text(p)).collect();
    let more = pts.len().saturating_sub(8);
    if more > 0 {
        format!("[{}, ... and {more} more]", shown.join(", "))
    } else {
        format!("[{}]", shown.join(", "))
    }
}

pub(crate) fn positive(key: &str, v: f64) -> Check<f64> {
    ensure(
        v.is_finite() && v > 0.0 && v <= LARGEST,
        key,
        number(v),
        "a finite number > 0 (at most 1e9)",
    )?;
    Ok(v)
}

pub(crate) fn non_negative(key: &str, v: f64) -> Check<f64> {
    ensure(
        (0.0..=LARGEST).contains(&v),
        key,
        number(v),
        "a finite number >= 0 (at most 1e9)",
    )?;
    Ok(v)
}
