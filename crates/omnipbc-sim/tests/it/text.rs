//! How user strings and numbers appear in messages.

use omnipbc_sim::text::*;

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
    assert_eq!(num(2e6), "2000000");
    assert_eq!(num(f64::INFINITY), "inf");
    assert_eq!(fixed(3.91214, 4), "3.9121");
    assert_eq!(fixed(18773971801532953823.0, 4), "1.8774e19");
    assert_eq!(fixed(0.0, 4), "0.0000");
}
