//! `identify::log`.

use omnipbc_sim::identify::log::*;

fn rows(n: usize) -> String {
    let mut s = String::from("t,u1,u2,u3,x,y,theta\n");
    for k in 0..n {
        s.push_str(&format!("{},1,2,3,0,0,0\n", k as f64 * 0.01));
    }
    s
}

#[test]
fn a_good_log_is_read_with_its_lines() {
    let log = Log::parse(&rows(60), "l.csv").expect("parses");
    assert_eq!(log.t.len(), 60);
    assert_eq!(log.lines[0], 2);
    assert_eq!(log.u[3], [1.0, 2.0, 3.0]);
}

#[test]
fn bad_logs_name_line_and_column() {
    let e =
        Log::parse(&rows(60).replace("t,u1,u2,u3", "t,u1,u2,u4"), "l.csv").expect_err("u3 missing");
    assert!(e.found.contains("missing u3"), "{e}");
    let bad = rows(60).replacen("0.03,1,2,3", "0.03,1,NaN,3", 1);
    let e = Log::parse(&bad, "l.csv").expect_err("NaN");
    assert_eq!(e.place, "line 5, column u2");
    let bad = rows(60).replacen("0.03,", "0.01,", 1);
    let e = Log::parse(&bad, "l.csv").expect_err("unsorted");
    assert_eq!(e.place, "line 5, column t");
    let e = Log::parse(&rows(10), "l.csv").expect_err("short");
    assert_eq!(e.found, "10 rows");
}
