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

/// The value of `#define NAME value` in the checked-in header.
fn define(header: &str, name: &str) -> String {
    let prefix = format!("#define {name} ");
    let mut found = header
        .lines()
        .filter_map(|l| l.strip_prefix(&prefix))
        .map(|v| v.trim().to_string());
    let value = found
        .next()
        .unwrap_or_else(|| panic!("include/voronoi_quality.h defines {name}"));
    assert!(found.next().is_none(), "{name} is defined once");
    value
}

#[test]
fn version_macros_match_cargo_toml() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/include/voronoi_quality.h");
    let header = std::fs::read_to_string(path).expect("include/voronoi_quality.h exists");
    // Cargo.toml itself, not only the CARGO_PKG_* variables the build script also reads.
    let manifest = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/Cargo.toml"))
        .expect("Cargo.toml exists");
    let version = manifest
        .lines()
        .find_map(|l| l.strip_prefix("version = \""))
        .and_then(|v| v.strip_suffix('"'))
        .expect("Cargo.toml has a `version = \"...\"` line");
    assert_eq!(version, env!("CARGO_PKG_VERSION"));
    let parts: Vec<&str> = version.split(['.', '-', '+']).collect();
    assert_eq!(define(&header, "VQ_VERSION_MAJOR"), parts[0]);
    assert_eq!(define(&header, "VQ_VERSION_MINOR"), parts[1]);
    assert_eq!(define(&header, "VQ_VERSION_PATCH"), parts[2]);
    assert_eq!(
        define(&header, "VQ_VERSION_STRING"),
        format!("\"{version}\"")
    );
}
