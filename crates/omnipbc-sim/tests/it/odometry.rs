//! Odometry, encoders, the driver and their scenario keys.

use omnipbc_core::VoltageLimit;
use omnipbc_sim::hardware::Driver;
use omnipbc_sim::report::{self, Run};
use omnipbc_sim::scenario::Scenario;
use proptest::prelude::*;

const PAPER: &str = include_str!("../../../../scenarios/paper-circle.toml");

fn with(replace: &[(&str, &str)], append: &str) -> String {
    let mut s = PAPER.to_string();
    for (a, b) in replace {
        assert!(s.contains(a), "{a} not in the scenario");
        s = s.replace(a, b);
    }
    s + append
}

fn run(text: &str) -> Run {
    let (s, _) = Scenario::parse(text, "test.toml").expect("valid");
    let r = report::run(&s);
    assert!(r.failure.is_none());
    r
}

fn drift(r: &Run) -> (f64, f64) {
    r.records.iter().fold((0.0f64, 0.0f64), |(p, h), rec| {
        let e = rec.measurement.q - rec.q;
        (p.max(e.x.hypot(e.y)), h.max(e.z.abs()))
    })
}

const AVERAGE: (&str, &str) = ("contact = \"switched\"", "contact = \"average\"");
const NO_SWITCH_KEYS: (&str, &str) = (
    "switch_angle = 3.141592653589793   # assumption: half a wheel turn per contact (the paper gives no rule)\ncontact_phase = [0.0, 0.0, 0.0]\n",
    "",
);
const NO_ROTATION: (&str, &str) = (
    "kind = \"ramp\"\nstart = 10.0\nrate = 0.32",
    "kind = \"constant\"",
);
const ODOMETRY: &str = "\n[measurement]\nkind = \"odometry\"\n";

/// Exact wheel angles, average contact, constant heading: the increments are exact integrals
/// of the rim speeds and R(theta) is constant, so Euler odometry is exact (to round-off).
#[test]
fn exact_odometry_reproduces_the_pose_without_rotation() {
    let r = run(&with(&[AVERAGE, NO_SWITCH_KEYS, NO_ROTATION], ODOMETRY));
    let (p, h) = drift(&r);
    eprintln!("translation only, exact angles: drift {p:e} m, {h:e} rad");
    assert!(p < 1e-9 && h < 1e-12, "drift {p:e} m, {h:e} rad");
}

/// With rotation and the average contact, the heading estimate telescopes,
/// theta_hat = theta_0 + r sum(phi_i) / (3 L_0) = theta exactly; the position has Euler's
/// error, at most |v| T |theta'| T / 2 per sample summed over the 2000 rotating samples
/// (|v| <= 0.8 * 2 pi / 30 m/s, theta' = 0.32 rad/s): 5.4e-3 m.
#[test]
fn exact_odometry_with_rotation_drifts_only_by_euler_error() {
    let r = run(&with(&[AVERAGE, NO_SWITCH_KEYS], ODOMETRY));
    let (p, h) = drift(&r);
    eprintln!("average contact, exact angles: drift {p:e} m, {h:e} rad");
    let bound = 2000.0 * (0.8 * 2.0 * std::f64::consts::PI / 30.0) * 0.01 * 0.32 * 0.01 / 2.0;
    assert!(h < 1e-9, "heading drift {h:e}");
    assert!(
        p > 0.0 && p < bound,
        "position drift {p:e} (bound {bound:e})"
    );
}

/// The switched contact makes the true heading rate sum(L_i) theta' / 3 differ from what
/// odometry assumes (L_0): the estimate drifts, and metrics.json reports it apart.
#[test]
fn switched_contact_odometry_drifts_and_is_reported() {
    let r = run(&with(&[], ODOMETRY));
    let (_, h) = drift(&r);
    let doc = serde_json::to_value(r.metrics()).expect("json");
    let reported = doc["estimate"]["drift"]["max_heading_drift_rad"]
        .as_f64()
        .expect("estimate.drift.max_heading_drift_rad");
    eprintln!("switched contact: heading drift {h:e} rad");
    assert_eq!(reported, h);
    // The drift in closed form (issue 18): odometry reads theta' as r sum(w_i) / (3 L_0) while
    // the rims turn at r w_i = (translation, summing to zero over the three wheels) + L_i
    // theta', so theta_hat - theta = int (sum L_i / (3 L_0) - 1) theta' dt. Computed here from
    // the record: on each row interval int theta' = theta(b) - theta(a), and L_i is piecewise
    // constant, so int L_i theta' = L_i(a) (theta(b) - theta(a)) + sum over its switches of
    // (L_after - L_before) (theta(b) - theta(t_s)), theta(t_s) by the cubic Hermite
    // interpolant of theta and theta' at the rows.
    let c = r.contact.as_ref().expect("wheels plant");
    let l0 = r.model.l0();
    let (d_in, d_out) = (0.147, 0.236);
    let mut expected = 0.0;
    let mut worst: f64 = 0.0;
    let mut biggest: f64 = 0.0;
    for (k, w) in r.records.windows(2).enumerate() {
        let (a, b) = (&w[0], &w[1]);
        let dt = b.t - a.t;
        let theta_at = |t: f64| {
            let s = (t - a.t) / dt;
            let (s2, s3) = (s * s, s * s * s);
            (2.0 * s3 - 3.0 * s2 + 1.0) * a.q.z
                + (s3 - 2.0 * s2 + s) * dt * a.q_dot.z
                + (-2.0 * s3 + 3.0 * s2) * b.q.z
                + (s3 - s2) * dt * b.q_dot.z
        };
        let dtheta = b.q.z - a.q.z;
        for i in 0..3 {
            let mut l = c.radii[k][i];
            let mut weighted = l * dtheta;
            // The log's convention: a switch within 1e-12 s after a row belongs to it.
            let inside = |ts: f64| ts > a.t + 1e-12 && ts <= b.t + 1e-12;
            for &ts in c.switch_times[i].iter().filter(|&&ts| inside(ts)) {
                let after = if l == d_in { d_out } else { d_in };
                weighted += (after - l) * (b.q.z - theta_at(ts.min(b.t)));
                l = after;
            }
            assert_eq!(l, c.radii[k + 1][i], "t = {}: wheel {i}'s radius", b.t);
            expected += weighted / (3.0 * l0);
        }
        expected -= dtheta;
        let got = b.measurement.q.z - b.q.z;
        worst = worst.max((got - expected).abs());
        biggest = biggest.max(expected.abs());
    }
    eprintln!("closed-form drift: largest {biggest:e} rad, deviation {worst:e} rad");
    // Measured: 0.18426 rad, deviation 2.5e-6 rad (1.3e-5 of it) over the 3000 rows: the
    // interpolation cannot follow the kink of theta' at a switch (M changes with L_i).
    assert!((biggest - h).abs() <= 1e-4 * h, "{biggest} vs {h}");
    assert!(
        worst <= 1e-4 * biggest,
        "deviation {worst:e} of {biggest:e}"
    );
    // Metrics against the true pose and against the estimate are both there and differ.
    assert!(
        doc["max_heading_error_rad"].as_f64() != doc["estimate"]["max_heading_error_rad"].as_f64()
    );
    // With the ideal measurement there is no estimate key.
    let ideal = serde_json::to_value(run(PAPER).metrics()).expect("json");
    assert!(ideal.get("estimate").is_none());
}

/// Quantised angles (500 lines x 4 x 185.7 per wheel turn), no rotation: the counts
/// telescope, so the position error is one count's rim distance through B_0^-T (< 1.8 q_r)
/// plus the heading error (< r q / L_0) times the distance travelled (< 1.7 m).
#[test]
fn encoder_quantisation_bounds_the_drift() {
    let enc = "\n[measurement.encoder]\ncounts_per_revolution = 500\nquadrature = true\n";
    let r = run(&with(
        &[AVERAGE, NO_SWITCH_KEYS, NO_ROTATION],
        &format!("{ODOMETRY}{enc}"),
    ));
    let (p, h) = drift(&r);
    let q = 2.0 * std::f64::consts::PI / (500.0 * 4.0 * 185.7);
    let q_rim = 0.06 * q;
    let l0 = 0.5 * (0.147 + 0.236);
    let bound_h = q_rim / l0;
    let bound_p = 1.8 * q_rim + bound_h * 1.7;
    eprintln!("encoders: drift {p:e} m (bound {bound_p:e}), {h:e} rad (bound {bound_h:e})");
    assert!(p > 0.0 && p < bound_p && h < bound_h);
}

/// Same seed, same bits; another seed, other bits.
#[test]
fn same_seed_gives_bit_identical_results() {
    let enc = |seed: u64| {
        format!("{ODOMETRY}\n[measurement.encoder]\ncounts_per_revolution = 500\nnoise_counts = 0.7\nseed = {seed}\n")
    };
    let csv = |text: &str| {
        let mut buf = Vec::new();
        run(text).write_timeseries(&mut buf).expect("csv");
        buf
    };
    let a = csv(&with(&[], &enc(7)));
    let b = csv(&with(&[], &enc(7)));
    let c = csv(&with(&[], &enc(8)));
    assert!(a == b, "same seed, different output");
    assert!(a != c, "different seeds, same output");
}

fn error_key(text: &str) -> String {
    match Scenario::parse(text, "bad.toml") {
        Ok(_) => panic!("accepted"),
        Err(e) => {
            let msg = e.to_string();
            assert!(msg.starts_with("bad.toml: "), "{msg}");
            e.key().to_string()
        }
    }
}

#[test]
fn bad_keys_are_named() {
    let nominal = with(&[("model = \"wheels\"", "model = \"nominal\"")], "");
    // Contact keys on the nominal plant.
    assert_eq!(error_key(&nominal), "plant.contact");
    assert_eq!(
        error_key(&with(
            &[
                ("contact = \"switched\"", ""),
                NO_SWITCH_KEYS,
                ("model = \"wheels\"", "model = \"nominal\"")
            ],
            ODOMETRY
        )),
        "measurement.kind"
    );
    assert_eq!(
        error_key(&with(&[], "\n[driver]\npwm_level = 10\n")),
        "driver.pwm_level"
    );
    assert_eq!(
        error_key(&with(&[], "\n[driver]\npwm_levels = 10\n")),
        "driver.pwm_levels"
    );
    assert_eq!(
        error_key(&with(&[], "\n[driver]\ndead_zone = -1.0\n")),
        "driver.dead_zone"
    );
    assert_eq!(
        error_key(&with(
            &[("contact = \"switched\"", "contact = \"switch\"")],
            ""
        )),
        "plant.contact"
    );
    assert_eq!(
        error_key(&with(
            &[("switch_angle = 3.141592653589793", "switch_angle = 0.0")],
            ""
        )),
        "plant.switch_angle"
    );
    assert_eq!(
        error_key(&with(
            &[(
                "gear_ratio = 185.7 ",
                "gear_ratio = 185.7\narmature_inductance = 1e-4 "
            )],
            ""
        )),
        "plant.step"
    );
    assert_eq!(
        error_key(&with(&[], "\n[measurement]\nkind = \"odometry\"\n[measurement.encoder]\ncounts_per_revolution = 0\n")),
        "measurement.encoder.counts_per_revolution"
    );
    assert_eq!(
        error_key(&with(&[], "\n[measurement]\nkind = \"odometry\"\n[measurement.encoder]\ncounts_per_revolution = 500\nphase = [0.0, 1.0, 0.5]\n")),
        "measurement.encoder.phase[1]"
    );
}

/// `phase`: the count is `floor(phi N / (2 pi) + phase)`. With `N` = 4 x 100 x 1 = 400 counts
/// per wheel turn, `phi = 2 pi 2.7 / 400` (2.7 counts) reads 2 at phases 0 and 0.29, 3 at 0.31
/// and 0.99 (the edge is at 0.3).
#[test]
fn the_encoder_phase_shifts_the_count() {
    use omnipbc_sim::hardware::EncoderSpec;
    use omnipbc_sim::odometry::Encoders;
    let phi = core::f64::consts::TAU * 2.7 / 400.0;
    for (phase, count) in [(0.0, 2), (0.29, 2), (0.31, 3), (0.99, 3)] {
        let spec = EncoderSpec {
            counts_per_revolution: 100,
            quadrature: true,
            noise_counts: 0.0,
            seed: 0,
            phase: [phase; 3],
        };
        let mut enc = Encoders::new(&spec, 1.0);
        let c = enc.counts(&nalgebra::Vector3::new(phi, phi, phi));
        assert_eq!(c, [count; 3], "phase {phase}");
    }
}

proptest! {
    /// The driver chain holds its bounds: |u_out| <= limit; the PWM output is a whole number
    /// of steps within half a step of the clamped command; the dead zone never adds voltage,
    /// never flips the sign, takes off at most the dead zone, and is 0 exactly inside it.
    #[test]
    fn driver_holds_its_bounds(
        u in -100.0..100.0f64, limit in 1.0..48.0f64, levels in 1u32..5000, dz in 0.0..2.0f64,
    ) {
        let clamp = Driver { limit: VoltageLimit::clamp(Some(limit)), pwm_step: None, dead_zone: None }.apply_one(u);
        prop_assert!(clamp.abs() <= limit && (clamp == u || clamp.abs() == limit));
        let step = limit / levels as f64;
        let pwm = Driver { limit: VoltageLimit::clamp(Some(limit)), pwm_step: Some(step), dead_zone: None }.apply_one(u);
        prop_assert!(pwm.abs() <= limit * (1.0 + 1e-12));
        prop_assert!((pwm - clamp).abs() <= 0.5 * step * (1.0 + 1e-9));
        let k = pwm / step;
        prop_assert!((k - k.round()).abs() < 1e-6);
        let dead = Driver { limit: VoltageLimit::clamp(None), pwm_step: None, dead_zone: Some(dz) }.apply_one(u);
        prop_assert!(dead.abs() <= u.abs());
        prop_assert!(dead == 0.0 || dead.signum() == u.signum());
        // Round-off of the subtraction is relative to |u|, not to the dead zone.
        prop_assert!((u - dead).abs() <= dz + 4.0 * f64::EPSILON * u.abs());
        prop_assert_eq!(dead == 0.0, u.abs() <= dz);
    }
}

const EXPERIMENT: &str = include_str!("../../../../scenarios/paper-experiment.toml");

/// The paper's experiment with every non-ideality on: it completes, the stick-slip friction
/// changes mode a bounded number of times (each wheel's rim speed reverses a few times per
/// lap; chatter would give thousands), the backlash engages and releases fewer times than
/// there are samples (the gears rattle, tens of ms apart, while a wheel's load passes
/// through zero; integrator chatter would give one or more per step), and the same file
/// gives the same bits twice.
#[test]
fn paper_experiment_runs_without_chatter_and_reproducibly() {
    let r = run(EXPERIMENT);
    let doc = serde_json::to_value(r.metrics()).expect("json");
    let friction = doc["contact"]["friction_events"]
        .as_u64()
        .expect("friction_events");
    let backlash = doc["contact"]["backlash_events"]
        .as_u64()
        .expect("backlash_events");
    eprintln!("paper-experiment: {friction} friction events, {backlash} backlash events");
    assert!(friction < 50, "{friction} friction events");
    assert!(backlash < 1000, "{backlash} backlash events");
    // The voltage limit holds on every row.
    assert!(r.records.iter().all(|rec| rec.u.amax() <= 24.0));
    let csv = |run: &Run| {
        let mut buf = Vec::new();
        run.write_timeseries(&mut buf).expect("csv");
        buf
    };
    assert!(csv(&r) == csv(&run(EXPERIMENT)));
}
