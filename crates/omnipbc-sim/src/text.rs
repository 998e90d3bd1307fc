//! How user-given strings and numbers appear in messages: a string with a control character
//! (an escape sequence, a newline that would forge a line) is shown escaped, as Rust's `{:?}`
//! does; numbers in a compact form (no hundreds of digits).

use std::path::Path;

/// `s` as it is when it holds no control character, else escaped and quoted (`{:?}`).
pub fn quoted(s: &str) -> String {
    if s.chars().any(char::is_control) {
        format!("{s:?}")
    } else {
        s.to_string()
    }
}

/// A path for a message, escaped like [`quoted`].
pub fn quoted_path(p: &Path) -> String {
    quoted(&p.display().to_string())
}

/// `v` for a message: as Rust prints it for magnitudes in `[1e-4, 1e15)` (`0.01`, `185.7`,
/// `2000000`), else in exact scientific form (`1e-12`, `1e300`), never hundreds of digits.
pub fn num(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && a.is_finite() && !(1e-4..1e15).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// `v` with `digits` decimals for a measured quantity (`3.9121`), in scientific form
/// (`1.8774e19`) outside `[1e-4, 1e6)`.
pub fn fixed(v: f64, digits: usize) -> String {
    let a = v.abs();
    if a != 0.0 && a.is_finite() && !(1e-4..1e6).contains(&a) {
        format!("{v:.digits$e}")
    } else {
        format!("{v:.digits$}")
    }
}

/// Appends `v` to `out` exactly as `format!("{v}")` writes it (the shortest digits that read
/// back as `v`, in plain decimal notation, `NaN`, `inf`), without an allocation per number:
/// the digits come from [`zmij`] and are laid out in `{}`'s notation here.
///
/// The two differ only where two shortest candidates are equally close to `v` (an exact tie,
/// `1 + 2^-17 = 1.00000762939453125` has `...312` and `...313` at 17 digits): zmij rounds such
/// a tie to even, `{}` up. A tie needs `v` to be exactly the midpoint, i.e. to have one more
/// fractional binary digit than the shortest form has decimal ones, which this checks; there
/// (and for `|v| >= 1e15`, where integer ties live) `{}` itself writes the number. Tests
/// compare the result with `{}` over random bit patterns and over dyadic fractions.
pub fn push_display_f64(out: &mut Vec<u8>, v: f64) {
    use std::io::Write as _;
    let start = out.len();
    // NaN and infinities also take `{}`.
    if v.is_nan() || v.abs() >= 1e15 || !push_zmij_plain(out, v) {
        out.truncate(start);
        // Writing into a Vec cannot fail.
        let _ = write!(out, "{v}");
    }
}

/// [`push_display_f64`] through zmij; false where `{}` could round differently (an exact tie).
fn push_zmij_plain(out: &mut Vec<u8>, v: f64) -> bool {
    let start = out.len();
    let mut buf = zmij::Buffer::new();
    let s = buf.format(v).as_bytes();
    // zmij writes plain notation from 1e-5 up (to 1e16), so only small numbers need a look
    // for the exponent.
    let exp_at = if v == 0.0 || v.abs() >= 1e-5 {
        None
    } else {
        s.iter().position(|&c| c == b'e')
    };
    match exp_at {
        // Plain notation already; `{}` writes no ".0" after an integer.
        None => out.extend_from_slice(s.strip_suffix(b".0").unwrap_or(s)),
        Some(e) => {
            // `d.ddde-x` (or `de-x`; only small magnitudes arrive here): the digits with the
            // first one at 10^-x.
            let (mantissa, exponent) = (&s[..e], &s[e + 1..]);
            let (negative, mantissa) = match mantissa.split_first() {
                Some((b'-', rest)) => (true, rest),
                _ => (false, mantissa),
            };
            let Some((b'-', exp_digits)) = exponent.split_first() else {
                return false;
            };
            let magnitude = exp_digits
                .iter()
                .fold(0usize, |acc, d| acc * 10 + usize::from(d - b'0'));
            if negative {
                out.push(b'-');
            }
            // 0.000ddd: `magnitude - 1` zeros after the point.
            out.extend_from_slice(b"0.");
            out.resize(out.len() + magnitude.saturating_sub(1), b'0');
            out.extend(mantissa.iter().copied().filter(|&c| c != b'.'));
        }
    }
    let written = &out[start..];
    let decimals = written
        .iter()
        .position(|&c| c == b'.')
        .map_or(0, |p| written.len() - p - 1);
    fractional_bits(v) != decimals + 1
}

/// The number of binary digits after the point in `v`'s exact value (0 for an integer).
fn fractional_bits(v: f64) -> usize {
    let bits = v.to_bits();
    let biased = ((bits >> 52) & 0x7ff) as i64;
    let fraction = bits & ((1u64 << 52) - 1);
    let (mantissa, exp) = if biased == 0 {
        (fraction, -1074)
    } else {
        (fraction | (1u64 << 52), biased - 1075)
    };
    if mantissa == 0 {
        return 0;
    }
    let e = exp + i64::from(mantissa.trailing_zeros());
    usize::try_from(-e).unwrap_or(0)
}
