//! Quick timing of the keypoint detector on one thread:
//! `cargo run --release --example kpperf -- IMAGE [WIDTH HEIGHT] [REPS] [THREADS] [noori]` (the image is resized
//! bilinearly to WIDTH x HEIGHT when given). Each run prints a checksum of every bit of the
//! keypoints, to compare the output of two builds.
#[path = "support/bench_image.rs"]
mod bench_image;

use std::time::Instant;
use voronoi_quality::sites::{detect_keypoints, set_num_threads, SiftParams};
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let (img, _) = bench_image::load(&a, "tests/data/camera.png");
    let reps: usize = a.get(4).and_then(|s| s.parse().ok()).unwrap_or(5);
    let threads: usize = a.get(5).and_then(|s| s.parse().ok()).unwrap_or(1);
    // A sixth argument `noori` turns the orientations off.
    let params = SiftParams {
        orientations: a.get(6).is_none_or(|s| s != "noori"),
        ..SiftParams::default()
    };
    set_num_threads(threads);
    let cpu = || {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: a valid out-pointer.
        unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
        ts.tv_sec as f64 * 1e3 + ts.tv_nsec as f64 * 1e-6
    };
    for _ in 0..reps {
        let (t0, c0) = (Instant::now(), cpu());
        let k = detect_keypoints(&img.view(), &params).unwrap();
        let (wall, cpu_ms) = (t0.elapsed().as_secs_f64() * 1e3, cpu() - c0);
        // Every bit of every keypoint, to compare the output of two builds.
        let mut sum = 0xcbf29ce484222325u64;
        for kp in &k {
            for v in [kp.x, kp.y, kp.size, kp.angle, kp.response] {
                sum = (sum ^ v.to_bits()).wrapping_mul(0x100000001b3);
            }
            sum = (sum ^ kp.packed_octave as u64).wrapping_mul(0x100000001b3);
        }
        println!(
            "{} keypoints, {wall:.1} ms wall, {cpu_ms:.1} ms cpu, checksum {sum:016x}",
            k.len()
        );
    }
}
