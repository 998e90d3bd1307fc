//! `omnipbc identify LOG --robot FILE --out DIR` and `omnipbc excite FILE --out DIR
//! [--simulate]` (docs/identify.md). The regression, the experiment and the simulation are in
//! `omnipbc_sim::identify`; this module reads the files, words the errors and writes the
//! outputs through the output-directory policy (`outdir.rs`).

use crate::out::load;
use crate::outdir::{Mode, OutDir};
use crate::plots::{err, line_panel, png_and_svg, Drawing, Series, COLORS, LIGHT};
use crate::Failure;
use omnipbc_sim::identify::excite::{self, Design, Signal};
use omnipbc_sim::identify::log::Log;
use omnipbc_sim::identify::{identify as run_identify, Identification, Options};
use omnipbc_sim::text::{fixed, quoted_path};
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::Path;

fn write(path: &Path, text: &str) -> Result<(), Failure> {
    std::fs::write(path, text)
        .map_err(|e| Failure::Run(format!("writing {} failed: {e}", path.display())))
}

fn read_text(path: &Path, what: &str) -> Result<String, Failure> {
    std::fs::read_to_string(path).map_err(|e| {
        Failure::Input(format!(
            "{}: found a file that cannot be read ({e}), expected a readable {what}",
            quoted_path(path)
        ))
    })
}

/// `omnipbc identify`.
#[allow(clippy::too_many_arguments)]
pub fn identify(
    log_file: &Path,
    robot_file: &Path,
    out: &Path,
    force: bool,
    holdout: f64,
    bandwidth: Option<f64>,
    coulomb: bool,
    no_bias_correction: bool,
    partial: bool,
    refine: bool,
    pose_heading: Option<omnipbc_sim::identify::PoseHeading>,
    plots: bool,
) -> Result<(), Failure> {
    if !(0.0..1.0).contains(&holdout) {
        return Err(Failure::Input(format!(
            "--holdout: found {holdout}, expected a fraction 0 <= f < 1"
        )));
    }
    if let Some(w) = bandwidth {
        if !(w.is_finite() && w > 0.0) {
            return Err(Failure::Input(format!(
                "--filter-bandwidth: found {w}, expected a number > 0 (rad/s)"
            )));
        }
    }
    let robot = load(robot_file)?;
    let robot_text = read_text(robot_file, "scenario file (TOML, UTF-8)")?;
    let name = quoted_path(log_file);
    let text = read_text(log_file, "log (CSV, UTF-8)")?;
    let log = Log::parse(&text, &name).map_err(|e| Failure::Input(e.to_string()))?;
    let opts = Options {
        holdout,
        bandwidth,
        coulomb,
        bias_correction: !no_bias_correction,
        partial,
        lags: None,
        refine,
        pose_heading,
    };
    let id = run_identify(&log, &robot, &robot_text, &name, &opts)
        .map_err(|e| Failure::Input(e.to_string()))?;
    for w in &id.warnings {
        eprintln!("warning: {}: {w}", quoted_path(robot_file));
    }
    // The identified scenario must load as it is written.
    if let Err(e) = omnipbc_sim::scenario::Scenario::parse(&id.scenario_toml, "identified.toml") {
        return Err(Failure::Run(format!(
            "the identified scenario does not load ({e}); identified.json was not written"
        )));
    }
    let dir = OutDir::claim(out, force, Mode::Replace, &[log_file, robot_file])?;
    let staging = dir.staging()?;
    let p = staging.path();
    let json = serde_json::to_string_pretty(&id)
        .map_err(|e| Failure::Run(format!("identified.json: {e}")))?;
    write(&p.join("identified.json"), &(json + "\n"))?;
    write(&p.join("identified.toml"), &id.scenario_toml)?;
    let mut csv = String::from(
        "t,vx_measured,vy_measured,omega_measured,vx_simulated,vy_simulated,omega_simulated\n",
    );
    for r in &id.validation {
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{}",
            r.t,
            r.measured[0],
            r.measured[1],
            r.measured[2],
            r.simulated[0],
            r.simulated[1],
            r.simulated[2]
        );
    }
    write(&p.join("validation.csv"), &csv)?;
    if plots && id.validation.len() > 1 {
        crate::plots::register_font().map_err(|e| Failure::Run(e.to_string()))?;
        crate::plots::guarded("validation", || {
            png_and_svg(p, "validation", (1200, 900), &Figure { id: &id })
        })
        .map_err(|e| Failure::Run(format!("{e:#}")))?;
    }
    dir.place(staging)?;
    out!("{}", summary(&id));
    outln!("-> {}", out.display());
    Ok(())
}

/// The text summary `identify` prints.
fn summary(id: &Identification) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "filter w^5/(s+w)^5, w = {} rad/s; {} rows ({} estimation, {} held out from t = {} s; {} saturated, {} gaps, {} excluded)",
        fixed(id.filter_bandwidth, 2),
        id.samples.rows,
        id.samples.estimation,
        id.samples.validation,
        fixed(id.samples.validation_start, 3),
        id.samples.saturated,
        id.samples.gaps,
        id.samples.excluded
    );
    let _ = writeln!(
        s,
        "{:<16} {:>14} {:>12} {:>30} {:>14}",
        "parameter", "estimate", "std error", "95 % interval", "robot file"
    );
    for e in &id.estimates {
        match (e.value, e.std_error, e.ci95) {
            (Some(v), Some(se), Some(ci)) => {
                let _ = writeln!(
                    s,
                    "{:<16} {:>14} {:>12} {:>30} {:>14}  {}",
                    e.name,
                    fixed(v, 6),
                    fixed(se, 6),
                    format!("[{}, {}]", fixed(ci[0], 6), fixed(ci[1], 6)),
                    fixed(e.robot_file, 6),
                    e.unit
                );
            }
            _ => {
                let _ = writeln!(s, "{:<16} {:>14}", e.name, "not identifiable");
            }
        }
    }
    for g in &id.groups {
        if let Some(r) = &g.reason {
            let _ = writeln!(s, "{}: not identifiable: {r}", g.name);
        }
    }
    for d in &id.table1 {
        let _ = writeln!(
            s,
            "{:<30} {} {} ({})",
            d.key,
            fixed(d.in_scenario, 6),
            d.unit,
            d.source
        );
    }
    let fit = id
        .fit_percent
        .iter()
        .zip(["V_x", "V_y", "theta'"])
        .map(|(f, n)| {
            format!(
                "{n} {}",
                f.map_or("-".into(), |f| format!("{} %", fixed(f, 2)))
            )
        })
        .collect::<Vec<_>>()
        .join(", ");
    let _ = writeln!(s, "held-out fit (NRMSE, as MATLAB compare): {fit}");
    if let Some(r) = &id.refined {
        let _ = writeln!(
            s,
            "output-error refinement ({} simulations, {}): weighted RMS error {} -> {}",
            r.evaluations,
            r.termination,
            fixed(r.rms_before, 6),
            fixed(r.rms_after, 6)
        );
        for e in &r.estimates {
            let _ = writeln!(
                s,
                "{:<16} {:>14} {:>12} {:>30}  (from {})",
                e.name,
                fixed(e.value, 6),
                fixed(e.std_error, 6),
                format!("[{}, {}]", fixed(e.ci95[0], 6), fixed(e.ci95[1], 6)),
                fixed(e.start, 6)
            );
        }
        let fit = |f: &[Option<f64>; 3]| {
            f.iter()
                .map(|f| f.map_or("-".into(), |f| format!("{} %", fixed(f, 2))))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let _ = writeln!(
            s,
            "held-out fit before and after: {} -> {}",
            fit(&r.fit_percent_before),
            fit(&r.fit_percent_after)
        );
    }
    s
}

struct Figure<'a> {
    id: &'a Identification,
}

impl Drawing for Figure<'_> {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, plotters::coord::Shift>,
    ) -> anyhow::Result<()> {
        root.fill(&WHITE).map_err(err)?;
        let panels = root.split_evenly((3, 1));
        let v = &self.id.validation;
        for (i, (name, unit)) in [("V_x", "m/s"), ("V_y", "m/s"), ("theta'", "rad/s")]
            .iter()
            .enumerate()
        {
            let fit = self.id.fit_percent[i].map_or("-".into(), |f| format!("{} %", fixed(f, 2)));
            let series: Vec<Series<'_>> = vec![
                (
                    "measured",
                    LIGHT[i],
                    v.iter().map(|r| (r.t, r.measured[i])).collect(),
                ),
                (
                    "simulated",
                    COLORS[i],
                    v.iter().map(|r| (r.t, r.simulated[i])).collect(),
                ),
            ];
            line_panel(
                &panels[i],
                &format!("Held-out {name}: measured and simulated (fit {fit})"),
                "t [s]",
                &format!("{name} [{unit}]"),
                &series,
                &[],
            )?;
        }
        root.present().map_err(err)
    }
}

/// `omnipbc excite`.
pub fn excite(
    file: &Path,
    out: &Path,
    force: bool,
    amplitude: f64,
    seed: u64,
    signal: Signal,
    simulate: bool,
) -> Result<(), Failure> {
    if !(amplitude > 0.0 && amplitude <= 1.0) {
        return Err(Failure::Input(format!(
            "--amplitude: found {amplitude}, expected a fraction 0 < f <= 1 of the voltage limit"
        )));
    }
    let s = load(file)?;
    let e = excite::design(
        &s,
        &Design {
            amplitude_fraction: amplitude,
            seed,
            signal,
        },
    );
    let log = if simulate {
        Some(excite::simulate(&s, &e).map_err(|m| {
            Failure::Run(format!(
                "{}: the simulated experiment failed {m}",
                quoted_path(file)
            ))
        })?)
    } else {
        None
    };
    let dir = OutDir::claim(out, force, Mode::Replace, &[file])?;
    let staging = dir.staging()?;
    let p = staging.path();
    let mut buf = Vec::new();
    e.write_csv(&mut buf)
        .map_err(|er| Failure::Run(format!("excitation.csv: {er}")))?;
    write(&p.join("excitation.csv"), &String::from_utf8_lossy(&buf))?;
    let json = serde_json::to_string_pretty(&e)
        .map_err(|er| Failure::Run(format!("experiment.json: {er}")))?;
    write(&p.join("experiment.json"), &(json + "\n"))?;
    if let Some(log) = &log {
        let mut buf = Vec::new();
        log.write_csv(&mut buf)
            .map_err(|er| Failure::Run(format!("log.csv: {er}")))?;
        write(&p.join("log.csv"), &String::from_utf8_lossy(&buf))?;
    }
    dir.place(staging)?;
    let signal_text = match (e.period, e.band) {
        (Some(p), Some(b)) => format!(
            "{} of period {} s (x{}), band {} to {} Hz, ",
            if signal == Signal::Prbs {
                "PRBS"
            } else {
                "multisine"
            },
            fixed(p, 2),
            excite::REPEATS,
            fixed(b[0], 3),
            fixed(b[1], 2)
        ),
        _ => String::new(),
    };
    outln!(
        "{}: {signal_text}excitation of {} s at {} s samples, wheel voltages up to {} V ({} % of {} V); validation from t = {} s (identify --holdout {}){} -> {}",
        quoted_path(file),
        fixed(e.duration, 2),
        e.sample_time,
        fixed(e.amplitude, 2),
        fixed(100.0 * amplitude, 0),
        e.voltage_limit,
        fixed(e.validation_start, 2),
        fixed(e.holdout, 4),
        if log.is_some() { "; simulated log in log.csv" } else { "" },
        out.display()
    );
    Ok(())
}
