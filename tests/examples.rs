//! The README's examples: each C, C++ and shell snippet of the README is a file of `examples/`
//! that the README quotes verbatim (after a `<!-- example: examples/FILE -->` line), and each is
//! built and run here (the C ones under valgrind when it is installed), against the library
//! cargo just built (see tests/cbuild). Every `examples/*.c` and `*.cpp` compiles.

mod cbuild;

use cbuild::*;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn readme() -> String {
    std::fs::read_to_string(Path::new(ROOT).join("README.md")).expect("README.md")
}

/// The fenced block right after the line `marker` in the README (its language tag dropped).
fn block_after(readme: &str, marker: &str) -> Option<String> {
    let start = readme.find(marker)? + marker.len();
    let rest = readme[start..].strip_prefix('\n')?;
    let fence_end = rest.find('\n')?;
    if !rest.starts_with("```") {
        return None;
    }
    let body = &rest[fence_end + 1..];
    let end = body.find("\n```")?;
    Some(body[..end + 1].to_string())
}

/// The files the README quotes, from its `<!-- example: ... -->` lines.
fn quoted(readme: &str) -> Vec<String> {
    readme
        .lines()
        .filter_map(|l| {
            l.strip_prefix("<!-- example: ")
                .and_then(|r| r.strip_suffix(" -->"))
                .map(String::from)
        })
        .collect()
}

#[test]
fn readme_quotes_every_example_verbatim() {
    let readme = readme();
    let files = quoted(&readme);
    for f in [
        "examples/quickstart.c",
        "examples/study.c",
        "examples/opencv_quickstart.cpp",
        "examples/sweep.sh",
    ] {
        assert!(files.iter().any(|q| q == f), "README.md does not quote {f}");
    }
    for f in &files {
        let marker = format!("<!-- example: {f} -->");
        let block = block_after(&readme, &marker)
            .unwrap_or_else(|| panic!("no fenced block right after {marker}"));
        let file =
            std::fs::read_to_string(Path::new(ROOT).join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert_eq!(
            block, file,
            "the README's block after {marker} differs from {f}"
        );
    }
    // Every C or C++ block of the README is one of them (no fragment left unquoted).
    let lines: Vec<&str> = readme.lines().collect();
    let mut n = 0;
    for (i, l) in lines.iter().enumerate() {
        if *l == "```c" || *l == "```cpp" {
            let before = if i > 0 { lines[i - 1] } else { "" };
            assert!(
                before.starts_with("<!-- example: "),
                "the C/C++ block at line {} of the README is not an example file",
                i + 1
            );
            n += 1;
        }
    }
    assert!(n >= 3, "{n} C/C++ blocks");
}

/// A build folder, the library folder and the flags for an example, or `None` (with a note)
/// when a peer is missing and not required.
fn prepare(file: &str, tag: &str) -> Option<(PathBuf, PathBuf, Flags)> {
    let lib = lib_dir();
    let stem = Path::new(file).file_stem().unwrap().to_string_lossy();
    let dir = build_dir(&format!("{tag}_{stem}"), &lib);
    let peers = peers_in(&Path::new(ROOT).join("examples"), file);
    match flags_of(&peers, &dir) {
        Ok(f) => Some((dir, lib, f)),
        Err(why) if env_flag("VQ_REQUIRE_PEERS") => {
            panic!("examples/{file} {why}, and VQ_REQUIRE_PEERS=1 makes that a failure")
        }
        Err(why) => {
            note(&format!("SKIPPED examples/{file}: {why}"));
            None
        }
    }
}

/// Builds `examples/<file>`; its executable, or `None` when skipped.
fn build(file: &str) -> Option<PathBuf> {
    build_as(file, "example")
}

/// [`build`] into a folder of its own per `tag`: nextest runs the tests in parallel processes,
/// and a test that rebuilt the executable another one is running would fail ("Text file
/// busy").
fn build_as(file: &str, tag: &str) -> Option<PathBuf> {
    let (dir, lib, flags) = prepare(file, tag)?;
    let stem = Path::new(file)
        .file_stem()
        .unwrap()
        .to_string_lossy()
        .into_owned();
    let exe = dir.join(stem);
    compile(
        &Path::new(ROOT).join("examples").join(file),
        &exe,
        &dir,
        &lib,
        &flags,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    Some(exe)
}

/// Runs `exe args` from the repository root, under valgrind when `checked` and installed.
fn run(exe: &Path, args: &[&str], checked: bool) -> Output {
    let mut cmd = if checked && valgrind_installed() {
        valgrind(exe)
    } else {
        Command::new(exe)
    };
    cmd.args(args).current_dir(ROOT);
    cmd.output().expect("run the example")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn every_example_compiles() {
    let mut n = 0;
    for e in std::fs::read_dir(Path::new(ROOT).join("examples")).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        if (name.ends_with(".c") || name.ends_with(".cpp"))
            && build_as(&name, "compile_only").is_some()
        {
            n += 1;
        }
    }
    note(&format!("{n} examples compiled"));
    assert!(n >= 5 || !env_flag("VQ_REQUIRE_PEERS"), "{n} examples");
}

#[test]
fn quickstart_c() {
    let Some(exe) = build("quickstart.c") else {
        return;
    };
    let o = run(&exe, &[], true);
    assert!(o.status.success(), "{}", output_text(&o));
    let out = stdout(&o);
    let mut lines = out.lines();
    let first = lines.next().unwrap_or_default();
    assert!(
        first.starts_with("q_all = ") && first.ends_with(" over 5 cells"),
        "{out}"
    );
    let q: f64 = first["q_all = ".len()..first.len() - " over 5 cells".len()]
        .parse()
        .unwrap();
    assert!(q > 0.3 && q < 1.0, "{q}");
    let cells: Vec<&str> = lines.collect();
    assert_eq!(cells.len(), 5, "{out}");
    for (c, l) in cells.iter().enumerate() {
        assert!(l.starts_with(&format!("cell {c}: ")), "{l}");
    }
}

#[test]
fn study_c() {
    let Some(exe) = build("study.c") else {
        return;
    };
    let o = run(&exe, &[], true);
    assert!(o.status.success(), "{}", output_text(&o));
    let out = stdout(&o);
    let rows: Vec<&str> = out.lines().collect();
    assert_eq!(rows.len(), 8, "{out}");
    for (i, g) in ["corner", "edge", "dominant", "keypoint"]
        .iter()
        .enumerate()
    {
        for (j, kind) in ["sites", "centroid"].iter().enumerate() {
            let r = rows[2 * i + j];
            assert!(r.starts_with(&format!("{g:<8} {kind:<8}")), "{r}");
            assert!(r.contains(" q_all 0.") && r.contains(" interior 0."), "{r}");
        }
    }
    // Another image, and the error path (which frees what it holds: valgrind checks).
    let o = run(&exe, &["tests/data/coins.png"], true);
    assert!(o.status.success(), "{}", output_text(&o));
    assert_eq!(stdout(&o).lines().count(), 8);
    let o = run(&exe, &["tests/data/missing.png"], true);
    assert_eq!(o.status.code(), Some(1), "{}", output_text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("tests/data/missing.png: VQ_STATUS_IO"),
        "{err}"
    );
    let o = run(&exe, &["README.md"], true);
    assert_eq!(o.status.code(), Some(1), "{}", output_text(&o));
}

/// A binary PGM of `w x h` pixels (a gradient with a bright square).
fn pgm(path: &Path, w: usize, h: usize) {
    let mut b = format!("P5\n{w} {h}\n255\n").into_bytes();
    for y in 0..h {
        for x in 0..w {
            let square = x > w / 4 && x < w / 2 && y > h / 4 && y < h / 2;
            b.push(if square {
                250
            } else {
                ((x * 7 + y * 3) % 120) as u8
            });
        }
    }
    std::fs::write(path, b).unwrap();
}

#[test]
fn opencv_quickstart_cpp() {
    let Some(exe) = build("opencv_quickstart.cpp") else {
        return;
    };
    let o = run(&exe, &[], false);
    assert!(o.status.success(), "{}", output_text(&o));
    let out = stdout(&o);
    assert!(
        out.starts_with("181x241: ")
            && out.contains(" corners, q_all 0.")
            && out.contains("Harris 181x241"),
        "{out}"
    );
    // Images smaller than any fixed ROI: the quarter is derived from the size.
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("example_images");
    std::fs::create_dir_all(&dir).unwrap();
    for (w, h) in [(40, 30), (23, 17), (160, 120)] {
        let p = dir.join(format!("small_{w}x{h}.pgm"));
        pgm(&p, w, h);
        let o = run(&exe, &[p.to_str().unwrap()], false);
        assert!(o.status.success(), "{w}x{h}: {}", output_text(&o));
        assert!(
            stdout(&o).starts_with(&format!("{w}x{h}: ")),
            "{}",
            stdout(&o)
        );
    }
    let o = run(&exe, &["tests/data/missing.png"], false);
    assert_eq!(o.status.code(), Some(1), "{}", output_text(&o));
}

/// The README's sweep runs as quoted, and prints the README's table across the images.
#[test]
fn sweep_sh() {
    let readme = readme();
    let want = block_after(&readme, "<!-- output: examples/sweep.sh -->")
        .expect("the README shows the output of examples/sweep.sh");
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("example_sweep");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::os::unix::fs::symlink(Path::new(ROOT).join("tests"), dir.join("tests")).unwrap();
    let bin = Path::new(env!("CARGO_BIN_EXE_vq")).parent().unwrap();
    let path = format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let o = Command::new("sh")
        .arg(Path::new(ROOT).join("examples/sweep.sh"))
        .current_dir(&dir)
        .env("PATH", path)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", output_text(&o));
    let out = stdout(&o);
    let across = out
        .find("across 4 images")
        .map(|i| &out[i..])
        .unwrap_or_else(|| panic!("{out}"));
    let got: String = across
        .lines()
        .take_while(|l| !l.is_empty())
        .map(|l| format!("{l}\n"))
        .collect();
    assert_eq!(got, want, "the README's table differs from the run");
    assert!(dir.join("sweep/summary.csv").is_file());
    std::fs::remove_dir_all(&dir).ok();
}
