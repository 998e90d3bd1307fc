//! Issue 12: `omnipbc export-c`. The exported C99 controller is compiled with the system C
//! compiler, warnings as errors, run on the recorded run of `scenarios/paper-experiment.toml`
//! (the measurements and references its controller saw), and compared with that run's
//! Rust f64 controller (omnipbc-core's `EnergyShaping<f64>`).

use crate::common::{scenarios_dir, BIN};
use crate::firmware::{record, Recorded};
use std::path::Path;
use std::process::{Command, Stdio};

const U32: f64 = 5.960_464_477_539_063e-8;
const U64: f64 = 1.110_223_024_625_156_5e-16;

const DRIVER: &str = r#"/* Reads samples "q0 q1 q2 theta_dot qd0 qd1 qd2 qd'0 qd'1 qd'2 qd''0 qd''1 qd''2" and
   prints the unsaturated and the saturated u. */
#include <stdio.h>
#include "omnipbc_controller.h"

int main(void)
{
    double v[13];
    for (;;) {
        int i;
        int n = 0;
        omnipbc_real q[3];
        omnipbc_reference ref;
        omnipbc_output out;
        omnipbc_real sat[3];
        for (i = 0; i < 13; ++i) {
            n += scanf("%lf", &v[i]);
        }
        if (n != 13) {
            break;
        }
        for (i = 0; i < 3; ++i) {
            q[i] = (omnipbc_real)v[i];
            ref.q[i] = (omnipbc_real)v[4 + i];
            ref.q_dot[i] = (omnipbc_real)v[7 + i];
            ref.q_ddot[i] = (omnipbc_real)v[10 + i];
        }
        omnipbc_update(q, (omnipbc_real)v[3], &ref, &out);
        for (i = 0; i < 3; ++i) {
            sat[i] = out.u[i];
        }
        omnipbc_saturate(sat);
        printf("%.17g %.17g %.17g %.17g %.17g %.17g\n", (double)out.u[0], (double)out.u[1],
               (double)out.u[2], (double)sat[0], (double)sat[1], (double)sat[2]);
    }
    return 0;
}
"#;

fn export(dir: &Path, flag: &str) {
    let out = Command::new(BIN)
        .arg("export-c")
        .arg(scenarios_dir().join("paper-experiment.toml"))
        .arg("--out")
        .arg(dir)
        .arg(flag)
        .output()
        .expect("run omnipbc");
    assert!(
        out.status.success(),
        "export-c failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    for f in ["omnipbc_controller.h", "omnipbc_controller.c"] {
        assert!(dir.join(f).is_file(), "{f} written");
    }
}

/// Compiles the export and the driver; returns the driver's rows.
fn compile_and_run(dir: &Path, input: &str, extra: &[&str]) -> Vec<[f64; 6]> {
    std::fs::write(dir.join("main.c"), DRIVER).expect("write main.c");
    let exe = dir.join("driver");
    let out = Command::new("cc")
        .args([
            "-std=c99",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-pedantic",
            "-O2",
        ])
        .args(extra)
        .arg("-I")
        .arg(dir)
        .arg(dir.join("main.c"))
        .arg(dir.join("omnipbc_controller.c"))
        .arg("-lm")
        .arg("-o")
        .arg(&exe)
        .output()
        .unwrap_or_else(|e| panic!("the C compiler `cc` cannot be run ({e}): install one"));
    assert!(
        out.status.success(),
        "the export does not compile warning-free:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The input from a file, not a pipe: the driver's output would fill a pipe's buffer
    // while this process is still writing its input.
    let input_path = dir.join("input.txt");
    std::fs::write(&input_path, input).expect("write the input");
    let out = Command::new(&exe)
        .stdin(Stdio::from(
            std::fs::File::open(&input_path).expect("open the input"),
        ))
        .output()
        .expect("run the driver");
    assert!(out.status.success());
    String::from_utf8(out.stdout)
        .expect("utf-8")
        .lines()
        .map(|l| {
            let v: Vec<f64> = l
                .split_whitespace()
                .map(|w| w.parse().expect("a number"))
                .collect();
            assert_eq!(v.len(), 6, "row {l:?}");
            [v[0], v[1], v[2], v[3], v[4], v[5]]
        })
        .collect()
}

/// The inputs, printed with 17 significant digits (exact round trip of the f64).
fn input(r: &Recorded) -> String {
    let mut s = String::new();
    for rec in &r.records {
        let m = &rec.measurement;
        let f = &rec.reference;
        let vals = [
            m.q.x, m.q.y, m.q.z, m.q_dot.z, f.q.x, f.q.y, f.q.z, f.q_dot.x, f.q_dot.y, f.q_dot.z,
            f.q_ddot.x, f.q_ddot.y, f.q_ddot.z,
        ];
        for v in vals {
            s.push_str(&format!("{v:.17e} "));
        }
        s.push('\n');
    }
    s
}

/// A bound on `|u_C - u_Rust|` for one evaluation of eq. (11) in a precision with unit
/// roundoff `u` (docs/embedded.md, "Tolerance"): the inputs rounded once (the pose moves `e`
/// by `u |q|` and `B^-1` by `u |theta|`) and about 24 roundings along the evaluation.
fn bound(r: &Recorded, k: usize, u: f64) -> f64 {
    let rec = &r.records[k];
    let m = &r.model;
    let b0i = m.input_inverse(0.0);
    let binv: f64 = (0..3)
        .map(|i| {
            (b0i[(i, 0)].abs() + b0i[(i, 1)].abs()) * std::f64::consts::SQRT_2 + b0i[(i, 2)].abs()
        })
        .fold(0.0, f64::max);
    let c = &rec.command;
    let parts = c.u_ff_acc.amax() + c.u_ff_vel.amax() + c.u_shaping.amax();
    let q = rec.measurement.q.amax().max(rec.reference.q.amax());
    let tau = (m.input(rec.measurement.q.z) * c.u).amax();
    binv * 20.0 * 2.0 * u * q + binv * tau * u * q + 24.0 * u * (parts + c.u.amax())
}

fn compare(r: &Recorded, rows: &[[f64; 6]], u: f64, what: &str) -> f64 {
    assert_eq!(rows.len(), r.records.len(), "one row per sample");
    let limit = r.scenario.voltage_limit.expect("a voltage limit");
    let mut worst = (0.0f64, 0usize, 0.0f64);
    for (k, (row, rec)) in rows.iter().zip(&r.records).enumerate() {
        let b = bound(r, k, u);
        for i in 0..3 {
            let d = (row[i] - rec.command.u[i]).abs();
            assert!(
                d <= b,
                "{what}, sample {k}, wheel {i}: C {} vs Rust {}: {d:e} > {b:e}",
                row[i],
                rec.command.u[i]
            );
            let sat = rec.command.u[i].clamp(-limit, limit);
            assert!(
                (row[3 + i] - sat).abs() <= b,
                "{what}: saturation, sample {k}"
            );
            if d > worst.0 {
                worst = (d, k, b);
            }
        }
    }
    println!(
        "C export ({what}) vs Rust f64: worst |du| = {:.3e} V at sample {} (t = {:.2} s), bound there {:.3e} V",
        worst.0, worst.1, r.records[worst.1].t, worst.2
    );
    worst.0
}

/// The float and double exports compile with `-std=c99 -Wall -Wextra -Werror -pedantic`
/// (the float one also with `-Wdouble-promotion`: no silent double arithmetic on a
/// single-precision FPU) and match the Rust core on the whole recorded run.
#[test]
fn c_export_compiles_warning_free_and_matches_the_rust_core() {
    let r = record();
    let text = input(&r);
    let tmp = tempfile::tempdir().expect("tempdir");

    let fdir = tmp.path().join("float");
    export(&fdir, "--float");
    let header = std::fs::read_to_string(fdir.join("omnipbc_controller.h")).expect("header");
    assert!(header.contains("typedef float omnipbc_real;"));
    let source = std::fs::read_to_string(fdir.join("omnipbc_controller.c")).expect("source");
    for eq in ["eq. (5)", "eq. (11)", "eq. (1)"] {
        assert!(source.contains(eq), "the source cites {eq}");
    }
    assert!(
        !source.contains("malloc") && source.matches("#include").count() == 2,
        "only the header and math.h"
    );
    let rows = compile_and_run(&fdir, &text, &["-Wdouble-promotion"]);
    let worst_f = compare(&r, &rows, U32, "float");
    // The float export really is float: it deviates from f64 by more than double round-off.
    assert!(worst_f > 1e-9, "the float export computes in float");

    let ddir = tmp.path().join("double");
    export(&ddir, "--double");
    let header = std::fs::read_to_string(ddir.join("omnipbc_controller.h")).expect("header");
    assert!(header.contains("typedef double omnipbc_real;"));
    let rows = compile_and_run(&ddir, &text, &[]);
    compare(&r, &rows, U64, "double");
}

/// export-c writes only the passivity law, and follows the output-directory policy: a
/// non-empty directory that omnipbc did not write is refused (exit 2) and left untouched.
#[test]
fn export_c_refuses_other_laws_and_foreign_directories() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let pd = tmp.path().join("pd.toml");
    let text = std::fs::read_to_string(scenarios_dir().join("paper-circle-nominal.toml"))
        .expect("scenario");
    let text = text.replace("kind = \"passivity\"", "kind = \"p-regulator\"");
    assert!(text.contains("p-regulator"));
    std::fs::write(&pd, text).expect("write");
    let out = Command::new(BIN)
        .args(["export-c"])
        .arg(&pd)
        .arg("--out")
        .arg(tmp.path().join("c"))
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("expected \"passivity\""));
    assert!(!tmp.path().join("c").exists(), "nothing written");

    let mine = tmp.path().join("mine");
    std::fs::create_dir(&mine).expect("mkdir");
    std::fs::write(mine.join("notes.txt"), "keep me").expect("write");
    let out = Command::new(BIN)
        .args(["export-c"])
        .arg(scenarios_dir().join("paper-experiment.toml"))
        .arg("--out")
        .arg(&mine)
        .arg("--force")
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(
        std::fs::read_to_string(mine.join("notes.txt")).expect("kept"),
        "keep me"
    );
    assert!(!mine.join("omnipbc_controller.c").exists());
}

/// With `voltage_limit_mode = "scale"` the export's `omnipbc_saturate` scales the vector as
/// the core's `VoltageLimit::scale` does (the same voltages to double round-off), and leaves
/// a command within the limit alone.
#[test]
fn c_export_in_scale_mode_saturates_as_the_core_does() {
    let r = record();
    let tmp = tempfile::tempdir().expect("tempdir");
    let text = std::fs::read_to_string(scenarios_dir().join("paper-experiment.toml"))
        .expect("scenario")
        .replace(
            "voltage_limit = 24.0",
            "voltage_limit_mode = \"scale\"\nvoltage_limit = 15.0\n#",
        );
    assert!(text.contains("voltage_limit_mode"));
    // 15 V: below the recorded run's commands some of the time (its own limit is 24 V).
    let limit = 15.0;
    let file = tmp.path().join("s.toml");
    std::fs::write(&file, text).expect("write");
    let dir = tmp.path().join("double");
    let out = Command::new(BIN)
        .arg("export-c")
        .arg(&file)
        .args(["--out"])
        .arg(&dir)
        .arg("--double")
        .output()
        .expect("run omnipbc");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let header = std::fs::read_to_string(dir.join("omnipbc_controller.h")).expect("header");
    assert!(
        header.contains("Scales u by OMNIPBC_VOLTAGE_LIMIT"),
        "{header}"
    );
    let rows = compile_and_run(&dir, &input(&r), &[]);
    let core = omnipbc_core::VoltageLimit::scale(Some(limit));
    let mut scaled = 0;
    for row in &rows {
        let u = nalgebra::Vector3::new(row[0], row[1], row[2]);
        let want = core.limit(&u);
        let got = nalgebra::Vector3::new(row[3], row[4], row[5]);
        assert!(
            (got - want).amax() <= 4.0 * U64 * u.amax(),
            "{got} vs {want}"
        );
        if u.amax() > limit {
            scaled += 1;
        }
    }
    assert!(
        scaled > 0 && scaled < rows.len(),
        "{scaled} of {} scaled",
        rows.len()
    );
}
