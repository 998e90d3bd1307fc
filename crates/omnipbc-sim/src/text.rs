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
