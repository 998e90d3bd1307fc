//! No heap allocation per sample or per integrator step: the test binary's global allocator
//! is `allocation_counter`'s, which counts the allocations of the calling thread. A run makes
//! the same number of allocations at 2 s as at 30 s (15 times the samples and steps), so none
//! of them happens in the loop; the controller's update makes none at all.

use omnipbc_core::{Controller, EnergyShaping, Measurement, Model, RefSample, RobotParams};
use omnipbc_sim::scenario::Scenario;
use std::path::Path;

/// `scenarios/NAME` with `duration = SECONDS`.
fn scenario(name: &str, seconds: f64) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(name);
    let text = std::fs::read_to_string(&path).expect("scenario file");
    let text = text
        .replacen("duration = 30.0", &format!("duration = {seconds:?}"), 1)
        .replacen("windows = [[0.0, 10.0], [10.0, 30.0]]", "windows = []", 1);
    assert!(
        text.contains(&format!("duration = {seconds:?}")),
        "{name}: duration"
    );
    assert!(text.contains("windows = []"), "{name}: windows");
    Scenario::parse(&text, name).expect("valid").0
}

/// The allocations of one simulation of `s` (the loop, without the checks and outputs
/// that follow it) and the number of its rows.
fn allocations_of_run(s: &Scenario) -> (u64, usize) {
    let mut controller = s.controller.build(s.model);
    let mut rows = 0;
    let info = allocation_counter::measure(|| {
        let (records, ..) = omnipbc_sim::report::simulate_with(s, &mut controller);
        rows = records.len();
    });
    (info.count_total, rows)
}

#[test]
fn the_nominal_loop_allocates_nothing_per_sample_or_step() {
    let (short, rows_short) = allocations_of_run(&scenario("paper-circle-nominal.toml", 2.0));
    let (long, rows_long) = allocations_of_run(&scenario("paper-circle-nominal.toml", 30.0));
    assert_eq!((rows_short, rows_long), (201, 3001));
    // 2800 more samples and 28,000 more RK4 steps, and not one more allocation.
    assert_eq!(short, long, "allocations at 2 s {short}, at 30 s {long}");
    // What there is: the rows' vector and the loop's small buffers, set up once.
    assert!(long <= 16, "{long} allocations for the whole run");
}

#[test]
fn the_held_gauss_loop_allocates_nothing_per_sample_or_step() {
    let held = |seconds| {
        let mut s = scenario("paper-circle-nominal.toml", seconds);
        s.plant.integrator = omnipbc_sim::scenario::Integrator::HeldGauss { step: 0.01 };
        s
    };
    let (short, rows_short) = allocations_of_run(&held(2.0));
    let (long, rows_long) = allocations_of_run(&held(30.0));
    assert_eq!((rows_short, rows_long), (201, 3001));
    assert_eq!(short, long, "allocations at 2 s {short}, at 30 s {long}");
    assert!(long <= 16, "{long} allocations for the whole run");
}

/// The allocations of the simulator's loop alone on the per-wheel plant of `s`, and the
/// number of events it located.
fn allocations_of_wheels_loop(s: &Scenario) -> (u64, usize) {
    use omnipbc_sim::hardware::Driver;
    use omnipbc_sim::noise::NoisySensor;
    use omnipbc_sim::odometry::WheelsSensor;
    use omnipbc_sim::scenario::PlantModel;
    use omnipbc_sim::wheels::WheelsPlant;
    let PlantModel::Wheels { contact, options } = s.plant.model else {
        panic!("not the wheels plant")
    };
    let plant = WheelsPlant::new(s.plant_model, contact, options);
    let mut controller = s.controller.build(s.model);
    let q0 = nalgebra::Vector3::from(s.initial_pose.expect("initial pose"));
    let v0 = nalgebra::Vector3::zeros();
    let mut sim = omnipbc_sim::sim::Simulator {
        plant: &plant,
        sensor: WheelsSensor::Ideal(NoisySensor::new(s.sensor)),
        actuator: Driver::new(s.voltage_limiter(), &s.driver),
        config: omnipbc_sim::report::sim_config(s),
    };
    let mut events = 0;
    let info = allocation_counter::measure(|| {
        let o = sim.run(&mut controller, &s.reference, &q0, &v0);
        events = o.events.len();
    });
    (info.count_total, events)
}

#[test]
fn the_switched_loop_allocates_only_as_its_event_list_grows() {
    // The per-wheel plant with exact contact switches: the list of located events grows by
    // doubling (Vec's amortised growth), nothing per sample or step.
    let (short, events_short) = allocations_of_wheels_loop(&scenario("paper-circle.toml", 2.0));
    let (long, events_long) = allocations_of_wheels_loop(&scenario("paper-circle.toml", 30.0));
    assert!(
        events_long > 2 * events_short.max(1),
        "{events_short} {events_long}"
    );
    // Doublings from `events_short` to `events_long` elements, and one for the first event.
    let doublings = (events_long as f64 / events_short.max(1) as f64)
        .log2()
        .ceil() as u64
        + 1;
    assert!(
        long - short <= doublings,
        "allocations at 2 s {short}, at 30 s {long} ({events_short} and {events_long} \
         events): more than the event list's {doublings} doublings"
    );
}

#[test]
fn a_controller_update_allocates_nothing() {
    let model = Model::new(RobotParams::<f64>::paper()).expect("paper robot");
    let mut law = EnergyShaping::passivity(model, nalgebra::Vector3::new(20.0, 20.0, 20.0));
    let meas = Measurement::new(
        1.0,
        nalgebra::Vector3::new(0.8, 0.01, 0.1),
        nalgebra::Vector3::new(0.0, 0.17, 0.3),
    );
    let r = RefSample {
        q: nalgebra::Vector3::new(0.8, 0.0, 0.0),
        q_dot: nalgebra::Vector3::new(0.0, 0.17, 0.32),
        q_ddot: nalgebra::Vector3::new(-0.04, 0.0, 0.0),
    };
    let mut sum = 0.0;
    let info = allocation_counter::measure(|| {
        for _ in 0..1000 {
            sum += law.update(&meas, &r).u.x;
        }
    });
    assert!(sum.is_finite());
    assert_eq!(info.count_total, 0);
}

/// The counter counts: the check above cannot pass with a counter that sees nothing.
#[test]
fn the_counter_sees_an_allocation() {
    let info = allocation_counter::measure(|| {
        std::hint::black_box(vec![1.0f64; 16]);
    });
    assert_eq!(info.count_total, 1);
}
