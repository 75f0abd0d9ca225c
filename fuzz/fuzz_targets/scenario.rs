//! cargo-fuzz target: any bytes through the scenario parser, validator and
//! a short run. On stable Rust:
//!   cargo install cargo-fuzz
//!   mkdir -p corpus && cargo fuzz run --sanitizer none scenario corpus ../scenarios -- -max_total_time=60
//! (libFuzzer writes new inputs to the first folder: keep it `corpus`).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    formica_scenario::exercise(&String::from_utf8_lossy(data));
});
