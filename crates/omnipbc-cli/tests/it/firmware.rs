//! Issue 12: the Cortex-M4F firmware (`firmware/`) against the simulator.
//!
//! The firmware replays the encoder counts that the simulator's encoders produced in its run
//! of `scenarios/paper-experiment.toml` (`firmware/data/paper-experiment.counts`, written
//! here). The reference for its voltages is that same run's f64 controller, fed by the
//! simulator's own odometry (`omnipbc_sim::odometry`), not the firmware's code.
//!
//! The QEMU test is opt-in: it runs when `OMNIPBC_FIRMWARE_ELF` names the built image
//! (`.ci/run` sets it); then a missing `qemu-system-arm` is a failure, not a skip.

use nalgebra::Vector3;
use omnipbc_core::{ControlOutput, Controller, Measurement, Model, RefSample};
use omnipbc_sim::hardware::{Driver, MeasurementSpec};
use omnipbc_sim::odometry::{Encoders, Odometry, WheelsSensor};
use omnipbc_sim::report;
use omnipbc_sim::scenario::{PlantModel, Scenario};
use omnipbc_sim::sim::{self, Record, Sensor};
use omnipbc_sim::wheels::{WheelsPlant, WheelsState};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The unit roundoff of f32, `2^-24`.
const U32: f64 = 5.960_464_477_539_063e-8;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn recording_path() -> PathBuf {
    repo().join("firmware/data/paper-experiment.counts")
}

/// The simulator's sensor, plus a twin of its encoders (same spec, same seed, so the same
/// noise draws in the same order) that keeps the counts it read.
struct Recording {
    inner: WheelsSensor,
    twin: Encoders,
    counts: Vec<[i64; 3]>,
}

impl Sensor<WheelsPlant> for Recording {
    fn measure(&mut self, t: f64, plant: &WheelsPlant, x: &WheelsState) -> Measurement<f64> {
        self.counts.push(self.twin.counts(&plant.encoder_angles(x)));
        self.inner.measure(t, plant, x)
    }
}

/// A controller that replays given voltages, one per sample.
struct Replay {
    u: Vec<Vector3<f64>>,
    k: usize,
}

impl Controller<f64> for Replay {
    fn update(&mut self, _: &Measurement<f64>, _: &RefSample<f64>) -> ControlOutput<f64> {
        let u = self.u[self.k.min(self.u.len() - 1)];
        self.k += 1;
        let z = Vector3::zeros();
        ControlOutput::from_parts(z, u, z, z)
    }
}

pub struct Recorded {
    pub scenario: Scenario,
    pub model: Model<f64>,
    pub counts: Vec<[i64; 3]>,
    /// counts per wheel revolution.
    pub counts_per_rev: f64,
    pub records: Vec<Record>,
}

fn scenario() -> Scenario {
    let path = repo().join("scenarios/paper-experiment.toml");
    Scenario::load(&path)
        .expect("scenarios/paper-experiment.toml loads")
        .0
}

/// Runs the scenario as `report::run` does, recording the encoder counts; `controller`
/// replaces the scenario's controller when given.
fn run_wheels(s: &Scenario, replay: Option<Replay>) -> (Vec<[i64; 3]>, Vec<Record>) {
    let model = Model::new(s.robot).expect("valid robot");
    let PlantModel::Wheels { contact, options } = s.plant.model else {
        panic!("paper-experiment uses the wheels plant")
    };
    let MeasurementSpec::Odometry {
        encoder: Some(encoder),
    } = s.measurement
    else {
        panic!("paper-experiment reads encoders")
    };
    let plant = WheelsPlant::new(model, contact, options);
    let mut sensor = Recording {
        inner: WheelsSensor::Odometry(Odometry::new(
            &model,
            Some(&encoder),
            s.controller.timing.row_interval(),
        )),
        twin: Encoders::new(&encoder, s.robot.motor().gear_ratio()),
        counts: Vec::new(),
    };
    let mut actuator = Driver::new(s.voltage_limiter(), &s.driver);
    let q0 = Vector3::from(
        s.initial_pose
            .expect("paper-experiment sets [initial] pose"),
    );
    let v0 = Vector3::from(s.initial_velocity);
    let cfg = report::sim_config(s);
    let o = match replay {
        None => {
            let mut c = s.controller.build(model);
            sim::Simulator {
                plant: &plant,
                sensor: &mut sensor,
                actuator: &mut actuator,
                config: cfg,
            }
            .run(&mut c, &s.reference, &q0, &v0)
        }
        Some(mut c) => sim::Simulator {
            plant: &plant,
            sensor: &mut sensor,
            actuator: &mut actuator,
            config: cfg,
        }
        .run(&mut c, &s.reference, &q0, &v0),
    };
    assert!(o.failure.is_none(), "the run failed: {:?}", o.failure);
    (sensor.counts, o.records)
}

pub fn record() -> Recorded {
    let s = scenario();
    let model = Model::new(s.robot).expect("valid robot");
    let MeasurementSpec::Odometry {
        encoder: Some(encoder),
    } = s.measurement
    else {
        panic!("paper-experiment reads encoders")
    };
    let counts_per_rev = encoder.counts_per_wheel_revolution(s.robot.motor().gear_ratio());
    let (counts, records) = run_wheels(&s, None);
    Recorded {
        scenario: s,
        model,
        counts,
        counts_per_rev,
        records,
    }
}

/// The counts as the firmware embeds them: little-endian `i32` triples.
pub fn counts_bytes(counts: &[[i64; 3]]) -> Vec<u8> {
    counts
        .iter()
        .flat_map(|c| {
            c.iter().flat_map(|&v| {
                i32::try_from(v)
                    .expect("counts fit a 32-bit counter")
                    .to_le_bytes()
            })
        })
        .collect()
}

/// The recording in the firmware is this simulator's run: the same rows as `report::run`,
/// the counts are what its odometry read (Euler odometry recomputed here from the counts
/// reproduces its measurements), and the committed file holds exactly them. Regenerate with
/// `OMNIPBC_BLESS=1 cargo test -p omnipbc-cli --test it firmware::`.
#[test]
fn the_firmware_replays_the_simulators_encoder_counts() {
    let r = record();
    let full = report::run(&r.scenario);
    assert_eq!(
        r.records, full.records,
        "the recording run is report::run's"
    );
    assert_eq!(r.counts.len(), r.records.len());

    // Euler odometry from the counts (docs/simulator.md), independently of odometry.rs.
    let ts = r.scenario.controller.timing.row_interval();
    let rad_per_count = std::f64::consts::TAU / r.counts_per_rev;
    let body_from_rim = r.model.input_inverse(0.0).transpose();
    let mut q = r.records[0].q;
    for k in 1..r.counts.len() {
        let rim = Vector3::from_fn(|i, _| (r.counts[k][i] - r.counts[k - 1][i]) as f64)
            * (rad_per_count * r.model.params().wheel_radius() / ts);
        let q_dot = Model::world_from_body(q.z) * (body_from_rim * rim);
        q += q_dot * ts;
        let m = &r.records[k].measurement;
        assert!(
            (m.q - q).amax() < 1e-12 && (m.q_dot - q_dot).amax() < 1e-9,
            "sample {k}: the counts do not give the simulator's odometry: {:?} vs {:?}",
            m.q,
            q
        );
    }

    let bytes = counts_bytes(&r.counts);
    let path = recording_path();
    if std::env::var_os("OMNIPBC_BLESS").is_some() {
        std::fs::write(&path, &bytes).expect("write the recording");
    }
    let committed = std::fs::read(&path).expect("firmware/data/paper-experiment.counts");
    assert!(
        committed == bytes,
        "{} is stale: regenerate it with OMNIPBC_BLESS=1 cargo test -p omnipbc-cli --test it firmware::",
        path.display()
    );
}

/// What the firmware printed.
pub struct FirmwareRun {
    pub u: Vec<Vector3<f64>>,
    pub duty: Vec<[i32; 3]>,
    pub stack_bytes: u64,
    pub stack_loop_bytes: u64,
    pub calib_ticks: u64,
    pub calib_instructions: u64,
    pub update_ticks: u64,
    pub updates: u64,
}

fn parse_firmware(out: &str) -> FirmwareRun {
    let mut run = FirmwareRun {
        u: Vec::new(),
        duty: Vec::new(),
        stack_bytes: 0,
        stack_loop_bytes: 0,
        calib_ticks: 0,
        calib_instructions: 0,
        update_ticks: 0,
        updates: 0,
    };
    let mut ended = false;
    for line in out.lines() {
        let w: Vec<&str> = line.split_whitespace().collect();
        let num = |i: usize| -> u64 { w[i].parse().expect("a number") };
        match w.first().copied() {
            Some("u") => {
                assert_eq!(w.len(), 8, "bad line {line:?}");
                let k: usize = w[1].parse().expect("sample index");
                assert_eq!(k, run.u.len(), "samples out of order");
                let f = |i: usize| {
                    f64::from(f32::from_bits(
                        u32::from_str_radix(w[i], 16).expect("f32 bits in hex"),
                    ))
                };
                run.u.push(Vector3::new(f(2), f(3), f(4)));
                let d = |i: usize| w[i].parse::<i32>().expect("duty");
                run.duty.push([d(5), d(6), d(7)]);
            }
            Some("stack") => run.stack_bytes = num(1),
            Some("stack_loop") => run.stack_loop_bytes = num(1),
            Some("calib") => (run.calib_ticks, run.calib_instructions) = (num(1), num(2)),
            Some("updates") => (run.update_ticks, run.updates) = (num(1), num(2)),
            Some("faults") => assert_eq!(num(1), 0, "HAL faults in the firmware"),
            Some("error") => panic!("the firmware failed: {line}"),
            Some("end") => ended = true,
            _ => {}
        }
    }
    assert!(ended, "the firmware did not finish; its output:\n{out}");
    run
}

/// Runs the image under QEMU with `-icount shift=0` (one instruction per ns of virtual time:
/// deterministic, so the counts below repeat bit for bit).
pub fn run_qemu(elf: &Path) -> FirmwareRun {
    let qemu = "qemu-system-arm";
    let out = Command::new(qemu)
        .args([
            "-machine",
            "mps2-an386",
            "-cpu",
            "cortex-m4",
            "-nographic",
            "-monitor",
            "none",
            "-serial",
            "none",
            "-semihosting-config",
            "enable=on,target=native",
            "-icount",
            "shift=0",
            "-kernel",
        ])
        .arg(elf)
        .output()
        .unwrap_or_else(|e| {
            panic!(
                "OMNIPBC_FIRMWARE_ELF is set but {qemu} cannot be run ({e}): install it \
                 (apt-get install qemu-system-arm) or unset OMNIPBC_FIRMWARE_ELF"
            )
        });
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{qemu} exited with {}; stderr: {}; stdout tail: {}",
        out.status,
        String::from_utf8_lossy(&out.stderr),
        text.lines().rev().take(5).collect::<Vec<_>>().join(" | ")
    );
    parse_firmware(&text)
}

/// The image to test, when the QEMU tests are enabled.
fn firmware_elf() -> Option<PathBuf> {
    let elf = PathBuf::from(std::env::var_os("OMNIPBC_FIRMWARE_ELF")?);
    assert!(
        elf.is_file(),
        "OMNIPBC_FIRMWARE_ELF={} is not a file: build it with `cargo build --release` in \
         firmware/ (see docs/embedded.md)",
        elf.display()
    );
    Some(elf)
}

/// A first-order bound on `|u_f32 - u_f64|` at every sample (docs/embedded.md, "Tolerance"):
/// the odometry's accumulated rounding, carried to the voltages through `B^-1 K_p` and
/// through `dB^-1/dtheta`, plus the rounding of one evaluation of eq. (11).
pub fn f32_bound(r: &Recorded) -> Vec<f64> {
    let model = &r.model;
    let kp = 20.0f64; // K_p = 20 I in paper-experiment.toml
    assert!(
        r.scenario
            .controller
            .law
            .spec()
            .eq12_gains()
            .expect("passivity")
            .0
            == [kp; 3]
    );
    // ||B^-1||_inf is independent of theta up to the rotation: bound it by the max over rows
    // of |B_0^-1| row sums times sqrt(2) (a rotated xy pair).
    let b0i = model.input_inverse(0.0);
    let binv: f64 = (0..3)
        .map(|i| {
            (b0i[(i, 0)].abs() + b0i[(i, 1)].abs()) * std::f64::consts::SQRT_2 + b0i[(i, 2)].abs()
        })
        .fold(0.0, f64::max);
    let mut odo = 0.0f64; // accumulated |delta q_hat|_inf bound
    let mut out = Vec::with_capacity(r.records.len());
    for (k, rec) in r.records.iter().enumerate() {
        let m = &rec.measurement;
        if k > 0 {
            let dq = (m.q - r.records[k - 1].measurement.q).amax();
            // one addition into q_hat (|q_hat| u) + 12 roundings in the increment
            // (count scale, B_0^-T product, sin/cos and rotation, times T).
            odo += U32 * (m.q.amax() + 12.0 * dq);
        }
        let c = &rec.command;
        let parts = c.u_ff_acc.amax() + c.u_ff_vel.amax() + c.u_shaping.amax();
        // t_k = k T in f32: relative error 2u; the reference moves at |q_d'|.
        let dt = 2.0 * U32 * rec.t * rec.reference.q_dot.amax();
        // eq. (11) is u = B^-1(theta) tau; a heading error d moves it by dB^-1/dtheta tau,
        // at most ||B^-1|| |tau| d (dR/dtheta is R turned by 90 degrees).
        let tau = (model.input(m.q.z) * c.u).amax();
        let bound = binv * kp * (odo + dt) + tau * odo + 24.0 * U32 * (parts + c.u.amax());
        out.push(bound);
    }
    out
}

/// The firmware under QEMU computes the host's voltages on the whole recorded run, within
/// the f32 bound; its duty cycles are the host voltages' to within one PWM step.
#[test]
fn firmware_matches_the_host_controller_under_qemu() {
    let Some(elf) = firmware_elf() else {
        eprintln!(
            "skipped: set OMNIPBC_FIRMWARE_ELF to the built firmware to run the QEMU parity \
             test (.ci/run does)"
        );
        return;
    };
    let r = record();
    let fw = run_qemu(&elf);
    assert_eq!(fw.u.len(), r.records.len(), "one line per recorded sample");
    let limit = r
        .scenario
        .voltage_limit
        .expect("paper-experiment has a limit");
    let levels = f64::from(r.scenario.driver.pwm_levels.expect("pwm_levels"));
    let bound = f32_bound(&r);
    let (mut worst, mut worst_k, mut worst_ratio) = (0.0f64, 0usize, 0.0f64);
    for (k, rec) in r.records.iter().enumerate() {
        let host = rec.command.u.map(|v| v.clamp(-limit, limit));
        let d = (fw.u[k] - host).amax();
        assert!(
            d <= bound[k],
            "sample {k}: firmware {:?} vs host {:?}: {d:e} V > bound {:e} V",
            fw.u[k],
            host,
            bound[k]
        );
        if d > worst {
            (worst, worst_k) = (d, k);
        }
        worst_ratio = worst_ratio.max(d / bound[k]);
        for i in 0..3 {
            let ideal = host[i].abs() / limit * levels * host[i].signum();
            assert!(
                (f64::from(fw.duty[k][i]) - ideal).abs() <= 1.0,
                "sample {k}, wheel {i}: duty {} for {} V",
                fw.duty[k][i],
                host[i]
            );
        }
    }
    // The worst deviation per 10 s window: the odometry's rounding accumulates.
    let windows: Vec<String> = [(0.0, 10.0), (10.0, 20.0), (20.0, 30.01)]
        .iter()
        .map(|&(a, b)| {
            let w = r
                .records
                .iter()
                .zip(&fw.u)
                .filter(|(rec, _)| rec.t >= a && rec.t < b)
                .map(|(rec, u)| (u - rec.command.u.map(|v| v.clamp(-limit, limit))).amax())
                .fold(0.0f64, f64::max);
            format!("[{a}, {b}) s: {w:.2e} V")
        })
        .collect();
    println!("worst |du| per window: {}", windows.join(", "));
    let instr = fw.update_ticks as f64 * fw.calib_instructions as f64
        / fw.calib_ticks as f64
        / fw.updates as f64;
    println!(
        "firmware vs host f64: worst |du| = {worst:.3e} V at sample {worst_k} (t = {:.2} s), \
         bound there {:.3e} V, worst ratio to the bound {worst_ratio:.2e}; stack {} B \
         (replay with printing), {} B (control loop alone); {} SysTick ticks for {} \
         instructions, {} ticks for {} updates: {instr:.0} instructions per update",
        r.records[worst_k].t,
        bound[worst_k],
        fw.stack_bytes,
        fw.stack_loop_bytes,
        fw.calib_ticks,
        fw.calib_instructions,
        fw.update_ticks,
        fw.updates
    );

    // The firmware's voltages through the simulator's plant (a replay, not a co-simulation):
    // the robot tracks the circle as the host run does.
    let s = &r.scenario;
    let (_, replayed) = run_wheels(
        s,
        Some(Replay {
            u: fw.u.clone(),
            k: 0,
        }),
    );
    let err = |rows: &[Record]| {
        rows.iter()
            .map(|x| {
                let e = x.q - x.reference.q;
                e.x.hypot(e.y)
            })
            .fold(0.0f64, f64::max)
    };
    let (e_host, e_fw) = (err(&r.records), err(&replayed));
    let drift = r
        .records
        .iter()
        .zip(&replayed)
        .map(|(a, b)| (a.q - b.q).amax())
        .fold(0.0f64, f64::max);
    println!(
        "closed loop: max translation error {:.3} mm (host) vs {:.3} mm (firmware's \
         voltages); max pose difference {drift:.3e}",
        e_host * 1e3,
        e_fw * 1e3
    );
    assert!(
        (e_fw - e_host).abs() <= 0.01 * e_host && drift < 1e-3,
        "the firmware's voltages do not track as the host's: {e_fw} vs {e_host} m, drift {drift}"
    );
}

/// The f32 bound is tight enough to catch a firmware that is one sample behind: the host's
/// own voltages, delayed by one sample, leave it.
#[test]
fn the_f32_bound_rejects_a_one_sample_delay() {
    let r = record();
    let bound = f32_bound(&r);
    let worst = (1..r.records.len())
        .map(|k| (r.records[k - 1].command.u - r.records[k].command.u).amax() / bound[k])
        .fold(0.0f64, f64::max);
    assert!(
        worst > 1.0,
        "a one-sample delay stays within the bound (ratio {worst})"
    );
    println!("a one-sample delay exceeds the f32 bound by up to {worst:.1} times");
}
