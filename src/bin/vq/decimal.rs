//! Fast shortest round-trip decimal text of `f64`, laid out as `format!("{v}")` writes it.
//!
//! The cells CSVs of `vq study --out` hold five floats per cell; formatting them with
//! `Display` took about an eighth of a 512x512 study's instructions. `zmij` (the formatter
//! serde_json uses) finds the shortest digits that read back as the same `f64` several times
//! faster; [`push_f64`] lays them out as `Display` does: no exponent, no trailing `.0`, `-0`
//! for negative zero. Where two shortest candidates are equally near the value (common for
//! values that come from `f32`) `zmij` rounds to the even digit and `Display` away from zero;
//! [`push_f64`] detects the exact midpoint in integer arithmetic and writes `Display`'s digit,
//! so the text is always `Display`'s (tested on 2.2 million values).

/// Appends `v` to `out` exactly as `write!(out, "{v}")` would.
pub fn push_f64(out: &mut Vec<u8>, v: f64) {
    // Outside this range `Display` writes long runs of zeros; those numbers are rare here.
    if !v.is_finite() || v != 0.0 && !(1e-15..1e17).contains(&v.abs()) {
        use std::io::Write as _;
        let _ = write!(out, "{v}");
        return;
    }
    let mut buf = zmij::Buffer::new();
    let s = buf.format_finite(v).as_bytes();
    if !s.contains(&b'e') {
        // Plain decimal (1e-5 <= |v| < 1e16): `Display`'s text but for zmij's ".0" on
        // integers, and the tie rounding.
        let body = s.strip_suffix(b".0").unwrap_or(s);
        let (last, p) = match body.iter().position(|&c| c == b'.') {
            Some(dot) => (body.len() - 1, -((body.len() - dot - 1) as i64) - 1),
            None => {
                let z = body.iter().rev().take_while(|&&c| c == b'0').count();
                (body.len() - 1 - z.min(body.len() - 1), z as i64 - 1)
            }
        };
        let even = body[last].is_ascii_digit() && body[last].is_multiple_of(2);
        if even && lowest_bit_exponent(v) == Some(p) {
            let digits: Vec<u8> = body[..=last]
                .iter()
                .copied()
                .filter(u8::is_ascii_digit)
                .skip_while(|&c| c == b'0')
                .collect();
            if is_midpoint(v.abs(), &digits, p) {
                let start = out.len();
                out.extend_from_slice(body);
                out[start + last] += 1;
                return;
            }
        }
        out.extend_from_slice(body);
        return;
    }
    let (negative, s) = match s.split_first() {
        Some((b'-', rest)) => (true, rest),
        _ => (false, s),
    };
    // zmij writes `digits[.digits][e[-]exponent]`: collect the significant digits and the
    // position of the decimal point among them (value = 0.d1 d2 ... dn x 10^point).
    let mut digits = [0u8; 24];
    let (mut n, mut point, mut exponent) = (0usize, None, 0i64);
    let mut i = 0;
    while i < s.len() {
        match s[i] {
            b'.' => point = Some(n as i64),
            b'e' | b'E' => {
                exponent = parse_exponent(&s[i + 1..]);
                break;
            }
            c => {
                if n > 0 || c != b'0' {
                    digits[n] = c;
                    n += 1;
                } else if let Some(p) = point.as_mut() {
                    // A leading zero after the point ("0.001"): moves the point left.
                    *p -= 1;
                }
            }
        }
        i += 1;
    }
    let mut point = point.unwrap_or(n as i64) + exponent;
    if n == 0 {
        point = 0;
    }
    while n > 0 && digits[n - 1] == b'0' {
        n -= 1;
    }
    // zmij rounds a tie between two shortest candidates to the even last digit, `Display`
    // away from zero: at an exact midpoint between D and D + 1 (D's last digit even), write
    // D + 1 as `Display` does. The digit is at most 8: no carry.
    if n > 0
        && digits[n - 1].is_multiple_of(2)
        && is_midpoint(v.abs(), &digits[..n], point - n as i64 - 1)
    {
        digits[n - 1] += 1;
    }
    // The layout of `Display`: no exponent, no trailing zeros after the point.
    let mut text = [0u8; 48];
    let mut len = 0;
    let mut put = |bytes: &[u8]| {
        text[len..len + bytes.len()].copy_from_slice(bytes);
        len += bytes.len();
    };
    if negative {
        put(b"-");
    }
    let digits = &digits[..n];
    if n == 0 {
        put(b"0");
    } else if point <= 0 {
        put(b"0.");
        put(&ZEROS[..(-point) as usize]);
        put(digits);
    } else if point as usize >= n {
        put(digits);
        put(&ZEROS[..point as usize - n]);
    } else {
        let (int, frac) = digits.split_at(point as usize);
        put(int);
        put(b".");
        put(frac);
    }
    out.extend_from_slice(&text[..len]);
}

/// Appends the decimal digits of `n` (no allocation, unlike `to_string`).
pub fn push_usize(out: &mut Vec<u8>, mut n: usize) {
    let mut text = [0u8; 20];
    let mut i = text.len();
    loop {
        i -= 1;
        text[i] = b'0' + (n % 10) as u8;
        n /= 10;
        if n == 0 {
            break;
        }
    }
    out.extend_from_slice(&text[i..]);
}

const ZEROS: [u8; 20] = [b'0'; 20];

/// Whether `v > 0` equals `(10 D + 5) 10^p` exactly, `D` the decimal `digits`: the midpoint
/// between `D 10^(p+1)` and `(D + 1) 10^(p+1)`. With `v = m 2^e` (m odd) and `c = 10 D + 5`
/// odd, `m 2^e = c 5^p 2^p` needs `e = p` and `m 5^-p = c` (p < 0), or `m = c 5^p` (p >= 0).
fn is_midpoint(v: f64, digits: &[u8], p: i64) -> bool {
    if lowest_bit_exponent(v) != Some(p) || p.unsigned_abs() > 27 {
        return false;
    }
    let bits = v.to_bits();
    let mantissa = (bits & ((1u64 << 52) - 1)) | (1u64 << 52);
    let m = u128::from(mantissa >> mantissa.trailing_zeros());
    let c = digits
        .iter()
        .fold(0u128, |acc, &d| acc * 10 + u128::from(d - b'0'))
        * 10
        + 5;
    let five = 5u128.pow(p.unsigned_abs() as u32);
    if p < 0 {
        m * five == c
    } else {
        m == c * five
    }
}

/// `e` of `|v| = m 2^e` with `m` odd, for normal non-zero `v`.
fn lowest_bit_exponent(v: f64) -> Option<i64> {
    let bits = v.to_bits();
    let biased = ((bits >> 52) & 0x7ff) as i64;
    if biased == 0 || biased == 0x7ff {
        return None;
    }
    let mantissa = (bits & ((1u64 << 52) - 1)) | (1u64 << 52);
    Some(biased - 1075 + i64::from(mantissa.trailing_zeros()))
}

fn parse_exponent(s: &[u8]) -> i64 {
    let (sign, s) = match s.split_first() {
        Some((b'-', rest)) => (-1, rest),
        Some((b'+', rest)) => (1, rest),
        _ => (1, s),
    };
    sign * s
        .iter()
        .fold(0i64, |acc, &c| acc * 10 + i64::from(c - b'0'))
}

#[cfg(test)]
mod tests {
    use super::push_f64;

    /// `v`'s text is `Display`'s; returns whether `zmij` alone would have differed (a tie).
    fn check(v: f64) -> bool {
        let mut out = Vec::new();
        push_f64(&mut out, v);
        assert_eq!(String::from_utf8(out).unwrap(), format!("{v}"), "{v:e}");
        // A tie: zmij's own significant digits differ from Display's.
        let significant = |t: &str| -> String {
            let m = t.split(['e', 'E']).next().unwrap_or("");
            let d: String = m.chars().filter(|c| c.is_ascii_digit()).collect();
            d.trim_start_matches('0').trim_end_matches('0').to_string()
        };
        v.is_finite()
            && significant(zmij::Buffer::new().format_finite(v)) != significant(&format!("{v}"))
    }

    #[test]
    fn f32_values_and_their_ties() {
        let mut ties = 0;
        for i in 0..1_000_000u32 {
            let v = f64::from(f32::from_bits(0x3f80_0000 + i * 2089) * 300.0);
            ties += usize::from(check(v));
        }
        println!("ties: {ties} of 1000000 f32 values");
        assert!(ties > 0, "the tie path is exercised");
    }

    #[test]
    fn integers() {
        for n in [0, 1, 9, 10, 99, 100, 12345, usize::MAX] {
            let mut out = Vec::new();
            super::push_usize(&mut out, n);
            assert_eq!(out, n.to_string().into_bytes());
        }
    }

    #[test]
    fn special_values() {
        for v in [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1,
            0.5,
            1e-7,
            1e-5,
            123.456,
            1e15,
            1e16,
            1e17,
            1e21,
            1e22,
            1e23,
            123456789012345680.0,
            f64::MAX,
            f64::MIN,
            f64::MIN_POSITIVE,
            5e-324,
            -5e-324,
            f64::EPSILON,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            511.5,
            0.6576228652524341,
            20103936675.635456,
        ] {
            assert!(!check(v), "{v:e}");
        }
    }

    #[test]
    fn random_bit_patterns_match_display() {
        // Every exponent, random mantissas (a fixed xorshift sequence), and the quantities of
        // a cells CSV (coordinates in pixels, areas, qualities in [0, 1]).
        let mut x = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        let (mut ties, mut cells_ties) = (0, 0);
        for _ in 0..200_000 {
            ties += usize::from(check(f64::from_bits(next())));
            let r = (next() >> 11) as f64 / (1u64 << 53) as f64;
            for v in [r, r * 4096.0, (r * 4096.0).round() + 0.5, r * 1e6] {
                cells_ties += usize::from(check(v));
            }
            // Every decade of the fast path and beyond its ends, and short integers.
            let k = (next() % 36) as i32 - 17;
            check(r * 10f64.powi(k));
            check(-((next() % 100_000) as f64) * 10f64.powi(k));
        }
        println!("ties: {ties} of 200000 bit patterns, {cells_ties} of 800000 CSV-like values");
        assert!(ties > 0, "the tie path is exercised");
    }
}
