//! cargo-fuzz target: any bytes through the scenario parser, validator and
//! a short run. On stable Rust:
//!   cargo install cargo-fuzz
//!   cargo fuzz run --sanitizer none scenario -- -max_total_time=60 ../scenarios
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    formica_scenario::exercise(&String::from_utf8_lossy(data));
});
