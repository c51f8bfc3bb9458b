//! Generates the C header with cbindgen.
//!
//! The header is always written to `$OUT_DIR/voronoi_quality.h`; `tests/header.rs` fails when the
//! checked-in `include/voronoi_quality.h` differs from it. Run
//! `VQ_UPDATE_HEADER=1 cargo build` to regenerate the checked-in copy.
//!
//! The header's version macros (`VQ_VERSION_*`) come from `CARGO_PKG_VERSION_*`, so the header
//! depends only on the sources and Cargo.toml. On Linux the shared library gets the soname
//! `libvoronoi_quality.so.<major>` (see scripts/install.sh).
//!
//! It also compiles `src/image/jpeg.c`, the JPEG decoding shim, against the headers of the
//! libjpeg that `mozjpeg-sys` builds (`DEP_JPEG_INCLUDE`).

use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-changed=src");
    println!("cargo:rerun-if-changed=cbindgen.toml");
    println!("cargo:rerun-if-changed=Cargo.toml");
    println!("cargo:rerun-if-env-changed=VQ_UPDATE_HEADER");
    if std::env::var("CARGO_CFG_TARGET_OS").as_deref() == Ok("linux") {
        // The ABI version: consumers record `libvoronoi_quality.so.<major>` as NEEDED.
        let major = env("CARGO_PKG_VERSION_MAJOR");
        println!("cargo:rustc-cdylib-link-arg=-Wl,-soname,libvoronoi_quality.so.{major}");
    }
    build_jpeg_shim();
    let crate_dir = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap());
    let out_dir = PathBuf::from(std::env::var("OUT_DIR").unwrap());
    let mut config = cbindgen::Config::from_file(crate_dir.join("cbindgen.toml"))
        .expect("cbindgen.toml is readable");
    config.after_includes = Some(version_macros());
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

/// `src/image/jpeg.c`, linked into the library (its symbols stay private to the shared
/// library: only the `vq_` functions are exported).
fn build_jpeg_shim() {
    println!("cargo:rerun-if-changed=src/image/jpeg.c");
    let include = env("DEP_JPEG_INCLUDE");
    let mut build = cc::Build::new();
    build
        .file("src/image/jpeg.c")
        .warnings(true)
        .extra_warnings(true)
        .flag_if_supported("-fvisibility=hidden");
    for dir in std::env::split_paths(&include) {
        build.include(dir);
    }
    build.compile("vq_jpeg_shim");
}

fn env(name: &str) -> String {
    std::env::var(name).unwrap_or_else(|_| panic!("cargo sets {name}"))
}

/// The `VQ_VERSION_*` macros, placed after the `#include`s of the header.
fn version_macros() -> String {
    let (major, minor, patch) = (
        env("CARGO_PKG_VERSION_MAJOR"),
        env("CARGO_PKG_VERSION_MINOR"),
        env("CARGO_PKG_VERSION_PATCH"),
    );
    let full = env("CARGO_PKG_VERSION");
    format!(
        "\n/** Version of this header (from Cargo.toml); `vq_version()` gives the library's. */\n\
         #define VQ_VERSION_MAJOR {major}\n\
         #define VQ_VERSION_MINOR {minor}\n\
         #define VQ_VERSION_PATCH {patch}\n\
         #define VQ_VERSION_STRING \"{full}\""
    )
}
