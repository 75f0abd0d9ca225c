//! `formica._formica`: the Rust core behind the Python package.
//!
//! This module is thin on purpose: the Python package (`python/formica`)
//! gives it its API, docstrings and numpy arrays. Columns cross as
//! `(dtype, bytearray)` pairs that numpy views without a further copy.
//!
//! The bindings (`python.rs` the simulation class, `columns.rs` its
//! trace as numpy columns, `pictures.rs` the figures and the command line,
//! `worlds.rs` the batch of worlds) are behind the `python`
//! feature, which maturin turns on; the parts that need no interpreter
//! (the environments' observations and rewards in `env.rs`, snapshots in
//! `snapshot.rs`) build and test without it, in `cargo test --workspace`.
// Without the bindings, what only they call is unused.
#![cfg_attr(not(feature = "python"), allow(dead_code))]

#[cfg(feature = "python")]
mod columns;
mod env;
#[cfg(feature = "python")]
mod pictures;
#[cfg(feature = "python")]
mod python;
mod snapshot;
#[cfg(feature = "python")]
mod worlds;
