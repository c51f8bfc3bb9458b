//! Compiling C and C++ against the library cargo just built, with the `cc` crate: shared by
//! tests/c_api.rs (the C/C++ tests of c_tests/) and tests/examples.rs (the README's examples).
#![allow(dead_code)]

use std::collections::BTreeSet;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// Compiler flags and linker flags.
pub type Flags = (Vec<String>, Vec<String>);

/// Writes straight to the terminal's stderr: the test harness captures `println!`, and a skip
/// or a note must be seen even when the test passes.
pub fn note(msg: &str) {
    let _ = writeln!(std::io::stderr(), "c_api: {msg}");
}

pub fn env_flag(name: &str) -> bool {
    std::env::var(name).is_ok_and(|v| v == "1")
}

pub fn c_tests_dir() -> PathBuf {
    Path::new(ROOT).join("c_tests")
}

/// `c_tests/test_*.c` and `test_*.cpp`, sorted.
pub fn discovered() -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(c_tests_dir())
        .expect("c_tests/ is readable")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("test_") && (n.ends_with(".c") || n.ends_with(".cpp")))
        .collect();
    v.sort();
    v
}

/// A library the tests can be built against: OpenCV, CGAL, VLFeat, or the codecs OpenCV reads
/// files with (libjpeg, libpng: the file-decoding test writes its corpus with them).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Peer {
    OpenCv,
    Cgal,
    VlFeat,
    LibJpeg,
    LibPng,
}

impl Peer {
    pub const ALL: [Peer; 5] = [
        Peer::OpenCv,
        Peer::Cgal,
        Peer::VlFeat,
        Peer::LibJpeg,
        Peer::LibPng,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Peer::OpenCv => "OpenCV 4 (pkg-config opencv4)",
            Peer::Cgal => "CGAL with GMP and MPFR",
            Peer::VlFeat => "VLFeat",
            Peer::LibJpeg => "libjpeg (libjpeg-turbo)",
            Peer::LibPng => "libpng (pkg-config libpng)",
        }
    }

    pub fn debian(self) -> &'static str {
        match self {
            Peer::OpenCv => "libopencv-dev",
            Peer::Cgal => "libcgal-dev libgmp-dev libmpfr-dev",
            Peer::VlFeat => "libvlfeat-dev",
            Peer::LibJpeg => "libjpeg62-turbo-dev",
            Peer::LibPng => "libpng-dev",
        }
    }

    /// The include prefix that marks a test as needing this peer.
    pub fn include_prefix(self) -> &'static str {
        match self {
            Peer::OpenCv => "opencv2/",
            Peer::Cgal => "CGAL/",
            Peer::VlFeat => "vl/",
            Peer::LibJpeg => "jpeglib.h",
            Peer::LibPng => "png.h",
        }
    }
}

/// The `#include` targets of a source (`<x>` and `"x"`).
pub fn includes(text: &str) -> Vec<String> {
    text.lines()
        .filter_map(|l| {
            let l = l.trim_start().strip_prefix('#')?.trim_start();
            let rest = l.strip_prefix("include")?.trim();
            let (open, close) = match rest.chars().next()? {
                '<' => ('<', '>'),
                '"' => ('"', '"'),
                _ => return None,
            };
            let rest = rest.strip_prefix(open)?;
            Some(rest[..rest.find(close)?].to_string())
        })
        .collect()
}

/// The peers a test needs: from its includes and those of the `c_tests/` headers it includes.
pub fn peers_of(file: &str) -> BTreeSet<Peer> {
    peers_in(&c_tests_dir(), file)
}

/// The peers `dir/file` needs: from its includes and those of the local headers of `dir` it
/// includes.
pub fn peers_in(dir: &Path, file: &str) -> BTreeSet<Peer> {
    let mut peers = BTreeSet::new();
    let mut seen = BTreeSet::new();
    let mut todo = vec![file.to_string()];
    while let Some(f) = todo.pop() {
        if !seen.insert(f.clone()) {
            continue;
        }
        let Ok(text) = std::fs::read_to_string(dir.join(&f)) else {
            continue;
        };
        for inc in includes(&text) {
            for p in Peer::ALL {
                if inc.starts_with(p.include_prefix()) {
                    peers.insert(p);
                }
            }
            if dir.join(&inc).is_file() {
                todo.push(inc);
            }
        }
    }
    peers
}

/// The flags of `peers`, or why some are missing (with their Debian packages).
pub fn flags_of(peers: &BTreeSet<Peer>, dir: &Path) -> Result<(Vec<String>, Vec<String>), String> {
    let mut cflags = Vec::new();
    let mut libs = Vec::new();
    let mut missing = Vec::new();
    for &p in peers {
        match peer_flags(p, dir) {
            Ok((c, l)) => {
                cflags.extend(c);
                libs.extend(l);
            }
            Err(why) => missing.push(format!(
                "{} ({why}; Debian: apt-get install {})",
                p.name(),
                p.debian()
            )),
        }
    }
    if missing.is_empty() {
        Ok((cflags, libs))
    } else {
        Err(format!("needs {}", missing.join(", ")))
    }
}

/// Compiles `src` into `exe` as the Makefile did: C99 with `-Wall -Wextra -Wpedantic -Werror
/// -O2 -g`, C++17 with `-Wall -Wextra -O2 -DNDEBUG -DCGAL_NDEBUG`; `-I include`, the peers'
/// flags, linked with `-lvoronoi_quality -lm` from `lib` (rpath: `build/lib`, where
/// [`build_dir`] put the soname link).
pub fn compile(
    src: &Path,
    exe: &Path,
    build: &Path,
    lib: &Path,
    flags: &Flags,
) -> Result<(), String> {
    let cpp = src.extension().is_some_and(|e| e == "cpp");
    let mut cmd = compiler(cpp).to_command();
    if cpp {
        cmd.args([
            "-std=c++17",
            "-Wall",
            "-Wextra",
            "-DNDEBUG",
            "-DCGAL_NDEBUG",
        ]);
    } else {
        cmd.args(["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror"]);
    }
    cmd.arg(format!("-I{ROOT}/include"))
        .args(&flags.0)
        .arg(src)
        .arg("-o")
        .arg(exe)
        .arg(format!("-L{}", lib.display()))
        .arg(format!("-Wl,-rpath,{}", build.join("lib").display()))
        .args(["-lvoronoi_quality", "-lm"])
        .args(&flags.1);
    if cpp {
        cmd.arg("-lpthread");
    }
    let built = cmd
        .output()
        .map_err(|e| format!("cannot run {}: {e}", shown(&cmd)))?;
    if built.status.success() {
        Ok(())
    } else {
        Err(format!(
            "{} does not compile ({}):\n{}\n{}",
            src.display(),
            built.status,
            shown(&cmd),
            output_text(&built)
        ))
    }
}

/// The valgrind command of the C tests: every error, and definite or indirect leaks, give exit
/// status 99.
pub fn valgrind(exe: &Path) -> Command {
    let mut c = Command::new("valgrind");
    c.args([
        "--quiet",
        "--error-exitcode=99",
        "--leak-check=full",
        "--errors-for-leak-kinds=definite,indirect",
        "--show-possibly-lost=no",
    ]);
    c.arg(exe);
    c
}

pub fn target_triple() -> String {
    std::env::var("TARGET").unwrap_or_else(|_| {
        format!(
            "{}-unknown-{}-gnu",
            std::env::consts::ARCH,
            std::env::consts::OS
        )
    })
}

/// The compiler `cc` chooses, with its default flags for `-O2` (and `-g` for C).
pub fn compiler(cpp: bool) -> cc::Tool {
    let target = target_triple();
    cc::Build::new()
        .cargo_metadata(false)
        .cargo_warnings(false)
        .emit_rerun_if_env_changed(false)
        .inherit_rustflags(false)
        .target(&target)
        .host(&target)
        .opt_level(2)
        .debug(!cpp)
        .cpp(cpp)
        .warnings(false)
        .extra_warnings(false)
        .try_get_compiler()
        .unwrap_or_else(|e| {
            panic!(
                "cc finds no {} compiler: {e}",
                if cpp { "C++" } else { "C" }
            )
        })
}

pub fn pkg_config(args: &[&str]) -> Option<Vec<String>> {
    let out = Command::new("pkg-config").args(args).output().ok()?;
    out.status.success().then(|| {
        String::from_utf8_lossy(&out.stdout)
            .split_whitespace()
            .map(String::from)
            .collect()
    })
}

/// Whether the C++ compiler preprocesses these headers (the peer's development package is
/// installed).
pub fn headers_found(headers: &[&str], dir: &Path) -> bool {
    let probe = dir.join(format!("probe_{}.cpp", headers[0].replace(['/', '.'], "_")));
    let text: String = headers
        .iter()
        .map(|h| format!("#include <{h}>\n"))
        .collect();
    std::fs::write(&probe, text).expect("write the probe");
    compiler(true)
        .to_command()
        .arg("-E")
        .arg(&probe)
        .arg("-o")
        .arg(dir.join("probe.i"))
        .output()
        .is_ok_and(|o| o.status.success())
}

/// Why a peer is unusable, or its compiler and linker flags.
pub fn peer_flags(p: Peer, dir: &Path) -> Result<Flags, String> {
    match p {
        Peer::OpenCv => pkg_config_flags("opencv4"),
        Peer::Cgal => {
            if headers_found(&["CGAL/version.h", "gmp.h", "mpfr.h"], dir) {
                Ok((vec![], vec!["-lgmp".into(), "-lmpfr".into()]))
            } else {
                Err("the headers CGAL/version.h, gmp.h, mpfr.h are not found".into())
            }
        }
        Peer::VlFeat => {
            if headers_found(&["vl/sift.h"], dir) {
                Ok((vec![], vec!["-lvl".into()]))
            } else {
                Err("the header vl/sift.h is not found".into())
            }
        }
        Peer::LibJpeg => {
            if headers_found(&["stdio.h", "jpeglib.h"], dir) {
                Ok((vec![], vec!["-ljpeg".into()]))
            } else {
                Err("the header jpeglib.h is not found".into())
            }
        }
        Peer::LibPng => pkg_config_flags("libpng"),
    }
}

/// `pkg-config --cflags` and `--libs` of `package`.
fn pkg_config_flags(package: &str) -> Result<Flags, String> {
    match (
        pkg_config(&["--cflags", package]),
        pkg_config(&["--libs", package]),
    ) {
        (Some(c), Some(l)) => Ok((c, l)),
        _ => Err(format!("`pkg-config --cflags --libs {package}` fails")),
    }
}

/// `target/<profile>/deps/`, the folder of this test executable, where cargo just built the
/// library: rustc writes every crate type of the lib target (`rlib`, `cdylib`, `staticlib`) in
/// one run there, and the tests link that `rlib`. (Cargo copies them up to `target/<profile>/`
/// only when the lib itself is a target of the command, as for `cargo build`, not for
/// `cargo test`: the copy there may be stale.) A `.so` older than the `rlib` is refused.
pub fn lib_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("the test executable");
    let dir = exe.parent().expect("a folder").to_path_buf();
    let so = dir.join("libvoronoi_quality.so");
    let rlib = dir.join("libvoronoi_quality.rlib");
    let mtime = |p: &Path| {
        std::fs::metadata(p)
            .and_then(|m| m.modified())
            .unwrap_or_else(|e| panic!("{}: {e} (cargo builds it with the tests)", p.display()))
    };
    let (so_t, rlib_t) = (mtime(&so), mtime(&rlib));
    assert!(
        so_t + std::time::Duration::from_secs(5) >= rlib_t,
        "{} is older than {}: not the library cargo just built",
        so.display(),
        rlib.display()
    );
    dir
}

pub fn major_version() -> &'static str {
    env!("CARGO_PKG_VERSION_MAJOR")
}

/// A fresh build folder for one test, with the soname link of the library in `lib/`.
pub fn build_dir(name: &str, lib: &Path) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("c_api")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    let so_dir = dir.join("lib");
    std::fs::create_dir_all(&so_dir).expect("create the build folder");
    std::os::unix::fs::symlink(
        lib.join("libvoronoi_quality.so"),
        so_dir.join(format!("libvoronoi_quality.so.{}", major_version())),
    )
    .expect("link the soname");
    dir
}

pub fn shown(cmd: &Command) -> String {
    let mut s = cmd.get_program().to_string_lossy().into_owned();
    for a in cmd.get_args() {
        s.push(' ');
        s.push_str(&a.to_string_lossy());
    }
    s
}

pub fn output_text(o: &Output) -> String {
    format!(
        "--- stdout ---\n{}--- stderr ---\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

pub fn valgrind_installed() -> bool {
    Command::new("valgrind")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}
