//! Fuzz target `c_api`: `voronoi_quality::fuzz_checks::check_c_api` (the same check replays the saved
//! failures in tests/fuzz_regressions.rs).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Err(e) = voronoi_quality::fuzz_checks::check_c_api(data) {
        panic!("{e}");
    }
});
