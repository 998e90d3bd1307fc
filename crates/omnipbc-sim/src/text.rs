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
/// `v` is finite and below 1e15 in magnitude.
fn push_zmij_plain(out: &mut Vec<u8>, v: f64) -> bool {
    let mut buf = zmij::Buffer::new();
    let s = buf.format_finite(v).as_bytes();
    // zmij writes plain notation from 1e-5 up (to 1e16), so only small numbers need a look
    // for the exponent.
    let exp_at = if v == 0.0 || v.abs() >= 1e-5 {
        None
    } else {
        s.iter().position(|&c| c == b'e')
    };
    let fraction_bits = fractional_bits(v);
    let decimals = match exp_at {
        // Plain notation already; `{}` writes no ".0" after an integer.
        None => {
            let plain = s.strip_suffix(b".0").unwrap_or(s);
            out.extend_from_slice(plain);
            // A tie needs `decimals + 1` fractional bits, and `decimals + 1 <= plain.len()`
            // (a point and a digit before it, or no point and no decimals): more bits than
            // characters rule a tie out without counting the decimals.
            if fraction_bits > plain.len() {
                return true;
            }
            plain
                .iter()
                .position(|&c| c == b'.')
                .map_or(0, |p| plain.len() - p - 1)
        }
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
            let zeros = magnitude.saturating_sub(1);
            out.resize(out.len() + zeros, b'0');
            // The mantissa's digits: the first, then those after its point.
            let Some((first, rest)) = mantissa.split_first() else {
                return false;
            };
            let rest = rest.strip_prefix(b".").unwrap_or(rest);
            out.push(*first);
            out.extend_from_slice(rest);
            zeros + 1 + rest.len()
        }
    };
    fraction_bits != decimals + 1
}

/// Numbers written into one buffer exactly as [`push_display_f64`] writes them, where a
/// number bit for bit equal to one written before (the previous row's value of the same
/// column, or a recent value of any column) is copied from where it was written instead of
/// formatted again. `timeseries.csv` repeats many values: a constant column, a command equal
/// to the applied voltage below the limit, a measurement equal to the state on an ideal
/// sensor.
pub struct DisplayWriter {
    out: Vec<u8>,
    /// Per column: the last value written in it.
    last: Vec<Written>,
    /// Recent values by a hash of their bits (a later value overwrites its slot).
    recent: [Written; RECENT],
}

/// A number's bits and where its text lies in [`DisplayWriter`]'s buffer (none when empty).
#[derive(Clone, Copy)]
struct Written {
    bits: u64,
    start: usize,
    end: usize,
}

const NOTHING: Written = Written {
    bits: 0,
    start: 0,
    end: 0,
};

/// The slots of [`DisplayWriter::recent`], a power of two.
const RECENT: usize = 64;

impl DisplayWriter {
    /// An empty buffer with room for `bytes`, for rows of `columns` numbers.
    pub fn new(columns: usize, bytes: usize) -> Self {
        Self {
            out: Vec::with_capacity(bytes),
            last: vec![NOTHING; columns],
            recent: [NOTHING; RECENT],
        }
    }

    /// Appends `v` as `format!("{v}")` writes it, as the value of `column` (an index below
    /// the `columns` given to [`DisplayWriter::new`] is compared with the previous value of
    /// that column first; any index with the recent values).
    #[inline]
    pub fn push_f64(&mut self, column: usize, v: f64) {
        let bits = v.to_bits();
        // Fibonacci hashing: the top bits of the product mix all of `bits`.
        let slot =
            (bits.wrapping_mul(0x9e37_79b9_7f4a_7c15) >> (64 - RECENT.trailing_zeros())) as usize;
        let last = self.last.get(column).copied().unwrap_or(NOTHING);
        let recent = self.recent[slot];
        let start = self.out.len();
        if last.holds(bits) {
            self.out.extend_from_within(last.start..last.end);
        } else if recent.holds(bits) {
            self.out.extend_from_within(recent.start..recent.end);
        } else {
            push_display_f64(&mut self.out, v);
        }
        let written = Written {
            bits,
            start,
            end: self.out.len(),
        };
        if let Some(l) = self.last.get_mut(column) {
            *l = written;
        }
        self.recent[slot] = written;
    }

    /// Appends one byte (a separator).
    #[inline]
    pub fn push_byte(&mut self, b: u8) {
        self.out.push(b);
    }

    /// The bytes written.
    pub fn into_bytes(self) -> Vec<u8> {
        self.out
    }

    /// The bytes written so far.
    pub fn bytes(&self) -> &[u8] {
        &self.out
    }

    /// Empties the buffer (keeping its memory) and forgets the values written, as a new
    /// writer for the same columns.
    pub fn clear(&mut self) {
        self.out.clear();
        self.last.fill(NOTHING);
        self.recent = [NOTHING; RECENT];
    }
}

impl Written {
    /// Whether this holds the text of the number with `bits`.
    fn holds(&self, bits: u64) -> bool {
        self.bits == bits && self.end > self.start
    }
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
