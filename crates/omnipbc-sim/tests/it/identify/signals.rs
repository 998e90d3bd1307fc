//! `identify::excite` with `--signal prbs` and `--signal multisine`: within the voltage limit,
//! spectra from the DFT of one period against what the construction implies, and the
//! identification of the simulated log against the robot's own eq. (5) coefficients.

use super::{load, paper_robot, truth, COARSE};
use omnipbc_sim::identify::excite::{self, max_length_sequence, Design, Signal, REPEATS};
use omnipbc_sim::identify::{identify, Options};

/// `|X_k|` of the DFT of `x` at harmonic `k`.
fn dft_abs(x: &[f64], k: usize) -> f64 {
    let n = x.len() as f64;
    let (mut re, mut im) = (0.0, 0.0);
    for (j, v) in x.iter().enumerate() {
        let a = core::f64::consts::TAU * (k * j) as f64 / n;
        re += v * a.cos();
        im -= v * a.sin();
    }
    (re * re + im * im).sqrt()
}

/// A maximum-length sequence has period `2^n - 1`, one more +1 than -1 (or the other way),
/// and a flat spectrum: `|X_k|^2 = N + 1` for every `k != 0` (its autocorrelation is N at lag 0
/// and -1 elsewhere). A wrong tap breaks all three.
#[test]
fn max_length_sequences_have_a_flat_spectrum() {
    for order in [5, 6, 7, 9, 10] {
        let s = max_length_sequence(order, 12345).expect("listed order");
        let n = s.len();
        assert_eq!(n, (1 << order) - 1);
        assert_eq!(s.iter().sum::<f64>().abs(), 1.0, "order {order}");
        for k in 1..n {
            let p = dft_abs(&s, k).powi(2);
            assert!(
                (p - (n + 1) as f64).abs() < 1e-6 * n as f64,
                "order {order} k {k}: {p}"
            );
        }
    }
    assert!(max_length_sequence(8, 1).is_none());
}

/// The body-direction inputs `B_0 u` of one period of the estimation part, per direction.
fn body_inputs(s: &omnipbc_sim::scenario::Scenario, e: &excite::Experiment) -> [Vec<f64>; 3] {
    let seg = &e.segments[0];
    let period = e.period.expect("broadband");
    let a = ((seg.start + (REPEATS - 1) as f64 * period) / e.sample_time).round() as usize;
    let b = a + (period / e.sample_time).round() as usize;
    let b0 = s.model.body_input();
    let g = nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, 1.0, 1.0 / s.model.l0()));
    core::array::from_fn(|d| {
        (a..b)
            .map(|k| (g * b0 * nalgebra::Vector3::from(e.u[k]))[d])
            .collect()
    })
}

/// The default experiment with `signal`.
fn design(s: &omnipbc_sim::scenario::Scenario, signal: Signal) -> excite::Experiment {
    excite::design(
        s,
        &Design {
            signal,
            ..Design::default()
        },
    )
}

#[test]
fn broadband_signals_stay_within_the_limit_and_cover_their_band() {
    let s = load(&paper_robot(COARSE.0, COARSE.1, 1));
    let limit = s.voltage_limit.expect("24 V");
    for signal in [Signal::Prbs, Signal::Multisine] {
        let e = design(&s, signal);
        let peak = e.u.iter().flatten().fold(0.0f64, |a, v| a.max(v.abs()));
        assert!(
            peak <= 0.5 * limit * (1.0 + 1e-12) && peak > 0.49 * limit,
            "{peak}"
        );
        let band = e.band.expect("band");
        let period = e.period.expect("period");
        // Twice the fastest pole D/M (44.3 and 45.7 1/s), in Hz.
        let (md, dd) = (s.model.mass_diag(), s.model.damping_diag());
        let f_hi = 2.0 * (dd.x / md.x).max(dd.z / md.z) / core::f64::consts::TAU;
        let x = body_inputs(&s, &e);
        let n = x[0].len();
        let kmax = (band[1] * period).floor() as usize;
        match signal {
            Signal::Multisine => {
                assert!((band[1] - f_hi).abs() <= 1.0 / period, "{band:?} vs {f_hi}");
                // Sampled cosines are orthogonal over a period: direction d has |X_k| = N/2
                // times its scale at its harmonics (k - 1 = d mod 3) and 0 elsewhere.
                for (d, xd) in x.iter().enumerate() {
                    let on: Vec<f64> = (1..=kmax)
                        .filter(|k| (k - 1) % 3 == d)
                        .map(|k| dft_abs(xd, k))
                        .collect();
                    let level = on[0];
                    for v in &on {
                        assert!(
                            (v / level - 1.0).abs() < 1e-9,
                            "direction {d}: {v} vs {level}"
                        );
                    }
                    for k in (1..=kmax + 5).filter(|k| (k - 1) % 3 != d || *k > kmax) {
                        assert!(dft_abs(xd, k) < 1e-9 * level, "direction {d}, k {k}");
                    }
                }
            }
            _ => {
                // Bits held for m samples: |X_k| = sqrt(N_bits + 1) |sum_(i<m) e^(-2 pi i k i / n)|
                // times the scale, within 3 dB of the lowest harmonic up to 0.44 / T_b.
                assert!(band[1] >= f_hi, "{band:?} vs {f_hi}");
                for xd in &x {
                    let low = dft_abs(xd, 1);
                    for k in 1..=kmax {
                        let v = dft_abs(xd, k);
                        assert!(v * v >= 0.5 * low * low, "k {k}: {v} vs {low}");
                    }
                }
                assert!(n as f64 * e.sample_time >= 10.0);
            }
        }
    }
}

/// The simulated log of each broadband experiment (paper robot, coarse encoder) identifies
/// the robot's eq. (5) coefficients within 1 % and within 4 standard errors.
#[test]
fn broadband_experiments_identify_the_robot() {
    let text = paper_robot(COARSE.0, COARSE.1, 3);
    let s = load(&text);
    for signal in [Signal::Prbs, Signal::Multisine] {
        let e = design(&s, signal);
        let log = excite::simulate(&s, &e).expect("simulates");
        let id = identify(
            &log,
            &s,
            &text,
            "log.csv",
            &Options {
                holdout: e.holdout,
                ..Options::default()
            },
        )
        .expect("identifies");
        for (est, tr) in id.estimates.iter().zip(truth(&s)) {
            let (v, se) = (est.value.expect("value"), est.std_error.expect("se"));
            assert!(
                ((v - tr) / tr).abs() < 0.01 && ((v - tr) / se).abs() < 4.0,
                "{signal:?} {}: {v} vs {tr} (se {se})",
                est.name
            );
        }
    }
}
