//! Replays, on the stable toolchain, every input a fuzz target ever failed on: the files under
//! tests/data/fuzz_regressions/<target>/ (scripts/fuzz.sh copies new crashes there), each
//! through the same check the target runs (`voronoi_quality::fuzz_checks`). A few hand-made
//! inputs run too, so that the checks themselves are exercised whatever the directories hold.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use voronoi_quality::fuzz_checks::{check_c_api, check_decode_and_study, check_tessellation};

type Check = fn(&[u8]) -> Result<(), String>;

fn replay(target: &str, check: Check, extra: &[&[u8]]) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/fuzz_regressions")
        .join(target);
    let mut inputs: Vec<(String, Vec<u8>)> = extra
        .iter()
        .enumerate()
        .map(|(i, b)| (format!("built-in {i}"), b.to_vec()))
        .collect();
    if let Ok(entries) = std::fs::read_dir(&dir) {
        for e in entries {
            let p = e.unwrap().path();
            let hidden = p
                .file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with('.'));
            if p.is_file() && !hidden {
                inputs.push((p.display().to_string(), std::fs::read(&p).unwrap()));
            }
        }
    }
    let mut failures = Vec::new();
    for (name, bytes) in &inputs {
        match catch_unwind(AssertUnwindSafe(|| check(bytes))) {
            Ok(Ok(())) => {}
            Ok(Err(e)) => failures.push(format!("{name}: {e}")),
            Err(_) => failures.push(format!("{name}: panicked")),
        }
    }
    eprintln!("{target}: {} inputs replayed", inputs.len());
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn tessellation_regressions() {
    let mut lattice = vec![40u8, 30, 0];
    for k in 0..200u16 {
        lattice.extend_from_slice(&(k * 331).to_le_bytes());
        lattice.extend_from_slice(&(k * 997).to_le_bytes());
    }
    let mut cocircular = vec![20u8, 20, 1];
    for k in 0..64u32 {
        let a = k as f64 * std::f64::consts::TAU / 64.0;
        for v in [0.5 + 0.4 * a.cos(), 0.5 + 0.4 * a.sin()] {
            cocircular.extend_from_slice(&((v * 65535.0) as u16).to_le_bytes());
        }
    }
    replay(
        "tessellation",
        check_tessellation,
        &[&[], &[0, 0, 0, 1, 2, 3, 4], &lattice, &cocircular],
    );
}

#[test]
fn decode_study_regressions() {
    let face = std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/astronaut_face_181x241.png"
    ))
    .unwrap();
    let pgm = b"P5\n16 16\n255\n"
        .iter()
        .copied()
        .chain(0..=255u8)
        .collect::<Vec<u8>>();
    replay(
        "decode_study",
        check_decode_and_study,
        &[
            &[],
            b"P5\n1 1\n255\n",
            &pgm,
            &face[..face.len() / 2],
            &face[..200],
        ],
    );
}

#[test]
fn c_api_regressions() {
    let inputs: Vec<Vec<u8>> = (0u8..6)
        .flat_map(|which| {
            (0u8..8).map(move |k| {
                let mut v = vec![which, k, 200, k.wrapping_mul(37), 3, 9, k, 1, 2];
                v.extend((0..64u8).map(|i| i.wrapping_mul(k + 1)));
                v
            })
        })
        .collect();
    let refs: Vec<&[u8]> = inputs.iter().map(|v| v.as_slice()).collect();
    replay("c_api", check_c_api, &refs);
}
