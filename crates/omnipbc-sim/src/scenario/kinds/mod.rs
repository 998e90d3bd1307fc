//! The controller kinds of a `[controller]` (or `[compare.<kind>]`) table, as types.
//!
//! Each kind is one module holding everything about it: its name and keys, how its table is
//! parsed and validated into typed gains, the core controller it builds, its matched default
//! gains for `omnipbc compare`, whether eq. (12) is its energy, and its closed-loop linear
//! equivalent on the nominal plant (or why it has none). [`KINDS`] is the registry that the
//! loader, the checks, `omnipbc compare` and the docs test walk; [`Law`] is the typed spec a
//! scenario holds, one variant per kind, so an exhaustive `match` finds every place a new
//! kind must be handled. docs/controllers.md documents the keys.
//!
//! Adding a kind: its law in `omnipbc-core`, one module here implementing [`Kind`] and
//! [`Spec`], one line in the `registry!` invocation below, docs/controllers.md (the test
//! `every_kind_is_documented_and_compared` fails until it is there), and its tests.

use super::{
    describe, fixed, fixed_opt, Ctx, PlantModel, ScenarioError, Warning,
    CONTINUOUS_OUTPUT_INTERVAL, DEFAULT_SAMPLE_TIME,
};
use crate::analysis::LinearEquivalent;
use crate::controllers::AnyController;
use crate::sim::Timing;
use omnipbc_core::{Model, RobotParams};
use serde::{Deserialize, Serialize};

/// Declares the gain keys once: [`RawGains`] (a `[compare.<kind>]` table), `RawController`
/// (the `[controller]` table: `kind`, `kp` required, `sample_time`, and the same keys), the
/// conversion between them and [`RawGains::present`]. `sample_time` follows the first key so
/// that serde lists the `[controller]` keys in their documented order (kind, kp, kd,
/// sample_time, kv, ...).
macro_rules! gain_keys {
    (
        $(#[$first_meta:meta])* $first:ident: $first_ty:ty,
        $( $(#[$meta:meta])* $key:ident: $ty:ty, )*
    ) => {
        /// The keys of a controller table other than `kind` and `sample_time` (the part a
        /// `[compare.<kind>]` table gives), each as written; also the values a law runs with
        /// ([`Spec::values`]), as `comparison.json` records them (`null`: the kind does not
        /// take the key).
        #[derive(Deserialize, Serialize, Default, Clone, Copy, Debug, PartialEq)]
        #[serde(deny_unknown_fields)]
        pub struct RawGains {
            /// diag(K_p); its units depend on the kind (docs/controllers.md).
            #[serde(default, deserialize_with = "fixed_opt")]
            pub kp: Option<[f64; 3]>,
            $(#[$first_meta])* pub $first: Option<$first_ty>,
            $( $(#[$meta])* pub $key: Option<$ty>, )*
        }

        /// The `[controller]` table.
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        pub(crate) struct RawController {
            pub(crate) kind: String,
            #[serde(deserialize_with = "fixed")]
            pub(crate) kp: [f64; 3],
            $(#[$first_meta])* pub(crate) $first: Option<$first_ty>,
            /// s; 0 = continuous-time.
            pub(crate) sample_time: Option<f64>,
            /// s; the measurement-to-actuation delay of a sampled controller (default 0).
            pub(crate) actuation_delay: Option<f64>,
            $( $(#[$meta])* pub(crate) $key: Option<$ty>, )*
        }

        impl RawController {
            /// The table's gain keys.
            pub(crate) fn gains(&self) -> RawGains {
                RawGains { kp: Some(self.kp), $first: self.$first, $( $key: self.$key, )* }
            }
        }

        impl RawGains {
            /// Every key besides `kp`, and whether the table gives it.
            pub fn present(&self) -> Vec<(&'static str, bool)> {
                vec![
                    (stringify!($first), self.$first.is_some()),
                    $( (stringify!($key), self.$key.is_some()), )*
                ]
            }
            /// Every key given, `kp` first, with its value as a table writes it
            /// (`[20.0, 20.0, 20.0]`, `5.81`).
            pub fn written(&self) -> Vec<(&'static str, String)> {
                let mut out = Vec::new();
                if let Some(v) = &self.kp {
                    out.push(("kp", v.written()));
                }
                if let Some(v) = &self.$first {
                    out.push((stringify!($first), v.written()));
                }
                $(
                    if let Some(v) = &self.$key {
                        out.push((stringify!($key), v.written()));
                    }
                )*
                out
            }
        }
    };
}

/// A gain value as a table writes it.
trait Written {
    fn written(&self) -> String;
}

impl Written for f64 {
    fn written(&self) -> String {
        format!("{self}")
    }
}

impl Written for [f64; 3] {
    fn written(&self) -> String {
        format!("{self:?}")
    }
}

gain_keys! {
    /// pd-plus, computed-torque: diag(K_d).
    #[serde(default, deserialize_with = "fixed_opt")]
    kd: [f64; 3],
    /// kinematic: speed-loop proportional gain, V s/rad.
    kv: f64,
    /// kinematic: speed-loop integral gain, V/rad.
    ki: f64,
    /// kinematic: speed feedforward, V s/rad.
    kff: f64,
    /// kinematic: clamp of the integral term, V.
    integral_limit: f64,
    /// adaptive: adaptation gains per wheel, V/m.
    #[serde(default, deserialize_with = "fixed_opt")]
    gamma: [f64; 3],
    /// adaptive: weight of e in the update, 1/s.
    lambda: f64,
    /// adaptive: projection bound, V.
    bias_limit: f64,
}

/// Declares the kinds: one module each, the [`Law`] enum, `Law::name`, `Law::spec`,
/// `Law::descriptor` and the registry [`KINDS`], in the order docs/controllers.md lists them.
macro_rules! registry {
    ( $( $(#[$doc:meta])* $variant:ident($module:ident), )* ) => {
        $( pub mod $module; )*

        /// A controller table's law and its typed gains: one variant per kind.
        #[derive(Clone, Copy, Debug, PartialEq)]
        pub enum Law {
            $( $(#[$doc])* $variant($module::Gains), )*
        }

        $(
            impl From<$module::Gains> for Law {
                fn from(g: $module::Gains) -> Law {
                    Law::$variant(g)
                }
            }
        )*

        impl Law {
            /// The kind's name in scenario files.
            pub fn name(&self) -> &'static str {
                match self {
                    $( Law::$variant(_) => <$module::Gains as Kind>::NAME, )*
                }
            }
            /// What the typed gains do.
            pub fn spec(&self) -> &dyn Spec {
                match self {
                    $( Law::$variant(g) => g, )*
                }
            }
            /// The kind's registry entry.
            pub fn descriptor(&self) -> &'static Descriptor {
                match self {
                    $( Law::$variant(_) => &descriptors::$variant, )*
                }
            }
        }

        /// One descriptor per kind, named after its [`Law`] variant.
        #[allow(non_upper_case_globals)]
        mod descriptors {
            use super::*;
            $( pub(super) static $variant: Descriptor = Descriptor::of::<$module::Gains>(); )*
        }

        /// Every kind, in the order docs/controllers.md lists them.
        pub static KINDS: &[&Descriptor] = &[ $( &descriptors::$variant, )* ];
    };
}

registry! {
    /// Eq. (11): energy shaping only.
    Passivity(passivity),
    /// Eq. (11) plus damping injection `-K_d e'` (PD+).
    PdPlus(pd_plus),
    /// Feedback linearisation: `tau = M (q_d'' - K_d e' - K_p e) + (C + D) q'`.
    ComputedTorque(computed_torque),
    /// Remark 4: `u = -B^-1 K_p e`.
    PRegulator(p_regulator),
    /// Velocity reference + P correction, inverse kinematics, per-wheel PI voltage loop.
    Kinematic(kinematic),
    /// Eq. (11) with `B`, `M`, `C`, `D` from the measured per-wheel contact radii.
    ContactAware(contact_aware),
    /// Eq. (11) minus an adaptive per-wheel voltage bias.
    Adaptive(adaptive),
}

/// Why a kind has no closed-loop linear equivalent: the checks that need one are skipped
/// and `omnipbc model` prints the reason.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NoEquivalent {
    /// The reason, as text.
    pub reason: &'static str,
}

/// `K_p`, `K_d` of an eq. (11)-shaped law, V/m and V s/m (V/rad, V s/rad on theta).
pub type ShapingGains = ([f64; 3], [f64; 3]);

/// What a kind's typed gains do once parsed (object-safe: [`Law::spec`] returns it).
pub trait Spec {
    /// diag(K_p) as written; every kind has one (units per kind: docs/controllers.md).
    fn kp(&self) -> [f64; 3];
    /// Every key with the value the law runs with (defaults resolved on `model`).
    fn values(&self, model: &Model<f64>) -> RawGains;
    /// The core controller, on the controller's model, called every `sample_time` s.
    fn build(&self, model: Model<f64>, sample_time: f64) -> AnyController;
    /// `K_p`, `K_d` when the closed loop on the nominal plant has eq. (12) as its energy,
    /// `V = 1/2 e'^T M e' + 1/2 e^T K_p e`, `V' = -e'^T (D + K_d) e'`; `None` otherwise (the
    /// `lyapunov` columns are NaN and `stability` is null).
    fn eq12_gains(&self) -> Option<ShapingGains>;
    /// `K_p`, `K_d` when the law is eq. (11)'s energy shaping (plus terms): what the
    /// damping-injection design sheet and `analyze damping` study. `None` for laws whose
    /// `kp` is not eq. (11)'s `K_p`.
    fn eq11_gains(&self) -> Option<ShapingGains>;
    /// The closed loop on the nominal plant at constant heading as a linear system, derived
    /// from the law; `plant` says whether the simulated contact radii switch.
    fn linear_equivalent(
        &self,
        model: &Model<f64>,
        plant: &PlantModel,
    ) -> Result<LinearEquivalent, NoEquivalent>;
    /// Load-time warnings about these gains on `robot` (`table` is the key path).
    fn warnings(&self, _table: &str, _robot: &RobotParams<f64>) -> Vec<Warning> {
        Vec::new()
    }
}

/// The static half of a kind: its name, keys, parsing and matched defaults, from which its
/// [`Descriptor`] is built.
pub trait Kind: Spec + Into<Law> + Sized {
    /// The name in scenario files (`kind = "..."`) and in `[compare.<name>]`.
    const NAME: &'static str;
    /// The keys besides `kind`, `kp` and `sample_time` that the kind takes.
    const KEYS: &'static [&'static str];
    /// What `kp` must be, for its error message.
    const KP_EXPECTED: &'static str =
        "a finite number > 0 (K_p must be positive definite for the stability theorem)";
    /// Extra words for a key the kind does not take (`(key, hint)`).
    const UNUSED_HINTS: &'static [(&'static str, &'static str)] = &[];
    /// The law integrates its state once per sample, so it needs `sample_time > 0`.
    const NEEDS_SAMPLE_TIME: bool = false;
    /// Run by `omnipbc compare` when `--controllers` is not given.
    const COMPARED_BY_DEFAULT: bool = true;
    /// The kind's own keys; `kp` is already valid, and so is everything the table-wide
    /// checks cover. `table.key("kd")` is the key path for messages.
    fn parse(
        ctx: &Ctx<'_>,
        table: &Table<'_>,
        kp: [f64; 3],
        g: &RawGains,
    ) -> Result<Self, ScenarioError>;
    /// The matched default gains of docs/comparison.md section 4.
    fn matched_default(m: &Matched<'_>) -> Self;
}

/// What the matched defaults of `omnipbc compare` start from (docs/comparison.md section 4).
#[derive(Clone, Copy, Debug)]
pub struct Matched<'a> {
    /// The controller's model.
    pub model: &'a Model<f64>,
    /// The reference passivity gains `K_p`.
    pub kp_ref: [f64; 3],
    /// `a_i`: minus the slow closed-loop pole of the passivity law with `kp_ref`, per axis.
    pub rate: [f64; 3],
}

/// One kind in the registry.
pub struct Descriptor {
    /// The name in scenario files (`kind = "..."`) and in `[compare.<name>]`.
    pub name: &'static str,
    /// The keys besides `kind`, `kp` and `sample_time`.
    pub keys: &'static [&'static str],
    /// The law integrates its state once per sample, so it needs `sample_time > 0`.
    pub needs_sample_time: bool,
    /// Run by `omnipbc compare` when `--controllers` is not given.
    pub compared_by_default: bool,
    kp_expected: &'static str,
    unused_hints: &'static [(&'static str, &'static str)],
    parse: fn(&Ctx<'_>, &Table<'_>, [f64; 3], &RawGains) -> Result<Law, ScenarioError>,
    matched_default: fn(&Matched<'_>) -> Law,
}

impl std::fmt::Debug for Descriptor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Descriptor({})", self.name)
    }
}

fn parse_as<K: Kind>(
    ctx: &Ctx<'_>,
    table: &Table<'_>,
    kp: [f64; 3],
    g: &RawGains,
) -> Result<Law, ScenarioError> {
    K::parse(ctx, table, kp, g).map(Into::into)
}

fn matched_as<K: Kind>(m: &Matched<'_>) -> Law {
    K::matched_default(m).into()
}

impl Descriptor {
    /// The descriptor of kind `K`.
    pub const fn of<K: Kind>() -> Descriptor {
        Descriptor {
            name: K::NAME,
            keys: K::KEYS,
            needs_sample_time: K::NEEDS_SAMPLE_TIME,
            compared_by_default: K::COMPARED_BY_DEFAULT,
            kp_expected: K::KP_EXPECTED,
            unused_hints: K::UNUSED_HINTS,
            parse: parse_as::<K>,
            matched_default: matched_as::<K>,
        }
    }

    /// The kind named `s` in a scenario (`"passivity"`, `"pd-plus"`, ...).
    pub fn find(s: &str) -> Option<&'static Descriptor> {
        KINDS.iter().copied().find(|d| d.name == s)
    }

    /// `one of "passivity", "pd-plus", ...` for error messages.
    pub fn expected_list() -> String {
        let names: Vec<String> = KINDS.iter().map(|d| format!("\"{}\"", d.name)).collect();
        format!("one of {}", names.join(", "))
    }

    /// The matched default gains of this kind (docs/comparison.md section 4).
    pub fn matched_default(&self, m: &Matched<'_>, timing: Timing) -> ControllerSpec {
        ControllerSpec {
            law: (self.matched_default)(m),
            timing,
        }
    }
}

/// The controller section: the law with its gains, and when it runs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerSpec {
    /// The law and its gains.
    pub law: Law,
    /// When it runs (`sample_time`, parsed once).
    pub timing: Timing,
}

impl ControllerSpec {
    /// The controller a run uses, with the controller's model `model`. A stateful law
    /// (kinematic, adaptive) integrates its state once per row interval, which validation
    /// makes the sample period.
    pub fn build(&self, model: Model<f64>) -> AnyController {
        self.law.spec().build(model, self.timing.row_interval())
    }
}

/// The key path of a controller table (`controller`, `compare.<kind>`), for messages.
#[derive(Clone, Copy, Debug)]
pub struct Table<'a>(&'a str);

impl Table<'_> {
    /// `table.key`.
    pub fn key(&self, key: &str) -> String {
        format!("{}.{key}", self.0)
    }
}

/// The largest gain any kind takes, in its own SI unit. At the divergence limit (1e3 m of
/// error) a gain of 1e12 already asks for about 1e15 V; beyond it the run's arithmetic says
/// nothing (a `kp` of 1.7e308 made every metric null).
pub const MAX_GAIN: f64 = 1e12;

/// `v` at `key` no larger than [`MAX_GAIN`].
pub(crate) fn bounded(ctx: &Ctx<'_>, key: &str, v: f64) -> Result<(), ScenarioError> {
    if v > MAX_GAIN {
        return Err(ctx.invalid(
            key,
            crate::text::num(v),
            format!("a gain of at most {MAX_GAIN:e}, where the command's arithmetic still means something"),
        ));
    }
    Ok(())
}

/// Each of `v` finite, > 0 and at most [`MAX_GAIN`], else an error at `key[i]`.
pub(crate) fn positive_all(
    ctx: &Ctx<'_>,
    key: &str,
    v: [f64; 3],
    what: &str,
) -> Result<(), ScenarioError> {
    for (i, k) in v.iter().enumerate() {
        if !(k.is_finite() && *k > 0.0) {
            return Err(ctx.invalid(&format!("{key}[{i}]"), crate::text::num(*k), what));
        }
        bounded(ctx, &format!("{key}[{i}]"), *k)?;
    }
    Ok(())
}

/// The required `kd = [.., .., ..]` of kind `name`, each entry finite and `>= 0`
/// (`positive`: `> 0`, and the expectation to print).
pub(crate) fn required_kd(
    ctx: &Ctx<'_>,
    table: &Table<'_>,
    name: &str,
    g: &RawGains,
    positive: Option<&str>,
) -> Result<[f64; 3], ScenarioError> {
    let kd = ctx.required(
        &table.key("kd"),
        g.kd,
        &format!("kd = [.., .., ..] for kind \"{name}\""),
    )?;
    for (i, v) in kd.iter().enumerate() {
        let ok = match positive {
            Some(_) => *v > 0.0,
            None => *v >= 0.0,
        };
        if !(v.is_finite() && ok) {
            return Err(ctx.invalid(
                &format!("{}[{i}]", table.key("kd")),
                crate::text::num(*v),
                positive.unwrap_or("a finite number >= 0"),
            ));
        }
        bounded(ctx, &format!("{}[{i}]", table.key("kd")), *v)?;
    }
    Ok(kd)
}

/// Validates one controller table. `table` is its key path (`controller` or
/// `compare.<kind>`), `kind` its kind, `sample_time` the raw `sample_time` (or `None`).
pub(crate) fn validate_controller(
    ctx: &Ctx<'_>,
    table: &str,
    kind: &Descriptor,
    g: &RawGains,
    sample_time: Option<f64>,
) -> Result<ControllerSpec, ScenarioError> {
    let name = kind.name;
    let table = Table(table);
    let k = |key: &str| table.key(key);
    for (key, p) in g.present() {
        if p && !kind.keys.contains(&key) {
            let hint = kind
                .unused_hints
                .iter()
                .find(|(k, _)| *k == key)
                .map(|(_, h)| format!(" ({h})"))
                .unwrap_or_default();
            return Err(ctx.invalid(
                &k(key),
                format!("a value for a key that kind = \"{name}\" does not use{hint}"),
                format!(
                    "only the keys of kind \"{name}\": kp, sample_time{}",
                    kind.keys
                        .iter()
                        .map(|s| format!(", {s}"))
                        .collect::<String>()
                ),
            ));
        }
    }
    let kp = ctx.required(&k("kp"), g.kp, "kp = [.., .., ..]")?;
    positive_all(ctx, &k("kp"), kp, kind.kp_expected)?;
    let sample_time = sample_time.unwrap_or(DEFAULT_SAMPLE_TIME);
    if !(sample_time.is_finite() && sample_time >= 0.0) {
        return Err(ctx.invalid(
            &k("sample_time"),
            sample_time,
            "a finite number >= 0 (s; 0 = continuous)",
        ));
    }
    if kind.needs_sample_time && sample_time == 0.0 {
        return Err(ctx.invalid(
            &k("sample_time"),
            "0 (continuous time)",
            format!("a sample time > 0: kind \"{name}\" integrates its state once per sample"),
        ));
    }
    let law = (kind.parse)(ctx, &table, kp, g)?;
    let timing = if sample_time > 0.0 {
        Timing::sampled(sample_time)
    } else {
        Timing::Continuous {
            output_interval: CONTINUOUS_OUTPUT_INTERVAL,
        }
    };
    Ok(ControllerSpec { law, timing })
}

/// Parses a kind name at key `key`.
pub(crate) fn parse_kind(
    ctx: &Ctx<'_>,
    key: &str,
    s: &str,
) -> Result<&'static Descriptor, ScenarioError> {
    Descriptor::find(s).ok_or_else(|| ctx.invalid(key, describe(&s), Descriptor::expected_list()))
}
