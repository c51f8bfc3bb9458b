//! The messages and exit statuses of `vq`: 0 success, 1 some work failed, 2 usage error; every
//! output path checked before any work; `--no-pictures` and the picture size limit.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn vq() -> Command {
    Command::new(env!("CARGO_BIN_EXE_vq"))
}

fn run(args: &[&str]) -> Output {
    vq().args(args).output().expect("run vq")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// A fresh folder for one test.
fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("cli_messages_{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const FACE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/data/astronaut_face_181x241.png"
);

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn help_lists_the_exit_statuses() {
    let want = "Exit status: 0 success; 1 some work failed";
    for args in [
        &["--help"][..],
        &["help"],
        &["help", "tessellate"],
        &["compare", "--help"],
    ] {
        let o = run(args);
        assert!(o.status.success(), "{args:?}");
        assert!(
            text(&o.stdout).contains(want),
            "vq {args:?}:\n{}",
            text(&o.stdout)
        );
        assert!(text(&o.stdout).contains("2 usage error"), "{args:?}");
    }
    let o = run(&["help", "study"]);
    let out = text(&o.stdout);
    assert!(
        out.contains("Exit status: 0 every image and generator ran; 1 some image or generator")
            && out.contains("2 usage error"),
        "{out}"
    );
    // The internal `vq generate` of scripts/install.sh is not offered.
    assert!(!text(&run(&["--help"]).stdout).contains("generate"));
}

#[test]
fn usage_errors_exit_2_and_failures_exit_1() {
    let d = scratch("status");
    // No sites, no domain: usage.
    assert_eq!(run(&["tessellate"]).status.code(), Some(2));
    let sites = d.join("sites.csv");
    std::fs::write(&sites, "1,1\n5,5\n99,99\n").unwrap();
    let o = run(&["tessellate", s(&sites)]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains("give the domain"));
    // A site outside the domain: the tessellation fails.
    let o = run(&["tessellate", s(&sites), "--image-size", "10x10"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    // An unknown option: clap's usage error.
    assert_eq!(run(&["study", "--no-such-option"]).status.code(), Some(2));
    // An unreadable image: the work failed.
    let o = run(&["compare", s(&d.join("missing.png")), FACE]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
}

#[test]
fn out_naming_a_file_says_what_to_do() {
    let d = scratch("out_file");
    let file = d.join("results.csv");
    std::fs::write(&file, "keep me\n").unwrap();
    let o = run(&["study", FACE, "--generators", "corner", "--out", s(&file)]);
    assert_eq!(o.status.code(), Some(2));
    let err = text(&o.stderr);
    assert!(
        err.contains("is a file, not a folder")
            && err.contains("--out names the folder the results are written to")
            && err.contains("choose another name or remove the file"),
        "{err}"
    );
    assert!(o.stdout.is_empty(), "work was done: {}", text(&o.stdout));
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "keep me\n");
    // A file on the way to the folder.
    let o = run(&[
        "study",
        FACE,
        "--generators",
        "corner",
        "--out",
        s(&file.join("sub")),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = text(&o.stderr);
    assert!(
        err.contains(&format!("{} is a file, not a folder", file.display())),
        "{err}"
    );
    assert!(o.stdout.is_empty());
}

#[test]
fn output_files_are_checked_before_any_work() {
    let d = scratch("outputs");
    let missing = d.join("no_such_folder");
    // vq compare --map in a missing folder: refused before the SSIM is printed.
    let o = run(&["compare", FACE, FACE, "--map", s(&missing.join("map.png"))]);
    assert_eq!(o.status.code(), Some(2));
    let err = text(&o.stderr);
    assert!(err.contains("does not exist (create it first)"), "{err}");
    assert!(o.stdout.is_empty(), "{}", text(&o.stdout));
    // --map naming a folder.
    let o = run(&["compare", FACE, FACE, "--map", s(&d)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("is a folder; --map names a file"));
    assert!(o.stdout.is_empty());
    // vq tessellate --cells: the same, before the tessellation is printed.
    let o = run(&[
        "tessellate",
        "--random",
        "100",
        "--cells",
        s(&missing.join("cells.csv")),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("--cells"), "{}", text(&o.stderr));
    assert!(o.stdout.is_empty(), "{}", text(&o.stdout));
    let blocker = d.join("a_file");
    std::fs::write(&blocker, "").unwrap();
    let o = run(&[
        "tessellate",
        "--random",
        "100",
        "--cells",
        s(&blocker.join("cells.csv")),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("is a file, not a folder"),
        "{}",
        text(&o.stderr)
    );
    // The checks leave nothing behind, and a writable path works.
    assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
    let map = d.join("map.png");
    let o = run(&["compare", FACE, FACE, "--map", s(&map)]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(map.is_file());
}

fn strip_png(path: &Path, w: u32, h: u32) {
    let img = image::GrayImage::from_fn(w, h, |x, y| {
        image::Luma([((x * 37 + y * 11 + (y / 7) * 50) % 256) as u8])
    });
    img.save(path).unwrap();
}

fn files_with(dir: &Path, suffix: &str) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                todo.push(p);
            } else if p.to_string_lossy().ends_with(suffix) {
                out.push(p);
            }
        }
    }
    out
}

#[test]
fn no_pictures_draws_nothing_and_says_so() {
    let d = scratch("nopic");
    // A 14x4096 strip: at the usual enlargement its picture would be 151552 pixels high.
    let strip = d.join("strip_14x4096.png");
    strip_png(&strip, 14, 4096);
    let out = d.join("out");
    let o = run(&["study", s(&strip), "--out", s(&out), "--no-pictures"]);
    assert!(
        o.status.success(),
        "{}\n{}",
        text(&o.stdout),
        text(&o.stderr)
    );
    let stdout = text(&o.stdout);
    let wrote = stdout.lines().last().unwrap();
    assert!(
        wrote.starts_with("wrote ") && wrote.ends_with(", the cells CSVs)"),
        "{wrote}"
    );
    assert!(!stdout.contains("pictures"), "{stdout}");
    assert!(files_with(&out, ".png").is_empty() && files_with(&out, ".svg").is_empty());
    assert_eq!(files_with(&out, "_cells.csv").len(), 8);
    let o = run(&[
        "study",
        FACE,
        "--generators",
        "corner",
        "--out",
        s(&d.join("with")),
    ]);
    assert!(o.status.success());
    assert!(text(&o.stdout).contains(", the cells CSVs and the pictures of each tessellation)"));
}

#[test]
fn tall_images_get_smaller_pictures() {
    let d = scratch("tall");
    // The strip's picture is drawn at scale 8 (32768 pixels high), not refused. (An image too
    // large to draw even at scale 1 gets a note instead of pictures, but the decoder's limits,
    // 16384 pixels per side, refuse such images first.)
    let strip = d.join("strip_14x4096.png");
    strip_png(&strip, 14, 4096);
    let out = d.join("strip");
    let o = run(&[
        "study",
        s(&strip),
        "--generators",
        "corner",
        "--centroidal",
        "0",
        "--out",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let overlay = out.join("strip_14x4096/corner_plain_overlay.png");
    let (w, h) = image::image_dimensions(&overlay).unwrap();
    assert_eq!((w, h), (14 * 8, 4096 * 8));
}

#[test]
fn a_closed_pipe_ends_vq_quietly() {
    // `vq tessellate --random 200000 --cells /dev/stdout | head -n 1`: the reader goes away
    // after one line of megabytes (more than a pipe holds), so vq's later writes fail.
    use std::io::{BufRead, BufReader};
    use std::process::Stdio;
    let mut child = vq()
        .args(["tessellate", "--random", "200000", "--cells", "/dev/stdout"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run vq");
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let err = text(&out.stderr);
    assert!(!first.is_empty());
    // Ended by SIGPIPE, as `head` expects of a Unix tool: no message, no panic.
    use std::os::unix::process::ExitStatusExt;
    assert_eq!(out.status.signal(), Some(13), "{:?}: {err}", out.status);
    assert!(err.is_empty(), "{err}");
}

#[test]
fn generators_are_checked_by_name_and_generate_names_itself() {
    let out = run(&["study", "--generators", "corner,bogus"]);
    assert_eq!(out.status.code(), Some(2));
    let e = text(&out.stderr);
    assert!(
        e.contains("bogus") && e.contains("possible values: corner"),
        "{e}"
    );
    // Names are case-insensitive.
    let out = run(&["study", FACE, "--generators", "Corner", "--centroidal", "0"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let out = run(&["generate", "--help"]);
    assert!(text(&out.stdout).contains("Usage: vq generate <COMMAND>"));
}
