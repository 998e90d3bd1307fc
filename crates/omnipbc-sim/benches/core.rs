//! Benchmarks: one controller update (f32, f64); the nominal and the per-wheel plant's
//! derivative and RK4 step, the nominal held-gauss step; the paper's nominal and switched scenarios end to end (the run,
//! its checks, its CSV); a sweep's throughput. Method and numbers: BENCHMARKS.md.
#![allow(clippy::unwrap_used)] // benchmark setup on fixed inputs

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{SVector, Vector3};
use omnipbc_core::{Controller, EnergyShaping, Measurement, Model, RefSample, RobotParams};
use omnipbc_sim::ode::rk4_step;
use omnipbc_sim::plant::{NominalPlant, Plant};
use omnipbc_sim::scenario::{PlantModel, Scenario};
use omnipbc_sim::wheels::WheelsPlant;
use std::hint::black_box;

fn controller_update(c: &mut Criterion) {
    let m64 = Model::new(RobotParams::<f64>::paper()).unwrap();
    let mut c64 = EnergyShaping::passivity(m64, Vector3::new(20.0, 20.0, 20.0));
    let meas = Measurement::new(
        12.0,
        Vector3::new(0.31, -0.52, 0.71),
        Vector3::new(0.05, -0.12, 0.29),
    );
    let r = RefSample {
        q: Vector3::new(0.3, -0.5, 0.64),
        q_dot: Vector3::new(0.06, -0.1, 0.32),
        q_ddot: Vector3::new(-0.01, 0.02, 0.0),
    };
    c.bench_function("controller_update_f64", |b| {
        b.iter(|| c64.update(black_box(&meas), black_box(&r)))
    });
    let m32 = Model::new(RobotParams::<f32>::paper()).unwrap();
    let mut c32 = EnergyShaping::passivity(m32, Vector3::new(20.0f32, 20.0, 20.0));
    let meas32 = Measurement::new(12.0f32, meas.q.cast(), meas.q_dot.cast());
    let r32 = RefSample {
        q: r.q.cast::<f32>(),
        q_dot: r.q_dot.cast::<f32>(),
        q_ddot: r.q_ddot.cast::<f32>(),
    };
    c.bench_function("controller_update_f32", |b| {
        b.iter(|| c32.update(black_box(&meas32), black_box(&r32)))
    });
}

fn plant(c: &mut Criterion) {
    let plant = NominalPlant {
        model: Model::new(RobotParams::<f64>::paper()).unwrap(),
    };
    let x = SVector::<f64, 6>::new(0.3, -0.5, 0.6, 0.1, 0.05, 0.3);
    let u = Vector3::new(3.0, -2.0, 5.0);
    c.bench_function("nominal_plant_derivative", |b| {
        b.iter(|| plant.derivative(0.0, black_box(&x), (), black_box(&u)))
    });
    c.bench_function("rk4_step_nominal", |b| {
        b.iter(|| {
            let mut f = |t: f64, x: &SVector<f64, 6>| plant.derivative(t, x, (), &u);
            rk4_step(&mut f, 0.0, black_box(&x), 1e-3)
        })
    });
    // The heading changes every iteration, so that its sin_cos is never the one the plant
    // remembers from the last call (in a run, the row's acceleration has computed it).
    let mut xr = x;
    c.bench_function("rk4_held_nominal", |b| {
        b.iter(|| {
            xr[2] += 1e-9;
            plant.rk4_held(0.0, black_box(&xr), (), black_box(&u), 1e-3)
        })
    });
    // The held-voltage step over a whole 10 ms sample (the coefficients already built).
    let coefficients = omnipbc_sim::plant::HeldGauss::new(&plant.model, 0.01);
    let mut xg = x;
    c.bench_function("held_gauss_step_nominal_10ms", |b| {
        b.iter(|| {
            xg[2] += 1e-9;
            plant.held_gauss_step(black_box(&coefficients), black_box(&xg), black_box(&u))
        })
    });
    // The per-wheel plant of the switched paper scenario.
    let s = load("paper-circle.toml");
    let PlantModel::Wheels { contact, options } = s.plant.model else {
        unreachable!("paper-circle.toml has the wheels plant")
    };
    let wheels = WheelsPlant::new(s.plant_model, contact, options);
    let xw = wheels.initial_state(&Vector3::new(0.3, -0.5, 0.6), &Vector3::new(0.1, 0.05, 0.3));
    let mode = wheels.mode(&xw);
    c.bench_function("wheels_plant_derivative", |b| {
        b.iter(|| wheels.derivative(0.0, black_box(&xw), mode, black_box(&u)))
    });
    c.bench_function("rk4_held_wheels", |b| {
        b.iter(|| wheels.rk4_held(0.0, black_box(&xw), mode, black_box(&u), 1e-3))
    });
}

fn load(name: &str) -> Scenario {
    let path = format!("{}/../../scenarios/{name}", env!("CARGO_MANIFEST_DIR"));
    Scenario::load(std::path::Path::new(&path)).unwrap().0
}

fn scenario(c: &mut Criterion) {
    let nominal = load("paper-circle-nominal.toml");
    let switched = load("paper-circle.toml");
    let mut held = nominal.clone();
    held.plant.integrator = omnipbc_sim::scenario::Integrator::HeldGauss { step: 0.01 };
    let mut g = c.benchmark_group("scenario");
    g.sample_size(20);
    // The same run with integrator = "held-gauss", one step per sample.
    g.bench_function("paper_circle_nominal_30s_held_gauss", |b| {
        b.iter(|| omnipbc_sim::report::run(black_box(&held)))
    });
    g.bench_function("paper_circle_nominal_30s_held_gauss_with_checks", |b| {
        b.iter(|| omnipbc_sim::report::run(black_box(&held)).metrics())
    });
    // The simulation with the per-row eq. (12) and passivity samples (`report::run`).
    g.bench_function("paper_circle_nominal_30s", |b| {
        b.iter(|| omnipbc_sim::report::run(black_box(&nominal)))
    });
    // ... and its summary: metrics, the sub-step identity, the sampled-data certificate.
    g.bench_function("paper_circle_nominal_30s_with_checks", |b| {
        b.iter(|| omnipbc_sim::report::run(black_box(&nominal)).metrics())
    });
    g.bench_function("paper_circle_switched_30s", |b| {
        b.iter(|| omnipbc_sim::report::run(black_box(&switched)))
    });
    g.bench_function("paper_circle_switched_30s_with_checks", |b| {
        b.iter(|| omnipbc_sim::report::run(black_box(&switched)).metrics())
    });
    // timeseries.csv of the nominal run (3001 rows, 45 columns) into memory.
    let run = omnipbc_sim::report::run(&nominal);
    g.bench_function("timeseries_csv_nominal", |b| {
        b.iter(|| {
            let mut out = Vec::with_capacity(3 << 20);
            run.write_timeseries(&mut out).unwrap();
            out
        })
    });
    g.finish();
}

/// A sweep's throughput: `RUNS` runs of the switched scenario as `omnipbc sweep` does them
/// (each run's scenario patched and re-parsed, run, summarised, formatted as a row), on
/// rayon's pool (all cores).
fn sweep(c: &mut Criterion) {
    use omnipbc_sim::sweep::{Axis, Prepared, Sampling, SweepSpec};
    use rayon::prelude::*;
    const RUNS: usize = 20;
    let path = format!(
        "{}/../../scenarios/paper-circle.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let spec = SweepSpec {
        file: path.clone(),
        base: std::fs::read_to_string(&path).unwrap(),
        axes: vec![Axis {
            key: "robot.mass".into(),
            lo: 33.0,
            hi: 33.0,
            points: RUNS,
        }],
        sampling: Sampling::Grid,
        seed: 1,
        seed_key: None,
    };
    let prep = Prepared::new(spec).unwrap();
    let mut g = c.benchmark_group("sweep");
    g.sample_size(10);
    g.throughput(criterion::Throughput::Elements(RUNS as u64));
    g.bench_function("switched_runs", |b| {
        b.iter(|| {
            (0..RUNS)
                .into_par_iter()
                .map(|i| prep.run_row(i).unwrap().len())
                .sum::<usize>()
        })
    });
    g.finish();
}

criterion_group!(benches, controller_update, plant, scenario, sweep);
criterion_main!(benches);
