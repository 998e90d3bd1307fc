//! What the controller looks like on a robot's microcontroller: `f32`, no allocation, one
//! call of [`omnipbc_core::sample`] per 10 ms tick, over the core's [`Sensor`] and
//! [`Actuator`] traits. The hardware is faked here (an Euler-integrated nominal model stands
//! in for the robot) so that the example runs on a desktop: `cargo run -p omnipbc-core
//! --example firmware_loop`. On a board, implement `Sensor` over the encoders and odometry and
//! `Actuator` over the PWM outputs; the tick stays as it is.

use omnipbc_core::{
    sample, EnergyShaping, Measurement, Model, Reference, RobotParams, Sensor, Trajectory, Vector3,
    VoltageLimit,
};

/// The fake robot: pose and velocity, advanced with 10 Euler sub-steps per tick.
struct FakeRobot {
    model: Model<f32>,
    q: Vector3<f32>,
    q_dot: Vector3<f32>,
}

impl Sensor<f32> for FakeRobot {
    fn measure(&mut self, t: f32) -> Measurement<f32> {
        Measurement::new(t, self.q, self.q_dot) // read_pose()
    }
}

impl FakeRobot {
    fn advance(&mut self, u: &Vector3<f32>, ts: f32) {
        for _ in 0..10 {
            let a = self.model.acceleration(&self.q, &self.q_dot, u); // eq. (5)
            self.q += self.q_dot * (ts / 10.0);
            self.q_dot += a * (ts / 10.0);
        }
    }
}

fn main() {
    let model = Model::new(RobotParams::<f32>::paper()).expect("the paper's robot is valid");
    let mut controller = EnergyShaping::passivity(model, Vector3::new(20.0, 20.0, 20.0));
    let reference = Reference::paper(0.0);
    let mut pwm = VoltageLimit::clamp(Some(24.0)); // write_pwm(u)
    let mut robot = FakeRobot {
        model,
        q: Vector3::new(0.8, 0.0, 0.0),
        q_dot: Vector3::zeros(),
    };
    let ts = 0.01f32;
    let mut worst = 0.0f32;
    for k in 0..3000u32 {
        let t = k as f32 * ts;
        // The firmware's tick: measure, compute (eq. 11), write.
        let tick = sample(
            t,
            &reference.sample(t),
            &mut robot,
            &mut controller,
            &mut pwm,
        );
        robot.advance(&tick.u, ts);
        let e = robot.q - reference.sample(t + ts).q;
        worst = worst.max(e.x.hypot(e.y));
    }
    println!(
        "f32 firmware loop, 30 s of the paper's circle: max translation error {:.2} mm",
        worst * 1e3
    );
}
