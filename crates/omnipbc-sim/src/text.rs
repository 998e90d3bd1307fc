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

/// `x` in at most about a dozen characters: the shortest exact form when it is short
/// (`0.01`, `185.7`), else scientific with five significant digits (`1.8774e19`).
pub fn num(x: f64) -> String {
    let plain = format!("{x}");
    if plain.len() <= 12 {
        return plain;
    }
    let exact = format!("{x:e}");
    if exact.len() <= 12 {
        return exact;
    }
    format!("{x:.4e}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_characters_are_escaped() {
        assert_eq!(quoted("circle"), "circle");
        assert_eq!(
            quoted("circ\u{1b}[2J\nerror: forged line"),
            "\"circ\\u{1b}[2J\\nerror: forged line\""
        );
        assert!(!quoted("a\rb").contains('\r'));
    }

    #[test]
    fn numbers_are_compact() {
        assert_eq!(num(0.01), "0.01");
        assert_eq!(num(185.7), "185.7");
        assert_eq!(num(1e300), "1e300");
        assert_eq!(num(0.000000000001), "1e-12");
        assert_eq!(num(18773971801532953823.0), "1.8774e19");
        assert_eq!(num(2e6), "2000000");
        assert_eq!(num(f64::INFINITY), "inf");
    }
}
