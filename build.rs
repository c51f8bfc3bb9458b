//! Generates the C header with cbindgen.
//!
//! The header is always written to `$OUT_DIR/voronoi_quality.h`; `tests/header.rs` fails when the
//! checked-in `include/voronoi_quality.h` differs from it. Run
//! `VQ_UPDATE_HEADER=1 cargo build` to regenerate the checked-in copy.

use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-changed=src");
    println!("cargo:rerun-if-changed=cbindgen.toml");
    println!("cargo:rerun-if-env-changed=VQ_UPDATE_HEADER");
    let crate_dir = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap());
    let out_dir = PathBuf::from(std::env::var("OUT_DIR").unwrap());
    let config = cbindgen::Config::from_file(crate_dir.join("cbindgen.toml"))
        .expect("cbindgen.toml is readable");
    let bindings = cbindgen::Builder::new()
        .with_crate(&crate_dir)
        .with_config(config)
        .generate()
        .expect("cbindgen generates the header");
    let generated = out_dir.join("voronoi_quality.h");
    bindings.write_to_file(&generated);
    if std::env::var_os("VQ_UPDATE_HEADER").is_some() {
        let target = crate_dir.join("include").join("voronoi_quality.h");
        std::fs::create_dir_all(target.parent().unwrap()).unwrap();
        std::fs::copy(&generated, &target).expect("include/voronoi_quality.h is writable");
    }
}
