//! cargo-fuzz target: any bytes as a sweep file, through its checks, its
//! instances and the scenarios they make (a checked sweep must make valid
//! scenarios). On stable Rust:
//!   mkdir -p corpus-sweep && cargo fuzz run --sanitizer none sweep corpus-sweep ../sweeps -- -max_total_time=60
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    formica_scenario::family::exercise(&String::from_utf8_lossy(data));
});
