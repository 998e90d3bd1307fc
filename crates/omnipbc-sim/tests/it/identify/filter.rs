//! `identify::filter`.

use omnipbc_sim::identify::filter::*;

/// On `v = t^2` (after the transient) the outputs are those of the filter's closed form:
/// `F t^2 = (t - 5/w)^2 + 5/w^2`, so `s F v = 2 (t - 5/w)` and `s^2 F v = 2`; the
/// interpolation correction makes the first exact too (linear interpolation of `t^2` is
/// `h^2 / 6` high on average).
#[test]
fn derivatives_of_a_parabola_follow_the_closed_form() {
    let svf = Svf { bandwidth: 20.0 };
    let w = svf.bandwidth;
    for irregular in [false, true] {
        let mut t = vec![0.0];
        for k in 0..400 {
            let last = *t.last().expect("non-empty");
            let h = if irregular && k % 3 == 0 {
                0.013
            } else if irregular {
                0.007
            } else {
                0.01
            };
            t.push(last + h);
        }
        let v: Vec<f64> = t.iter().map(|t| t * t).collect();
        let out = svf.apply(&t, &v, Hold::Linear);
        let tol0 = if irregular { 3e-5 } else { 1e-9 };
        for (tk, o) in t.iter().zip(&out) {
            if *tk < 2.0 {
                continue;
            }
            let f = (tk - 5.0 / w).powi(2) + 5.0 / (w * w);
            assert!((o[0] - f).abs() < tol0, "t {tk}: {} vs {f}", o[0]);
            assert!((o[1] - 2.0 * (tk - 5.0 / w)).abs() < 1e-4);
            assert!((o[2] - 2.0).abs() < 1e-3, "{}", o[2]);
        }
    }
}
