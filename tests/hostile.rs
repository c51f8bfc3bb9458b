//! Hostile input (issue 15), through the Rust API and the `vq` tool: decompression bombs and
//! forged headers refused quickly with the limit in the message, strict decoding of truncated
//! and inconsistent files, metadata bombs never inflated, FIFOs and devices refused without
//! blocking, caller-sized allocations as errors, and the peak memory of the study on the
//! largest image the default limits accept, measured in a child process, against the budget.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};
use voronoi_quality::image::{GrayImage, LoadOptions};
use voronoi_quality::limits::{self, Limits};
use voronoi_quality::ErrorKind;

/// The library-wide limits are process state: `cargo test` runs this file's tests as threads of
/// one process (nextest as processes). Every test holds this lock, so that one raising the
/// limits cannot change what another sees, and [`raise_limits`] restores the defaults when the
/// test ends, even by a panic.
static LIMITS_LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn lock_limits() -> std::sync::MutexGuard<'static, ()> {
    let g = LIMITS_LOCK.lock().unwrap_or_else(|e| e.into_inner());
    limits::set_limits(Limits::default()).unwrap();
    g
}

/// Restores the default limits when dropped.
struct DefaultLimitsOnDrop;

impl Drop for DefaultLimitsOnDrop {
    fn drop(&mut self) {
        limits::set_limits(Limits::default()).unwrap();
    }
}

/// Sets the library-wide limits until the returned guard is dropped (the caller holds
/// [`lock_limits`]).
fn raise_limits(l: Limits) -> DefaultLimitsOnDrop {
    limits::set_limits(l).unwrap();
    DefaultLimitsOnDrop
}

fn tmp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vq_hostile_{name}_{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A black `side x side` 8-bit gray PNG, compressed as well as the encoder can (the bombs of
/// the issue: 16 KB at 4096^2, 65 KB at 8192^2, 261 KB at 16384^2).
fn black_png(side: u32) -> Vec<u8> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, side, side);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::High);
        let mut w = enc.write_header().unwrap();
        let mut s = w.stream_writer().unwrap();
        let row = vec![0u8; side as usize];
        for _ in 0..side {
            s.write_all(&row).unwrap();
        }
        s.finish().unwrap();
    }
    out
}

/// A small gradient PNG with the given extra chunks before IDAT.
fn gradient_png(w: u32, h: u32, extra: &[(&[u8; 4], Vec<u8>)]) -> Vec<u8> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc.write_header().unwrap();
        for (ty, data) in extra {
            wr.write_chunk(png::chunk::ChunkType(**ty), data).unwrap();
        }
        let px: Vec<u8> = (0..w * h)
            .map(|i| ((i % w) * 3 + (i / w) * 5) as u8)
            .collect();
        wr.write_image_data(&px).unwrap();
    }
    out
}

fn gradient_jpeg(w: u32, h: u32) -> Vec<u8> {
    let px: Vec<u8> = (0..w * h)
        .map(|i| (((i % w) * 7) ^ ((i / w) * 3)) as u8)
        .collect();
    let mut out = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 90)
        .encode(&px, w, h, image::ExtendedColorType::L8)
        .unwrap();
    out
}

fn vq() -> Command {
    Command::new(env!("CARGO_BIN_EXE_vq"))
}

/// Runs `vq` with `args`, killing it after `limit`; returns (status, stdout + stderr, time).
fn run_vq(args: &[&std::ffi::OsStr], limit: Duration) -> (Option<i32>, String, Duration) {
    let t = Instant::now();
    let mut child = vq()
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if t.elapsed() > limit {
            child.kill().unwrap();
            child.wait().unwrap();
            panic!("vq {args:?} still running after {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let out = child.wait_with_output().unwrap();
    let elapsed = t.elapsed();
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    (out.status.code(), text, elapsed)
}

#[test]
fn png_bombs_are_refused_from_their_header() {
    let _lock = lock_limits();
    let dir = tmp_dir("bombs");
    for side in [8192u32, 16384] {
        let bytes = black_png(side);
        eprintln!("black {side}^2 PNG: {} bytes", bytes.len());
        assert!(bytes.len() < 400_000, "{}", bytes.len());
        // In-process: refused before inflating (the times printed are figures, not assertions:
        // timings are noisy; the 20 s kill of run_vq only guards against a hang).
        let t = Instant::now();
        let e = GrayImage::decode(&bytes).unwrap_err();
        let dt = t.elapsed();
        eprintln!("  refused in {dt:?}: {e}");
        assert_eq!(e.kind(), ErrorKind::LimitExceeded, "{e}");
        assert!(e.message().contains("max_pixels"), "{e}");
        // Through the tool: the image's rows fail with the limit in the message.
        let path = dir.join(format!("black{side}.png"));
        std::fs::write(&path, &bytes).unwrap();
        let (code2, text2, dt2) = run_vq(
            &["study".as_ref(), path.as_os_str()],
            Duration::from_secs(120),
        );
        eprintln!("  vq study: {dt2:?}");
        assert_eq!(code2, Some(1), "{text2}");
        assert!(text2.contains("max_pixels"), "{text2}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn raised_limits_admit_a_bomb_within_the_budget() {
    // 8192^2 with the pixel limit raised (restored when the test ends).
    let _lock = lock_limits();
    let bytes = black_png(8192);
    let _restore = raise_limits(Limits {
        max_pixels: 8192 * 8192,
        max_memory: 8 << 30,
    });
    let img = GrayImage::decode(&bytes).unwrap();
    assert_eq!((img.width(), img.height()), (8192, 8192));
    assert!(img.as_bytes().iter().all(|&v| v == 0));
    // The study's estimate at this size is 8 GiB: a 4 GiB budget refuses it at once.
    let _restore = raise_limits(Limits {
        max_pixels: 8192 * 8192,
        max_memory: 4 << 30,
    });
    let t = Instant::now();
    let e = voronoi_quality::study::study_tessellations(
        &img.view(),
        &[voronoi_quality::study::Generator::Corner],
        1,
    )
    .unwrap_err();
    assert_eq!(e.kind(), ErrorKind::LimitExceeded, "{e}");
    assert!(e.message().contains("max_memory") && e.message().contains("8192 x 8192"));
    // Refused before any allocation (the message names the limit); the time is a figure, not
    // an assertion (timings are noisy).
    eprintln!("8192 x 8192 study refused in {:?}", t.elapsed());
}

#[test]
fn forged_and_truncated_jpegs_are_refused() {
    let _lock = lock_limits();
    let jpeg = gradient_jpeg(64, 48);
    let good = GrayImage::decode(&jpeg).unwrap();
    assert_eq!((good.width(), good.height()), (64, 48));
    // Every truncation is refused (strict), with a message saying what is wrong.
    let lenient = LoadOptions {
        lenient: true,
        ..LoadOptions::default()
    };
    let mut lenient_ok = 0;
    for cut in 1..jpeg.len() {
        let e = GrayImage::decode(&jpeg[..cut]).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Decode, "cut {cut}: {e}");
        // (Below 3 bytes the format cannot be recognised at all.)
        assert!(
            cut < 3 || e.message().contains("truncated") || e.message().contains("EOI"),
            "cut {cut}: {e}"
        );
        lenient_ok += GrayImage::decode_with_options(&jpeg[..cut], &lenient).is_ok() as usize;
    }
    eprintln!(
        "{} truncations refused; lenient decoding accepts {lenient_ok}",
        jpeg.len() - 1
    );
    // SOF0 claiming 16000 x 16000.
    let mut forged = jpeg.clone();
    let sof = forged
        .windows(2)
        .position(|w| w == [0xFF, 0xC0])
        .expect("baseline JPEG");
    forged[sof + 5..sof + 9].copy_from_slice(&[0x3E, 0x80, 0x3E, 0x80]);
    let t = Instant::now();
    let e = GrayImage::decode(&forged).unwrap_err();
    let dt = t.elapsed();
    eprintln!("forged SOF refused in {dt:?}: {e}");
    assert_eq!(e.kind(), ErrorKind::Decode, "{e}");
    assert!(e.message().contains("16000 x 16000"), "{e}");
    // Lenient: still refused by the pixel limit, from the header.
    let e = GrayImage::decode_with_options(&forged, &lenient).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::LimitExceeded, "{e}");
    // Through the tool.
    let dir = tmp_dir("jpeg");
    let path = dir.join("forged.jpg");
    std::fs::write(&path, &forged).unwrap();
    let (code, text, _) = run_vq(
        &["study".as_ref(), path.as_os_str()],
        Duration::from_secs(120),
    );
    assert_eq!(code, Some(1), "{text}");
    assert!(text.contains("16000 x 16000"), "{text}");
    let path = dir.join("cut.jpg");
    std::fs::write(&path, &jpeg[..jpeg.len() * 2 / 3]).unwrap();
    let (code, text, _) = run_vq(
        &["study".as_ref(), path.as_os_str()],
        Duration::from_secs(120),
    );
    assert_eq!(code, Some(1), "{text}");
    assert!(text.contains("truncated"), "{text}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn png_crc_errors_truncations_and_metadata_bombs() {
    let _lock = lock_limits();
    let png = gradient_png(40, 30, &[]);
    let img = GrayImage::decode(&png).unwrap();
    for cut in 1..png.len() {
        let e = GrayImage::decode(&png[..cut]).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Decode, "cut {cut}: {e}");
    }
    let lenient = LoadOptions {
        lenient: true,
        ..LoadOptions::default()
    };
    // A broken IEND CRC (the last four bytes).
    let mut bad = png.clone();
    *bad.last_mut().unwrap() ^= 0x40;
    let e = GrayImage::decode(&bad).unwrap_err();
    assert!(e.message().contains("CRC error in the IEND chunk"), "{e}");
    assert_eq!(GrayImage::decode_with_options(&bad, &lenient).unwrap(), img);
    // An iCCP profile inflating to 268 MB (the zlib stream of a 16384^2 black image) and a
    // zTXt chunk: dropped unread.
    let bomb = black_png(16384);
    let idat = bomb.windows(4).position(|w| w == b"IDAT").unwrap();
    let len = u32::from_be_bytes(bomb[idat - 4..idat].try_into().unwrap()) as usize;
    let zlib = &bomb[idat + 4..idat + 4 + len];
    let mut iccp = b"evil\0\0".to_vec();
    iccp.extend_from_slice(zlib);
    let mut ztxt = b"Comment\0\0".to_vec();
    ztxt.extend_from_slice(zlib);
    let with_meta = gradient_png(40, 30, &[(b"iCCP", iccp), (b"zTXt", ztxt)]);
    let t = Instant::now();
    let decoded = GrayImage::decode(&with_meta).unwrap();
    let dt = t.elapsed();
    eprintln!(
        "{} byte PNG with a 268 MB iCCP and zTXt decoded in {dt:?}",
        with_meta.len()
    );
    // The metadata chunks are dropped unread (check.rs); the time printed is the figure.
    assert_eq!(decoded, img);
}

/// CRC-32 of PNG chunks (bitwise; the test's own, independent of the library's).
fn crc32(data: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in data {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xedb8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// The PNG with its (single) IDAT chunk's data replaced, the chunk's length and CRC rewritten
/// so that only the zlib stream inside is wrong.
fn with_idat(png: &[u8], f: impl Fn(&mut Vec<u8>)) -> Vec<u8> {
    let at = png.windows(4).position(|w| w == b"IDAT").unwrap() - 4;
    let len = u32::from_be_bytes(png[at..at + 4].try_into().unwrap()) as usize;
    let mut data = png[at + 8..at + 8 + len].to_vec();
    f(&mut data);
    let mut out = png[..at].to_vec();
    out.extend_from_slice(&(data.len() as u32).to_be_bytes());
    let mut body = b"IDAT".to_vec();
    body.extend_from_slice(&data);
    out.extend_from_slice(&body);
    out.extend_from_slice(&crc32(&body).to_be_bytes());
    out.extend_from_slice(&png[at + 12 + len..]);
    out
}

#[test]
fn png_adler32_errors_are_refused_in_strict_mode() {
    let _lock = lock_limits();
    let png = gradient_png(40, 30, &[]);
    let img = GrayImage::decode(&png).unwrap();
    let lenient = LoadOptions {
        lenient: true,
        ..LoadOptions::default()
    };
    assert_eq!(
        with_idat(&png, |_| {}),
        png,
        "the rewriting itself changes nothing"
    );
    // A wrong Adler-32 (the last byte of the zlib stream), every CRC right.
    let bad = with_idat(&png, |d| *d.last_mut().unwrap() ^= 0x01);
    let e = GrayImage::decode(&bad).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Decode, "{e}");
    eprintln!("wrong Adler-32: {e}");
    assert_eq!(GrayImage::decode_with_options(&bad, &lenient).unwrap(), img);
    // The Adler-32 missing (the zlib stream ends after its deflate data).
    let cut = with_idat(&png, |d| d.truncate(d.len() - 4));
    let e = GrayImage::decode(&cut).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Decode, "{e}");
    eprintln!("missing Adler-32: {e}");
    assert_eq!(GrayImage::decode_with_options(&cut, &lenient).unwrap(), img);
}

#[test]
fn pnm_samples_above_maxval_are_refused() {
    let _lock = lock_limits();
    let pgm = b"P5\n3 2\n200\n\x00\x10\x20\x30\xc9\x50".to_vec();
    let e = GrayImage::decode(&pgm).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Decode);
    assert!(
        e.message().contains("201") && e.message().contains("maxval 200"),
        "{e}"
    );
    let lenient = LoadOptions {
        lenient: true,
        ..LoadOptions::default()
    };
    assert!(GrayImage::decode_with_options(&pgm, &lenient).is_ok());
    let ppm = b"P3\n1 1\n15\n15 16 0\n".to_vec();
    assert_eq!(
        GrayImage::decode(&ppm).unwrap_err().kind(),
        ErrorKind::Decode
    );
}

#[cfg(unix)]
#[test]
fn fifos_and_devices_are_refused_without_blocking() {
    let _lock = lock_limits();
    let dir = tmp_dir("fifo");
    let fifo = dir.join("pipe.png");
    let c = std::ffi::CString::new(fifo.as_os_str().as_encoded_bytes()).unwrap();
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    let t = Instant::now();
    for p in [fifo.as_path(), Path::new("/dev/zero"), dir.as_path()] {
        let e = GrayImage::load(p).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Io, "{}: {e}", p.display());
        assert!(e.message().contains("regular") || e.message().contains("directory"));
        let e = voronoi_quality::image::read_image_file(p, 1 << 20).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Io);
    }
    // A FIFO would block a blocking open forever (the test would hang): the time is a figure.
    eprintln!(
        "FIFO, /dev/zero and a directory refused in {:?}",
        t.elapsed()
    );
    // A file above max_file_size is refused before it is read.
    let big = dir.join("big.pgm");
    std::fs::write(&big, vec![b'P'; 4096]).unwrap();
    let e = GrayImage::load_with_options(
        &big,
        &LoadOptions {
            max_file_size: 1000,
            ..LoadOptions::default()
        },
    )
    .unwrap_err();
    assert!(e.message().contains("max_file_size"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[cfg(unix)]
#[test]
fn non_utf8_paths_load_through_c() {
    let _lock = lock_limits();
    use std::os::unix::ffi::OsStrExt;
    let dir = tmp_dir("path");
    let name = std::ffi::OsStr::from_bytes(b"gradient_\xff\xfe.png");
    let path = dir.join(name);
    std::fs::write(&path, gradient_png(20, 10, &[])).unwrap();
    let c = std::ffi::CString::new(path.as_os_str().as_bytes()).unwrap();
    let mut img = std::ptr::null_mut();
    let st = unsafe {
        voronoi_quality::ffi::image::vq_image_load(c.as_ptr(), std::ptr::null(), &mut img)
    };
    assert_eq!(st, voronoi_quality::ffi::vq_status::VQ_STATUS_OK);
    unsafe { voronoi_quality::ffi::image::vq_image_free(img) };
    assert!(GrayImage::load(&path).is_ok());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn caller_sized_allocations_are_errors_not_aborts() {
    let _lock = lock_limits();
    use voronoi_quality::quality::QualitySummary;
    use voronoi_quality::sites::patterns;
    // `vq tessellate --bins 100000000000000`: the library side of the summary.
    let e = QualitySummary::from_qualities(&[0.5], &[true], 100_000_000_000_000).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::LimitExceeded, "{e}");
    assert!(e.message().contains("max_memory"), "{e}");
    let d = voronoi_quality::Rect::new(0.0, 0.0, 100.0, 100.0);
    let e = patterns::uniform_random(d, i32::MAX as usize, 1).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::LimitExceeded, "{e}");
    // With no limit, the system's refusal is an OutOfMemory error (SIZE_MAX / 16 bins).
    let _restore = raise_limits(Limits {
        max_pixels: u64::MAX,
        max_memory: u64::MAX,
    });
    let e = QualitySummary::from_qualities(&[0.5], &[true], usize::MAX / 16).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::OutOfMemory, "{e}");
}

/// The peak memory of the study of the largest image the default limits accept, measured in
/// a child process (`getrusage(RUSAGE_CHILDREN)`), against the default budget.
#[cfg(unix)]
#[test]
fn study_of_the_largest_accepted_image_stays_within_the_budget() {
    let _lock = lock_limits();
    let l = Limits::default();
    let side = (l.max_pixels as f64).sqrt() as usize;
    assert_eq!(side * side, l.max_pixels as usize);
    // A textured image (many corner sites, every generator busy), as a binary PGM.
    let dir = tmp_dir("peak");
    let path = dir.join("texture.pgm");
    let mut bytes = format!("P5\n{side} {side}\n255\n").into_bytes();
    bytes.extend((0..side * side).map(|i| {
        let (x, y) = (i % side, i / side);
        (((x * 7) ^ (y * 13)) + ((x * y) >> 5)) as u8
    }));
    std::fs::write(&path, &bytes).unwrap();
    drop(bytes);
    // One more pixel is refused.
    let mut over = format!("P5\n{} {side}\n255\n", side + 1).into_bytes();
    over.resize(over.len() + (side + 1) * side, 0);
    let e = GrayImage::decode(&over).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::LimitExceeded, "{e}");
    drop(over);
    let t = Instant::now();
    let out = vq().arg("study").arg(&path).output().expect("vq runs");
    let elapsed = t.elapsed();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    assert_eq!(
        unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut ru) },
        0
    );
    let peak = ru.ru_maxrss as u64 * 1024;
    eprintln!(
        "study of {side} x {side}: {elapsed:?}, peak {} MiB, budget {} MiB\n{text}",
        peak >> 20,
        l.max_memory >> 20
    );
    assert!(
        peak <= l.max_memory,
        "peak {peak} above the budget {}",
        l.max_memory
    );
    // The estimate is an upper bound of what was used.
    assert!(
        peak <= side as u64 * side as u64 * limits::STUDY_BYTES_PER_PIXEL,
        "peak {peak} above the study's estimate"
    );
    std::fs::remove_dir_all(&dir).ok();
}
