//! `omnipbc analyze damping`: D, the damping ratio and the slow pole against the gear ratio
//! and the wheel radius (Remark 1), with the point where energy shaping alone stops being
//! enough (damping ratio below the target on some axis, K_d = 0).

use crate::out::load;
use crate::plots::{err, panel, register_font, Mark, Panel, Series, COLORS};
use crate::ranges::{parse_range, Range};
use crate::Failure;
use anyhow::Context;
use clap::Subcommand;
use omnipbc_sim::analysis::{self, DampingPoint, AXES};
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// `omnipbc analyze ...`.
#[derive(Subcommand)]
pub enum Analyze {
    /// D, the damping ratio and the slow pole against the gear ratio and the wheel radius
    /// (Remark 1); CSV and plots in DIR, marking where energy shaping alone stops being enough.
    Damping {
        file: PathBuf,
        /// Gear ratios A..B.
        #[arg(long)]
        gear_ratio: Option<String>,
        /// Wheel radii A..B, m.
        #[arg(long)]
        wheel_radius: Option<String>,
        /// Points per range.
        #[arg(long, default_value_t = 200)]
        points: usize,
        /// Energy shaping alone is "enough" where zeta >= this on every axis (K_d = 0).
        #[arg(long, default_value_t = 1.0)]
        target_damping_ratio: f64,
        #[arg(long)]
        out: PathBuf,
        #[arg(long)]
        force: bool,
    },
}

/// Runs an `analyze` subcommand.
pub fn dispatch(what: Analyze) -> Result<(), Failure> {
    match what {
        Analyze::Damping {
            file,
            gear_ratio,
            wheel_radius,
            points,
            target_damping_ratio,
            out,
            force,
        } => damping(
            &file,
            gear_ratio.as_deref(),
            wheel_radius.as_deref(),
            points,
            target_damping_ratio,
            &out,
            force,
        ),
    }
}

/// One 1-D sweep: which parameter varies.
#[derive(Clone, Copy)]
enum Vary {
    GearRatio,
    WheelRadius,
}

impl Vary {
    fn name(self) -> &'static str {
        match self {
            Vary::GearRatio => "gear_ratio",
            Vary::WheelRadius => "wheel_radius",
        }
    }
    fn label(self) -> &'static str {
        match self {
            Vary::GearRatio => "gear reduction ratio n",
            Vary::WheelRadius => "wheel radius r [m]",
        }
    }
}

fn csv_row(p: &DampingPoint) -> Vec<String> {
    let mut row = vec![p.gear_ratio.to_string(), p.wheel_radius_m.to_string()];
    for arr in [
        p.d,
        p.d_viscous,
        p.damping_ratio,
        p.slow_pole,
        p.settling_time_s,
    ] {
        row.extend(arr.iter().map(|v| v.to_string()));
    }
    row.push(p.enough.to_string());
    row
}

fn csv_header() -> Vec<String> {
    let mut h = vec!["gear_ratio".to_string(), "wheel_radius_m".to_string()];
    for part in ["D", "D_viscous", "zeta", "slow_pole", "settling_time_s"] {
        h.extend(AXES.iter().map(|a| format!("{part}_{a}")));
    }
    h.push("energy_shaping_enough".into());
    h
}

/// One damping figure: D, zeta and the slow pole against the varied parameter.
struct Figure<'a> {
    vary: Vary,
    pts: &'a [DampingPoint],
    target: f64,
    crossing: Option<f64>,
    nominal: f64,
}

impl crate::plots::Drawing for Figure<'_> {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, plotters::coord::Shift>,
    ) -> anyhow::Result<()> {
        plot(root, self)
    }
}

fn plot<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    f: &Figure<'_>,
) -> anyhow::Result<()> {
    let (vary, pts, target, crossing, nominal) = (f.vary, f.pts, f.target, f.crossing, f.nominal);
    root.fill(&WHITE).map_err(err)?;
    let panels = root.split_evenly((3, 1));
    let x = |p: &DampingPoint| match vary {
        Vary::GearRatio => p.gear_ratio,
        Vary::WheelRadius => p.wheel_radius_m,
    };
    // The scenario's value and the boundary: labelled, dashed, in colours of their own (the
    // light grey lines are the grid).
    let nominal_label = format!("scenario {} = {nominal:.4}", vary.name());
    let boundary_label = crossing.map(|c| format!("boundary {c:.4}"));
    let mut marks = vec![Mark {
        x: nominal,
        label: Some(&nominal_label),
        color: RGBColor(148, 103, 189),
    }];
    if let (Some(c), Some(l)) = (crossing, &boundary_label) {
        marks.push(Mark {
            x: c,
            label: Some(l),
            color: RGBColor(255, 127, 14),
        });
    }
    let lp = |area: &DrawingArea<DB, plotters::coord::Shift>,
              caption: &str,
              y_label: &str,
              series: &[Series<'_>]|
     -> anyhow::Result<()> {
        panel(
            area,
            &Panel {
                caption,
                x_label: vary.label(),
                y_label,
                series,
                marks: &marks,
                y_range: None,
            },
        )
    };
    let per_axis = |f: &dyn Fn(&DampingPoint, usize) -> f64| -> Vec<Series<'static>> {
        (0..3)
            .filter(|i| *i != 1) // y equals x
            .map(|i| {
                (
                    ["x, y", "", "theta"][i],
                    COLORS[if i == 0 { 0 } else { 2 }],
                    pts.iter().map(|p| (x(p), f(p, i))).collect(),
                )
            })
            .collect()
    };
    lp(
        &panels[0],
        "Own damping D (Remark 1)",
        "D [V s/m] (theta: V m s)",
        &per_axis(&|p, i| p.d[i]),
    )?;
    let mut zeta = per_axis(&|p, i| p.damping_ratio[i]);
    zeta.push((
        "target zeta",
        COLORS[1],
        pts.iter().map(|p| (x(p), target)).collect(),
    ));
    let caption = match crossing {
        Some(c) => format!(
            "Damping ratio with K_d = 0; energy shaping alone is enough where zeta >= {target} (boundary {c:.4})"
        ),
        None => format!("Damping ratio with K_d = 0; target zeta >= {target}"),
    };
    lp(&panels[1], &caption, "zeta [-]", &zeta)?;
    lp(
        &panels[2],
        "Slow closed-loop pole (real part)",
        "Re s_slow [1/s]",
        &per_axis(&|p, i| p.slow_pole[i]),
    )?;
    root.present().map_err(err)
}

/// The most points of a damping analysis (each is a few numbers; a million is a 100 MB CSV).
pub const MAX_POINTS: usize = 1_000_000;

#[allow(clippy::too_many_arguments)]
pub fn damping(
    file: &Path,
    gear_ratio: Option<&str>,
    wheel_radius: Option<&str>,
    points: usize,
    target: f64,
    out: &Path,
    force: bool,
) -> Result<(), Failure> {
    let s = load(file)?;
    if !(target.is_finite() && target > 0.0) {
        return Err(Failure::Input(format!(
            "--target-damping-ratio: found {target}, expected a finite number > 0"
        )));
    }
    if !(2..=MAX_POINTS).contains(&points) {
        return Err(Failure::Input(format!(
            "--points: found {points}, expected 2 to {MAX_POINTS}"
        )));
    }
    let mut sweeps: Vec<(Vary, Range)> = Vec::new();
    if let Some(g) = gear_ratio {
        sweeps.push((Vary::GearRatio, parse_range("--gear-ratio", g, true)?));
    }
    if let Some(w) = wheel_radius {
        sweeps.push((Vary::WheelRadius, parse_range("--wheel-radius", w, true)?));
    }
    if sweeps.is_empty() {
        return Err(Failure::Input(
            "analyze damping: found neither --gear-ratio nor --wheel-radius, expected at least one range A..B".into(),
        ));
    }
    // Energy shaping's K_p: the law's own if it is eq. (11)-shaped; other kinds' kp is not
    // eq. (11)'s (computed-torque: 1/s^2, kinematic: 1/s).
    let Some((kp, _)) = s.controller.law.spec().eq11_gains() else {
        return Err(Failure::Input(format!(
            "{}: controller.kind: found \"{}\", whose kp is not eq. (11)'s K_p, expected a kind whose law is eq. (11)'s energy shaping (docs/controllers.md): analyze damping studies K_d = 0 with the scenario's K_p",
            omnipbc_sim::text::quoted_path(file),
            s.controller.law.name(),
        )));
    };
    let dir = crate::outdir::OutDir::claim(out, force, crate::outdir::Mode::Replace, &[file])?;
    let staging = dir.staging()?;
    let mut report = Vec::new();
    let robot = s.robot;
    for (vary, range) in sweeps {
        let pts: Vec<DampingPoint> = (0..points)
            .filter_map(|k| {
                let v = range.lo + (range.hi - range.lo) * k as f64 / (points - 1) as f64;
                let (n, r) = match vary {
                    Vary::GearRatio => (v, robot.wheel_radius()),
                    Vary::WheelRadius => (robot.motor().gear_ratio(), v),
                };
                analysis::damping_point(&robot, &kp, n, r, target)
            })
            .collect();
        // The boundary: the largest crossing over the axes (n) or the smallest (r).
        let crossings: Vec<f64> = (0..3)
            .filter_map(|axis| {
                analysis::damping_crossing(
                    &robot,
                    &kp,
                    axis,
                    target,
                    matches!(vary, Vary::GearRatio),
                    range.lo,
                    range.hi,
                )
            })
            .collect();
        let crossing = match vary {
            Vary::GearRatio => crossings.iter().copied().reduce(f64::max),
            Vary::WheelRadius => crossings.iter().copied().reduce(f64::min),
        };
        let nominal = match vary {
            Vary::GearRatio => robot.motor().gear_ratio(),
            Vary::WheelRadius => robot.wheel_radius(),
        };
        let name = format!("damping_{}", vary.name());
        let csv_path = staging.path().join(format!("{name}.csv"));
        let shown_csv = out.join(format!("{name}.csv"));
        let write = || -> anyhow::Result<()> {
            let mut w = csv::Writer::from_path(&csv_path)?;
            w.write_record(csv_header())?;
            for p in &pts {
                w.write_record(csv_row(p))?;
            }
            w.flush()?;
            register_font()?;
            let fig = Figure {
                vary,
                pts: &pts,
                target,
                crossing,
                nominal,
            };
            crate::plots::png_and_svg(staging.path(), &name, (1000, 1050), &fig)
        };
        crate::plots::guarded("the damping analysis", write)
            .with_context(|| format!("writing {}", shown_csv.display()))
            .map_err(|e| Failure::Run(format!("{e:#}")))?;
        report.push(match crossing {
            Some(c) => format!(
                "{}: energy shaping alone (K_d = 0) gives zeta >= {target} on every axis for {} {} {c:.6}; the scenario's value is {nominal} -> {}",
                omnipbc_sim::text::quoted(&s.name),
                vary.name(),
                if matches!(vary, Vary::GearRatio) { ">=" } else { "<=" },
                shown_csv.display()
            ),
            None => format!(
                "{}: zeta does not cross {target} for {} in [{}, {}] -> {}",
                omnipbc_sim::text::quoted(&s.name),
                vary.name(),
                range.lo,
                range.hi,
                shown_csv.display()
            ),
        });
    }
    dir.place(staging)?;
    for line in report {
        outln!("{line}");
    }
    Ok(())
}
