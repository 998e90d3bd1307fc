//! `omnipbc export-c FILE --out DIR [--float|--double]`: the scenario's passivity controller
//! (eq. 11) as portable C99, the robot's constants folded in: `omnipbc_controller.h` and
//! `omnipbc_controller.c`, no dynamic memory, nothing beyond `math.h` (docs/embedded.md,
//! "The C export"). The output directory follows the CLI's policy (`outdir.rs`).

use crate::out::load;
use crate::outdir::{Mode, OutDir};
use crate::Failure;
use omnipbc_sim::scenario::{Law, Scenario};
use std::fmt::Write as _;
use std::path::Path;

/// The files written.
pub const HEADER: &str = "omnipbc_controller.h";
pub const SOURCE: &str = "omnipbc_controller.c";

/// The C scalar type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Precision {
    Float,
    Double,
}

impl Precision {
    fn c_type(self) -> &'static str {
        match self {
            Precision::Float => "float",
            Precision::Double => "double",
        }
    }
    /// A literal of this type: shortest round-trip decimal of the f64 (for `float`, of the
    /// value rounded to f32 first, with the `f` suffix), so the C constant is the Rust one.
    fn lit(self, v: f64) -> String {
        let s = match self {
            Precision::Float => format!("{:?}", v as f32),
            Precision::Double => format!("{v:?}"),
        };
        let s = if s.contains(['.', 'e', 'E']) {
            s
        } else {
            format!("{s}.0")
        };
        match self {
            Precision::Float => format!("{s}f"),
            Precision::Double => s,
        }
    }
    fn math(self, f: &str) -> String {
        match self {
            Precision::Float => format!("{f}f"),
            Precision::Double => f.to_string(),
        }
    }
}

/// The command.
pub fn export_c(file: &Path, out: &Path, force: bool, precision: Precision) -> Result<(), Failure> {
    let scenario = load(file)?;
    let kp = match &scenario.controller.law {
        Law::Passivity(g) => g.kp,
        other => {
            return Err(Failure::Input(format!(
                "{}: [controller] kind: found \"{}\", expected \"passivity\" (export-c writes \
                 the controller of eq. (11))",
                file.display(),
                other.name()
            )))
        }
    };
    let (header, source) = generate(&scenario, kp, precision);
    let dir = OutDir::claim(out, force, Mode::Replace, &[file])?;
    let staging = dir.staging()?;
    for (name, text) in [(HEADER, &header), (SOURCE, &source)] {
        let path = staging.path().join(name);
        std::fs::write(&path, text)
            .map_err(|e| Failure::Run(format!("writing {} failed: {e}", path.display())))?;
    }
    dir.place(staging)?;
    outln!(
        "{}: passivity controller (eq. 11) in C99 ({}) -> {}",
        scenario.name,
        precision.c_type(),
        out.display()
    );
    Ok(())
}

/// The header and the source.
pub fn generate(s: &Scenario, kp: [f64; 3], p: Precision) -> (String, String) {
    // The controller's model, validated when the scenario was loaded.
    let model = s.model;
    let m = model.mass_diag();
    let d = model.damping_diag();
    let c = model.coriolis_coefficient();
    let b0_inv = model.input_inverse(0.0);
    let ty = p.c_type();
    let l = |v: f64| p.lit(v);
    let (sin, cos) = (p.math("sin"), p.math("cos"));
    let limit = s.voltage_limit;
    let scale = s.voltage_limit_mode == omnipbc_core::LimitMode::Scale;
    let guard = "OMNIPBC_CONTROLLER_H";

    let mut h = String::new();
    let _ = write!(
        h,
        "\
/* omnipbc_controller.h: the passivity-based controller of Ren, Sun and Ma, eq. (11),
 *   u = B(theta)^-1 (M q_d'' + (C(theta') + D) q_d' - K_p e),   e = q - q_d,
 * for the robot of scenario \"{name}\", written by `omnipbc export-c`. Portable C99: no dynamic
 * memory, no globals that change, only <math.h>. Units SI, angles in rad, u in V.
 * Do not edit: regenerate from the scenario. */
#ifndef {guard}
#define {guard}

typedef {ty} omnipbc_real;

/* The reference at t_k: pose q_d = [x, y, theta], its first and second derivatives. */
typedef struct {{
    omnipbc_real q[3];
    omnipbc_real q_dot[3];
    omnipbc_real q_ddot[3];
}} omnipbc_reference;

/* The command and its terms, each already mapped to voltages by B^-1 (u is their sum). */
typedef struct {{
    omnipbc_real u[3];         /* motor voltages, V */
    omnipbc_real u_ff_acc[3];  /* B^-1 M q_d''          (eq. 11) */
    omnipbc_real u_ff_vel[3];  /* B^-1 (C + D) q_d'     (eq. 11) */
    omnipbc_real u_shaping[3]; /* -B^-1 K_p e           (eq. 11) */
}} omnipbc_output;

/* Eq. (11) at one sample: q the measured (or estimated) pose, theta_dot the measured heading
 * rate (the only velocity the law reads). Unsaturated; see omnipbc_saturate. */
void omnipbc_update(const omnipbc_real q[3], omnipbc_real theta_dot,
                    const omnipbc_reference *ref, omnipbc_output *out);

/* Clamps each u_i to +-OMNIPBC_VOLTAGE_LIMIT (the scenario's voltage_limit), if there is one. */
void omnipbc_saturate(omnipbc_real u[3]);

",
        name = s.name,
    );
    if scale {
        // voltage_limit_mode = "scale": the same function scales the vector instead.
        h = h.replace(
            "/* Clamps each u_i to +-OMNIPBC_VOLTAGE_LIMIT (the scenario's voltage_limit), if there is one. */",
            "/* Scales u by OMNIPBC_VOLTAGE_LIMIT / max_i |u_i| when that is below 1 (the scenario's\n * voltage_limit with voltage_limit_mode = \"scale\"): the direction of B u is kept. */",
        );
    }
    match limit {
        Some(v) => {
            let _ = writeln!(h, "#define OMNIPBC_VOLTAGE_LIMIT {}", l(v));
        }
        None => {
            let _ = writeln!(
                h,
                "/* The scenario has no voltage_limit: omnipbc_saturate does nothing. */"
            );
        }
    }
    let _ = writeln!(
        h,
        "#define OMNIPBC_SAMPLE_TIME {} /* s */\n",
        l(s.controller.timing.sample_time())
    );
    let _ = writeln!(h, "#endif /* {guard} */");

    let r = &s.robot;
    let mut src = String::new();
    let _ = write!(
        src,
        "\
/* omnipbc_controller.c: see omnipbc_controller.h. Written by `omnipbc export-c` for
 * scenario \"{name}\"; the constants below are the model of eq. (5) for its robot
 * (m = {mass} kg, I_v = {inertia} kg m^2, r = {wr} m, L_0 = {l0} m, n = {n}), computed in
 * double precision by omnipbc-core and rounded once to {ty}. */
#include \"{HEADER}\"
#include <math.h>

/* Eq. (5): M = diag(m_xy, m_xy, m_th), D = diag(d_xy, d_xy, d_th) (Remark 1), and
 * C(theta') = c theta' [[0, 1, 0], [-1, 0, 0], [0, 0, 0]] with c = (3/2) beta0 / beta2. */
static const omnipbc_real M_XY = {mxy};
static const omnipbc_real M_TH = {mth};
static const omnipbc_real D_XY = {dxy};
static const omnipbc_real D_TH = {dth};
static const omnipbc_real C_COEF = {c};

/* Eq. (11): K_p = diag(kp). */
static const omnipbc_real KP[3] = {{{kp0}, {kp1}, {kp2}}};

/* B(theta)^-1 = B_0^-1 R(theta)^T in closed form (after eq. 5): the rows of B_0 are
 * orthogonal, so B_0^-1 = B_0^T diag(2/3, 2/3, 1/(3 L_0^2)). Row i is wheel i. */
static const omnipbc_real B0_INV[3][3] = {{
",
        name = s.name,
        mass = r.mass(),
        inertia = r.inertia(),
        wr = r.wheel_radius(),
        l0 = model.l0(),
        n = r.motor().gear_ratio(),
        mxy = l(m[0]),
        mth = l(m[2]),
        dxy = l(d[0]),
        dth = l(d[2]),
        c = l(c),
        kp0 = l(kp[0]),
        kp1 = l(kp[1]),
        kp2 = l(kp[2]),
    );
    for i in 0..3 {
        let _ = writeln!(
            src,
            "    {{{}, {}, {}}},",
            l(b0_inv[(i, 0)]),
            l(b0_inv[(i, 1)]),
            l(b0_inv[(i, 2)])
        );
    }
    let _ = write!(
        src,
        "\
}};

/* u = B(theta)^-1 tau = B_0^-1 (R(theta)^T tau); R(theta) of eq. (1), world from body. */
static void b_inverse(omnipbc_real s, omnipbc_real c, const omnipbc_real tau[3],
                      omnipbc_real u[3])
{{
    const omnipbc_real body[3] = {{c * tau[0] + s * tau[1], -s * tau[0] + c * tau[1], tau[2]}};
    int i;
    for (i = 0; i < 3; ++i) {{
        u[i] = B0_INV[i][0] * body[0] + B0_INV[i][1] * body[1] + B0_INV[i][2] * body[2];
    }}
}}

void omnipbc_update(const omnipbc_real q[3], omnipbc_real theta_dot,
                    const omnipbc_reference *ref, omnipbc_output *out)
{{
    const omnipbc_real s = {sin}(q[2]);
    const omnipbc_real c = {cos}(q[2]);
    const omnipbc_real w = C_COEF * theta_dot; /* C(theta') of eq. (5) */
    omnipbc_real tau[3];
    int i;

    /* eq. (11): M q_d'' */
    tau[0] = M_XY * ref->q_ddot[0];
    tau[1] = M_XY * ref->q_ddot[1];
    tau[2] = M_TH * ref->q_ddot[2];
    b_inverse(s, c, tau, out->u_ff_acc);

    /* eq. (11): (C(theta') + D) q_d' */
    tau[0] = w * ref->q_dot[1] + D_XY * ref->q_dot[0];
    tau[1] = -w * ref->q_dot[0] + D_XY * ref->q_dot[1];
    tau[2] = D_TH * ref->q_dot[2];
    b_inverse(s, c, tau, out->u_ff_vel);

    /* eq. (11): -K_p e, e = q - q_d (unwrapped, as the Lyapunov function of eq. 10 needs) */
    for (i = 0; i < 3; ++i) {{
        tau[i] = -(KP[i] * (q[i] - ref->q[i]));
    }}
    b_inverse(s, c, tau, out->u_shaping);

    for (i = 0; i < 3; ++i) {{
        out->u[i] = out->u_ff_acc[i] + out->u_ff_vel[i] + out->u_shaping[i];
    }}
}}

void omnipbc_saturate(omnipbc_real u[3])
{{
",
    );
    if limit.is_some() && scale {
        src.push_str(
            "    int i;
    omnipbc_real peak = 0;
    for (i = 0; i < 3; ++i) {
        omnipbc_real a = u[i] < 0 ? -u[i] : u[i];
        if (a > peak) {
            peak = a;
        }
    }
    if (peak > OMNIPBC_VOLTAGE_LIMIT) {
        omnipbc_real k = OMNIPBC_VOLTAGE_LIMIT / peak;
        for (i = 0; i < 3; ++i) {
            u[i] *= k;
        }
    }
",
        );
    } else if limit.is_some() {
        src.push_str(
            "    int i;
    for (i = 0; i < 3; ++i) {
        if (u[i] > OMNIPBC_VOLTAGE_LIMIT) {
            u[i] = OMNIPBC_VOLTAGE_LIMIT;
        } else if (u[i] < -OMNIPBC_VOLTAGE_LIMIT) {
            u[i] = -OMNIPBC_VOLTAGE_LIMIT;
        }
    }
",
        );
    } else {
        src.push_str("    (void)u;\n");
    }
    src.push_str("}\n");
    (h, src)
}
