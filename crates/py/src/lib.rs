//! `formica._formica`: the Rust core behind the Python package.
//!
//! This module is thin on purpose: the Python package (`python/formica`)
//! gives it its API, docstrings and numpy arrays. Columns cross as
//! `(dtype, bytearray)` pairs that numpy views without a further copy.
//!
//! The bindings (`python.rs`, `worlds.rs`) are behind the `python`
//! feature, which maturin turns on; the parts that need no interpreter
//! (the environments' observations and rewards in `env.rs`, snapshots in
//! `snapshot.rs`) build and test without it, in `cargo test --workspace`.
// Without the bindings, what only they call is unused.
#![cfg_attr(not(feature = "python"), allow(dead_code))]

mod env;
#[cfg(feature = "python")]
mod python;
mod snapshot;
#[cfg(feature = "python")]
mod worlds;
