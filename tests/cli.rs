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
