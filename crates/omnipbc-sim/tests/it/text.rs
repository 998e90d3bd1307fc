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

/// `push_display_f64` against the standard library's `{}`, an independent implementation of
/// the same notation (Grisu with a Dragon fallback, where zmij is Schubfach-based).
fn display(v: f64) -> String {
    let mut out = Vec::new();
    omnipbc_sim::text::push_display_f64(&mut out, v);
    String::from_utf8(out).expect("ASCII")
}

#[test]
fn push_display_f64_matches_std_on_edge_values() {
    let cases = [
        0.0,
        -0.0,
        1.0,
        -1.0,
        0.1,
        1e15,
        1e16,
        123456789012345680.0,
        1e-4,
        1e-5,
        1.5e-5,
        1e-6,
        1e-7,
        -2.5e-10,
        5e-324,
        -5e-324,
        2.2250738585072014e-308,
        1e300,
        f64::MAX,
        f64::MIN,
        f64::EPSILON,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        185.7,
        0.147,
        9007199254740993.0,
        // Exact ties between two shortest candidates: `{}` rounds them up.
        1.0 + 2f64.powi(-17),
        3.0 + 5.0 * 2f64.powi(-17),
        8.0 + 2f64.powi(-16),
        -(8.0 + 2f64.powi(-16)),
        2252494714.0820313,
        9.5e-7 + 2f64.powi(-40),
    ];
    for v in cases {
        assert_eq!(display(v), format!("{v}"), "bits {:#x}", v.to_bits());
    }
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(50_000))]
    #[test]
    fn push_display_f64_matches_std_on_any_bit_pattern(bits in proptest::prelude::any::<u64>()) {
        let v = f64::from_bits(bits);
        proptest::prop_assert_eq!(display(v), format!("{v}"));
    }

    #[test]
    fn push_display_f64_matches_std_on_dyadic_fractions(m in -(1i64 << 53)..(1i64 << 53), k in 0i32..80) {
        // m / 2^k: the values with few fractional bits, where exact ties live.
        let v = m as f64 * 2f64.powi(-k);
        proptest::prop_assert_eq!(display(v), format!("{v}"));
    }

    #[test]
    fn push_display_f64_matches_std_at_simulation_magnitudes(m in -1.0e3f64..1.0e3, e in -12i32..4) {
        let v = m * 10f64.powi(e);
        proptest::prop_assert_eq!(display(v), format!("{v}"));
    }
}

/// Rows written through `DisplayWriter`, each value in its own column, comma-separated.
fn written_rows(rows: &[Vec<f64>]) -> String {
    let mut w = DisplayWriter::new(rows.first().map_or(0, Vec::len), 0);
    for row in rows {
        for (i, &v) in row.iter().enumerate() {
            if i > 0 {
                w.push_byte(b',');
            }
            w.push_f64(i, v);
        }
        w.push_byte(b'\n');
    }
    String::from_utf8(w.into_bytes()).expect("ASCII")
}

/// The same rows through `{}`, each number formatted on its own.
fn std_rows(rows: &[Vec<f64>]) -> String {
    rows.iter()
        .map(|r| {
            let cells: Vec<String> = r.iter().map(|v| format!("{v}")).collect();
            cells.join(",") + "\n"
        })
        .collect()
}

#[test]
fn display_writer_copies_repeated_values_as_std_writes_them() {
    let quiet_nan = f64::NAN;
    let other_nan = f64::from_bits(f64::NAN.to_bits() | 1);
    // Repeats within a row: the same number in two columns, 0.0 beside -0.0, two NaNs.
    let first = vec![
        0.1,
        0.1,
        0.0,
        -0.0,
        quiet_nan,
        other_nan,
        1e-7,
        2.5e20,
        f64::INFINITY,
    ];
    let rows = vec![
        first.clone(),
        // Every column as in the previous row.
        first,
        // Columns swapped: each value was written before, in another column.
        vec![
            -0.0,
            0.0,
            0.1,
            1e-7,
            other_nan,
            quiet_nan,
            f64::INFINITY,
            0.1,
            2.5e20,
        ],
        // New values beside old ones; a tie that `{}` rounds up, twice.
        vec![
            1.0 + 2f64.powi(-17),
            1.0 + 2f64.powi(-17),
            -0.0,
            -1e-300,
            5e-324,
            quiet_nan,
            f64::NEG_INFINITY,
            185.7,
            -185.7,
        ],
    ];
    assert_eq!(written_rows(&rows), std_rows(&rows));
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(2_000))]
    /// Rows drawn from a small pool of values (many repeats in and across columns, and
    /// more distinct values than the writer remembers, so remembered ones are replaced).
    #[test]
    fn display_writer_matches_std_on_rows_with_repeats(
        pool in proptest::collection::vec(proptest::prelude::any::<u64>(), 1..200),
        picks in proptest::collection::vec(proptest::collection::vec(0usize..1000, 12), 1..40),
    ) {
        let rows: Vec<Vec<f64>> = picks
            .iter()
            .map(|r| r.iter().map(|&i| f64::from_bits(pool[i % pool.len()])).collect())
            .collect();
        proptest::prop_assert_eq!(written_rows(&rows), std_rows(&rows));
    }
}
