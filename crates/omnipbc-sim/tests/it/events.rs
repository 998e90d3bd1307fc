//! Event location: the Illinois guesses from a plant's event residual against bisection and
//! against the closed form.
//!
//! The plant `x' = 1 + x^2` from `x(0) = 0` has `x(t) = tan t`; its mode is `floor(x / w)`,
//! so the k-th change (x reaching `k w`) is at `t_k = atan(k w)` exactly. The motion is far
//! from linear over a step (x'' = 2 x x'), so a linear guess is not exact.

use nalgebra::{SVector, Vector3};
use omnipbc_core::{ControlOutput, Controller, Heading, Measurement, Path, RefSample, Reference};
use omnipbc_sim::plant::Plant;
use omnipbc_sim::sim::{self, IdealSensor, Integrator, Outcome, SimConfig, Timing, VoltageLimit};

/// What the plant tells the simulator about its mode changes.
#[derive(Clone, Copy)]
enum Residual {
    /// Nothing: bisection.
    None,
    /// The signed distance past the level crossed.
    Exact,
    /// A continuous function with its root in the wrong place: 0.4 mm before the level,
    /// less than one step's travel (1 to 3.4 mm), so that it changes sign inside brackets
    /// and its guesses land off the crossing.
    Misleading,
}

struct Tangent {
    width: f64,
    residual: Residual,
}

impl Plant for Tangent {
    type State = SVector<f64, 1>;
    type Mode = i64;
    fn initial_state(&self, q0: &Vector3<f64>, _q_dot0: &Vector3<f64>) -> Self::State {
        SVector::<f64, 1>::new(q0.x)
    }
    fn mode(&self, x: &Self::State) -> i64 {
        (x[0] / self.width).floor() as i64
    }
    fn event_residual(
        &self,
        _lo: &Self::State,
        _hi: &Self::State,
        mode: i64,
        x: &Self::State,
    ) -> Option<f64> {
        let level = (mode + 1) as f64 * self.width;
        match self.residual {
            Residual::None => None,
            Residual::Exact => Some(x[0] - level),
            Residual::Misleading => Some(x[0] - level + 4e-4),
        }
    }
    fn derivative(&self, _t: f64, x: &Self::State, _mode: i64, _u: &Vector3<f64>) -> Self::State {
        SVector::<f64, 1>::new(1.0 + x[0] * x[0])
    }
    fn pose(&self, x: &Self::State) -> Vector3<f64> {
        Vector3::new(x[0], 0.0, 0.0)
    }
    fn velocity(&self, x: &Self::State) -> Vector3<f64> {
        Vector3::new(1.0 + x[0] * x[0], 0.0, 0.0)
    }
    fn acceleration(&self, _t: f64, _x: &Self::State, _m: i64, _u: &Vector3<f64>) -> Vector3<f64> {
        Vector3::zeros()
    }
}

struct Zero;

impl Controller<f64> for Zero {
    fn update(&mut self, _m: &Measurement<f64>, _r: &RefSample<f64>) -> ControlOutput<f64> {
        ControlOutput::from_parts(
            Vector3::zeros(),
            Vector3::zeros(),
            Vector3::zeros(),
            Vector3::zeros(),
        )
    }
}

fn run(residual: Residual, step: f64) -> Outcome<i64> {
    let plant = Tangent {
        width: 0.05,
        residual,
    };
    let reference = Reference {
        path: Path::Hold {
            pose: [0.0, 0.0, 0.0],
        },
        heading: Heading::Constant { value: 0.0 },
    };
    sim::Simulator {
        plant: &plant,
        sensor: &mut IdealSensor,
        actuator: &mut VoltageLimit::default(),
        config: SimConfig {
            duration: 1.0,
            timing: Timing::sampled(0.01),
            integrator: Integrator::Rk4 { step },
            max_distance: 1e4,
            max_speed: 1e3,
        },
    }
    .run(&mut Zero, &reference, &Vector3::zeros(), &Vector3::zeros())
}

/// The located instants against `atan(k w)`: within 1e-9 s (RK4's error at h = 1 ms) and,
/// between the three residuals, within twice the event tolerance of each other (each
/// brackets the crossing of the same RK4 trial steps to 1e-12 s). The exact residual takes
/// under a third of the trial steps that bisection takes; the misleading one finds the same
/// instants, in at most twice bisection's steps.
#[test]
fn illinois_guesses_find_the_bisection_instants_in_fewer_steps() {
    let step = 1e-3;
    let runs: Vec<Outcome<i64>> = [Residual::None, Residual::Exact, Residual::Misleading]
        .into_iter()
        .map(|r| run(r, step))
        .collect();
    // x(1 s) = tan 1 = 1.557: levels 0.05 .. 1.55, 31 changes.
    for o in &runs {
        assert!(o.failure.is_none());
        assert_eq!(o.events.len(), 31);
        for (k, e) in o.events.iter().enumerate() {
            let exact = ((k + 1) as f64 * 0.05).atan();
            assert!((e.t - exact).abs() < 1e-9, "event {k}: {} vs {exact}", e.t);
            assert_eq!(e.after, e.before + 1);
        }
    }
    for o in &runs[1..] {
        for (a, b) in runs[0].events.iter().zip(&o.events) {
            assert!(
                (a.t - b.t).abs() <= 2.0 * sim::EVENT_TOLERANCE,
                "{} vs {}",
                a.t,
                b.t
            );
        }
    }
    let steps = |o: &Outcome<i64>| o.stats.accepted_steps;
    let plain = 1000; // 1 s of 1 ms steps
    let bisection = runs[0].stats.derivative_evaluations / 4 - plain;
    let illinois = runs[1].stats.derivative_evaluations / 4 - plain;
    let misled = runs[2].stats.derivative_evaluations / 4 - plain;
    eprintln!(
        "trial steps for 31 events: bisection {bisection}, Illinois {illinois}, misleading residual {misled}; accepted {}",
        steps(&runs[1])
    );
    assert!(3 * illinois < bisection, "{illinois} vs {bisection}");
    // Never much worse than bisection: the guesses stop after a bounded number.
    assert!(misled <= 2 * bisection, "{misled} vs {bisection}");
}
