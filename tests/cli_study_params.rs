//! End-to-end tests of `vq study` as a controlled experiment: parameters (`--set`, study
//! files, `--print-config`), sweeps, provenance and reproducibility, batches that never abort,
//! `--out` safety, and the user's own sites.

mod common;

use common::csv_fields as fields;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn vq(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vq"))
        .args(args)
        .output()
        .unwrap()
}

fn ok(args: &[&str]) -> String {
    let out = vq(args);
    assert_eq!(
        out.status.code(),
        Some(0),
        "vq {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// Runs and expects exit status `code`; returns stderr.
fn fails(code: i32, args: &[&str]) -> String {
    let out = vq(args);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(code), "vq {args:?}: {err}");
    err
}

fn data(name: &str) -> String {
    format!("{}/tests/data/{name}", env!("CARGO_MANIFEST_DIR"))
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vq_params_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// summary.csv as a header and rows of fields.
fn summary(dir: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(dir.join("summary.csv")).unwrap();
    let mut lines = text.lines();
    let head = fields(lines.next().unwrap());
    (head, lines.map(fields).collect())
}

fn col(head: &[String], name: &str) -> usize {
    head.iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {head:?}"))
}

#[test]
fn print_config_is_the_documented_default_file_and_reads_back() {
    let text = ok(&["study", "--print-config"]);
    let t: toml::Table = text.parse().unwrap();
    assert_eq!(t["edge"]["low"].as_float(), Some(50.0));
    assert_eq!(t["dominant"]["a"].as_integer(), Some(10));
    assert_eq!(t["lloyd"]["density"].as_str(), Some("intensity"));
    assert_eq!(
        t["study"]["generators"].as_array().unwrap().len(),
        4,
        "the paper's generators"
    );
    // Documented: a comment above every key.
    let lines: Vec<&str> = text.lines().collect();
    let mut keys = 0;
    let mut section = "";
    for (i, l) in lines.iter().enumerate() {
        if l.starts_with('[') {
            section = l;
        }
        if l.is_empty() || l.starts_with('#') || l.starts_with('[') || section == "[study]" {
            continue;
        }
        // Every key: its documentation, then what it accepts and its default.
        keys += 1;
        assert!(
            lines[i - 1].starts_with("# ") && lines[i - 1].contains("; default "),
            "{l}"
        );
        assert!(lines[i - 2].starts_with("# "), "{l}");
    }
    assert_eq!(keys, voronoi_quality::study::PARAMS.len(), "{keys} keys");
    assert!(text.contains("# First Canny hysteresis threshold"));
    // --set and --sweep show in the printed file, which reads back.
    let dir = temp("print");
    let changed = ok(&[
        "study",
        "--set",
        "edge.low=30",
        "--set",
        "dominant.a=20",
        "--sweep",
        "corner.min_distance=1,5",
        "--centroidal",
        "0,2",
        "--print-config",
    ]);
    assert!(changed.contains("\nlow = 30.0\n") && changed.contains("\na = 20\n"));
    assert!(changed.contains("corner.min_distance = [1.0, 5.0]"));
    assert!(changed.contains("\nsteps = [0, 2]\n"));
    let f = dir.join("study.toml");
    std::fs::write(&f, &changed).unwrap();
    assert_eq!(ok(&["study", "--config", s(&f), "--print-config"]), changed);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn unknown_names_and_bad_values_are_usage_errors() {
    let e = fails(2, &["study", "--set", "edge.lowest=3"]);
    assert!(
        e.contains("unknown parameter `edge.lowest`") && e.contains("edge.low"),
        "{e}"
    );
    let e = fails(2, &["study", "--set", "bogus=3"]);
    assert!(
        e.contains("corner.max_corners") && e.contains("lloyd.floor"),
        "{e}"
    );
    for (set, expect) in [
        ("corner.use_harris=maybe", "true or false"),
        ("corner.max_corners=-1", "integer"),
        ("corner.gradient_size=4", "one of 3, 5, 7"),
        ("edge.low=nan", "not finite"),
        ("edge.high=x", "not a number"),
        ("keypoint.sigma=40", "<= 32"),
        ("lloyd.density=bright", "intensity, inverted, uniform"),
        ("lloyd.steps=1,x", "integer"),
        ("dominant.a=300", "from 0 to 255"),
        ("edge.low", "NAME=VALUE"),
    ] {
        let e = fails(2, &["study", "--set", set]);
        assert!(e.contains(expect), "--set {set}: {e}");
    }
    let e = fails(2, &["study", "--centroidal", "-1"]);
    assert!(
        e.contains("non-negative integer") && !e.contains("'-- -1'"),
        "{e}"
    );
    let e = fails(2, &["study", "--sweep", "edge.low=1,x"]);
    assert!(e.contains("edge.low") && e.contains("`x`"), "{e}");
    let e = fails(2, &["study", "--sweep", "lloyd.steps=1,2"]);
    assert!(e.contains("--centroidal"), "{e}");
    let e = fails(2, &["study", "--generators", "corner,bogus"]);
    assert!(e.contains("bogus") && e.contains("poisson"), "{e}");
    let dir = temp("badconfig");
    let f = dir.join("bad.toml");
    std::fs::write(&f, "[edge]\nlowest = 3\n").unwrap();
    let e = fails(2, &["study", "--config", s(&f)]);
    assert!(e.contains("bad.toml") && e.contains("edge.low"), "{e}");
    let e = fails(2, &["study", "--config", s(&dir.join("missing.toml"))]);
    assert!(e.contains("missing.toml"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_parameter_changes_the_rows_and_is_recorded() {
    let dir = temp("set");
    let face = data("astronaut_face_181x241.png");
    let (a, b) = (dir.join("a"), dir.join("b"));
    ok(&[
        "study",
        &face,
        "--generators",
        "corner",
        "--centroidal",
        "0",
        "--out",
        s(&a),
    ]);
    ok(&[
        "study",
        &face,
        "--generators",
        "corner",
        "--centroidal",
        "0",
        "--set",
        "corner.min_distance=10",
        "--out",
        s(&b),
    ]);
    let (head, ra) = summary(&a);
    let (_, rb) = summary(&b);
    let sites = col(&head, "sites");
    let na: usize = ra[0][sites].parse().unwrap();
    let nb: usize = rb[0][sites].parse().unwrap();
    assert!(nb < na / 2, "{na} corners at distance 1, {nb} at 10");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(b.join("summary.json")).unwrap()).unwrap();
    assert_eq!(json["rows"][0]["params"]["corner.min_distance"], 10.0);
    assert_eq!(json["config"]["params"]["corner"]["min_distance"], 10.0);
    let config = std::fs::read_to_string(b.join("config.toml")).unwrap();
    assert!(config.contains("\nmin_distance = 10.0\n"), "{config}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_sweep_gives_the_rows_of_separate_runs_and_reruns_byte_for_byte() {
    let dir = temp("sweep");
    let face = data("astronaut_face_181x241.png");
    let coins = data("coins.png");
    let out = dir.join("sweep");
    let text = ok(&[
        "study",
        &face,
        &coins,
        "--generators",
        "corner,edge,dominant,keypoint",
        "--sweep",
        "corner.min_distance=1,10",
        "--sweep",
        "edge.low=30,50",
        "--centroidal",
        "0,1,3",
        "--no-pictures",
        "--out",
        s(&out),
    ]);
    assert!(
        text.contains("corner.min_distance") && text.contains("95% CI"),
        "{text}"
    );
    assert!(text.contains("the paper's ordering"), "{text}");
    let (head, rows) = summary(&out);
    let (cd, el) = (col(&head, "corner.min_distance"), col(&head, "edge.low"));
    assert_eq!(cd, 2, "the swept columns follow the generator");
    // 2 images x 4 generators x 4 points x 3 Lloyd counts.
    assert_eq!(rows.len(), 2 * 4 * 4 * 3);
    let steps = col(&head, "centroidal_steps");
    let counts: std::collections::BTreeSet<&str> = rows.iter().map(|r| r[steps].as_str()).collect();
    assert_eq!(counts.into_iter().collect::<Vec<_>>(), ["0", "1", "3"]);
    // Each point's rows are those of a run with --set.
    for (d, l) in [("1", "30"), ("10", "50")] {
        let single = dir.join(format!("single_{d}_{l}"));
        ok(&[
            "study",
            &face,
            &coins,
            "--generators",
            "corner,edge,dominant,keypoint",
            "--set",
            &format!("corner.min_distance={d}"),
            "--set",
            &format!("edge.low={l}"),
            "--centroidal",
            "0,1,3",
            "--no-pictures",
            "--out",
            s(&single),
        ]);
        let (_, alone) = summary(&single);
        let mine: Vec<Vec<String>> = rows
            .iter()
            .filter(|r| r[cd] == d && r[el] == l)
            .map(|r| {
                let mut r = r.clone();
                r.remove(el);
                r.remove(cd);
                r
            })
            .collect();
        assert_eq!(mine, alone, "point {d}/{l}");
    }
    // The written configuration reproduces summary.csv byte for byte.
    let again = dir.join("again");
    ok(&[
        "study",
        &face,
        &coins,
        "--config",
        s(&out.join("config.toml")),
        "--no-pictures",
        "--out",
        s(&again),
    ]);
    assert_eq!(
        std::fs::read(out.join("summary.csv")).unwrap(),
        std::fs::read(again.join("summary.csv")).unwrap()
    );
    // Provenance: run.json names every image with its size and hash.
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    assert_eq!(run["library_version"], env!("CARGO_PKG_VERSION"));
    assert!(run["threads"].as_u64().unwrap() >= 1);
    let images = run["images"].as_array().unwrap();
    assert_eq!(images.len(), 2);
    assert_eq!(images[0]["width"], 181);
    assert_eq!(images[0]["height"], 241);
    assert_eq!(images[0]["sha256"].as_str().unwrap().len(), 64);
    assert_ne!(images[0]["sha256"], images[1]["sha256"]);
    // The figures across images, with the swept values.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let groups = json["across_images"]["groups"].as_array().unwrap();
    assert_eq!(groups.len(), 4 * 4 * 3);
    assert!(groups
        .iter()
        .all(|g| g["images"] == 2 && g["ci95"][0].is_number()));
    assert_eq!(
        json["across_images"]["paper_ordering"]
            .as_array()
            .unwrap()
            .len(),
        4 * 3
    );
    // Lloyd rows record the energy after every step, decreasing.
    let e = col(&head, "lloyd_steps_energy");
    for r in rows.iter().filter(|r| r[steps] == "3") {
        let v: Vec<f64> = r[e].split(' ').map(|x| x.parse().unwrap()).collect();
        assert_eq!(v.len(), 3);
        assert!(v.windows(2).all(|w| w[1] <= w[0] * (1.0 + 1e-12)), "{v:?}");
    }
    let index = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(index.contains("corner.min_distance=10") && index.contains("config.toml"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_batch_with_bad_images_completes_and_exits_1() {
    let dir = temp("batch");
    let images = dir.join("images");
    std::fs::create_dir_all(&images).unwrap();
    std::fs::copy(data("astronaut_face_181x241.png"), images.join("good.png")).unwrap();
    // A PNG cut in half, and a 10 x 10 image (too small for the keypoints).
    let png = std::fs::read(data("coins.png")).unwrap();
    std::fs::write(images.join("corrupt.png"), &png[..png.len() / 2]).unwrap();
    image::GrayImage::from_fn(10, 10, |x, y| image::Luma([(x * 20 + y * 3) as u8]))
        .save(images.join("tiny.png"))
        .unwrap();
    let out = dir.join("out");
    let o = vq(&["study", s(&images), "--centroidal", "1", "--out", s(&out)]);
    let err = String::from_utf8_lossy(&o.stderr);
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("corrupt.png") && err.contains("tiny.png"),
        "{err}"
    );
    assert!(err.contains("2 of 3 images had errors"), "{err}");
    assert!(text.contains("good.png"), "the table is printed: {text}");
    let (head, rows) = summary(&out);
    let (image, gen, error) = (
        col(&head, "image"),
        col(&head, "generator"),
        col(&head, "error"),
    );
    let good: Vec<&Vec<String>> = rows
        .iter()
        .filter(|r| r[image].ends_with("good.png"))
        .collect();
    assert_eq!(good.len(), 8);
    assert!(good.iter().all(|r| r[error].is_empty()));
    let tiny: Vec<&Vec<String>> = rows
        .iter()
        .filter(|r| r[image].ends_with("tiny.png"))
        .collect();
    assert_eq!(tiny.len(), 8);
    for r in &tiny {
        assert_eq!(r[gen] == "keypoint", !r[error].is_empty(), "{r:?}");
    }
    let corrupt: Vec<&Vec<String>> = rows
        .iter()
        .filter(|r| r[image].ends_with("corrupt.png"))
        .collect();
    assert_eq!(corrupt.len(), 8);
    assert!(corrupt.iter().all(|r| !r[error].is_empty()));
    let errors = std::fs::read_to_string(out.join("errors.csv")).unwrap();
    let lines: Vec<Vec<String>> = errors.lines().skip(1).map(fields).collect();
    assert!(lines
        .iter()
        .any(|l| l[0].ends_with("corrupt.png") && l[1].is_empty() && l[4] == "decode"));
    assert!(lines
        .iter()
        .any(|l| l[0].ends_with("tiny.png") && l[1] == "keypoint" && l[3] == "0"));
    assert!(!lines.iter().any(|l| l[0].ends_with("good.png")));
    // The summaries are complete; the good image has its pictures.
    assert!(out.join("good/corner_plain_overlay.png").is_file());
    assert!(out.join("index.html").is_file() && out.join("summary.json").is_file());
    // --fail-fast stops with status 1 and writes no summary.
    let ff = dir.join("ff");
    let e = fails(1, &["study", s(&images), "--fail-fast", "--out", s(&ff)]);
    assert!(e.contains("fail-fast"), "{e}");
    assert!(!ff.join("summary.csv").exists());
    // A missing file is an error of that image, not of the batch.
    let e = fails(
        1,
        &[
            "study",
            &data("astronaut_face_181x241.png"),
            s(&dir.join("nope.png")),
        ],
    );
    assert!(e.contains("nope.png"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn out_is_refused_when_not_empty_and_force_clears_only_the_previous_run() {
    let dir = temp("force");
    let face = data("astronaut_face_181x241.png");
    let out = dir.join("out");
    ok(&[
        "study",
        &face,
        "--generators",
        "corner,edge",
        "--out",
        s(&out),
    ]);
    assert!(out
        .join("astronaut_face_181x241/edge_plain_overlay.png")
        .is_file());
    std::fs::write(out.join("mine.txt"), "keep me").unwrap();
    let e = fails(2, &["study", &face, "--out", s(&out)]);
    assert!(e.contains("not empty") && e.contains("--force"), "{e}");
    ok(&[
        "study",
        &face,
        "--generators",
        "corner",
        "--force",
        "--out",
        s(&out),
    ]);
    assert!(!out
        .join("astronaut_face_181x241/edge_plain_overlay.png")
        .exists());
    assert!(out
        .join("astronaut_face_181x241/corner_plain_overlay.png")
        .is_file());
    assert_eq!(
        std::fs::read_to_string(out.join("mine.txt")).unwrap(),
        "keep me"
    );
    // A folder that holds no previous run is never cleared; a file is not a folder.
    let other = dir.join("other");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(other.join("thesis.tex"), "x").unwrap();
    let e = fails(2, &["study", &face, "--force", "--out", s(&other)]);
    assert!(e.contains("run.json"), "{e}");
    assert!(other.join("thesis.tex").is_file());
    let e = fails(2, &["study", &face, "--out", s(&other.join("thesis.tex"))]);
    assert!(
        e.contains("is a file, not a folder") && e.contains("choose another name"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn folders_are_searched_recursively_and_keep_their_relative_paths() {
    let dir = temp("recursive");
    let root = dir.join("set");
    for sub in ["a", "b/c"] {
        std::fs::create_dir_all(root.join(sub)).unwrap();
        std::fs::copy(
            data("astronaut_face_181x241.png"),
            root.join(sub).join("face.png"),
        )
        .unwrap();
    }
    // Other formats, the same pixels.
    let img = image::open(data("coins.png")).unwrap();
    img.save(root.join("coins.tiff")).unwrap();
    img.save(root.join("coins.bmp")).unwrap();
    let e = fails(2, &["study", s(&root.join("b"))]);
    assert!(e.contains("--recursive"), "{e}");
    let out = dir.join("out");
    let text = ok(&[
        "study",
        s(&root),
        "--recursive",
        "--generators",
        "corner",
        "--centroidal",
        "0",
        "--out",
        s(&out),
    ]);
    assert!(text.contains("across 4 images"), "{text}");
    assert!(out.join("a/face/corner_plain_cells.csv").is_file());
    assert!(out.join("b/c/face/corner_plain_cells.csv").is_file());
    let (head, rows) = summary(&out);
    let q = col(&head, "q_all");
    let q_of = |suffix: &str| {
        rows.iter()
            .find(|r| r[0].ends_with(suffix))
            .unwrap_or_else(|| panic!("{suffix}"))[q]
            .clone()
    };
    assert_eq!(q_of("coins.tiff"), q_of("coins.bmp"));
    assert_eq!(q_of("a/face.png"), q_of("c/face.png"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_users_own_sites() {
    let dir = temp("sites");
    let sites = dir.join("sites.csv");
    let mut csv = String::from("x,y\n");
    for k in 0..60 {
        csv.push_str(&format!("{},{}\n", (k * 37) % 181, (k * 53) % 241));
    }
    std::fs::write(&sites, csv).unwrap();
    let face = data("astronaut_face_181x241.png");
    let out = dir.join("out");
    let text = ok(&[
        "study",
        "--sites",
        s(&sites),
        "--image",
        &face,
        "--centroidal",
        "0,2",
        "--out",
        s(&out),
    ]);
    assert!(text.contains("sites"), "{text}");
    let (head, rows) = summary(&out);
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0][col(&head, "generator")], "sites");
    assert_eq!(rows[0][col(&head, "sites")], "60");
    assert!(out
        .join("astronaut_face_181x241/sites_lloyd2_overlay.png")
        .is_file());
    // Without an image: the domain of --image-size, a uniform density, no pictures.
    let out2 = dir.join("out2");
    ok(&[
        "study",
        "--sites",
        s(&sites),
        "--image-size",
        "181x241",
        "--out",
        s(&out2),
    ]);
    let (head2, rows2) = summary(&out2);
    assert_eq!(rows2[0][col(&head2, "q_all")], rows[0][col(&head, "q_all")]);
    assert!(rows2[1][col(&head2, "note")].contains("uniform"));
    let e = fails(2, &["study", "--sites", s(&sites)]);
    assert!(e.contains("--image"), "{e}");
    let e = fails(
        1,
        &["study", "--sites", s(&sites), "--image-size", "100x100"],
    );
    assert!(e.contains("outside") || e.contains("domain"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}
