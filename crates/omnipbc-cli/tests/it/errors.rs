//! Every class of bad input (docs/errors.md): the binary exits 2, its message names the key,
//! the value found and what is expected, and nothing is written. The table in docs/errors.md
//! must show exactly the message each case produces.

use crate::common;

use common::{edit, listing, paper, run_file, run_text, scenarios_dir, stderr};
use std::path::Path;

struct Case {
    id: &'static str,
    text: String,
    key: &'static str,
    found: &'static str,
    expected: &'static str,
}

fn case(
    id: &'static str,
    text: String,
    key: &'static str,
    found: &'static str,
    expected: &'static str,
) -> Case {
    Case {
        id,
        text,
        key,
        found,
        expected,
    }
}

/// The cases that are scenario text; keys and expectations from docs/errors.md and the
/// contract (spec/scenario.md).
fn text_cases() -> Vec<Case> {
    let p = paper();
    let e = |from: &str, to: &str| edit(&p, from, to);
    let dopri = edit(
        &e("integrator = ", "integrator = \"dopri5\"\nrtol = 1e-20"),
        "step = ",
        "",
    );
    let pd_plus = e("kind = \"passivity\"", "kind = \"pd-plus\"");
    let motor = |extra: &str| e("gear_ratio = ", &format!("gear_ratio = 185.7\n{extra}"));
    let traj = |body: &str| with_trajectory(&p, body);
    vec![
        case(
            "voltage-limit-mode-unknown",
            motor("voltage_limit = 12.0\nvoltage_limit_mode = \"clip\""),
            "robot.motor.voltage_limit_mode",
            "found \"clip\"",
            "one of \"clamp\", \"scale\"",
        ),
        case(
            "voltage-limit-mode-without-limit",
            motor("voltage_limit_mode = \"scale\""),
            "robot.motor.voltage_limit_mode",
            "a mode without robot.motor.voltage_limit",
            "robot.motor.voltage_limit beside it",
        ),
        case(
            "waypoints-unsorted",
            traj("kind = \"waypoints\"\npoints = [[0.0, 0.8, 0.0, 0.0], [2.0, 0.9, 0.0, 0.0], [1.0, 1.0, 0.0, 0.0]]"),
            "trajectory.points[2][0]",
            "t = 1, not after t = 2",
            "times strictly increasing",
        ),
        case(
            "waypoints-too-few",
            traj("kind = \"waypoints\"\npoints = [[0.0, 0.8, 0.0, 0.0]]"),
            "trajectory.points",
            "1 row,",
            "at least 2 timed poses",
        ),
        case(
            "waypoints-with-heading",
            e("kind = \"circle\"", "kind = \"waypoints\"\npoints = [[0.0, 0.8, 0.0, 0.0], [2.0, 0.9, 0.0, 0.0]]")
                .replace("radius = 0.8\nperiod = 30.0\n", ""),
            "trajectory.heading",
            "a [trajectory.heading] table with kind = \"waypoints\"",
            "the heading is the table's theta",
        ),
        case(
            "spline-ends-unknown",
            traj("kind = \"waypoints\"\npoints = [[0.0, 0.8, 0.0, 0.0], [2.0, 0.9, 0.0, 0.0]]\nends = \"free\""),
            "trajectory.ends",
            "found \"free\"",
            "one of \"clamped\", \"natural\"",
        ),
        case(
            "profile-repeated-pose",
            traj("kind = \"profile\"\nposes = [[0.8, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]\nmax_speed = 0.1\nmax_acceleration = 0.5"),
            "trajectory.poses[2]",
            "[1.0, 0.0, 0.0], the pose before it again",
            "each pose different from the one before it",
        ),
        case(
            "profile-turn-unlimited",
            traj("kind = \"profile\"\nposes = [[0.8, 0.0, 0.0], [0.8, 0.0, 1.0]]\nmax_speed = 0.1\nmax_acceleration = 0.5"),
            "trajectory.max_angular_acceleration",
            "the segment to poses[1] only turns",
            "bounds a turn on the spot",
        ),
        case(
            "profile-no-speed",
            traj("kind = \"profile\"\nposes = [[0.8, 0.0, 0.0], [1.0, 0.0, 0.0]]\nmax_acceleration = 0.5"),
            "trajectory.max_speed",
            "nothing (the key is missing)",
            "the largest speed in m/s",
        ),
        case(
            "unknown-key",
            e("mass = ", "masss = 33.0"),
            "robot.masss",
            "an unknown key `masss`",
            "(did you mean `mass`?)",
        ),
        case(
            "unknown-table",
            e("[initial]", "[initail]"),
            "initail",
            "an unknown key `initail`",
            "(did you mean `initial`?)",
        ),
        case(
            "wrong-type-number",
            e("mass = ", "mass = \"heavy\""),
            "robot.mass",
            "found string \"heavy\"",
            "expected a number",
        ),
        case(
            "wrong-type-string",
            e("kind = \"passivity\"", "kind = 1"),
            "controller.kind",
            "found integer `1`",
            "expected a string",
        ),
        case(
            "short-vector",
            e("kp = ", "kp = [20.0, 20.0]"),
            "controller.kp",
            "an array of 2 values",
            "exactly 3 numbers",
        ),
        case(
            "long-vector",
            e("pose = ", "pose = [0.8, 0.0, 0.0, 1.0]"),
            "initial.pose",
            "an array of 4 values",
            "exactly 3 numbers",
        ),
        case(
            "window-length",
            e("windows = ", "windows = [[0.0, 10.0, 20.0]]"),
            "metrics.windows[0]",
            "an array of 3 values",
            "exactly 2 numbers",
        ),
        case(
            "negative",
            e("mass = ", "mass = -33.0"),
            "robot.mass",
            "found -33",
            "a finite number > 0",
        ),
        case(
            "zero",
            e("wheel_radius = ", "wheel_radius = 0.0"),
            "robot.wheel_radius",
            "found 0",
            "a finite number > 0",
        ),
        case(
            "nan",
            e("inertia = ", "inertia = nan"),
            "robot.inertia",
            "found NaN",
            "a finite number > 0",
        ),
        case(
            "infinite",
            e("duration = ", "duration = inf"),
            "duration",
            "found inf",
            "a finite number > 0",
        ),
        case(
            "tiny-exponent",
            e("torque_constant = ", "torque_constant = -1e-300"),
            "robot.motor.torque_constant",
            "found -1e-300",
            "a finite number > 0",
        ),
        case(
            "negative-friction",
            e("viscous_friction = ", "viscous_friction = -1e-4"),
            "robot.motor.viscous_friction",
            "found -0.0001",
            "a finite number >= 0",
        ),
        case(
            "voltage-limit-zero",
            e("gear_ratio = ", "gear_ratio = 185.7\nvoltage_limit = 0.0"),
            "robot.motor.voltage_limit",
            "found 0",
            "a finite number > 0",
        ),
        case(
            "both-back-emf",
            e(
                "speed_constant = ",
                "speed_constant = 328.0\nback_emf_constant = 0.02911",
            ),
            "robot.motor.speed_constant",
            "both speed_constant and back_emf_constant",
            "exactly one of speed_constant (rpm/V) and back_emf_constant (V s/rad)",
        ),
        case(
            "no-back-emf",
            e("speed_constant = ", ""),
            "robot.motor.speed_constant",
            "nothing (the key is missing)",
            "exactly one of speed_constant",
        ),
        case(
            "contact-both",
            e(
                "contact_radius_inner = ",
                "contact_radius = 0.19\ncontact_radius_inner = 0.147",
            ),
            "robot.contact_radius",
            "contact_radius together with contact_radius_inner/outer",
            "either contact_radius, or both",
        ),
        case(
            "contact-half",
            e("contact_radius_outer = ", ""),
            "robot.contact_radius_outer",
            "nothing (the key is missing)",
            "both contact_radius_inner and contact_radius_outer",
        ),
        case(
            "contact-inverted",
            e("contact_radius_inner = ", "contact_radius_inner = 0.3"),
            "robot.contact_radius_inner",
            "0.3 (above contact_radius_outer = 0.236)",
            "contact_radius_inner <= contact_radius_outer",
        ),
        case(
            "unknown-trajectory-kind",
            e("kind = \"circle\"", "kind = \"circel\""),
            "trajectory.kind",
            "found \"circel\"",
            "one of \"circle\", \"lemniscate\", \"line\", \"hold\"",
        ),
        case(
            "unknown-heading-kind",
            e("kind = \"ramp\"", "kind = \"rampe\""),
            "trajectory.heading.kind",
            "found \"rampe\"",
            "one of \"ramp\", \"constant\"",
        ),
        case(
            "unknown-controller-kind",
            e("kind = \"passivity\"", "kind = \"pid\""),
            "controller.kind",
            "found \"pid\"",
            "one of \"passivity\", \"pd-plus\"",
        ),
        case(
            "unknown-plant-model",
            e("model = ", "model = \"ideal\""),
            "plant.model",
            "found \"ideal\"",
            "one of \"nominal\", \"wheels\"",
        ),
        case(
            "unknown-integrator",
            e("integrator = ", "integrator = \"euler\""),
            "plant.integrator",
            "found \"euler\"",
            "one of \"rk4\", \"dopri5\", \"held-gauss\"",
        ),
        case(
            "held-gauss-wheels",
            edit(
                &e("integrator = ", "integrator = \"held-gauss\""),
                "model = \"nominal\"",
                "model = \"wheels\"",
            ),
            "plant.integrator",
            "found \"held-gauss\" with plant.model = \"wheels\"",
            "\"rk4\" or \"dopri5\": held-gauss solves eq. (5) of the nominal plant only",
        ),
        case(
            "held-gauss-continuous",
            edit(
                &e("integrator = ", "integrator = \"held-gauss\""),
                "sample_time = ",
                "sample_time = 0.0",
            ),
            "plant.integrator",
            "found \"held-gauss\" with a continuous controller (no controller.sample_time)",
            "\"rk4\" or \"dopri5\": held-gauss integrates a voltage held between samples",
        ),
        case(
            "unused-trajectory-key",
            e("radius = ", "radius = 0.8\nsize = 1.0"),
            "trajectory.size",
            "a value for a key that kind = \"circle\" does not use",
            "only the keys of kind \"circle\"",
        ),
        case(
            "unused-kd",
            e("kp = ", "kp = [20.0, 20.0, 20.0]\nkd = [1.0, 1.0, 1.0]"),
            "controller.kd",
            "passivity injects no damping",
            "only the keys of kind \"passivity\"",
        ),
        case(
            "unused-tolerance",
            e("step = ", "step = 0.001\nrtol = 1e-6"),
            "plant.rtol",
            "a value with integrator = \"rk4\"",
            "they apply to integrator = \"dopri5\"",
        ),
        case(
            "unused-contact",
            e(
                "integrator = ",
                "integrator = \"rk4\"\ncontact = \"average\"",
            ),
            "plant.contact",
            "a value with model = \"nominal\"",
            "they apply to model = \"wheels\" only",
        ),
        case(
            "missing-kd",
            pd_plus.clone(),
            "controller.kd",
            "nothing (the key is missing)",
            "kd = [.., .., ..] for kind \"pd-plus\"",
        ),
        case(
            "negative-kd",
            edit(
                &pd_plus,
                "kp = ",
                "kp = [20.0, 20.0, 20.0]\nkd = [-1.0, 1.0, 1.0]",
            ),
            "controller.kd[0]",
            "found -1",
            "a finite number >= 0",
        ),
        case(
            "sample-time-not-multiple",
            e("step = ", "step = 0.003"),
            "plant.step",
            "0.003 s (controller.sample_time = 0.01 s is 3.333333 steps)",
            "a step that divides the sample time a whole number of times",
        ),
        case(
            "duration-not-multiple",
            e("duration = ", "duration = 30.005"),
            "duration",
            "30.005 s (3000.5 samples of 0.01 s)",
            "a whole multiple (at least 1) of the sample time",
        ),
        case(
            "window-outside",
            e("windows = ", "windows = [[0.0, 10.0], [10.0, 40.0]]"),
            "metrics.windows[1]",
            "[10.0, 40.0]",
            "0 <= start < end <= duration = 30",
        ),
        case(
            "window-reversed",
            e("windows = ", "windows = [[10.0, 5.0]]"),
            "metrics.windows[0]",
            "[10.0, 5.0]",
            "0 <= start < end <= duration = 30",
        ),
        case(
            "kp-zero",
            e("kp = ", "kp = [20.0, 0.0, 20.0]"),
            "controller.kp[1]",
            "found 0",
            "K_p must be positive definite",
        ),
        case(
            "kp-negative",
            e("kp = ", "kp = [-20.0, 20.0, 20.0]"),
            "controller.kp[0]",
            "found -20",
            "K_p must be positive definite",
        ),
        case(
            "missing-key",
            e("mass = ", ""),
            "robot.mass",
            "nothing (the key is missing)",
            "a value for the required key robot.mass",
        ),
        case(
            "missing-name",
            e("name = ", ""),
            "name",
            "nothing (the key is missing)",
            "a value for the required key name",
        ),
        case(
            "missing-table",
            p.replace(
                "[controller]\nkind = \"passivity\"\nkp = [20.0, 20.0, 20.0]\nsample_time = 0.01\n",
                "",
            ),
            "controller",
            "nothing (the key is missing)",
            "a value for the required key controller",
        ),
        case(
            "missing-kind-key",
            e("radius = ", ""),
            "trajectory.radius",
            "nothing (the key is missing)",
            "the circle's radius in m",
        ),
        case(
            "empty-name",
            e("name = ", "name = \" \""),
            "name",
            "an empty string",
            "a non-empty name",
        ),
        case(
            "negative-time",
            e("start = ", "start = -1.0"),
            "trajectory.heading.start",
            "found -1",
            "a time >= 0 s",
        ),
        case(
            "tolerance-too-small",
            dopri,
            "plant.rtol",
            "found 1e-20",
            "a relative tolerance >= 2.220446049250313e-14",
        ),
        case(
            "too-many-rows",
            e("duration = ", "duration = 1e9").replace("windows = [[0.0, 10.0], [10.0, 30.0]]", ""),
            "duration",
            "1000000000 s, which makes 1.0000e11 output rows of 0.01 s",
            "at most 2e6 rows",
        ),
        case(
            "too-many-steps",
            e("step = ", "step = 1e-8"),
            "plant.step",
            "1e-8 s, which makes 3.0000e9 RK4 steps over 30 s",
            "at most 5e8 steps",
        ),
        case(
            "stiff-dopri5",
            edit(
                &e("integrator = ", "integrator = \"dopri5\""),
                "step = ",
                "",
            )
            .replace("armature_resistance = 0.61", "armature_resistance = 1e-7"),
            "plant.integrator",
            "\"dopri5\" on a stiff plant",
            "at most 5e8 steps",
        ),
        case(
            "reference-not-finite",
            e("period = ", "period = 1e-300"),
            "trajectory",
            "a reference with q_d'' = [-inf, NaN, 0] at t = 0 s",
            "a reference whose position, velocity and acceleration stay finite",
        ),
        case(
            "derived-overflow",
            e("gear_ratio = ", "gear_ratio = 1e200"),
            "robot",
            "parameters for which beta0 = inf",
            "finite and > 0",
        ),
        // The simulated plant's derived model is validated at load time too (it failed as a
        // non-finite state at t = 0.001 s).
        case(
            "true-derived-overflow",
            format!("{p}\n[plant.true.motor]\ngear_ratio = 1e200\n"),
            "plant.true",
            "parameters for which beta0 = inf",
            "finite and > 0",
        ),
        case(
            "initial-far",
            e("pose = ", "pose = [5000.0, 0.0, 0.0]"),
            "initial.pose",
            "4999.2 m from the reference at t = 0",
            "a pose within 1e3 m of the reference",
        ),
        case(
            "syntax",
            e("name = ", "name = \"unterminated"),
            "(syntax)",
            "found invalid basic string (line 4)",
            "expected valid TOML",
        ),
        case(
            "duplicate-key",
            e("mass = ", "mass = 33.0\nmass = 34.0"),
            "(syntax)",
            "found duplicate key `mass`",
            "expected valid TOML",
        ),
        // Found: a sample time 1e6 times the duration
        // gave one row and null metrics.
        case(
            "sample-time-beyond-duration",
            e("sample_time = ", "sample_time = 3e7"),
            "duration",
            "(1e-6 samples of 30000000 s)",
            "a whole multiple (at least 1) of the sample time",
        ),
        // Found: a heading of 1e300 ran "complete" with a zero heading error.
        case(
            "heading-beyond-bound",
            e("pose = ", "pose = [0.8, 0.0, 1e300]"),
            "initial.pose",
            "a heading of 1e300 rad",
            "a heading within 1e6 rad",
        ),
        case(
            "reference-heading-beyond-bound",
            e("rate = ", "rate = 1e300"),
            "trajectory",
            "q_d = [",
            "a heading within 1e6 rad",
        ),
        // Found: a gain of 1.7e308 gave null metrics.
        case(
            "gain-beyond-bound",
            e("kp = ", "kp = [1.7e308, 20.0, 20.0]"),
            "controller.kp[0]",
            "found 1.7e308",
            "a gain of at most 1e12",
        ),
        case(
            "delay-negative",
            e(
                "sample_time = ",
                "sample_time = 0.01\nactuation_delay = -0.01",
            ),
            "controller.actuation_delay",
            "found -0.01",
            "a finite number >= 0 (s)",
        ),
        case(
            "delay-continuous",
            e(
                "sample_time = ",
                "sample_time = 0.0\nactuation_delay = 0.005",
            ),
            "controller.actuation_delay",
            "0.005 s with a continuous controller",
            "the delay counts from the sample instant",
        ),
        case(
            "delay-beyond-bound",
            e(
                "sample_time = ",
                "sample_time = 0.01\nactuation_delay = 1.5",
            ),
            "controller.actuation_delay",
            "1.5 s (150 samples of 0.01 s)",
            "at most 100 samples (1 s)",
        ),
        // Found: a kind with control characters was echoed raw, forging a line.
        case(
            "control-characters",
            e(
                "kind = \"circle\"",
                "kind = \"circ\\u001b[2J\\nerror: forged line\"",
            ),
            "trajectory.kind",
            "found \"circ\\u{1b}[2J\\nerror: forged line\"",
            "expected one of \"circle\"",
        ),
        case(
            "tune-unknown-key",
            e("windows = ", "windows = [[0.0, 10.0], [10.0, 30.0]]\n[tune]\nbudgett = 5"),
            "tune.budgett",
            "an unknown key `budgett`",
            "(did you mean `budget`?)",
        ),
        case(
            "tune-gain-key",
            e("windows = ", "windows = [[0.0, 10.0], [10.0, 30.0]]\n[tune]\n[[tune.gains]]\nkey = \"kd\"\nmin = 1.0\nmax = 50.0"),
            "tune.gains[0].key",
            "found \"kd\"",
            "a key of kind \"passivity\": kp",
        ),
        case(
            "tune-bounds",
            e("windows = ", "windows = [[0.0, 10.0], [10.0, 30.0]]\n[tune]\n[[tune.gains]]\nkey = \"kp\"\nmin = 30.0\nmax = 50.0"),
            "tune.gains[0].min",
            "bounds [30, 50] without the scenario's kp = 20",
            "bounds that hold the scenario's gain",
        ),
        case(
            "tune-metric",
            e("windows = ", "windows = [[0.0, 10.0], [10.0, 30.0]]\n[tune]\n[[tune.gains]]\nkey = \"kp\"\nmin = 5.0\nmax = 50.0\n[[tune.objective]]\nmetric = \"max_error\""),
            "tune.objective[0].metric",
            "found \"max_error\"",
            "one of \"max_translation_error_m\"",
        ),
        case(
            "tune-tied-unequal",
            edit(
                &e("kp = ", "kp = [20.0, 30.0, 20.0]"),
                "windows = ",
                "windows = [[0.0, 10.0], [10.0, 30.0]]\n[tune]\n[[tune.gains]]\nkey = \"kp\"\naxes = [0, 1]\nmin = 5.0\nmax = 50.0",
            ),
            "tune.gains[0].axes",
            "kp[0] = 20 and kp[1] = 30 tied together",
            "entries that are equal in [controller]",
        ),
        // Found: serde's words ("found map, expected u32").
        case(
            "table-for-a-number",
            e("mass = ", "mass = { kg = 33.0 }"),
            "robot.mass",
            "found a table",
            "expected a number",
        ),
    ]
}

/// The paper scenario with its `[trajectory]` and `[trajectory.heading]` tables replaced by
/// `[trajectory]` with `body`.
fn with_trajectory(p: &str, body: &str) -> String {
    let old = "[trajectory]\nkind = \"circle\"\nradius = 0.8\nperiod = 30.0\n\n[trajectory.heading]\nkind = \"ramp\"\nstart = 10.0\nrate = 0.32\n";
    assert!(p.contains(old), "the base scenario's trajectory tables");
    p.replace(old, &format!("[trajectory]\n{body}\n"))
}

/// The cases of a `file` trajectory: (id, CSV text, what the message must hold).
fn file_cases() -> Vec<(&'static str, &'static str, &'static str, &'static str)> {
    vec![
        (
            "trajectory-file-unsorted",
            "t,x,y,theta\n0,0.8,0,0\n2,0.9,0,0\n1,1.0,0,0\n",
            "line 4, column 1 (t): 1, before line 3 (t = 2)",
            "times strictly increasing",
        ),
        (
            "trajectory-file-duplicate-time",
            "0,0.8,0,0\n1,0.9,0,0\n1,1.0,0,0\n",
            "line 3, column 1 (t): 1, the same time as line 2 (t = 1)",
            "times strictly increasing",
        ),
        (
            "trajectory-file-nan",
            "t,x,y,theta\n0,0.8,0,0\n1,NaN,0,0\n",
            "line 3, column 2 (x): NaN",
            "a finite number",
        ),
        (
            "trajectory-file-not-a-number",
            "t,x,y,theta\n0,0.8,0,0\n1,0.9,north,0\n",
            "line 3, column 3 (y): \"north\"",
            "a number",
        ),
        (
            "trajectory-file-too-few-rows",
            "t,x,y,theta\n0,0.8,0,0\n",
            "1 row of data",
            "at least 2 rows t, x, y, theta",
        ),
        (
            "trajectory-file-columns",
            "t,x,y,theta\n0,0.8,0\n",
            "line 2: 3 columns",
            "4 columns per line: t, x, y, theta",
        ),
        (
            "trajectory-file-header",
            "time,x,y,heading\n0,0.8,0,0\n",
            "line 1: the header \"time,x,y,heading\"",
            "the header t,x,y,theta",
        ),
    ]
}

/// The first line of stderr with the scratch directory's path taken out.
fn message(o: &std::process::Output, dir: &Path) -> String {
    let prefix = format!("{}/", dir.display());
    stderr(o)
        .lines()
        .next()
        .unwrap_or("")
        .replace(&prefix, "")
        .replace(&dir.display().to_string(), "DIR")
}

/// The message each row of docs/errors.md shows, by row id.
fn documented() -> Vec<(String, String)> {
    let doc =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/errors.md"))
            .expect("docs/errors.md");
    let start = doc
        .find("## Every class of bad input")
        .expect("the section of bad inputs");
    let section = &doc[start..];
    let section = &section[..section[3..].find("\n## ").map_or(section.len(), |i| i + 3)];
    section
        .lines()
        .filter_map(|l| {
            let cells: Vec<&str> = l.split(" | ").collect();
            if cells.len() < 3 || !cells[0].starts_with("| `") {
                return None;
            }
            let id = cells[0]
                .trim_start_matches("| ")
                .trim_matches('`')
                .to_string();
            let msg = cells[cells.len() - 1]
                .trim_end_matches(" |")
                .trim()
                .trim_matches('`')
                .trim()
                .replace("\\|", "|");
            Some((id, msg))
        })
        .collect()
}

#[allow(clippy::too_many_arguments)]
fn check(
    id: &str,
    o: &std::process::Output,
    dir: &Path,
    key: &str,
    found: &str,
    expected: &str,
    failures: &mut Vec<String>,
    messages: &mut Vec<(String, String)>,
) {
    let msg = message(o, dir);
    let mut why = Vec::new();
    if o.status.code() != Some(2) {
        why.push(format!("exit {:?}, expected 2", o.status.code()));
    }
    for part in [key, found, expected] {
        if !msg.contains(part) {
            why.push(format!("message lacks `{part}`"));
        }
    }
    if !msg.contains(", expected ") {
        why.push("message has no `, expected `".into());
    }
    if !why.is_empty() {
        failures.push(format!("{id}: {}\n    {msg}", why.join("; ")));
    }
    messages.push((id.to_string(), msg));
}

/// [`check`] for a case, and that the scratch directory holds only the input file `left`.
fn check_case(
    c: &Case,
    o: &std::process::Output,
    dir: &Path,
    left: &str,
    failures: &mut Vec<String>,
    messages: &mut Vec<(String, String)>,
) {
    check(c.id, o, dir, c.key, c.found, c.expected, failures, messages);
    if listing(dir) != [left] {
        failures.push(format!("{}: left {:?}", c.id, listing(dir)));
    }
}

#[test]
fn every_class_of_bad_input_exits_2_names_key_found_expected_and_writes_nothing() {
    let mut failures = Vec::new();
    let mut messages = Vec::new();
    for c in text_cases() {
        let tmp = tempfile::tempdir().expect("tempdir");
        let o = run_text(tmp.path(), &c.text, &[]);
        check_case(&c, &o, tmp.path(), "s.toml", &mut failures, &mut messages);
    }

    // `file` trajectories: the CSV beside the scenario, named relative to it.
    let file_scenario = with_trajectory(&paper(), "kind = \"file\"\nfile = \"t.csv\"");
    for (id, csv, found, expected) in file_cases() {
        let tmp = tempfile::tempdir().expect("tempdir");
        std::fs::write(tmp.path().join("t.csv"), csv).expect("write csv");
        let o = run_text(tmp.path(), &file_scenario, &[]);
        check(
            id,
            &o,
            tmp.path(),
            "trajectory.file",
            &format!("\"t.csv\" {found}").replace("\"t.csv\" 1 row", "\"t.csv\": 1 row"),
            expected,
            &mut failures,
            &mut messages,
        );
        if listing(tmp.path()) != ["s.toml", "t.csv"] {
            failures.push(format!("{id}: left {:?}", listing(tmp.path())));
        }
    }
    let tmp = tempfile::tempdir().expect("tempdir");
    let o = run_text(tmp.path(), &file_scenario, &[]);
    check(
        "trajectory-file-missing",
        &o,
        tmp.path(),
        "trajectory.file",
        "\"t.csv\", a file that cannot be read (No such file or directory",
        "a readable CSV file of t, x, y, theta",
        &mut failures,
        &mut messages,
    );

    // Files that cannot be read.
    let tmp = tempfile::tempdir().expect("tempdir");
    let o = run_file(
        &tmp.path().join("missing.toml"),
        &tmp.path().join("out"),
        &[],
    );
    check(
        "unreadable-missing",
        &o,
        tmp.path(),
        "missing.toml",
        "found a file that cannot be read (No such file or directory",
        "a readable scenario file",
        &mut failures,
        &mut messages,
    );
    let o = run_file(tmp.path(), &tmp.path().join("out"), &[]);
    check(
        "unreadable-directory",
        &o,
        tmp.path(),
        "found a file that cannot be read (Is a directory",
        "",
        "a readable scenario file",
        &mut failures,
        &mut messages,
    );
    std::fs::write(tmp.path().join("latin1.toml"), b"name = \"caf\xe9\"\n").expect("write");
    let o = run_file(
        &tmp.path().join("latin1.toml"),
        &tmp.path().join("out"),
        &[],
    );
    check(
        "not-utf8",
        &o,
        tmp.path(),
        "latin1.toml",
        "did not contain valid UTF-8",
        "(TOML, UTF-8)",
        &mut failures,
        &mut messages,
    );
    if listing(tmp.path()) != ["latin1.toml"] {
        failures.push(format!("unreadable: left {:?}", listing(tmp.path())));
    }

    // An existing non-empty --out without --force: refused, and left as it was.
    let tmp = tempfile::tempdir().expect("tempdir");
    std::fs::create_dir(tmp.path().join("out")).expect("mkdir");
    std::fs::write(tmp.path().join("out/keep.txt"), "mine").expect("write");
    let o = run_text(tmp.path(), &paper(), &[]);
    check(
        "out-not-empty",
        &o,
        tmp.path(),
        "--out out",
        "found a non-empty directory",
        "pass --force to replace an earlier omnipbc output",
        &mut failures,
        &mut messages,
    );
    if listing(tmp.path()) != ["out", "s.toml"] || listing(&tmp.path().join("out")) != ["keep.txt"]
    {
        failures.push(format!("out-not-empty: left {:?}", listing(tmp.path())));
    }
    // --out naming a file.
    let tmp = tempfile::tempdir().expect("tempdir");
    std::fs::write(tmp.path().join("out"), "a file").expect("write");
    let o = run_text(tmp.path(), &paper(), &[]);
    check(
        "out-is-file",
        &o,
        tmp.path(),
        "--out out",
        "found a file",
        "expected a directory",
        &mut failures,
        &mut messages,
    );
    if std::fs::read_to_string(tmp.path().join("out"))
        .ok()
        .as_deref()
        != Some("a file")
    {
        failures.push("out-is-file: the file was changed".into());
    }

    // Bad logs for `omnipbc identify` (docs/identify.md): exit 2, the file, line and column,
    // nothing written.
    for c in log_cases() {
        let tmp = tempfile::tempdir().expect("tempdir");
        std::fs::write(tmp.path().join("log.csv"), &c.text).expect("write log");
        let robot = scenarios_dir().join("paper-experiment.toml");
        let o = std::process::Command::new(common::BIN)
            .arg("identify")
            .arg(tmp.path().join("log.csv"))
            .arg("--robot")
            .arg(&robot)
            .arg("--out")
            .arg(tmp.path().join("out"))
            .output()
            .expect("run omnipbc");
        check_case(&c, &o, tmp.path(), "log.csv", &mut failures, &mut messages);
    }

    // docs/errors.md shows exactly these messages, one row per case.
    let doc = documented();
    for (id, msg) in &messages {
        match doc.iter().find(|(d, _)| d == id) {
            None => failures.push(format!(
                "docs/errors.md has no row `{id}`; add:\n| `{id}` | .. | `{}` |",
                msg.replace('|', "\\|")
            )),
            Some((_, d)) if d != msg => failures.push(format!(
                "docs/errors.md row `{id}` shows\n    {d}\n  the binary says\n    {msg}"
            )),
            _ => {}
        }
    }
    for (id, _) in &doc {
        if !messages.iter().any(|(m, _)| m == id) {
            failures.push(format!("docs/errors.md row `{id}` has no test"));
        }
    }
    assert!(
        failures.is_empty(),
        "{} problems:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// A log of `n` rows at 10 ms: `u(k)` the voltages, the robot at rest at the origin.
fn log_text(header: &str, n: usize, u: impl Fn(usize) -> [f64; 3]) -> String {
    let mut s = format!("{header}\n");
    for k in 0..n {
        let u = u(k);
        s.push_str(&format!(
            "{},{},{},{},0,0,0\n",
            k as f64 * 0.01,
            u[0],
            u[1],
            u[2]
        ));
    }
    s
}

/// A log of 100 rows at 10 ms that translates along x only: wheel voltages `a [-1, -1, 2]`
/// (their sum, the rotation's input, is exactly 0), the body's `x` from the closed-form response
/// of `M x'' + D x' = 3 a` under each held voltage (eq. 5 with the paper's `M11` = 3.2777 V s^2/m,
/// `D11` = 145.247 V s/m, `T = M / D`): `v(h) = F/D + (v0 - F/D) e^(-h/T)`,
/// `x(h) = x0 + F/D h + (v0 - F/D) T (1 - e^(-h/T))`.
pub(crate) fn translation_only_log() -> String {
    let (m, d, h) = (3.2777, 145.247, 0.01);
    let tc = m / d;
    let (mut x, mut v) = (0.0f64, 0.0f64);
    let mut s = String::from("t,u1,u2,u3,x,y,theta\n");
    for k in 0..100 {
        let a = [0.0, 2.0, 1.0, 3.0, 0.5][(k / 15) % 5];
        s.push_str(&format!(
            "{},{},{},{},{x},0,0\n",
            k as f64 * h,
            -a,
            -a,
            2.0 * a
        ));
        let vs = 3.0 * a / d;
        let e = (-h / tc).exp();
        x += vs * h + (v - vs) * tc * (1.0 - e);
        v = vs + (v - vs) * e;
    }
    s
}

/// The bad logs, each with what its message must name (docs/errors.md).
fn log_cases() -> Vec<Case> {
    let header = "t,u1,u2,u3,x,y,theta";
    let good = log_text(header, 100, |k| [(k % 7) as f64, 0.0, 0.0]);
    vec![
        case(
            "log-columns",
            log_text("t,u1,u2,volt3,x,y,theta", 100, |_| [1.0; 3]),
            "log.csv: header (line 1)",
            "(missing u3)",
            "the columns t, u1, u2, u3 and either x, y, theta or phi1, phi2, phi3",
        ),
        case(
            "log-nan",
            good.replacen("0.03,3,0,0", "0.03,3,NaN,0", 1),
            "log.csv: line 5, column u2",
            "found NaN",
            "a finite number",
        ),
        case(
            "log-unsorted",
            good.replacen("0.03,3,", "0.01,3,", 1),
            "log.csv: line 5, column t",
            "found 0.01 after 0.02 (line 4)",
            "strictly increasing time stamps",
        ),
        case(
            "log-not-excited",
            log_text(header, 100, |_| [0.0; 3]),
            "log.csv: rows",
            "no direction identifiable",
            "a log that moves the robot",
        ),
        case(
            "log-partial",
            translation_only_log(),
            "log.csv: rows",
            "rotation not identifiable (M33, D33: not excited",
            "--partial to identify the rest and keep the robot file's values for M33, D33",
        ),
        case(
            "log-saturated",
            log_text(header, 100, |_| [30.0, -30.0, 30.0]),
            "log.csv: columns u1, u2, u3",
            "every one of the 100 rows saturated",
            "rows below the voltage limit",
        ),
    ]
}
