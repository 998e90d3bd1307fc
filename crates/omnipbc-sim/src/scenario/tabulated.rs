//! The tabulated `[trajectory]` kinds: `waypoints` (timed poses in the scenario), `file`
//! (timed poses in a CSV file beside it), both splined by the core's C2 cubic spline, and
//! `profile` (poses traversed in minimum time under limits). docs/scenario.md, `[trajectory]`.

use super::*;
use crate::reference::{ScenarioReference, Table, TableKind};
use omnipbc_core::trajectory::{Ends, Limits, ProfileError, TableError};

const EXPECTED_TIMES: &str =
    "times strictly increasing down the rows (no row before or at the time of the one above it)";

/// The reference of a tabulated kind, or `None` for the analytic kinds.
pub(super) fn trajectory(
    t: &RawTrajectory,
    present: &[(&str, bool)],
    ctx: &Ctx<'_>,
) -> Result<Option<ScenarioReference>, ScenarioError> {
    let kind = t.kind.as_str();
    let used: &[&str] = match kind {
        "waypoints" => &["points", "ends", "start_velocity", "end_velocity"],
        "file" => &["file", "ends", "start_velocity", "end_velocity"],
        "profile" => &[
            "poses",
            "max_speed",
            "max_acceleration",
            "max_deceleration",
            "max_angular_rate",
            "max_angular_acceleration",
            "start_time",
        ],
        _ => return Ok(None),
    };
    ctx.unused("trajectory", kind, present, used)?;
    if t.heading.is_some() {
        return Err(ctx.invalid(
            "trajectory.heading",
            format!("a [trajectory.heading] table with kind = \"{kind}\""),
            "no heading table: the heading is the table's theta",
        ));
    }
    let (kind, table) = match kind {
        "waypoints" => {
            let rows = ctx.required(
                "trajectory.points",
                t.points.clone(),
                "[[t, x, y, theta], ...]: at least 2 timed poses (s, m, m, rad)",
            )?;
            for (i, r) in rows.iter().enumerate() {
                ctx.finite_all(&format!("trajectory.points[{i}]"), *r)?;
            }
            let table = Table::spline(&rows, ends(t, ctx)?).map_err(|e| match e {
                TableError::TooFew { knots } => ctx.invalid(
                    "trajectory.points",
                    rows_text(knots),
                    "at least 2 timed poses [t, x, y, theta]",
                ),
                TableError::NotIncreasing { index } => ctx.invalid(
                    &format!("trajectory.points[{index}][0]"),
                    format!(
                        "t = {}, not after t = {}",
                        num(rows[index][0]),
                        num(rows[index - 1][0])
                    ),
                    EXPECTED_TIMES,
                ),
                other => ctx.invalid("trajectory.points", other, "a table the spline accepts"),
            })?;
            (TableKind::Waypoints, table)
        }
        "file" => {
            let name = ctx.required(
                "trajectory.file",
                t.file.clone(),
                "the path of a CSV file of t, x, y, theta (relative to the scenario file)",
            )?;
            let rows = read_csv(&name, ctx)?;
            let table = Table::spline(&rows, ends(t, ctx)?).map_err(|e| {
                ctx.invalid(
                    "trajectory.file",
                    format!("\"{name}\": {e}"),
                    EXPECTED_TIMES,
                )
            })?;
            (TableKind::File, table)
        }
        _ => {
            let poses = ctx.required(
                "trajectory.poses",
                t.poses.clone(),
                "[[x, y, theta], ...]: at least 2 poses (m, m, rad)",
            )?;
            for (i, p) in poses.iter().enumerate() {
                ctx.finite_all(&format!("trajectory.poses[{i}]"), *p)?;
            }
            let opt = |key: &str, v: Option<f64>| -> Result<Option<f64>, ScenarioError> {
                v.map(|x| ctx.positive(&format!("trajectory.{key}"), x))
                    .transpose()
            };
            let need = |key: &str, v: Option<f64>, what: &str| -> Result<f64, ScenarioError> {
                let k = format!("trajectory.{key}");
                ctx.positive(&k, ctx.required(&k, v, what)?)
            };
            let limits = Limits {
                speed: need("max_speed", t.max_speed, "the largest speed in m/s")?,
                acceleration: need(
                    "max_acceleration",
                    t.max_acceleration,
                    "the largest acceleration in m/s^2",
                )?,
                deceleration: opt("max_deceleration", t.max_deceleration)?,
                angular_rate: opt("max_angular_rate", t.max_angular_rate)?,
                angular_acceleration: opt("max_angular_acceleration", t.max_angular_acceleration)?,
            };
            let start = t.start_time.unwrap_or(0.0);
            if !(start.is_finite() && start >= 0.0) {
                return Err(ctx.invalid("trajectory.start_time", num(start), "a time >= 0 s"));
            }
            let table = Table::profile(&poses, &limits, start).map_err(|e| match e {
                ProfileError::TooFew => ctx.invalid(
                    "trajectory.poses",
                    format!("{} poses", poses.len()),
                    "at least 2 poses [x, y, theta]",
                ),
                ProfileError::Repeated { index } => ctx.invalid(
                    &format!("trajectory.poses[{index}]"),
                    format!("{:?}, the pose before it again", poses[index]),
                    "each pose different from the one before it",
                ),
                ProfileError::TurnUnlimited { index } => ctx.invalid(
                    "trajectory.max_angular_acceleration",
                    format!(
                        "nothing (the key is missing), and the segment to poses[{index}] only turns"
                    ),
                    "max_angular_acceleration (rad/s^2), which bounds a turn on the spot",
                ),
                other => ctx.invalid(
                    "trajectory",
                    format!("limits for which the profile fails: {other}"),
                    "limits whose profile times are finite",
                ),
            })?;
            (TableKind::Profile, table)
        }
    };
    Ok(Some(ScenarioReference::Tabulated { kind, table }))
}

/// `ends`, `start_velocity`, `end_velocity`: clamped (at rest unless given) or natural.
fn ends(t: &RawTrajectory, ctx: &Ctx<'_>) -> Result<Ends<f64>, ScenarioError> {
    match t.ends.as_deref() {
        None | Some("clamped") => Ok(Ends::Clamped {
            start: ctx.finite_all(
                "trajectory.start_velocity",
                t.start_velocity.unwrap_or([0.0; 3]),
            )?,
            end: ctx.finite_all(
                "trajectory.end_velocity",
                t.end_velocity.unwrap_or([0.0; 3]),
            )?,
        }),
        Some("natural") => {
            ctx.absent(
                "trajectory",
                &[
                    ("start_velocity", t.start_velocity.is_some()),
                    ("end_velocity", t.end_velocity.is_some()),
                ],
                "an end velocity with ends = \"natural\"",
                "end velocities only with ends = \"clamped\" (natural ends have q'' = 0)",
            )?;
            Ok(Ends::Natural)
        }
        Some(other) => Err(ctx.invalid(
            "trajectory.ends",
            describe(&other),
            "one of \"clamped\", \"natural\"",
        )),
    }
}

/// `1 row`, `0 rows`, `3 rows`.
fn rows_text(n: usize) -> String {
    format!("{n} row{}", if n == 1 { "" } else { "s" })
}

const COLUMNS: [&str; 4] = ["t", "x", "y", "theta"];

/// The rows of a CSV file of `t, x, y, theta` (s, m, m, rad), one pose per line. An optional
/// first line `t,x,y,theta` is the header; empty lines and lines starting with `#` are
/// skipped. Every error names the file, the line and the column.
fn read_csv(name: &str, ctx: &Ctx<'_>) -> Result<Vec<[f64; 4]>, ScenarioError> {
    let path = match ctx.dir {
        Some(d) => d.join(name),
        None => std::path::PathBuf::from(name),
    };
    let key = "trajectory.file";
    let shown = describe(&name);
    let text = std::fs::read_to_string(&path).map_err(|e| {
        ctx.invalid(
            key,
            format!("{shown}, a file that cannot be read ({e})"),
            "a readable CSV file of t, x, y, theta (UTF-8), relative to the scenario file",
        )
    })?;
    let mut rows: Vec<[f64; 4]> = Vec::new();
    let mut lines: Vec<usize> = Vec::new();
    let mut seen_data = false;
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let l = raw.trim();
        if l.is_empty() || l.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = l.split(',').map(str::trim).collect();
        if !seen_data && fields.iter().all(|f| f.parse::<f64>().is_err()) {
            if fields != COLUMNS {
                return Err(ctx.invalid(
                    key,
                    format!("{shown} line {line}: the header {}", describe(&l)),
                    "the header t,x,y,theta (or none: numbers from the first line)",
                ));
            }
            seen_data = true;
            continue;
        }
        seen_data = true;
        if fields.len() != 4 {
            return Err(ctx.invalid(
                key,
                format!("{shown} line {line}: {} columns", fields.len()),
                "4 columns per line: t, x, y, theta",
            ));
        }
        let mut row = [0.0; 4];
        for (c, f) in fields.iter().enumerate() {
            let at = format!("{shown} line {line}, column {} ({})", c + 1, COLUMNS[c]);
            let v: f64 = f
                .parse()
                .map_err(|_| ctx.invalid(key, format!("{at}: {}", describe(f)), "a number"))?;
            if !v.is_finite() {
                return Err(ctx.invalid(key, format!("{at}: {}", num(v)), "a finite number"));
            }
            row[c] = v;
        }
        if let (Some(prev), Some(prev_line)) = (rows.last(), lines.last()) {
            if row[0] <= prev[0] {
                let what = if row[0] == prev[0] {
                    "the same time as"
                } else {
                    "before"
                };
                return Err(ctx.invalid(
                    key,
                    format!(
                        "{shown} line {line}, column 1 (t): {}, {what} line {prev_line} (t = {})",
                        num(row[0]),
                        num(prev[0])
                    ),
                    EXPECTED_TIMES,
                ));
            }
        }
        rows.push(row);
        lines.push(line);
    }
    if rows.len() < 2 {
        return Err(ctx.invalid(
            key,
            format!("{shown}: {} of data", rows_text(rows.len())),
            "at least 2 rows t, x, y, theta (a spline needs one interval)",
        ));
    }
    Ok(rows)
}
