//! End-to-end tests of the `vq` binary.

use std::process::Command;

fn vq() -> Command {
    Command::new(env!("CARGO_BIN_EXE_vq"))
}

#[test]
fn random_sites_summary() {
    let out = vq()
        .args([
            "tessellate",
            "--random",
            "2000",
            "--seed",
            "3",
            "--bins",
            "5",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let q: f64 = text
        .lines()
        .find_map(|l| l.strip_prefix("q_all"))
        .expect("q_all line")
        .trim()
        .parse()
        .unwrap();
    assert!((q - 0.629).abs() < 0.02, "{q}");
    assert_eq!(
        text.lines()
            .filter(|l| l.trim_start().starts_with('['))
            .count(),
        5
    );
}

#[test]
fn csv_sites_and_cell_table() {
    let dir = std::env::temp_dir().join(format!("vq-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let sites = dir.join("sites.csv");
    std::fs::write(&sites, "x,y\n0,0\n1,0\n0,1\n1,1\n").unwrap();
    let cells = dir.join("cells.csv");
    let out = vq()
        .args([
            "tessellate",
            sites.to_str().unwrap(),
            "--image-size",
            "2x2",
            "--cells",
        ])
        .arg(&cells)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let table = std::fs::read_to_string(&cells).unwrap();
    let rows: Vec<&str> = table.lines().collect();
    assert_eq!(
        rows[0],
        "cell,site_x,site_y,vertices,area,perimeter,quality,on_border"
    );
    assert_eq!(rows.len(), 5);
    for r in &rows[1..] {
        let f: Vec<&str> = r.split(',').collect();
        assert_eq!(&f[3..], &["4", "1", "4", "1", "1"], "{r}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_input_fails_with_a_message() {
    let out = vq()
        .args(["tessellate", "--random", "5", "--rect", "0,0,-1,1"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("empty or inverted"));
    let out = vq()
        .args(["tessellate", "/nonexistent/sites.csv"])
        .output()
        .unwrap();
    assert!(!out.status.success());
}

/// Writes `text` to a fresh `sites.csv` of its own directory (tests run in parallel).
fn sites_file(name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("vq-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("sites.csv");
    std::fs::write(&path, text).unwrap();
    path
}

fn remove(sites: &std::path::Path) {
    std::fs::remove_dir_all(sites.parent().unwrap()).ok();
}

/// `vq tessellate` with `args`: (success, stdout, stderr).
fn tessellate(args: &[&str]) -> (bool, String, String) {
    let out = vq().arg("tessellate").args(args).output().unwrap();
    (
        out.status.success(),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

fn sites_line(stdout: &str) -> &str {
    stdout
        .lines()
        .find_map(|l| l.strip_prefix("sites"))
        .unwrap_or_else(|| panic!("no sites line in\n{stdout}"))
        .trim()
}

#[test]
fn sites_file_without_a_domain_is_an_error() {
    let sites = sites_file("no-domain", "0,0\n1,0\n0,1\n");
    let p = sites.to_str().unwrap();
    let (ok, stdout, stderr) = tessellate(&[p]);
    assert!(!ok, "{stdout}");
    assert!(
        stderr.contains("give the domain: --image-size WxH or --rect X0,Y0,X1,Y1"),
        "{stderr}"
    );
    // The same from standard input.
    let out = vq()
        .args(["tessellate", "-"])
        .stdin(std::fs::File::open(&sites).unwrap())
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("give the domain"));
    // Either option is enough.
    let (ok, stdout, stderr) = tessellate(&[p, "--rect", "-1,-1,2,2"]);
    assert!(ok, "{stderr}");
    assert!(
        stdout.contains("domain        [-1, 2] x [-1, 2]"),
        "{stdout}"
    );
    let (ok, stdout, stderr) = tessellate(&[p, "--image-size", "3x2"]);
    assert!(ok, "{stderr}");
    assert!(
        stdout.contains("domain        [-0.5, 2.5] x [-0.5, 1.5]"),
        "{stdout}"
    );
    let out = vq()
        .args(["tessellate", "-", "--image-size", "3x2"])
        .stdin(std::fs::File::open(&sites).unwrap())
        .output()
        .unwrap();
    assert!(out.status.success());
    assert_eq!(
        sites_line(&String::from_utf8_lossy(&out.stdout)),
        "3 (3 distinct)"
    );
    remove(&sites);
}

#[test]
fn random_sites_keep_the_default_domain() {
    let (ok, stdout, stderr) = tessellate(&["--random", "50", "--bins", "0"]);
    assert!(ok, "{stderr}");
    assert!(
        stdout.contains("domain        [0, 3840] x [0, 2160]"),
        "{stdout}"
    );
    assert_eq!(sites_line(&stdout), "50 (50 distinct)");
    // A given domain still applies to them.
    let (ok, stdout, stderr) = tessellate(&["--random", "50", "--image-size", "64x32"]);
    assert!(ok, "{stderr}");
    assert!(
        stdout.contains("domain        [-0.5, 63.5] x [-0.5, 31.5]"),
        "{stdout}"
    );
    // The help says so.
    let (ok, help, _) = tessellate(&["--help"]);
    assert!(ok);
    assert!(help.contains("0,0,3840,2160"), "{help}");
}

#[test]
fn header_after_comments_is_skipped() {
    let text = "# sites drawn by hand\n\n   # the columns:\n x , y \n0,0\n 1 ,\t0\n0,1\r\n1, 1\n";
    let sites = sites_file("header-after-comments", text);
    let (ok, stdout, stderr) = tessellate(&[sites.to_str().unwrap(), "--image-size", "2x2"]);
    assert!(ok, "{stderr}");
    assert_eq!(sites_line(&stdout), "4 (4 distinct)");
    // All four cells are unit squares: the sites were read as written.
    assert!(stdout.contains("q_all         1.000000000"), "{stdout}");
    remove(&sites);
}

#[test]
fn numeric_first_line_is_not_skipped() {
    // A first line with a number is a site, not a header...
    let sites = sites_file("numeric-first", "5,5\n0,0\n1,1\n");
    let (ok, stdout, stderr) = tessellate(&[sites.to_str().unwrap(), "--rect", "0,0,10,10"]);
    assert!(ok, "{stderr}");
    assert_eq!(sites_line(&stdout), "3 (3 distinct)");
    remove(&sites);
    // ... and when it does not parse it is an error, not a silently skipped header.
    for (name, first) in [("num-abc", "1,abc"), ("abc-num", "x,2"), ("nan", "nan,1")] {
        let sites = sites_file(name, &format!("# comment\n{first}\n0,0\n1,1\n"));
        let (ok, stdout, stderr) = tessellate(&[sites.to_str().unwrap(), "--rect", "0,0,10,10"]);
        assert!(!ok, "{first}: {stdout}");
        assert!(
            stderr.contains("1 unparseable line: line 2: "),
            "{first}: {stderr}"
        );
        assert!(stderr.contains(&format!("`{first}`")), "{first}: {stderr}");
        remove(&sites);
    }
}

#[test]
fn every_bad_line_is_reported_with_its_number() {
    let text = [
        "x,y",      // 1: the header
        "0,0",      // 2
        "1,1",      // 3
        "1,abc",    // 4: not a number
        "0.5, 0.5", // 5
        "1,2,3",    // 6: three fields
        "nan,1",    // 7: not finite
        "2,2",      // 8
        "5",        // 9: one field
        "x,y",      // 10: a second header
        "1e400,0",  // 11: overflows to inf
        "",         // 12
        "# 1,abc",  // 13: a comment
        "3;4",      // 14
    ]
    .join("\n");
    let sites = sites_file("bad-lines", &text);
    let (ok, stdout, stderr) = tessellate(&[sites.to_str().unwrap(), "--rect", "0,0,10,10"]);
    assert!(!ok, "{stdout}");
    assert!(
        stderr.contains("sites.csv: 7 unparseable lines: line 4: "),
        "{stderr}"
    );
    for n in [4, 6, 7, 9, 10, 11, 14] {
        assert!(
            stderr.contains(&format!("line {n}: ")),
            "line {n}: {stderr}"
        );
    }
    for n in [1, 2, 3, 5, 8, 12, 13] {
        assert!(
            !stderr.contains(&format!("line {n}: ")),
            "line {n}: {stderr}"
        );
    }
    assert!(stderr.contains("`abc` is not a number"), "{stderr}");
    assert!(stderr.contains("(3 fields)"), "{stderr}");
    assert!(stderr.contains("got `5` (1 field)"), "{stderr}");
    assert!(stderr.contains("`nan` is not finite"), "{stderr}");
    assert!(stderr.contains("`1e400` is not finite"), "{stderr}");
    remove(&sites);

    // The list stops at 20 lines, with a count of the rest.
    let mut text = String::from("0,0\n");
    for k in 0..25 {
        text.push_str(&format!("{k},bad\n"));
    }
    let sites = sites_file("many-bad-lines", &text);
    let (ok, _, stderr) = tessellate(&[sites.to_str().unwrap(), "--rect", "0,0,10,10"]);
    assert!(!ok);
    assert!(
        stderr.contains("25 unparseable lines: line 2: "),
        "{stderr}"
    );
    assert!(stderr.contains("line 21: "), "{stderr}");
    assert!(!stderr.contains("line 22: "), "{stderr}");
    assert!(stderr.contains("; and 5 more"), "{stderr}");
    remove(&sites);
}
