//! The C and C++ tests of `c_tests/`, compiled and linked by the `cc` crate against the library
//! cargo just built, and run from the repository root (they read `tests/data/`).
//!
//! - Every `c_tests/test_*.c` is compiled as C99 (`-Wall -Wextra -Wpedantic -Werror -O2 -g`)
//!   and every `c_tests/test_*.cpp` as C++17 (`-Wall -Wextra -O2 -DNDEBUG -DCGAL_NDEBUG`), with
//!   `-I include`, and linked with `-lvoronoi_quality -lm` (C++: and the libraries of the peers
//!   it includes: `pkg-config --libs opencv4`, `-lgmp -lmpfr` for CGAL, `-lvl` for VLFeat). The
//!   compiler is the one `cc` finds (`CC`, `CXX`, `CFLAGS`, `CXXFLAGS` are honoured).
//! - The library is the `cdylib` cargo builds with the `rlib` the tests link: rustc writes
//!   every crate type of the lib target in one run into `target/<profile>/deps/`, the folder
//!   of the test executable (cargo copies them up to `target/<profile>/` only for `cargo
//!   build`, so that copy may be stale under `cargo test`); a `.so` older than the `rlib` is
//!   refused. Its soname is `libvoronoi_quality.so.<major>` (build.rs), a file cargo does not
//!   create: each test's build folder (below `CARGO_TARGET_TMPDIR`) has the link, and the
//!   executable its rpath.
//! - Each test runs under valgrind (`--leak-check=full`, definite and indirect leaks are
//!   errors) when valgrind is installed, except the CGAL tests: CGAL's interval arithmetic
//!   switches the FPU rounding mode, which valgrind does not emulate (the filtered predicates
//!   then fail and the triangulation crashes), so they run natively.
//! - A test needing OpenCV, CGAL or VLFeat (found from its `#include`s and those of the local
//!   headers it includes) is skipped with the reason printed when the Debian package is
//!   missing; with `VQ_REQUIRE_PEERS=1` (set by `scripts/test.sh`) a missing peer fails.
//!   Without valgrind the tests run natively, with a note; `VQ_REQUIRE_VALGRIND=1` (set by
//!   `scripts/test.sh`) makes a missing valgrind a failure.
//!
//! Each file has its own `#[test]` below; `c_tests_without_their_own_test` builds and runs
//! every other `test_*.c` / `test_*.cpp` found in `c_tests/` at run time, so a new file is run
//! before anyone lists it here.

mod cbuild;

use cbuild::*;
use std::path::Path;
use std::process::Command;
use std::time::Instant;

/// The files with a `#[test]` of their own (the macro below); the others are run by
/// `c_tests_without_their_own_test`.
macro_rules! c_tests {
    ($($name:ident => $file:literal,)*) => {
        const LISTED: &[&str] = &[$($file),*];
        $(
            #[test]
            fn $name() {
                run_or_skip($file);
            }
        )*
    };
}

c_tests! {
    smoke_c => "test_smoke.c",
    study_c => "test_study.c",
    cgal_voronoi_cpp => "test_cgal_voronoi.cpp",
    cpp_wrapper_cpp => "test_cpp_wrapper.cpp",
    opencv_corners_edges_cpp => "test_opencv_corners_edges.cpp",
    opencv_imread_cpp => "test_opencv_imread.cpp",
    opencv_keypoints_cpp => "test_opencv_keypoints.cpp",
    opencv_ssim_cpp => "test_opencv_ssim.cpp",
    vlfeat_keypoints_cpp => "test_vlfeat_keypoints.cpp",
}

/// The OpenCV comparisons that valgrind slows beyond the CI budget, run natively (unless
/// `VQ_VALGRIND_ALL=1`); the library code they call is run under valgrind by the other tests.
/// Measured on the 2-core CI machine (valgrind 3.19, OpenCV 4.6), natively / under valgrind.
const NATIVE: &[(&str, &str)] = &[
    (
        "test_opencv_imread.cpp",
        "465 files decoded by OpenCV and by the library: 9.4 s natively (valgrind slows the \
         OpenCV comparisons 50 to 800 times); test_cpp_wrapper.cpp decodes a JPEG and a PNG \
         under valgrind",
    ),
    (
        "test_opencv_keypoints.cpp",
        "OpenCV's SIFT: 0.7 s natively, 600 s under valgrind",
    ),
    (
        "test_opencv_ssim.cpp",
        "OpenCV contrib's QualitySSIM: 1.0 s natively, 232 s under valgrind",
    ),
    (
        "test_vlfeat_keypoints.cpp",
        "VLFeat's and OpenCV's SIFT: 1.5 s natively, over 145 s under valgrind",
    ),
];

/// What happened to one test file.
enum Outcome {
    Passed,
    Skipped(String),
}

/// Builds and runs `c_tests/<file>`; `Err` holds the failure with the compiler's or the test's
/// output.
fn build_and_run(file: &str) -> Result<Outcome, String> {
    let stem = file.rsplit_once('.').map_or(file, |(s, _)| s);
    let lib = lib_dir();
    let dir = build_dir(stem, &lib);
    let peers = peers_of(file);
    let flags = match flags_of(&peers, &dir) {
        Ok(f) => f,
        Err(why) if env_flag("VQ_REQUIRE_PEERS") => {
            return Err(format!(
                "c_tests/{file} {why}, and VQ_REQUIRE_PEERS=1 makes a missing peer a failure \
                 (scripts/test.sh installs the packages)"
            ))
        }
        Err(why) => return Ok(Outcome::Skipped(why)),
    };
    let exe = dir.join(stem);
    let t = Instant::now();
    compile(&c_tests_dir().join(file), &exe, &dir, &lib, &flags)?;
    let build_s = t.elapsed().as_secs_f64();

    // CGAL's filtered predicates need the FPU rounding modes valgrind does not emulate.
    let valgrind = valgrind_installed();
    if !valgrind && env_flag("VQ_REQUIRE_VALGRIND") {
        return Err(
            "valgrind is not installed, and VQ_REQUIRE_VALGRIND=1 makes that a failure".into(),
        );
    }
    let exempt = NATIVE.iter().find(|(f, _)| *f == file).map(|(_, why)| *why);
    let cgal = peers.contains(&Peer::Cgal);
    let all = env_flag("VQ_VALGRIND_ALL");
    let under_valgrind = valgrind && !cgal && (exempt.is_none() || all);
    let mut run = if under_valgrind {
        cbuild::valgrind(&exe)
    } else {
        Command::new(&exe)
    };
    run.current_dir(ROOT);
    let t = Instant::now();
    let ran = run
        .output()
        .map_err(|e| format!("cannot run {}: {e}", shown(&run)))?;
    let run_s = t.elapsed().as_secs_f64();
    if !ran.status.success() {
        return Err(format!(
            "c_tests/{file} failed ({}{}):\n{}\n{}",
            ran.status,
            if ran.status.code() == Some(99) && under_valgrind {
                ", 99: valgrind found errors"
            } else {
                ""
            },
            shown(&run),
            output_text(&ran)
        ));
    }
    let how = if under_valgrind {
        "under valgrind".to_string()
    } else if !valgrind {
        "natively (valgrind is not installed)".to_string()
    } else if cgal {
        "natively (CGAL needs FPU rounding modes valgrind does not emulate)".to_string()
    } else {
        format!(
            "natively ({}; VQ_VALGRIND_ALL=1 runs it under valgrind)",
            exempt.unwrap_or_default()
        )
    };
    note(&format!(
        "c_tests/{file} passed {how}: built in {build_s:.1} s, ran in {run_s:.1} s"
    ));
    Ok(Outcome::Passed)
}

fn run_or_skip(file: &str) {
    assert!(
        c_tests_dir().join(file).is_file(),
        "c_tests/{file} is gone: remove it from the list in tests/c_api.rs"
    );
    match build_and_run(file) {
        Ok(Outcome::Passed) => {}
        Ok(Outcome::Skipped(why)) => note(&format!(
            "SKIPPED c_tests/{file}: {why} (VQ_REQUIRE_PEERS=1 makes this a failure)"
        )),
        Err(e) => panic!("{e}"),
    }
}

/// Every `c_tests/test_*.c` / `.cpp` without a test of its own above (a file added since):
/// built and run the same way, all of them, then the failures reported together.
#[test]
fn c_tests_without_their_own_test() {
    let all = discovered();
    let others: Vec<&String> = all
        .iter()
        .filter(|f| !LISTED.contains(&f.as_str()))
        .collect();
    note(&format!(
        "{} C/C++ test files in c_tests/: {} with a test of their own, {} run here{}",
        all.len(),
        all.len() - others.len(),
        others.len(),
        if others.is_empty() {
            String::new()
        } else {
            format!(
                " ({})",
                others
                    .iter()
                    .map(|s| s.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        }
    ));
    let mut failures = Vec::new();
    for f in others {
        match build_and_run(f) {
            Ok(Outcome::Passed) => {}
            Ok(Outcome::Skipped(why)) => note(&format!("SKIPPED c_tests/{f}: {why}")),
            Err(e) => failures.push(e),
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

/// The header compiles on its own and included twice, as C99 and as C++11 and C++17, with
/// strict warnings.
#[test]
fn header_compiles_as_c99_and_cpp() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("c_api")
        .join("header_check");
    std::fs::create_dir_all(&dir).unwrap();
    let src = dir.join("header_check.c");
    std::fs::write(
        &src,
        "#include \"voronoi_quality.h\"\n#include \"voronoi_quality.h\"\n\
         int main(void) { return VQ_STATUS_OK; }\n",
    )
    .unwrap();
    let warn = ["-Wall", "-Wextra", "-Wpedantic", "-Werror"];
    for (cpp, std) in [(false, "c99"), (true, "c++11"), (true, "c++17")] {
        let mut cmd = compiler(cpp).to_command();
        cmd.arg(format!("-std={std}"))
            .args(warn)
            .arg(format!("-I{ROOT}/include"))
            .arg("-fsyntax-only");
        if cpp {
            cmd.args(["-x", "c++"]);
        }
        cmd.arg(&src);
        let o = cmd.output().expect("run the compiler");
        assert!(o.status.success(), "{}\n{}", shown(&cmd), output_text(&o));
    }
}

#[test]
fn includes_and_peers_are_found() {
    let text = "#include <opencv2/core.hpp>\n  #  include \"vq_check.h\"\n#define X\n\
                #include<vl/sift.h>\n";
    assert_eq!(
        includes(text),
        ["opencv2/core.hpp", "vq_check.h", "vl/sift.h"]
    );
    // Through the local headers: vq_keypoint_match.hpp includes vq_opencv_common.hpp.
    assert!(peers_of("test_vlfeat_keypoints.cpp").contains(&Peer::OpenCv));
    assert!(peers_of("test_vlfeat_keypoints.cpp").contains(&Peer::VlFeat));
    assert!(peers_of("test_cgal_voronoi.cpp").contains(&Peer::Cgal));
    assert!(peers_of("test_smoke.c").is_empty());
}
