//! `omnipbc_sim::tune`: a known optimum from the closed-form poles, determinism, and a
//! resumed tune that gives the same journal byte for byte.

use omnipbc_sim::scenario::checks::linear_equivalent;
use omnipbc_sim::scenario::Scenario;
use omnipbc_sim::tune::{self, journal_path, Options, Tuner};
use std::path::{Path, PathBuf};

fn base() -> String {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper-circle-nominal.toml");
    std::fs::read_to_string(p)
        .expect("paper-circle-nominal.toml")
        .replace("duration = 30.0", "duration = 6.0")
        .replace(
            "windows = [[0.0, 10.0], [10.0, 30.0]]",
            "windows = [[0.0, 6.0]]",
        )
}

/// The nominal circle, K_p on x and y tuned in [5, 2000] from 20 to minimise the RMS error,
/// with the damping ratio of the linear equivalent at least `zeta`.
fn damping_tune(zeta: f64, budget: usize) -> String {
    format!(
        "{}\n[tune]\nbudget = {budget}\n\n[[tune.gains]]\nkey = \"kp\"\naxes = [0, 1]\nmin = 5.0\nmax = 2000.0\n\n\
         [[tune.objective]]\nmetric = \"rms_translation_error_m\"\n\n\
         [tune.constraints]\nmin_damping_ratio = {zeta}\n",
        base()
    )
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("omnipbc-tune-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn run(tuner: &Tuner, dir: &Path, stop_after: Option<usize>) -> tune::Outcome {
    tune::execute(
        tuner,
        dir,
        &Options {
            on_eval: &|_, _| {},
            stop_after,
            restart: false,
        },
    )
    .expect("tune")
}

/// On the nominal plant a larger K_p tracks better, and the damping ratio of
/// `M e'' + D e' + K_p e = 0` is `zeta = D / (2 sqrt(K_p M))`: the constrained optimum is the
/// boundary `K_p* = D^2 / (4 M zeta^2)`, from the characteristic polynomial's coefficients.
#[test]
fn the_damping_constraint_puts_the_optimum_on_the_closed_form_boundary() {
    let zeta = 1.2;
    let text = damping_tune(zeta, 60);
    let (s, _) = Scenario::parse(&text, "t.toml").expect("scenario");
    let le = linear_equivalent(&s, &s.model).expect("passivity has one");
    let (m, d) = (le.axes[0].plant_m, le.axes[0].plant_d);
    let expected = d * d / (4.0 * m * zeta * zeta);
    assert!(expected > 20.0 && expected < 2000.0, "K_p* = {expected}");
    let tuner = Tuner::new(&text, "t.toml").expect("tuner");
    let dir = scratch("boundary");
    let o = run(&tuner, &dir, None);
    let best = &o.evals[o.best];
    assert_eq!(best.violation, 0.0, "{best:?}");
    let rel = (best.gains[0] - expected).abs() / expected;
    assert!(
        rel < 1e-3,
        "K_p = {} vs K_p* = {expected} (relative {rel:.2e})",
        best.gains[0]
    );
    // The constraint is what stops it: without it the gain runs past the boundary.
    let free = text.replace(&format!("min_damping_ratio = {zeta}\n"), "");
    let tuner = Tuner::new(&free, "t.toml").expect("tuner");
    let dir2 = scratch("free");
    let o = run(&tuner, &dir2, None);
    assert!(
        o.evals[o.best].gains[0] > 1.2 * expected,
        "{:?}",
        o.evals[o.best]
    );
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&dir2);
}

/// An infeasible start (K_p = 20 against zeta >= 10 needs K_p below the bound 5) is flagged:
/// the best point keeps a violation.
#[test]
fn an_unreachable_constraint_leaves_the_best_point_infeasible() {
    let text = damping_tune(10.0, 8);
    let tuner = Tuner::new(&text, "t.toml").expect("tuner");
    let dir = scratch("infeasible");
    let o = run(&tuner, &dir, None);
    assert!(o.evals[o.best].violation > 0.0);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Same scenario, same journal, byte for byte; and a tune stopped after 3 evaluations (with
/// a torn last line, as a kill while writing leaves it) resumes to the same bytes.
#[test]
fn a_stopped_tune_resumes_to_the_same_bytes() {
    let text = format!(
        "{}\n[tune]\nbudget = 10\n\n[[tune.gains]]\nkey = \"kp\"\naxes = [0, 1]\nmin = 5.0\nmax = 400.0\n\n\
         [[tune.gains]]\nkey = \"kp\"\naxes = [2]\nmin = 5.0\nmax = 400.0\n\n\
         [[tune.objective]]\nmetric = \"max_translation_error_m\"\n\n\
         [tune.uncertainty]\nsamples = 3\nseed = 4\nkeys = {{ \"plant.true.mass\" = [28.0, 38.0] }}\n",
        base()
    );
    let tuner = Tuner::new(&text, "t.toml").expect("tuner");
    let a = scratch("whole");
    let b = scratch("again");
    let c = scratch("stopped");
    let whole = run(&tuner, &a, None);
    run(&tuner, &b, None);
    let read = |d: &Path| std::fs::read_to_string(journal_path(d)).expect("journal");
    assert_eq!(read(&a), read(&b));
    let stopped = run(&tuner, &c, Some(3));
    assert!(!stopped.complete);
    assert_eq!(stopped.evals.len(), 3);
    let mut torn = read(&c);
    torn.push_str("3,0.1");
    std::fs::write(journal_path(&c), torn).expect("write");
    let resumed = run(&tuner, &c, None);
    assert_eq!(resumed.resumed, 3);
    assert!(resumed.complete);
    assert_eq!(read(&a), read(&c));
    assert_eq!(whole.best, resumed.best);
    assert_eq!(whole.evals, resumed.evals);
    for d in [a, b, c] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// The tuned scenario keeps the user's comments and changes only the tuned numbers.
#[test]
fn the_tuned_scenario_keeps_comments_and_sets_the_gains() {
    let text = damping_tune(1.2, 1).replace(
        "kp = [20.0, 20.0, 20.0]",
        "kp = [20.0, 20.0, 20.0]   # my gains",
    );
    let tuner = Tuner::new(&text, "t.toml").expect("tuner");
    let out = tune::tuned_text(&text, &tuner.table.gains, &[55.5]).expect("text");
    assert!(
        out.contains("kp = [55.5, 55.5, 20.0]   # my gains"),
        "{out}"
    );
    assert_eq!(
        out.replace("[55.5, 55.5, 20.0]", "[20.0, 20.0, 20.0]"),
        text
    );
    let (s, _) = Scenario::parse(&out, "tuned.toml").expect("tuned scenario parses");
    assert_eq!(s.controller.law.spec().kp(), [55.5, 55.5, 20.0]);
}

fn set_text(extra: &str, quantile: &str) -> String {
    format!(
        "{}\n[tune]\nbudget = 5\n\n[[tune.gains]]\nkey = \"kp\"\nmin = 5.0\nmax = 400.0\n\n\
         [[tune.objective]]\nmetric = \"max_translation_error_m\"\n\n{extra}\
         [tune.uncertainty]\nsamples = 4\nseed = 9\n{quantile}keys = {{ \"plant.true.mass\" = [25.0, 45.0] }}\n",
        base()
    )
}

/// The cost over the set is the worst plant's, or the nearest-rank quantile: with 5 plants
/// (the scenario and 4 samples), `quantile = 0.5` is the 3rd smallest, `ceil(0.5 * 5)`.
#[test]
fn the_cost_over_the_set_is_the_worst_case_or_the_stated_quantile() {
    for (q, rank) in [
        ("", 4usize),
        ("quantile = 0.5\n", 2),
        ("quantile = 0.2\n", 0),
    ] {
        let tuner = Tuner::new(&set_text("", q), "t.toml").expect("tuner");
        let costs = tuner.plant_costs(&tuner.start_gains()).expect("costs");
        assert_eq!(costs.len(), 5);
        let mut sorted: Vec<f64> = costs.iter().map(|c| c.objective).collect();
        sorted.sort_by(f64::total_cmp);
        let e = tuner.evaluate(&tuner.start()).expect("evaluation");
        assert_eq!(e.objective, sorted[rank], "{q}");
        assert_eq!(costs[e.worst_plant].objective, e.objective);
        // The plants differ (else the test would not tell the ranks apart).
        assert!(sorted[0] < sorted[4]);
    }
}

/// The voltage constraint: the summed violation is `peak / limit - 1` of the commanded
/// voltage (before the driver clamps it), read here from the run's own records; 0 with a
/// limit above the peak.
#[test]
fn the_voltage_constraint_is_violated_by_the_commanded_peak_above_the_limit() {
    let limited = |v: f64| {
        set_text("[tune.constraints]\nwithin_voltage_limit = true\n\n", "").replace(
            "gear_ratio = 185.7",
            &format!("gear_ratio = 185.7\nvoltage_limit = {v}"),
        )
    };
    let tuner = Tuner::new(&limited(8.0), "t.toml").expect("tuner");
    let mut peak = 0.0f64;
    for p in 0..tuner.plants().len() {
        let s = tuner.scenario(&tuner.start_gains(), p).expect("scenario");
        let run = omnipbc_sim::report::run(&s);
        for r in &run.records {
            peak = peak.max(r.command.u.amax());
        }
    }
    assert!(peak > 8.0, "peak {peak}");
    let e = tuner.evaluate(&tuner.start()).expect("evaluation");
    assert!((e.violation - (peak / 8.0 - 1.0)).abs() < 1e-12, "{e:?}");
    assert!(e.merit >= tune::INFEASIBLE);
    let tuner = Tuner::new(&limited(100.0), "t.toml").expect("tuner");
    let e = tuner.evaluate(&tuner.start()).expect("evaluation");
    assert_eq!(e.violation, 0.0);
    assert_eq!(e.merit, e.objective);
}
