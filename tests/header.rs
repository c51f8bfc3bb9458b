//! The checked-in C header must be exactly what build.rs generates with cbindgen.

#[test]
fn checked_in_header_is_fresh() {
    let generated = include_str!(concat!(env!("OUT_DIR"), "/voronoi_quality.h"));
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/include/voronoi_quality.h");
    let checked_in = std::fs::read_to_string(path).expect("include/voronoi_quality.h exists");
    assert!(
        generated == checked_in,
        "include/voronoi_quality.h is stale: regenerate it with `VQ_UPDATE_HEADER=1 cargo build` and commit it"
    );
}
