//! The registry against the docs and `compare`, and each kind's closed-loop equivalent against
//! closed forms and the simulator.
#![allow(clippy::unwrap_used)] // in tests a failed unwrap is a failed test

use omnipbc_core::model::axis_poles;
use omnipbc_core::Model;
use omnipbc_sim::compare;
use omnipbc_sim::report;
use omnipbc_sim::scenario::checks;
use omnipbc_sim::scenario::kinds::*;
use omnipbc_sim::scenario::Scenario;

fn repo_file(path: &str) -> String {
    std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../..")
            .join(path),
    )
    .unwrap()
}

fn paper() -> String {
    repo_file("scenarios/paper-circle-nominal.toml")
}

/// The paper's scenario with its `[controller]` table replaced by `table`, and its trajectory
/// by `trajectory` if given.
fn with_controller(table: &str, trajectory: Option<&str>) -> String {
    let text = paper();
    let c0 = text.find("[controller]").unwrap();
    let c1 = text.find("[plant]").unwrap();
    let text = format!("{}{table}\n\n{}", &text[..c0], &text[c1..]);
    match trajectory {
        None => text,
        Some(t) => {
            let t0 = text.find("[trajectory]").unwrap();
            let t1 = text.find("[controller]").unwrap();
            format!("{}{t}\n\n{}", &text[..t0], &text[t1..])
        }
    }
}

fn computed_torque(kp: f64, kd: f64) -> String {
    format!(
        "[controller]\nkind = \"computed-torque\"\nkp = [{kp:?}, {kp:?}, {kp:?}]\nkd = [{kd:?}, {kd:?}, {kd:?}]\nsample_time = 0.01"
    )
}

/// The rows of a Markdown table in `doc` under the line that starts with `header`.
fn table_rows<'a>(doc: &'a str, header: &str) -> Vec<&'a str> {
    let start = doc
        .find(header)
        .unwrap_or_else(|| panic!("no table `{header}`"));
    doc[start..]
        .lines()
        .skip(2)
        .take_while(|l| l.starts_with('|'))
        .collect()
}

/// Walks the registry: every kind must be in docs/controllers.md (its row in the kinds table,
/// and a row of the keys table naming it for `kp` and for each of its keys), in the per-kind
/// table of docs/analysis.md, in the matched defaults of docs/comparison.md section 4, and in
/// `compare`: its matched default is of its own kind, uses only its keys, and written as a
/// `[compare.<kind>]` table it loads back into the same controller. The default
/// `--controllers` list of docs/controllers.md is the registry's.
#[test]
fn every_kind_is_documented_and_compared() {
    let controllers = repo_file("docs/controllers.md");
    let analysis = repo_file("docs/analysis.md");
    let comparison = repo_file("docs/comparison.md");
    let section4 =
        &comparison[comparison.find("## 4.").unwrap()..comparison.find("## 5.").unwrap()];
    let kinds_table = table_rows(&controllers, "| kind | law |");
    let keys_table = table_rows(&controllers, "| key | kinds |");
    let closed_loops = table_rows(&analysis, "| kind | closed loop on the nominal plant |");
    let (s, _) = Scenario::parse(&paper(), "paper").unwrap();
    let model = Model::new(s.robot).unwrap();
    let mut names: Vec<&str> = Vec::new();
    for d in KINDS {
        assert!(!names.contains(&d.name), "{} twice in KINDS", d.name);
        names.push(d.name);
        let row = format!("| `{}` |", d.name);
        assert!(
            kinds_table.iter().any(|l| l.starts_with(&row)),
            "docs/controllers.md: no row for kind `{}` in the kinds table",
            d.name
        );
        assert!(
            closed_loops.iter().any(|l| l.starts_with(&row)),
            "docs/analysis.md: no row for kind `{}` in the closed-loop table",
            d.name
        );
        assert!(
            section4.contains(&format!("`{}`", d.name)),
            "docs/comparison.md section 4: no matched default for `{}`",
            d.name
        );
        for key in std::iter::once(&"kp").chain(d.keys) {
            let documented = keys_table.iter().any(|l| {
                let cells: Vec<&str> = l.split('|').map(str::trim).collect();
                cells.get(1) == Some(&format!("`{key}`").as_str())
                    && cells.get(2).is_some_and(|k| {
                        k.split(", ")
                            .any(|n| n.split_whitespace().next() == Some(d.name))
                    })
            });
            assert!(
                documented,
                "docs/controllers.md: key `{key}` of kind `{}` not in the keys table",
                d.name
            );
        }
        // The matched default: its own kind, only its keys, and a valid [compare.<kind>] table.
        let spec = compare::default_spec(
            d,
            &model,
            compare::PAPER_KP,
            omnipbc_sim::sim::Timing::sampled(0.01),
        );
        assert_eq!(spec.law.name(), d.name);
        assert_eq!(spec.law.descriptor().name, d.name);
        let values = spec.law.spec().values(&model);
        for (key, given) in values.present() {
            assert!(
                !given || d.keys.contains(&key),
                "{}: the matched default sets `{key}`, not a key of the kind",
                d.name
            );
        }
        let table: String = values
            .written()
            .iter()
            .map(|(k, v)| format!("{k} = {v}\n"))
            .collect();
        let text = format!("{}\n[compare.{}]\n{table}", paper(), d.name);
        let (back, _) = Scenario::parse(&text, "t.toml")
            .unwrap_or_else(|e| panic!("{}: matched default as a table: {e}", d.name));
        assert_eq!(
            back.compare[d.name].build(model),
            spec.build(model),
            "{}",
            d.name
        );
    }
    let default_list = compare::default_controllers();
    assert!(
        controllers.contains(&format!("`{default_list}`")),
        "docs/controllers.md does not give the default --controllers list `{default_list}`"
    );
}

/// The two forms of each linear equivalent agree: as the sample time goes to 0, the sampled
/// map's spectral radius tends to `exp(Re(s_slow) T)` of the continuous poles, so
/// `ln(rho) / T -> Re(s_slow)` (error O(T)); checked at `T = 1e-5` on the paper's robot with
/// distinct poles.
#[test]
fn sampled_and_continuous_forms_agree() {
    let (s, _) = Scenario::parse(&paper(), "paper").unwrap();
    let model = Model::new(s.robot).unwrap();
    let tables = [
        "[controller]\nkind = \"passivity\"\nkp = [20.0, 20.0, 20.0]".to_string(),
        "[controller]\nkind = \"pd-plus\"\nkp = [40.0, 40.0, 30.0]\nkd = [145.0, 145.0, 10.0]"
            .to_string(),
        computed_torque(3600.0, 150.0),
        "[controller]\nkind = \"p-regulator\"\nkp = [20.0, 20.0, 20.0]".to_string(),
        "[controller]\nkind = \"contact-aware\"\nkp = [20.0, 20.0, 20.0]".to_string(),
    ];
    let ts = 1e-5;
    for t in &tables {
        let (s, _) = Scenario::parse(&with_controller(t, None), "t").unwrap();
        let eq = checks::linear_equivalent(&s, &model).unwrap();
        for (axis, (p, rho)) in eq
            .poles()
            .iter()
            .zip(eq.sampled_spectral_radius(ts))
            .enumerate()
        {
            let rate = rho.ln() / ts;
            assert!(
                (rate - p.slow.re).abs() < 1e-3 * p.slow.re.abs(),
                "{t}: axis {axis}: ln(rho)/T = {rate}, slow pole {}",
                p.slow.re
            );
        }
    }
}

/// The one-sample map of computed torque under a zero-order hold, derived by hand: per axis
/// (`a = D/M`), the plant `e'' + a e' = w` (eq. 5 at constant heading, divided by `M`, with a
/// held reference) and the held law `w = q_d''_k + a q'_k - kp e_k - kd e'_k - q_d''`, i.e.
/// `w = -kp e_k - (kd - a) e'_k` in error coordinates (the law cancels `D q'` only at `t_k`).
/// Over one sample, `e'(T) = E e'_k + h w`, `e(T) = e_k + h e'_k + g w`, `E = exp(-a T)`,
/// `h = (1 - E)/a`, `g = (T - h)/a`, so
/// `Phi = [[1 - kp g, h - (kd - a) g], [-kp h, E - (kd - a) h]]`; returns `(tr, det)`.
fn computed_torque_map(a: f64, kp: f64, kd: f64, t: f64) -> (f64, f64) {
    let e = (-a * t).exp();
    let h = (1.0 - e) / a;
    let g = (t - h) / a;
    let (p11, p12) = (1.0 - kp * g, h - (kd - a) * g);
    let (p21, p22) = (-kp * h, e - (kd - a) * h);
    (p11 + p22, p11 * p22 - p12 * p21)
}

/// The larger eigenvalue modulus of a real 2x2 map with trace `tr` and determinant `det`.
fn radius(tr: f64, det: f64) -> f64 {
    let disc = tr * tr / 4.0 - det;
    if disc >= 0.0 {
        (tr / 2.0).abs() + disc.sqrt()
    } else {
        det.sqrt()
    }
}

/// The computed-torque scenario (`kp = 3600`, `kd = 120`, 10 ms): the checks and
/// `omnipbc model` use the law actually used. Continuous poles: `s^2 + 120 s + 3600 =
/// (s + 60)^2`, a double pole at -60 on every axis. Sampled: the spectral radius of the map
/// of [`computed_torque_map`] (0.5981 on x, y), not eq. (11)'s 3.9121; so no warning. The
/// same map with `kp = 40000`, `kd = 400` has radius 3.1958: warned, and the run diverges.
/// The simulator itself confirms the map: from an initial error on a held pose, the sampled
/// error obeys `e_(k+2) = tr e_(k+1) - det e_k` (Cayley-Hamilton), and `tr`, `det` solved
/// from four simulated samples match the closed form.
#[test]
fn issue9_computed_torque_checks_use_the_law_actually_used() {
    let (s, _) = Scenario::parse(&paper(), "paper").unwrap();
    let model = Model::new(s.robot).unwrap();
    let (m, d) = (model.mass_diag(), model.damping_diag());
    let hold = "[trajectory]\nkind = \"hold\"\npose = [0.0, 0.0, 0.0]";
    for (kp, kd) in [(3600.0, 120.0), (40000.0, 400.0)] {
        let text = with_controller(&computed_torque(kp, kd), None);
        let (s, warnings) = Scenario::parse(&text, "ct.toml").unwrap();
        let expected: Vec<f64> = (0..3)
            .map(|i| {
                let (tr, det) = computed_torque_map(d[i] / m[i], kp, kd, 0.01);
                radius(tr, det)
            })
            .collect();
        let eq = checks::linear_equivalent(&s, &model).unwrap();
        let got = eq.sampled_spectral_radius(0.01);
        for i in 0..3 {
            assert!(
                (got[i] - expected[i]).abs() < 1e-12 * expected[i],
                "axis {i}: {} vs closed form {}",
                got[i],
                expected[i]
            );
            // s^2 + kd s + kp has the double root -kd/2 when kd^2 = 4 kp (both cases).
            let p = eq.poles()[i];
            assert_eq!((p.slow.re, p.fast.re), (-kd / 2.0, -kd / 2.0));
            assert_eq!((p.slow.im, p.fast.im), (0.0, 0.0));
        }
        let unstable = expected.iter().any(|r| *r >= 1.0);
        let warned = warnings.iter().any(|w| w.key == "controller.sample_time");
        assert_eq!(warned, unstable, "kp = {kp}: {warnings:?}");
        assert_eq!(
            warnings
                .iter()
                .filter(|w| w.key == "controller.sample_time")
                .count(),
            expected.iter().filter(|r| **r >= 1.0).count()
        );
        // The run diverges exactly when the closed form says so.
        let run = report::run(&s);
        assert_eq!(
            run.failure.is_some(),
            unstable,
            "kp = {kp}: {:?}",
            run.failure
        );
        if !unstable {
            assert_eq!(run.records.len(), 3001);
        }
        // The simulator's sampled error, from 10 mm on a held pose, against the closed form.
        let text = with_controller(&computed_torque(kp, kd), Some(hold))
            .replace("pose = [0.8, 0.0, 0.0]", "pose = [0.01, 0.0, 0.0]");
        let (s, _) = Scenario::parse(&text, "ct-hold.toml").unwrap();
        let e: Vec<f64> = report::run(&s).records.iter().map(|r| r.q.x).collect();
        let (k, k1, k2, k3) = (e[1], e[2], e[3], e[4]);
        // k2 = tr k1 - det k, k3 = tr k2 - det k1.
        let den = k1 * k1 - k2 * k;
        let tr_sim = (k2 * k1 - k3 * k) / den;
        let det_sim = (k2 * k2 - k3 * k1) / den;
        let (tr, det) = computed_torque_map(d[0] / m[0], kp, kd, 0.01);
        assert!(
            (tr_sim - tr).abs() < 1e-6 && (det_sim - det).abs() < 1e-6,
            "kp = {kp}: simulated tr {tr_sim}, det {det_sim}; closed form {tr}, {det}"
        );
    }
}

/// Kinds without a linear equivalent say why, and the sampled-loop check is skipped (reported
/// by `checks::skipped`) instead of run on gains that are not eq. (11)'s.
#[test]
fn kinds_without_an_equivalent_skip_the_checks() {
    let cases = [
        "[controller]\nkind = \"kinematic\"\nkp = [0.138, 0.138, 1.96]\nkv = 5.81\nki = 3.21",
        "[controller]\nkind = \"adaptive\"\nkp = [20.0, 20.0, 20.0]\ngamma = [200.0, 200.0, 200.0]\nlambda = 0.5",
    ];
    for t in cases {
        let (s, w) = Scenario::parse(&with_controller(t, None), "t").unwrap();
        assert!(w.is_empty(), "{w:?}");
        let model = Model::new(s.robot).unwrap();
        let none = checks::linear_equivalent(&s, &model).unwrap_err();
        assert!(!none.reason.is_empty());
        let skipped = checks::skipped(&s, &model);
        assert_eq!(skipped.len(), 1, "{skipped:?}");
        assert_eq!(skipped[0].key, "controller.sample_time");
        assert!(skipped[0].message.contains(none.reason));
    }
    // Contact-aware: passivity's loop while the radii are constant, none once they switch.
    let ca = "[controller]\nkind = \"contact-aware\"\nkp = [20.0, 20.0, 20.0]";
    let (s, _) = Scenario::parse(&with_controller(ca, None), "t").unwrap();
    let model = Model::new(s.robot).unwrap();
    let eq = checks::linear_equivalent(&s, &model).unwrap();
    let p = axis_poles(model.mass_diag().x, model.damping_diag().x, 20.0);
    assert_eq!(eq.poles()[0], p);
    let switched = with_controller(ca, None).replace(
        "model = \"nominal\"",
        "model = \"wheels\"\ncontact = \"switched\"",
    );
    let (s, _) = Scenario::parse(&switched, "t").unwrap();
    assert!(checks::linear_equivalent(&s, &model).is_err());
    assert_eq!(checks::skipped(&s, &model).len(), 1);
    // With an equivalent, nothing is skipped.
    let (s, _) = Scenario::parse(&paper(), "paper").unwrap();
    assert!(checks::skipped(&s, &model).is_empty());
}
