//! Scenario files (TOML): raw serde structs, parsed into validated types at load time.
//!
//! Every error names the file, the key path, the value found and what is expected. Unknown
//! keys are errors, and so are keys that the chosen `kind` does not use.

use crate::reference::ScenarioReference;
use omnipbc_core::params::{BackEmf, ContactRadius, MotorSpec, ParamError, RobotParams, RobotSpec};
use omnipbc_core::{Heading, LimitMode, Model, Path, Reference, VoltageLimit};
use serde::{Deserialize, Deserializer};
use std::collections::BTreeMap;
use std::fmt;

pub mod checks;
mod hardware;
pub mod kinds;
mod tables;
mod tabulated;
pub mod tune_table;
pub use crate::noise::SensorSpec;
pub use kinds::adaptive::DEFAULT_BIAS_LIMIT;
pub use kinds::kinematic::DEFAULT_INTEGRAL_LIMIT;
pub use kinds::{ControllerSpec, Descriptor, Law, RawGains, KINDS};

/// A scenario file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("{file}: found a file that cannot be read ({source}), expected a readable scenario file (TOML, UTF-8)")]
    /// The file cannot be read.
    Io {
        /// The file name.
        file: String,
        #[source]
        /// The I/O error.
        source: std::io::Error,
    },
    #[error("{file}: {key}: {message}")]
    /// The file is not valid TOML.
    Parse {
        /// The file name.
        file: String,
        /// The key path, or `(syntax)` at the top level.
        key: String,
        /// What was found and what was expected.
        message: String,
    },
    #[error("{file}: {key}: found {found}, expected {expected}")]
    /// A value outside what the contract allows.
    Invalid {
        /// The file name.
        file: String,
        /// The key path.
        key: String,
        /// The value found.
        found: String,
        /// What is expected.
        expected: String,
    },
}

impl ScenarioError {
    /// The key path the error is about (`""` for the whole file).
    pub fn key(&self) -> &str {
        match self {
            ScenarioError::Io { .. } => "",
            ScenarioError::Parse { key, .. } | ScenarioError::Invalid { key, .. } => key,
        }
    }
}

/// A physically suspicious but usable value.
#[derive(Clone, Debug, PartialEq)]
pub struct Warning {
    /// The key path.
    pub key: String,
    /// Why the value is suspicious.
    pub message: String,
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.key, self.message)
    }
}

// ---------------------------------------------------------------- raw (serde) structs

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: String,
    duration: f64,
    robot: RawRobot,
    trajectory: RawTrajectory,
    controller: kinds::RawController,
    #[serde(default)]
    plant: RawPlant,
    #[serde(default)]
    initial: RawInitial,
    #[serde(default)]
    metrics: RawMetrics,
    #[serde(default)]
    driver: hardware::RawDriver,
    #[serde(default)]
    measurement: hardware::RawMeasurement,
    #[serde(default)]
    sensor: RawSensor,
    /// `[compare.<kind>]`: gains for `omnipbc compare`.
    #[serde(default)]
    compare: BTreeMap<String, RawGains>,
    /// `[tune]`: what `omnipbc tune` chooses and minimises.
    tune: Option<tune_table::RawTune>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawSensor {
    pose_noise: Option<[f64; 3]>,
    velocity_noise: Option<[f64; 3]>,
    seed: Option<u64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRobot {
    mass: f64,
    inertia: f64,
    wheel_radius: f64,
    contact_radius: Option<f64>,
    contact_radius_inner: Option<f64>,
    contact_radius_outer: Option<f64>,
    motor: RawMotor,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMotor {
    rotor_inertia: f64,
    viscous_friction: f64,
    torque_constant: f64,
    speed_constant: Option<f64>,
    back_emf_constant: Option<f64>,
    armature_resistance: f64,
    gear_ratio: f64,
    voltage_limit: Option<f64>,
    voltage_limit_mode: Option<String>,
    armature_inductance: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTrajectory {
    kind: String,
    radius: Option<f64>,
    period: Option<f64>,
    #[serde(default, deserialize_with = "fixed_opt")]
    center: Option<[f64; 2]>,
    phase: Option<f64>,
    size: Option<f64>,
    #[serde(default, deserialize_with = "fixed_opt")]
    start: Option<[f64; 2]>,
    #[serde(default, deserialize_with = "fixed_opt")]
    velocity: Option<[f64; 2]>,
    #[serde(default, deserialize_with = "fixed_opt")]
    pose: Option<[f64; 3]>,
    heading: Option<RawHeading>,
    /// `waypoints`: `[[t, x, y, theta], ...]`.
    #[serde(default, deserialize_with = "fixed_rows")]
    points: Option<Vec<[f64; 4]>>,
    /// `profile`: `[[x, y, theta], ...]`.
    #[serde(default, deserialize_with = "fixed_rows")]
    poses: Option<Vec<[f64; 3]>>,
    /// `file`: a CSV of `t, x, y, theta`, relative to the scenario file.
    file: Option<String>,
    ends: Option<String>,
    #[serde(default, deserialize_with = "fixed_opt")]
    start_velocity: Option<[f64; 3]>,
    #[serde(default, deserialize_with = "fixed_opt")]
    end_velocity: Option<[f64; 3]>,
    max_speed: Option<f64>,
    max_acceleration: Option<f64>,
    max_deceleration: Option<f64>,
    max_angular_rate: Option<f64>,
    max_angular_acceleration: Option<f64>,
    start_time: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawHeading {
    kind: String,
    start: Option<f64>,
    rate: Option<f64>,
    initial: Option<f64>,
    smoothing: Option<f64>,
    value: Option<f64>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawPlant {
    model: Option<String>,
    contact: Option<String>,
    switch_angle: Option<f64>,
    #[serde(default, deserialize_with = "fixed_opt")]
    contact_phase: Option<[f64; 3]>,
    integrator: Option<String>,
    step: Option<f64>,
    rtol: Option<f64>,
    atol: Option<f64>,
    max_step: Option<f64>,
    disturbance: Option<hardware::RawDisturbance>,
    friction: Option<hardware::RawFriction>,
    backlash: Option<hardware::RawBacklash>,
    /// `[plant.true]`: the true plant's parameters where they differ from `[robot]`.
    #[serde(rename = "true")]
    truth: Option<RawRobotOverride>,
}

/// `[plant.true]`: any key of `[robot]` (and `[plant.true.motor]`: of `[robot.motor]`, but
/// `voltage_limit`), overriding the controller's nominal value for the simulated plant only.
#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawRobotOverride {
    mass: Option<f64>,
    inertia: Option<f64>,
    wheel_radius: Option<f64>,
    contact_radius: Option<f64>,
    contact_radius_inner: Option<f64>,
    contact_radius_outer: Option<f64>,
    motor: Option<RawMotorOverride>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawMotorOverride {
    rotor_inertia: Option<f64>,
    viscous_friction: Option<f64>,
    torque_constant: Option<f64>,
    speed_constant: Option<f64>,
    back_emf_constant: Option<f64>,
    armature_resistance: Option<f64>,
    gear_ratio: Option<f64>,
}

impl RawRobotOverride {
    /// `[robot]` with these keys replaced. A contact key (or a back-EMF key) given here
    /// replaces all of the nominal ones of its group.
    fn over(&self, r: &RawRobot) -> RawRobot {
        let contact_given = self.contact_radius.is_some()
            || self.contact_radius_inner.is_some()
            || self.contact_radius_outer.is_some();
        let (contact_radius, contact_radius_inner, contact_radius_outer) = if contact_given {
            (
                self.contact_radius,
                self.contact_radius_inner,
                self.contact_radius_outer,
            )
        } else {
            (
                r.contact_radius,
                r.contact_radius_inner,
                r.contact_radius_outer,
            )
        };
        let m = self.motor.as_ref();
        let pick = |o: Option<f64>, n: f64| o.unwrap_or(n);
        let emf_given =
            m.is_some_and(|m| m.speed_constant.is_some() || m.back_emf_constant.is_some());
        let (speed_constant, back_emf_constant) = match m {
            Some(m) if emf_given => (m.speed_constant, m.back_emf_constant),
            _ => (r.motor.speed_constant, r.motor.back_emf_constant),
        };
        let d = RawMotorOverride::default();
        let m = m.unwrap_or(&d);
        RawRobot {
            mass: pick(self.mass, r.mass),
            inertia: pick(self.inertia, r.inertia),
            wheel_radius: pick(self.wheel_radius, r.wheel_radius),
            contact_radius,
            contact_radius_inner,
            contact_radius_outer,
            motor: RawMotor {
                rotor_inertia: pick(m.rotor_inertia, r.motor.rotor_inertia),
                viscous_friction: pick(m.viscous_friction, r.motor.viscous_friction),
                torque_constant: pick(m.torque_constant, r.motor.torque_constant),
                speed_constant,
                back_emf_constant,
                armature_resistance: pick(m.armature_resistance, r.motor.armature_resistance),
                gear_ratio: pick(m.gear_ratio, r.motor.gear_ratio),
                voltage_limit: r.motor.voltage_limit,
                voltage_limit_mode: r.motor.voltage_limit_mode.clone(),
                armature_inductance: r.motor.armature_inductance,
            },
        }
    }
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawInitial {
    #[serde(default, deserialize_with = "fixed_opt")]
    pose: Option<[f64; 3]>,
    #[serde(default, deserialize_with = "fixed_opt")]
    velocity: Option<[f64; 3]>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawMetrics {
    #[serde(default, deserialize_with = "fixed_list")]
    windows: Option<Vec<[f64; 2]>>,
}

/// A TOML array of exactly `N` numbers (serde's `[f64; N]` silently drops extra elements).
struct Fixed<const N: usize>([f64; N]);

impl<'de, const N: usize> Deserialize<'de> for Fixed<N> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = Vec::<f64>::deserialize(d)?;
        let n = v.len();
        let expected = format!("an array of exactly {N} numbers");
        v.try_into()
            .map(Fixed)
            .map_err(|_| serde::de::Error::invalid_length(n, &expected.as_str()))
    }
}

fn fixed<'de, D: Deserializer<'de>, const N: usize>(d: D) -> Result<[f64; N], D::Error> {
    Fixed::<N>::deserialize(d).map(|f| f.0)
}

fn fixed_opt<'de, D: Deserializer<'de>, const N: usize>(
    d: D,
) -> Result<Option<[f64; N]>, D::Error> {
    Option::<Fixed<N>>::deserialize(d).map(|o| o.map(|f| f.0))
}

fn fixed_list<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<[f64; 2]>>, D::Error> {
    fixed_rows::<D, 2>(d)
}

fn fixed_rows<'de, D: Deserializer<'de>, const N: usize>(
    d: D,
) -> Result<Option<Vec<[f64; N]>>, D::Error> {
    Option::<Vec<Fixed<N>>>::deserialize(d).map(|o| o.map(|v| v.into_iter().map(|f| f.0).collect()))
}

// ---------------------------------------------------------------- validated types

/// Which plant model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PlantModel {
    /// Eq. (5) with `L_0`.
    Nominal,
    /// The per-wheel first-principles model ([`crate::wheels`]).
    Wheels {
        /// Where each wheel touches the ground.
        contact: crate::wheels::Contact,
        /// Inductance, disturbance, friction and backlash, each optional.
        options: crate::wheels::WheelsOptions,
    },
}

/// How the plant is integrated: the simulator's own settings, validated here.
pub use crate::sim::Integrator;

/// The plant section.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantSpec {
    /// Which plant model.
    pub model: PlantModel,
    /// How it is integrated.
    pub integrator: Integrator,
}

/// A validated scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    /// The scenario's `name`.
    pub name: String,
    /// s.
    pub duration: f64,
    /// Body, wheels and motors (Table 1).
    pub robot: RobotParams<f64>,
    /// V; `None` = unlimited.
    pub voltage_limit: Option<f64>,
    /// `voltage_limit_mode`: clamp each wheel (default) or scale the vector.
    pub voltage_limit_mode: LimitMode,
    /// The reference `q_d(t)`.
    pub reference: ScenarioReference,
    /// The controller law and its timing.
    pub controller: ControllerSpec,
    /// The plant model and its integrator.
    pub plant: PlantSpec,
    /// The initial pose; `None` = the reference pose at t = 0.
    pub initial_pose: Option<[f64; 3]>,
    /// World-frame initial velocity.
    pub initial_velocity: [f64; 3],
    /// Metric windows `[start, end]`, s.
    pub windows: Vec<[f64; 2]>,
    /// The motor driver between the controller and the motors (`[driver]`).
    pub driver: crate::hardware::DriverSpec,
    /// What the controller reads (`[measurement]`).
    pub measurement: crate::hardware::MeasurementSpec,
    /// `[plant.true]`: the simulated plant's parameters when they differ from the
    /// controller's model `robot`; `None`: the plant is the model.
    pub true_robot: Option<RobotParams<f64>>,
    /// Measurement noise (`[sensor]`); none by default.
    pub sensor: SensorSpec,
    /// Gains per kind (by name) from `[compare.<kind>]` tables, for `omnipbc compare`.
    pub compare: BTreeMap<&'static str, ControllerSpec>,
    /// `[tune]`, for `omnipbc tune` (docs/tune.md); `None` without the table.
    pub tune: Option<tune_table::TuneTable>,
    /// The controller's model of eq. (5), derived from `robot` and validated at load time
    /// (finite, positive), so that nothing downstream derives or validates it again.
    pub model: Model<f64>,
    /// The simulated plant's model: from `[plant.true]`, else `model`.
    pub plant_model: Model<f64>,
}

/// Output interval of a continuous-time controller, s (the contract's 0.01 s).
pub const CONTINUOUS_OUTPUT_INTERVAL: f64 = 0.01;
/// Default sample time, s: the paper's 10 ms.
pub const DEFAULT_SAMPLE_TIME: f64 = 0.01;
/// Default RK4 step, s.
pub const DEFAULT_STEP: f64 = 0.001;
/// The smallest Dormand-Prince relative tolerance: below 100 machine epsilons the error
/// estimate is rounding noise and the step size collapses.
pub const MIN_RTOL: f64 = 100.0 * f64::EPSILON;

impl Scenario {
    /// The voltage limit and its mode as the core's actuator.
    pub fn voltage_limiter(&self) -> VoltageLimit<f64> {
        VoltageLimit {
            limit: self.voltage_limit,
            mode: self.voltage_limit_mode,
        }
    }
}

/// The file being validated, which every error names; only the loader builds one.
pub struct Ctx<'a> {
    file: &'a str,
    /// The directory that relative paths in the file (`trajectory.file`) start from; `None`:
    /// the current directory.
    dir: Option<&'a std::path::Path>,
}

impl Ctx<'_> {
    pub(crate) fn invalid(
        &self,
        key: &str,
        found: impl fmt::Display,
        expected: impl fmt::Display,
    ) -> ScenarioError {
        ScenarioError::Invalid {
            file: self.file.to_string(),
            key: key.to_string(),
            found: found.to_string(),
            expected: expected.to_string(),
        }
    }
    pub(crate) fn positive(&self, key: &str, v: f64) -> Result<f64, ScenarioError> {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(self.invalid(key, num(v), "a finite number > 0"))
        }
    }
    pub(crate) fn finite(&self, key: &str, v: f64) -> Result<f64, ScenarioError> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.invalid(key, num(v), "a finite number"))
        }
    }
    pub(crate) fn finite_all<const N: usize>(
        &self,
        key: &str,
        v: [f64; N],
    ) -> Result<[f64; N], ScenarioError> {
        for (i, x) in v.iter().enumerate() {
            self.finite(&format!("{key}[{i}]"), *x)?;
        }
        Ok(v)
    }
    pub(crate) fn required<T>(
        &self,
        key: &str,
        v: Option<T>,
        expected: &str,
    ) -> Result<T, ScenarioError> {
        v.ok_or_else(|| self.invalid(key, "nothing (the key is missing)", expected))
    }
    /// Refuses the first of `present` that is there: `table.key: found {found}, expected {expected}`.
    pub(crate) fn absent(
        &self,
        table: &str,
        present: &[(&str, bool)],
        found: &str,
        expected: &str,
    ) -> Result<(), ScenarioError> {
        match present.iter().find(|(_, p)| *p) {
            Some((k, _)) => Err(self.invalid(&format!("{table}.{k}"), found, expected)),
            None => Ok(()),
        }
    }
    /// Keys present that the chosen kind does not use.
    fn unused(
        &self,
        table: &str,
        kind: &str,
        present: &[(&str, bool)],
        used: &[&str],
    ) -> Result<(), ScenarioError> {
        for (k, p) in present {
            if *p && !used.contains(k) {
                return Err(self.invalid(
                    &format!("{table}.{k}"),
                    format!("a value for a key that kind = \"{kind}\" does not use"),
                    format!("only the keys of kind \"{kind}\": {}", used.join(", ")),
                ));
            }
        }
        Ok(())
    }
}

fn nonnegative_all(ctx: &Ctx<'_>, key: &str, v: [f64; 3]) -> Result<[f64; 3], ScenarioError> {
    for (i, x) in v.iter().enumerate() {
        if !(x.is_finite() && *x >= 0.0) {
            return Err(ctx.invalid(&format!("{key}[{i}]"), x, "a finite number >= 0"));
        }
    }
    Ok(v)
}

/// A number as a message shows it: exponent notation when plain notation would be long.
pub(crate) use crate::text::num;

fn describe<T: fmt::Debug>(v: &T) -> String {
    format!("{v:?}")
}

impl Scenario {
    /// Reads and validates a scenario file.
    pub fn load(path: &std::path::Path) -> Result<(Scenario, Vec<Warning>), ScenarioError> {
        let file = crate::text::quoted_path(path);
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            file: file.clone(),
            source,
        })?;
        Scenario::parse_in(&text, &file, path.parent())
    }

    /// The whole-run checks ([`checks::check`]: the reference sampled over the run, the
    /// feedforward it needs, the plausibility warnings) of a scenario whose keys are valid,
    /// `file` naming it in errors; `reference` false leaves out the reference's check over
    /// the run, for a scenario that shares it with one that passed it
    /// ([`checks::shares_reference_check`]).
    pub(crate) fn whole_run_checks(
        &self,
        file: &str,
        reference: bool,
    ) -> Result<Vec<Warning>, ScenarioError> {
        let ctx = Ctx { file, dir: None };
        checks::check(self, reference).map_err(|i| ctx.invalid(&i.key, i.found, i.expected))
    }

    /// Parses and validates scenario text; `file` names it in errors. Relative paths in it
    /// start from the current directory.
    pub fn parse(text: &str, file: &str) -> Result<(Scenario, Vec<Warning>), ScenarioError> {
        Scenario::parse_in(text, file, None)
    }

    /// Parses and validates scenario text whose relative paths (`trajectory.file`) start
    /// from `dir`; `file` names it in errors.
    pub fn parse_in(
        text: &str,
        file: &str,
        dir: Option<&std::path::Path>,
    ) -> Result<(Scenario, Vec<Warning>), ScenarioError> {
        let de = toml::Deserializer::new(text);
        let raw: RawScenario = serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            let place = inner
                .span()
                .map(|s| {
                    let line = text[..s.start.min(text.len())].matches('\n').count() + 1;
                    format!(" (line {line})")
                })
                .unwrap_or_default();
            serde_error(file, &path, inner.message(), &place)
        })?;
        let (scenario, mut warnings) = validate(raw, &Ctx { file, dir })?;
        warnings.extend(scenario.whole_run_checks(file, true)?);
        Ok((scenario, warnings))
    }

    /// A scenario from an already parsed TOML document (a sweep's base with a run's keys
    /// set), its keys validated as [`Scenario::parse_in`] validates text but without the
    /// whole-run checks ([`Scenario::whole_run_checks`]): a sweep runs those once per run
    /// before the first run, and builds each run's scenario again for the run. Errors name
    /// `file` and the key, without a line (the document has no text of its own).
    pub(crate) fn from_document(
        doc: toml::Value,
        file: &str,
        dir: Option<&std::path::Path>,
    ) -> Result<Scenario, ScenarioError> {
        let raw: RawScenario = serde_path_to_error::deserialize(doc).map_err(|e| {
            let path = e.path().to_string();
            serde_error(file, &path, e.into_inner().message(), "")
        })?;
        validate(raw, &Ctx { file, dir }).map(|(s, _)| s)
    }
}

/// A serde or TOML error as `key: found .., expected ..`.
/// serde's words for TOML's: `map` is a table, `sequence` an array, `u32`/`f64` numbers
/// (the "found map, expected u32" a user cannot act on).
fn plain_words(s: &str) -> String {
    match s.trim() {
        "f64" | "f32" => "a number".into(),
        "u8" | "u16" | "u32" | "u64" | "usize" => "a whole number >= 0".into(),
        "i8" | "i16" | "i32" | "i64" | "isize" => "a whole number".into(),
        "a sequence" => "an array".into(),
        "sequence" => "an array".into(),
        "map" | "a map" => "a table".into(),
        "a boolean" | "bool" => "true or false".into(),
        "a string" | "string" => "a string".into(),
        other => other.replace("a sequence", "an array"),
    }
}

fn serde_error(file: &str, path: &str, msg: &str, place: &str) -> ScenarioError {
    let top = path == "." || path.is_empty();
    let invalid = |key: String, found: String, expected: String| ScenarioError::Invalid {
        file: file.to_string(),
        key,
        found: format!("{found}{place}"),
        expected,
    };
    let ticked = |m: &str| m.split('`').nth(1).unwrap_or("").to_string();
    if let Some(rest) = msg.strip_prefix("unknown field ") {
        let name = ticked(rest);
        let allowed: Vec<String> = rest
            .split('`')
            .skip(3)
            .step_by(2)
            .map(str::to_string)
            .collect();
        let hint = closest(&name, &allowed)
            .map(|c| format!(" (did you mean `{c}`?)"))
            .unwrap_or_default();
        let expected = if allowed.is_empty() {
            "no keys here".to_string()
        } else {
            format!("one of {}{hint}", allowed.join(", "))
        };
        return invalid(
            if top { name.clone() } else { path.to_string() },
            format!("an unknown key `{name}`"),
            expected,
        );
    }
    if let Some(rest) = msg.strip_prefix("missing field ") {
        let name = ticked(rest);
        let key = if top { name } else { format!("{path}.{name}") };
        return invalid(
            key.clone(),
            "nothing (the key is missing)".into(),
            format!("a value for the required key {key}"),
        );
    }
    let key = if top {
        "(top level)".to_string()
    } else {
        path.to_string()
    };
    for prefix in ["invalid type: ", "invalid length ", "invalid value: "] {
        if let Some(rest) = msg.strip_prefix(prefix) {
            if let Some((found, expected)) = rest.split_once(", expected ") {
                let found = if prefix == "invalid length " {
                    format!("an array of {found} values")
                } else {
                    plain_words(found)
                };
                let expected = plain_words(expected);
                return invalid(key, found, expected);
            }
        }
    }
    // TOML syntax errors read "what is wrong\nexpected what".
    let msg = msg.trim_end();
    let (found, expected) = match msg.split_once("\nexpected ") {
        Some((f, e)) => (f.to_string(), e.replace('\n', " ")),
        None => match msg.strip_prefix("expected ") {
            Some(e) => (
                "a character that does not belong there".into(),
                e.replace('\n', " "),
            ),
            None => (msg.replace('\n', " "), "valid TOML".to_string()),
        },
    };
    ScenarioError::Parse {
        file: file.to_string(),
        key: if top { "(syntax)".into() } else { key },
        message: format!("found {found}{place}, expected {expected}"),
    }
}

/// The allowed key nearest to a misspelt one (at most 2 edits, or a third of its length).
fn closest<'a>(name: &str, allowed: &'a [String]) -> Option<&'a str> {
    let dist = |a: &str, b: &str| -> usize {
        let b: Vec<char> = b.chars().collect();
        let mut prev: Vec<usize> = (0..=b.len()).collect();
        for (i, ca) in a.chars().enumerate() {
            let mut cur = vec![i + 1; b.len() + 1];
            for (j, cb) in b.iter().enumerate() {
                let sub = prev[j] + usize::from(ca != *cb);
                cur[j + 1] = sub.min(prev[j + 1] + 1).min(cur[j] + 1);
            }
            prev = cur;
        }
        prev[b.len()]
    };
    let limit = (name.chars().count() / 3).max(2);
    allowed
        .iter()
        .map(|a| (dist(name, a), a.as_str()))
        .filter(|(d, _)| *d <= limit)
        .min_by_key(|(d, _)| *d)
        .map(|(_, a)| a)
}

fn map_param(ctx: &Ctx<'_>, e: ParamError) -> ScenarioError {
    match e {
        ParamError::NotPositive { name, value } => {
            ctx.invalid(name, num(value), "a finite number > 0")
        }
        ParamError::Negative { name, value } => {
            ctx.invalid(name, num(value), "a finite number >= 0")
        }
        ParamError::InnerAboveOuter { inner, outer } => ctx.invalid(
            "robot.contact_radius_inner",
            format!("{inner} (above contact_radius_outer = {outer})"),
            "contact_radius_inner <= contact_radius_outer",
        ),
    }
}

/// `[robot]` (or `[robot]` overridden by `[plant.true]`) into validated parameters.
fn robot_params(raw_robot: &RawRobot, ctx: &Ctx<'_>) -> Result<RobotParams<f64>, ScenarioError> {
    let r = raw_robot;
    let contact = match (
        r.contact_radius,
        r.contact_radius_inner,
        r.contact_radius_outer,
    ) {
        (Some(l), None, None) => ContactRadius::Single(l),
        (None, Some(inner), Some(outer)) => ContactRadius::Dual { inner, outer },
        (Some(_), _, _) => {
            return Err(ctx.invalid(
                "robot.contact_radius",
                "contact_radius together with contact_radius_inner/outer",
                "either contact_radius, or both contact_radius_inner and contact_radius_outer",
            ))
        }
        (None, None, None) => {
            return Err(ctx.invalid(
                "robot.contact_radius",
                "nothing (the key is missing)",
                "either contact_radius, or both contact_radius_inner and contact_radius_outer",
            ))
        }
        (None, i, _) => {
            let missing = if i.is_none() {
                "robot.contact_radius_inner"
            } else {
                "robot.contact_radius_outer"
            };
            return Err(ctx.invalid(
                missing,
                "nothing (the key is missing)",
                "both contact_radius_inner and contact_radius_outer (or contact_radius alone)",
            ));
        }
    };
    let m = &r.motor;
    let back_emf = match (m.speed_constant, m.back_emf_constant) {
        (Some(k), None) => BackEmf::SpeedConstantRpmPerVolt(k),
        (None, Some(k)) => BackEmf::VoltSecondPerRad(k),
        (Some(_), Some(_)) => {
            return Err(ctx.invalid(
                "robot.motor.speed_constant",
                "both speed_constant and back_emf_constant",
                "exactly one of speed_constant (rpm/V) and back_emf_constant (V s/rad)",
            ))
        }
        (None, None) => {
            return Err(ctx.invalid(
                "robot.motor.speed_constant",
                "nothing (the key is missing)",
                "exactly one of speed_constant (rpm/V) and back_emf_constant (V s/rad)",
            ))
        }
    };
    RobotParams::try_from(RobotSpec {
        mass: r.mass,
        inertia: r.inertia,
        wheel_radius: r.wheel_radius,
        contact,
        motor: MotorSpec {
            rotor_inertia: m.rotor_inertia,
            viscous_friction: m.viscous_friction,
            torque_constant: m.torque_constant,
            back_emf,
            armature_resistance: m.armature_resistance,
            gear_ratio: m.gear_ratio,
        },
    })
    .map_err(|e| map_param(ctx, e))
}

/// An error about `[robot]` keys re-addressed to `[plant.true]`.
fn rekey_true(e: ScenarioError) -> ScenarioError {
    let fix = |k: String| match k.strip_prefix("robot.") {
        Some(rest) => format!("plant.true.{rest}"),
        None => k,
    };
    match e {
        ScenarioError::Invalid {
            file,
            key,
            found,
            expected,
        } => ScenarioError::Invalid {
            file,
            key: fix(key),
            found,
            expected,
        },
        other => other,
    }
}

/// The scenario of `raw` with its keys validated and its models derived, and the warnings
/// of that; the whole-run checks are [`Scenario::whole_run_checks`].
fn validate(raw: RawScenario, ctx: &Ctx<'_>) -> Result<(Scenario, Vec<Warning>), ScenarioError> {
    let mut warnings = Vec::new();
    if raw.name.trim().is_empty() {
        return Err(ctx.invalid("name", "an empty string", "a non-empty name"));
    }
    let duration = ctx.positive("duration", raw.duration)?;

    // [robot]
    let robot = robot_params(&raw.robot, ctx)?;
    let m = &raw.robot.motor;
    let true_robot = match &raw.plant.truth {
        Some(o) => Some(robot_params(&o.over(&raw.robot), ctx).map_err(rekey_true)?),
        None => None,
    };
    let voltage_limit = match m.voltage_limit {
        Some(v) => Some(ctx.positive("robot.motor.voltage_limit", v)?),
        None => None,
    };
    let voltage_limit_mode = match m.voltage_limit_mode.as_deref() {
        None | Some("clamp") => LimitMode::Clamp,
        Some("scale") => LimitMode::Scale,
        Some(other) => {
            return Err(ctx.invalid(
                "robot.motor.voltage_limit_mode",
                describe(&other),
                "one of \"clamp\", \"scale\"",
            ))
        }
    };
    if m.voltage_limit_mode.is_some() && voltage_limit.is_none() {
        return Err(ctx.invalid(
            "robot.motor.voltage_limit_mode",
            "a mode without robot.motor.voltage_limit",
            "robot.motor.voltage_limit beside it (the mode says how that limit is applied)",
        ));
    }

    let reference = tables::trajectory(&raw.trajectory, ctx)?;
    let (controller, compare) = tables::controllers(&raw, &robot, ctx, &mut warnings)?;
    let timing = controller.timing;
    let sensor = tables::sensor(&raw.sensor, timing, ctx)?;
    let plant = tables::plant(&raw, &robot, timing, ctx)?;
    tables::rows(duration, timing, ctx)?;
    let (initial_pose, initial_velocity) = tables::initial(&raw.initial, ctx)?;
    let windows = tables::windows(&raw.metrics, duration, ctx)?;
    let tune = match &raw.tune {
        Some(t) => Some(tune_table::tune(
            t,
            ctx,
            controller.law.descriptor(),
            &raw.controller.gains(),
            duration,
            voltage_limit,
        )?),
        None => None,
    };

    let driver = hardware::driver(ctx, &raw.driver, voltage_limit)?;
    let measurement = hardware::measurement(ctx, &raw.measurement, &plant.model, timing)?;
    if sensor.is_noisy() && !matches!(measurement, crate::hardware::MeasurementSpec::Ideal) {
        return Err(ctx.invalid(
            "sensor",
            "[sensor] noise together with measurement.kind = \"odometry\"",
            "noise on the encoders instead ([measurement.encoder]); [sensor] adds noise to the ideal measurement only",
        ));
    }

    let invalid = |i: checks::Issue| ctx.invalid(&i.key, i.found, i.expected);
    let nominal = checks::derived_model(&robot, "robot").map_err(invalid)?;
    let plant_model = match &true_robot {
        Some(p) => checks::derived_model(p, "plant.true").map_err(invalid)?,
        None => nominal,
    };
    let scenario = Scenario {
        name: raw.name,
        duration,
        robot,
        voltage_limit,
        voltage_limit_mode,
        reference,
        controller,
        plant,
        initial_pose,
        initial_velocity,
        windows,
        driver,
        measurement,
        true_robot,
        sensor,
        compare,
        tune,
        model: nominal,
        plant_model,
    };
    Ok((scenario, warnings))
}
