//! The seeded generator (SplitMix64) against its reference sequence and its distributions.

use omnipbc_sim::rng::*;

/// The first outputs for seed 0, from the reference implementation in Vigna's
/// splitmix64.c (also Java's `SplittableRandom`): 0xE220A8397B1DCDAF, 0x6E789E6AA1B965F4.
#[test]
fn matches_the_reference_sequence() {
    let mut r = SplitMix64::new(0);
    assert_eq!(r.next_u64(), 0xE220_A839_7B1D_CDAF);
    assert_eq!(r.next_u64(), 0x6E78_9E6A_A1B9_65F4);
}

#[test]
fn uniforms_stay_in_their_intervals_and_gaussians_have_unit_variance() {
    let mut r = SplitMix64::new(7);
    let n = 100_000;
    let (mut s, mut s2) = (0.0, 0.0);
    for _ in 0..n {
        let u = r.next_f64();
        assert!((0.0..1.0).contains(&u));
        let v = r.next_open01();
        assert!(v > 0.0 && v <= 1.0);
        let g = r.next_gaussian();
        s += g;
        s2 += g * g;
    }
    let mean = s / n as f64;
    let var = s2 / n as f64 - mean * mean;
    // Standard errors: 1/sqrt(n) = 0.0032 for the mean, sqrt(2/n) = 0.0045 for the
    // variance; 5 sigma.
    assert!(mean.abs() < 0.016, "{mean}");
    assert!((var - 1.0).abs() < 0.023, "{var}");
}
