//! Strict checks of image containers, run before the decoders (which are lenient on their own:
//! libjpeg fills the rows of a truncated JPEG with gray, the PNG decoder reads no chunk after
//! the image data and stops inflating once it has the pixels, the PNM decoder clamps samples
//! above maxval).
//!
//! * PNG: the signature, every chunk inside the file with its CRC-32, IHDR first, IDAT present,
//!   IEND present, the image data's zlib stream complete with its Adler-32. Ancillary chunks except `tRNS` (ICC profiles, text, EXIF, ...) are dropped
//!   unread, in strict and lenient mode alike, so a compressed metadata bomb is never inflated.
//! * JPEG: the marker structure from SOI to EOI (every segment inside the file, a frame before
//!   the first scan, the end marker present), at least one bit of entropy-coded data per block
//!   of the first component (the least any Huffman-coded scan needs), and the restart markers
//!   a scan with a restart interval needs.
//! * PNM (PBM, PGM, PPM, PAM): every sample at most maxval.
//!
//! Each check returns a message saying what is wrong; the caller prefixes the file's name.

type Check<T> = std::result::Result<T, String>;

/// CRC-32 (ISO 3309, as PNG uses it), by `crc32fast` (the implementation the png crate uses,
/// with SIMD folding).
pub(crate) fn crc32(data: &[u8]) -> u32 {
    crc32fast::hash(data)
}

fn be32(b: &[u8]) -> u32 {
    u32::from_be_bytes([b[0], b[1], b[2], b[3]])
}

const PNG_SIGNATURE: &[u8] = b"\x89PNG\r\n\x1a\n";

/// What [`png_critical_chunks`] found.
pub(crate) struct PngChunks<'a> {
    /// The file.
    bytes: &'a [u8],
    /// The byte ranges of the chunks kept (every chunk read but the dropped ancillary ones).
    kept: Vec<(usize, usize)>,
    /// Whether an ancillary chunk was dropped.
    dropped: bool,
    /// Strict mode: the data of the IDAT chunks, in order (their zlib stream is not checked yet:
    /// [`zlib_stream_complete`], or [`inflate_idat`] where the pixels are wanted too).
    /// Lenient mode: empty.
    pub idat: Vec<&'a [u8]>,
    /// Whether the file has a `tRNS` chunk.
    pub trns: bool,
}

impl PngChunks<'_> {
    /// The file rebuilt without its ancillary chunks but `tRNS` (and, in lenient mode, without
    /// what follows a chunk that could not be read), when it had any such chunk; `None` when
    /// the file is kept as it is. Built only when asked (the direct decoding reads the IDAT
    /// chunks in place).
    pub fn cleaned(&self) -> Option<Vec<u8>> {
        if !self.dropped {
            return None;
        }
        let mut out = self.bytes[..PNG_SIGNATURE.len()].to_vec();
        for &(a, b) in &self.kept {
            out.extend_from_slice(&self.bytes[a..b]);
        }
        Some(out)
    }
}

/// Walks a PNG's chunks. Strict: any CRC error, truncation, missing IHDR/IDAT/IEND is an error.
/// Always: the ancillary chunks but `tRNS` are dropped (see [`PngChunks`]).
pub(crate) fn png_critical_chunks(b: &[u8], strict: bool) -> Check<PngChunks<'_>> {
    if !b.starts_with(PNG_SIGNATURE) {
        return Err("not a PNG file (bad signature)".into());
    }
    let (mut kept, mut dropped) = (Vec::new(), false);
    let mut pos = PNG_SIGNATURE.len();
    let (mut seen_idat, mut seen_iend, mut first) = (false, false, true);
    let mut trns = false;
    let mut idat: Vec<&[u8]> = Vec::new();
    while pos < b.len() {
        if b.len() - pos < 12 {
            if strict {
                return Err(format!(
                    "truncated: {} bytes at byte {pos}, too few for a chunk (12 at least)",
                    b.len() - pos
                ));
            }
            break;
        }
        let len = be32(&b[pos..]) as usize;
        let ty = &b[pos + 4..pos + 8];
        let name = String::from_utf8_lossy(ty).into_owned();
        if len > 0x7fff_ffff || !ty.iter().all(|c| c.is_ascii_alphabetic()) {
            if strict {
                return Err(format!(
                    "bad chunk at byte {pos}: type {name:?}, length {len}"
                ));
            }
            break;
        }
        let end = pos + 12 + len;
        if end > b.len() {
            if strict {
                return Err(format!(
                    "truncated: the {name} chunk at byte {pos} declares {len} bytes of data, \
                     the file ends {} bytes after its header",
                    b.len() - pos - 8
                ));
            }
            break;
        }
        if strict {
            let stored = be32(&b[end - 4..]);
            let computed = crc32(&b[pos + 4..end - 4]);
            if stored != computed {
                return Err(format!(
                    "CRC error in the {name} chunk at byte {pos}: stored {stored:08x}, computed \
                     {computed:08x} (a corrupt file)"
                ));
            }
            if first && ty != b"IHDR" {
                return Err(format!("the first chunk is {name}, not IHDR"));
            }
        }
        first = false;
        trns |= ty == b"tRNS";
        let ancillary = ty[0].is_ascii_lowercase() && ty != b"tRNS";
        if ancillary {
            dropped = true;
        } else {
            kept.push((pos, end));
        }
        if ty == b"IDAT" {
            seen_idat = true;
            if strict {
                idat.push(&b[pos + 8..end - 4]);
            }
        }
        pos = end;
        if ty == b"IEND" {
            seen_iend = true;
            break;
        }
    }
    if strict {
        if !seen_idat {
            return Err("no IDAT chunk: the file holds no image data".into());
        }
        if !seen_iend {
            return Err("truncated: no IEND chunk (the file ends early)".into());
        }
    }
    Ok(PngChunks {
        bytes: b,
        kept,
        dropped,
        idat,
        trns,
    })
}

const ZLIB_TRUNCATED: &str = "truncated: the image data's zlib stream ends early (its Adler-32 \
                              checksum or deflate data missing)";

/// Inflates the zlib stream of a PNG's image data to nowhere (a sliding 32 KiB window), to
/// check what the decoder stops reading before: that the stream ends, with its Adler-32
/// checksum, within the IDAT chunks. Data after the end of the stream is ignored, as libpng
/// ignores it. `fdeflate` is the png crate's own inflater.
pub(crate) fn zlib_stream_complete(parts: &[&[u8]]) -> Check<()> {
    let mut out = vec![0u8; 4 * WINDOW];
    inflate_parts(parts, &mut out, true).map(|_| ())
}

/// Inflates the zlib stream of a PNG's image data into `out`, with the checks of
/// [`zlib_stream_complete`] (the same messages): `Some(n)` when the stream ended, with its
/// Adler-32, after `n` bytes; `None` when it fills `out` before it ends (the caller checks it
/// the other way).
pub(crate) fn inflate_idat(parts: &[&[u8]], out: &mut [u8]) -> Check<Option<usize>> {
    inflate_parts(parts, out, false)
}

/// The longest back-reference of deflate.
const WINDOW: usize = 1 << 15;

/// [`zlib_stream_complete`] (`slide`: `out` is a scratch of at least two windows, its last
/// 32 KiB kept as the others are overwritten) and [`inflate_idat`] (`out` is the destination).
fn inflate_parts(parts: &[&[u8]], out: &mut [u8], slide: bool) -> Check<Option<usize>> {
    use fdeflate::{DecompressionError as E, Decompressor};
    let mut d = Decompressor::new();
    let mut pos = 0usize;
    for (k, part) in parts.iter().enumerate() {
        let last = k + 1 == parts.len();
        let mut input = *part;
        loop {
            if slide && pos > out.len() - WINDOW {
                // Keep the last 32 KiB (the longest back-reference) and write after them.
                out.copy_within(pos - WINDOW..pos, 0);
                pos = WINDOW;
            } else if !slide && pos == out.len() {
                return Ok(None);
            }
            match d.read(input, out, pos, last) {
                Ok((read, written)) => {
                    input = &input[read..];
                    pos += written;
                    if d.is_done() {
                        return Ok(Some(pos));
                    }
                    if input.is_empty() && written == 0 {
                        break;
                    }
                }
                Err(E::WrongChecksum) => {
                    return Err(
                        "the image data's Adler-32 checksum is wrong (a corrupt zlib stream)"
                            .into(),
                    )
                }
                Err(E::InsufficientInput) => return Err(ZLIB_TRUNCATED.into()),
                Err(e) => return Err(format!("the image data's zlib stream is corrupt: {e:?}")),
            }
        }
    }
    Err(ZLIB_TRUNCATED.into())
}

struct Frame {
    width: usize,
    height: usize,
    /// (h, v) sampling factors of each component.
    sampling: Vec<(usize, usize)>,
    ids: Vec<u8>,
    progressive: bool,
    arithmetic: bool,
}

fn jpeg_marker_name(m: u8) -> String {
    match m {
        0xC0..=0xC3 | 0xC5..=0xC7 | 0xC9..=0xCB | 0xCD..=0xCF => format!("SOF{}", m - 0xC0),
        0xC4 => "DHT".into(),
        0xDA => "SOS".into(),
        0xDB => "DQT".into(),
        0xDD => "DRI".into(),
        0xE0..=0xEF => format!("APP{}", m - 0xE0),
        0xFE => "COM".into(),
        _ => format!("marker FF{m:02X}"),
    }
}

/// Checks a JPEG's structure (see the module docs).
pub(crate) fn check_jpeg(b: &[u8]) -> Check<()> {
    if !b.starts_with(&[0xFF, 0xD8]) {
        return Err("not a JPEG file (no SOI marker)".into());
    }
    let mut pos = 2;
    let mut frame: Option<Frame> = None;
    let mut restart_interval = 0usize;
    let mut entropy_bytes = 0u64;
    let mut scans = 0usize;
    loop {
        // A marker, possibly after fill bytes.
        if pos >= b.len() {
            return Err(format!(
                "truncated: no EOI marker (the file ends at byte {pos} between segments)"
            ));
        }
        if b[pos] != 0xFF {
            return Err(format!(
                "corrupt: byte {pos} is {:02X}, where a marker (FF) was expected",
                b[pos]
            ));
        }
        while pos < b.len() && b[pos] == 0xFF {
            pos += 1;
        }
        if pos >= b.len() {
            return Err("truncated: the file ends in a marker (no EOI)".into());
        }
        let m = b[pos];
        pos += 1;
        match m {
            0xD9 => break,
            0x01 | 0xD0..=0xD7 => continue,
            0xD8 | 0x00 => {
                return Err(format!(
                    "corrupt: unexpected marker FF{m:02X} at byte {}",
                    pos - 2
                ))
            }
            _ => {}
        }
        let name = jpeg_marker_name(m);
        if b.len() - pos < 2 {
            return Err(format!(
                "truncated: the {name} segment at byte {} has no length",
                pos - 2
            ));
        }
        let len = u16::from_be_bytes([b[pos], b[pos + 1]]) as usize;
        if len < 2 || pos + len > b.len() {
            return Err(format!(
                "truncated: the {name} segment at byte {} declares {len} bytes, {} remain",
                pos - 2,
                b.len() - pos
            ));
        }
        let seg = &b[pos + 2..pos + len];
        pos += len;
        match m {
            0xC0..=0xC3 | 0xC5..=0xC7 | 0xC9..=0xCB | 0xCD..=0xCF => {
                if seg.len() < 6 {
                    return Err(format!("corrupt: the {name} segment is too short"));
                }
                let height = u16::from_be_bytes([seg[1], seg[2]]) as usize;
                let width = u16::from_be_bytes([seg[3], seg[4]]) as usize;
                let n = seg[5] as usize;
                if seg.len() < 6 + 3 * n || n == 0 {
                    return Err(format!(
                        "corrupt: the {name} segment declares {n} components"
                    ));
                }
                let mut sampling = Vec::with_capacity(n);
                let mut ids = Vec::with_capacity(n);
                for c in 0..n {
                    let s = seg[6 + 3 * c + 1];
                    let (h, v) = ((s >> 4) as usize, (s & 15) as usize);
                    if h == 0 || v == 0 {
                        return Err(format!("corrupt: component {c} has sampling {h} x {v}"));
                    }
                    sampling.push((h, v));
                    ids.push(seg[6 + 3 * c]);
                }
                frame = Some(Frame {
                    width,
                    height,
                    sampling,
                    ids,
                    progressive: matches!(m, 0xC2 | 0xC6 | 0xCA | 0xCE),
                    arithmetic: m >= 0xC9,
                });
            }
            0xDD if seg.len() >= 2 => {
                restart_interval = u16::from_be_bytes([seg[0], seg[1]]) as usize;
            }
            0xDA => {
                let Some(f) = frame.as_ref() else {
                    return Err("corrupt: a scan (SOS) before the frame header (SOF)".into());
                };
                let ns = seg.first().copied().unwrap_or(0) as usize;
                let comps: Vec<u8> = (0..ns)
                    .filter_map(|k| seg.get(1 + 2 * k).copied())
                    .collect();
                // The entropy-coded data: up to the next marker that is not a restart.
                let start = pos;
                let mut restarts = 0usize;
                let mut stuffed = 0u64;
                loop {
                    let Some(off) = b[pos..].iter().position(|&x| x == 0xFF) else {
                        return Err(format!(
                            "truncated: scan {} starting at byte {start} has no end (no EOI \
                             marker): the file was cut in its entropy-coded data",
                            scans + 1
                        ));
                    };
                    pos += off;
                    if pos + 1 >= b.len() {
                        return Err(format!(
                            "truncated: scan {} starting at byte {start} ends in a marker \
                             prefix (no EOI)",
                            scans + 1
                        ));
                    }
                    match b[pos + 1] {
                        0x00 => {
                            stuffed += 1;
                            pos += 2;
                        }
                        0xD0..=0xD7 => {
                            restarts += 1;
                            pos += 2;
                        }
                        0xFF => pos += 1,
                        _ => break,
                    }
                }
                entropy_bytes += (pos - start) as u64 - stuffed - 2 * restarts as u64;
                scans += 1;
                if restart_interval > 0 && !f.progressive && !f.arithmetic {
                    let mcus = scan_mcus(f, &comps);
                    let expected = mcus.div_ceil(restart_interval).saturating_sub(1);
                    if restarts < expected {
                        return Err(format!(
                            "truncated or corrupt: scan {scans} has {restarts} restart markers, \
                             its {mcus} MCUs with a restart interval of {restart_interval} need \
                             {expected}"
                        ));
                    }
                }
            }
            _ => {}
        }
    }
    let Some(f) = frame else {
        return Err("corrupt: no frame header (SOF)".into());
    };
    if scans == 0 {
        return Err("corrupt: no scan (SOS): the file holds no image data".into());
    }
    if !f.arithmetic && f.height > 0 {
        // Every Huffman-coded block costs at least one bit in the first scan of its component.
        let blocks = component_blocks(&f, 0) as u64;
        if entropy_bytes * 8 < blocks {
            return Err(format!(
                "inconsistent: the frame declares {} x {} pixels ({blocks} blocks in its first \
                 component), more than its {entropy_bytes} bytes of entropy-coded data can hold \
                 (one bit per block at least): a forged or truncated header",
                f.width, f.height
            ));
        }
    }
    Ok(())
}

/// Blocks of component `c` (its own resolution, rounded up to whole blocks).
fn component_blocks(f: &Frame, c: usize) -> usize {
    let hmax = f.sampling.iter().map(|s| s.0).max().unwrap_or(1);
    let vmax = f.sampling.iter().map(|s| s.1).max().unwrap_or(1);
    let (h, v) = f.sampling[c];
    let cw = (f.width * h).div_ceil(hmax);
    let ch = (f.height * v).div_ceil(vmax);
    cw.div_ceil(8) * ch.div_ceil(8)
}

/// MCUs of a sequential scan of the components `comps` (by id).
fn scan_mcus(f: &Frame, comps: &[u8]) -> usize {
    if comps.len() == 1 {
        let c = f.ids.iter().position(|&i| i == comps[0]).unwrap_or(0);
        return component_blocks(f, c);
    }
    let hmax = f.sampling.iter().map(|s| s.0).max().unwrap_or(1);
    let vmax = f.sampling.iter().map(|s| s.1).max().unwrap_or(1);
    f.width.div_ceil(8 * hmax) * f.height.div_ceil(8 * vmax)
}

/// Reads PNM header tokens (whitespace separated, `#` comments to the end of the line).
struct Tokens<'a> {
    b: &'a [u8],
    pos: usize,
}

impl<'a> Tokens<'a> {
    fn next(&mut self) -> Option<&'a [u8]> {
        loop {
            while self.pos < self.b.len() && self.b[self.pos].is_ascii_whitespace() {
                self.pos += 1;
            }
            if self.pos < self.b.len() && self.b[self.pos] == b'#' {
                while self.pos < self.b.len()
                    && self.b[self.pos] != b'\n'
                    && self.b[self.pos] != b'\r'
                {
                    self.pos += 1;
                }
                continue;
            }
            break;
        }
        let start = self.pos;
        while self.pos < self.b.len()
            && !self.b[self.pos].is_ascii_whitespace()
            && self.b[self.pos] != b'#'
        {
            self.pos += 1;
        }
        (self.pos > start).then(|| &self.b[start..self.pos])
    }

    fn number(&mut self) -> Option<u64> {
        std::str::from_utf8(self.next()?).ok()?.parse().ok()
    }
}

/// Checks that every sample of a PGM/PPM/PAM is at most its maxval (see the module docs).
/// Headers the decoder would refuse anyway are left to it.
pub(crate) fn check_pnm(b: &[u8]) -> Check<()> {
    if b.len() < 2 || b[0] != b'P' {
        return Ok(());
    }
    let kind = b[1];
    let mut t = Tokens { b, pos: 2 };
    let (width, height, depth, maxval) = match kind {
        b'2' | b'3' | b'5' | b'6' => {
            let (Some(w), Some(h), Some(m)) = (t.number(), t.number(), t.number()) else {
                return Ok(());
            };
            (w, h, if matches!(kind, b'3' | b'6') { 3 } else { 1 }, m)
        }
        b'7' => {
            let (mut w, mut h, mut d, mut m) = (None, None, None, None);
            loop {
                let Some(key) = t.next() else { return Ok(()) };
                match key {
                    b"WIDTH" => w = t.number(),
                    b"HEIGHT" => h = t.number(),
                    b"DEPTH" => d = t.number(),
                    b"MAXVAL" => m = t.number(),
                    b"TUPLTYPE" => {
                        t.next();
                    }
                    b"ENDHDR" => break,
                    _ => return Ok(()),
                }
            }
            let (Some(w), Some(h), Some(d), Some(m)) = (w, h, d, m) else {
                return Ok(());
            };
            (w, h, d, m)
        }
        _ => return Ok(()),
    };
    if maxval == 0 || maxval > 65535 {
        return Ok(());
    }
    let Some(n) = width.checked_mul(height).and_then(|p| p.checked_mul(depth)) else {
        return Ok(());
    };
    let too_big = |i: u64, v: u64| {
        Err(format!(
            "sample {i} (pixel {}, {}) is {v}, above the maxval {maxval} of the header",
            (i / depth) % width.max(1),
            (i / depth) / width.max(1)
        ))
    };
    if matches!(kind, b'2' | b'3') {
        for i in 0..n {
            let Some(v) = t.number() else { return Ok(()) };
            if v > maxval {
                return too_big(i, v);
            }
        }
        return Ok(());
    }
    // Binary: exactly one whitespace byte after the header (PAM: the newline after ENDHDR).
    let data = &b[(t.pos + 1).min(b.len())..];
    if maxval < 256 {
        let n = (n as usize).min(data.len());
        if maxval < 255 {
            if let Some(i) = data[..n].iter().position(|&v| v as u64 > maxval) {
                return too_big(i as u64, data[i] as u64);
            }
        }
    } else if maxval < 65535 {
        let n = (n as usize).min(data.len() / 2);
        for i in 0..n {
            let v = u16::from_be_bytes([data[2 * i], data[2 * i + 1]]) as u64;
            if v > maxval {
                return too_big(i as u64, v);
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc_of_iend() {
        assert_eq!(crc32(b"IEND"), 0xae42_6082);
    }

    #[test]
    fn pnm_samples_above_maxval() {
        assert!(check_pnm(b"P5\n2 1\n100\n\x10\x64").is_ok());
        let e = check_pnm(b"P5\n2 1\n100\n\x10\x65").unwrap_err();
        assert!(e.contains("101") && e.contains("maxval 100"), "{e}");
        assert!(check_pnm(b"P2\n2 1\n# c\n15\n3 16\n")
            .unwrap_err()
            .contains("16"));
        assert!(check_pnm(b"P2 2 1 15 3 15").is_ok());
        assert!(check_pnm(b"P5\n1 1\n1000\n\x03\xe9").is_err());
        assert!(check_pnm(
            b"P7\nWIDTH 1\nHEIGHT 1\nDEPTH 1\nMAXVAL 3\nTUPLTYPE GRAYSCALE\nENDHDR\n\x04"
        )
        .is_err());
    }
}
