//! Reading a robot's log: a CSV with a header row, one row per sample.
//!
//! Columns (SI units; any other column is ignored):
//!
//! | column | meaning |
//! | --- | --- |
//! | `t` | s, strictly increasing (irregular spacing is fine) |
//! | `u1`, `u2`, `u3` | V, the voltage commanded to wheel 1..3 from this row's `t` to the next row's (zero-order hold) |
//! | `x`, `y`, `theta` | m, m, rad: the pose in the world frame (odometry, motion capture) |
//! | or `phi1`, `phi2`, `phi3` | rad: the wheel angles (encoder counts times 2 pi / counts per wheel revolution) |
//!
//! The pose is used when both are present.

use crate::text::{num, quoted};

/// A log as read: time stamps, commanded voltages and the body-frame path.
#[derive(Clone, Debug, PartialEq)]
pub struct Log {
    /// s, strictly increasing.
    pub t: Vec<f64>,
    /// V, per row.
    pub u: Vec<[f64; 3]>,
    /// The motion as it was logged.
    pub motion: Motion,
    /// The 1-based line of each row in the file.
    pub lines: Vec<u64>,
}

/// The logged motion.
#[derive(Clone, Debug, PartialEq)]
pub enum Motion {
    /// `x, y, theta` per row (m, m, rad).
    Pose(Vec<[f64; 3]>),
    /// `phi1, phi2, phi3` per row, rad at the wheel.
    WheelAngles(Vec<[f64; 3]>),
}

/// A log that cannot be used: the file, where (line, column), what was found, what is
/// expected. Shown as `FILE: PLACE: found FOUND, expected EXPECTED`.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{file}: {place}: found {found}, expected {expected}")]
pub struct LogError {
    /// The file, as the user named it.
    pub file: String,
    /// `line 5, column u2`, `header (line 1)`, ...
    pub place: String,
    /// What the file holds there.
    pub found: String,
    /// What it should hold.
    pub expected: String,
}

/// Fewer rows than this cannot identify anything.
pub const MIN_ROWS: usize = 50;

const REQUIRED: [&str; 4] = ["t", "u1", "u2", "u3"];
const POSE: [&str; 3] = ["x", "y", "theta"];
const ANGLES: [&str; 3] = ["phi1", "phi2", "phi3"];

impl Log {
    /// Parses CSV text; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<Log, LogError> {
        let err = |place: String, found: String, expected: &str| LogError {
            file: file.to_string(),
            place,
            found,
            expected: expected.to_string(),
        };
        let mut rdr = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        let header: Vec<String> = rdr
            .headers()
            .map_err(|e| err("header (line 1)".into(), format!("{e}"), "a CSV header row"))?
            .iter()
            .map(str::to_string)
            .collect();
        for (i, h) in header.iter().enumerate() {
            if header[..i].contains(h) {
                return Err(err(
                    "header (line 1)".into(),
                    format!("the column `{}` twice", quoted(h)),
                    "each column once",
                ));
            }
        }
        let col = |name: &str| header.iter().position(|h| h == name);
        let has_all = |names: &[&str]| names.iter().all(|n| col(n).is_some());
        let expected_cols = "the columns t, u1, u2, u3 and either x, y, theta or phi1, phi2, phi3";
        let motion_cols = if has_all(&POSE) { POSE } else { ANGLES };
        let wanted: Vec<&str> = REQUIRED.iter().chain(motion_cols.iter()).copied().collect();
        let missing: Vec<&str> = REQUIRED
            .iter()
            .copied()
            .filter(|n| col(n).is_none())
            .collect();
        if !missing.is_empty() || !(has_all(&POSE) || has_all(&ANGLES)) {
            let mut miss = missing.clone();
            if !(has_all(&POSE) || has_all(&ANGLES)) {
                // Name the motion columns of the set the header comes closer to.
                let pose_n = POSE.iter().filter(|n| col(n).is_some()).count();
                let ang_n = ANGLES.iter().filter(|n| col(n).is_some()).count();
                let set = if ang_n > pose_n { ANGLES } else { POSE };
                miss.extend(set.iter().copied().filter(|n| col(n).is_none()));
            }
            return Err(err(
                "header (line 1)".into(),
                format!(
                    "the columns {} (missing {})",
                    header
                        .iter()
                        .map(|h| quoted(h))
                        .collect::<Vec<_>>()
                        .join(", "),
                    miss.join(", ")
                ),
                expected_cols,
            ));
        }
        let idx: Vec<usize> = wanted.iter().map(|n| col(n).unwrap_or(0)).collect();
        let mut log = Log {
            t: Vec::new(),
            u: Vec::new(),
            motion: Motion::Pose(Vec::new()),
            lines: Vec::new(),
        };
        let mut motion = Vec::new();
        for rec in rdr.records() {
            let rec = rec.map_err(|e| {
                let line = e.position().map_or(0, |p| p.line());
                err(
                    format!("line {line}"),
                    format!("{e}"),
                    "as many fields as the header",
                )
            })?;
            let line = rec.position().map_or(0, |p| p.line());
            let mut v = [0.0; 7];
            for (k, (&i, name)) in idx.iter().zip(&wanted).enumerate() {
                let field = rec.get(i).unwrap_or("");
                let x: f64 = field.parse().map_err(|_| {
                    err(
                        format!("line {line}, column {name}"),
                        format!("`{}`", quoted(field)),
                        "a number (SI units)",
                    )
                })?;
                if !x.is_finite() {
                    return Err(err(
                        format!("line {line}, column {name}"),
                        quoted(field),
                        "a finite number (SI units)",
                    ));
                }
                v[k] = x;
            }
            if let Some(&prev) = log.t.last() {
                if v[0] <= prev {
                    return Err(err(
                        format!("line {line}, column t"),
                        format!(
                            "{} after {} (line {})",
                            num(v[0]),
                            num(prev),
                            log.lines.last().copied().unwrap_or(0)
                        ),
                        "strictly increasing time stamps",
                    ));
                }
            }
            log.t.push(v[0]);
            log.u.push([v[1], v[2], v[3]]);
            motion.push([v[4], v[5], v[6]]);
            log.lines.push(line);
        }
        if log.t.len() < MIN_ROWS {
            return Err(err(
                "rows".into(),
                format!("{} rows", log.t.len()),
                &format!("at least {MIN_ROWS} rows of samples"),
            ));
        }
        log.motion = if motion_cols == POSE {
            Motion::Pose(motion)
        } else {
            Motion::WheelAngles(motion)
        };
        Ok(log)
    }

    /// Writes the log as CSV: `t, u1, u2, u3` and the motion columns.
    pub fn write_csv(&self, w: impl std::io::Write) -> csv::Result<()> {
        let mut out = csv::Writer::from_writer(w);
        let (names, rows) = match &self.motion {
            Motion::Pose(p) => (POSE, p),
            Motion::WheelAngles(p) => (ANGLES, p),
        };
        out.write_record(REQUIRED.iter().chain(names.iter()))?;
        for ((t, u), m) in self.t.iter().zip(&self.u).zip(rows) {
            out.write_record(
                [*t, u[0], u[1], u[2], m[0], m[1], m[2]]
                    .iter()
                    .map(|v| v.to_string()),
            )?;
        }
        out.flush()?;
        Ok(())
    }
}
