//! `omnipbc compare FILE --controllers a,b,c --out DIR`: one scenario under several
//! controllers. Writes `comparison.md`, `comparison.csv`, `comparison.json`, overlay plots
//! `errors` and `voltages` (PNG and SVG), and each run's `timeseries.csv` and `metrics.json`
//! under `DIR/<kind>/`; atomically, like `run`.

use crate::out::{load, write_files};
use crate::outdir::OutDir;
use crate::plots::{self, line_panel, Series};
use crate::Failure;
use anyhow::Result;
use omnipbc_core::Model;
use omnipbc_sim::compare::{self, CompareRow, GainSource, RIPPLE_CUTOFF_HZ};
use omnipbc_sim::metrics::tracking_error;
use omnipbc_sim::report::Run;
use omnipbc_sim::scenario::{ControllerSpec, Descriptor, RawGains};
use omnipbc_sim::sim::Record;
use omnipbc_sim::summary::RunSummary;
use omnipbc_sim::text::quoted_path;
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::Serialize;
use std::fmt::Write as _;
use std::fs;
use std::path::Path;

const PALETTE: [RGBColor; 7] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(140, 86, 75),
    RGBColor(23, 190, 207),
];

/// Parses `--controllers`: known kinds, each once.
pub fn parse_controllers(list: &str) -> Result<Vec<&'static Descriptor>, Failure> {
    let mut kinds: Vec<&'static Descriptor> = Vec::new();
    for name in list.split(',').map(str::trim) {
        let k = Descriptor::find(name).ok_or_else(|| {
            Failure::Input(format!(
                "--controllers: found \"{name}\", expected a comma-separated list of {}",
                Descriptor::expected_list()
            ))
        })?;
        if kinds.iter().any(|d| d.name == k.name) {
            return Err(Failure::Input(format!(
                "--controllers: found \"{name}\" twice, expected each kind once"
            )));
        }
        kinds.push(k);
    }
    Ok(kinds)
}

#[derive(Serialize)]
struct GainsDoc {
    controller: &'static str,
    source: GainSource,
    /// Every gain key, with the value the law runs with; `null` for keys the kind does not
    /// take.
    #[serde(flatten)]
    gains: RawGains,
    complete: bool,
    failure: Option<String>,
}

#[derive(Serialize)]
struct CompareDoc<'a> {
    scenario: &'a str,
    sample_time_s: f64,
    ripple_filter: String,
    control_effort: &'static str,
    sensor_pose_noise: [f64; 3],
    sensor_velocity_noise: [f64; 3],
    sensor_seed: u64,
    controllers: Vec<GainsDoc>,
    rows: Vec<CompareRow>,
}

fn ripple_filter() -> String {
    format!(
        "first-order high-pass, y_k = a (y_(k-1) + u_k - u_(k-1)), a = tau / (tau + T_s), tau = 1 / (2 pi {RIPPLE_CUTOFF_HZ} Hz), y_0 = 0, applied from t = 0; ripple = RMS over the window's samples and the three wheels"
    )
}

fn gains_doc(
    spec: &ControllerSpec,
    source: GainSource,
    model: &Model<f64>,
    summary: &RunSummary,
) -> GainsDoc {
    GainsDoc {
        controller: spec.law.name(),
        source,
        gains: spec.law.spec().values(model),
        complete: summary.complete,
        failure: summary
            .failure
            .as_ref()
            .map(|f| format!("t = {} s: {}", f.t, f.cause)),
    }
}

fn markdown(doc: &CompareDoc<'_>) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Comparison: {}\n",
        omnipbc_sim::text::quoted(doc.scenario)
    );
    let _ = writeln!(
        s,
        "Sample time {} s. Sensor noise (1 sigma): pose {:?}, velocity {:?}, seed {}.\n",
        doc.sample_time_s, doc.sensor_pose_noise, doc.sensor_velocity_noise, doc.sensor_seed
    );
    let _ = writeln!(s, "Voltage ripple: {}.\n", doc.ripple_filter);
    let _ = writeln!(s, "Control effort: {}.\n", doc.control_effort);
    let _ = writeln!(
        s,
        "| window [s] | controller | max e_xy [mm] | RMS e_xy [mm] | max e_theta [mrad] | RMS e_theta [mrad] | peak \\|u\\| [V] | effort [V^2 s] | ripple [V] |"
    );
    let _ = writeln!(s, "| --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    for r in &doc.rows {
        let _ = writeln!(
            s,
            "| {}-{} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.2} | {:.1} | {:.4} |",
            r.start,
            r.end,
            r.controller,
            1e3 * r.max_translation_error_m,
            1e3 * r.rms_translation_error_m,
            1e3 * r.max_heading_error_rad,
            1e3 * r.rms_heading_error_rad,
            r.max_abs_voltage_v,
            r.control_effort_v2s,
            r.voltage_ripple_v
        );
    }
    let _ = writeln!(s, "\n## Gains\n");
    for g in &doc.controllers {
        let source = match g.source {
            GainSource::CompareTable => "[compare] table",
            GainSource::MatchedDefault => "matched default",
        };
        let gains: Vec<String> = g
            .gains
            .written()
            .iter()
            .map(|(k, v)| format!("{k} = {v}"))
            .collect();
        let _ = write!(s, "- `{}` ({source}): {}", g.controller, gains.join(", "));
        if let Some(f) = &g.failure {
            let _ = write!(s, " -- FAILED at {f}");
        }
        let _ = writeln!(s);
    }
    s
}

fn write_csv(path: &Path, rows: &[CompareRow]) -> Result<(), String> {
    let f = fs::File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut w = csv::Writer::from_writer(std::io::BufWriter::new(f));
    for r in rows {
        w.serialize(r)
            .map_err(|e| format!("{}: {e}", path.display()))?;
    }
    w.flush().map_err(|e| format!("{}: {e}", path.display()))
}

fn overlay<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    runs: &[&Run],
    labels: &[&str],
    voltages: bool,
) -> Result<()> {
    root.fill(&WHITE).map_err(plots::err)?;
    let panels = root.split_evenly((2, 1));
    // One series per run: y = f(run index, record index, record).
    let series = |f: &dyn Fn(usize, usize, &Record) -> f64| -> Vec<Series<'_>> {
        runs.iter()
            .enumerate()
            .map(|(i, r)| {
                let pts = r
                    .records
                    .iter()
                    .enumerate()
                    .map(|(k, x)| (x.t, f(i, k, x)))
                    .collect();
                (labels[i], PALETTE[i % PALETTE.len()], pts)
            })
            .collect()
    };
    let (top, bottom) = if voltages {
        let hp: Vec<_> = runs
            .iter()
            .map(|r| compare::high_pass(&r.records, RIPPLE_CUTOFF_HZ))
            .collect();
        (series(&|_, _, x| x.u.x), series(&|i, k, _| hp[i][k].x))
    } else {
        (
            series(&|_, _, x| 1e3 * compare::translation_error(x)),
            series(&|_, _, x| 1e3 * tracking_error(x).z),
        )
    };
    let marks: Vec<f64> = runs
        .first()
        .map(|r| {
            r.scenario
                .windows
                .iter()
                .flat_map(|w| [w[0], w[1]])
                .collect()
        })
        .unwrap_or_default();
    if voltages {
        line_panel(
            &panels[0],
            "Wheel 1 voltage (applied)",
            "t [s]",
            "u1 [V]",
            &top,
            &marks,
        )?;
        line_panel(
            &panels[1],
            &format!("Wheel 1 voltage, high-passed at {RIPPLE_CUTOFF_HZ} Hz (ripple)"),
            "t [s]",
            "u1 high-pass [V]",
            &bottom,
            &marks,
        )
    } else {
        line_panel(
            &panels[0],
            "Translation error |e_xy|",
            "t [s]",
            "|e_xy| [mm]",
            &top,
            &marks,
        )?;
        line_panel(
            &panels[1],
            "Heading error",
            "t [s]",
            "e_theta [mrad]",
            &bottom,
            &marks,
        )
    }
}

struct Overlay<'a> {
    runs: &'a [&'a Run],
    labels: &'a [&'a str],
    voltages: bool,
}

impl plots::Drawing for Overlay<'_> {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, plotters::coord::Shift>,
    ) -> Result<()> {
        overlay(root, self.runs, self.labels, self.voltages)
    }
}

fn write_plots(dir: &Path, runs: &[&Run]) -> Result<()> {
    let labels: Vec<&str> = runs
        .iter()
        .map(|r| r.scenario.controller.law.name())
        .collect();
    write_overlays(dir, runs, &labels)
}

/// `errors` and `voltages` (PNG and SVG) in `dir`: one series per run, named by `labels`.
pub(crate) fn write_overlays(dir: &Path, runs: &[&Run], labels: &[&str]) -> Result<()> {
    crate::plots::guarded("the comparison", || {
        plots::register_font()?;
        // Two figures, two files each: the four drawings on the two cores.
        let files = [("errors", false), ("voltages", true)]
            .map(|f| [(f, plots::Format::Png), (f, plots::Format::Svg)]);
        plots::each_on_cores(files.as_flattened(), |&((name, voltages), format)| {
            let fig = Overlay {
                runs,
                labels,
                voltages,
            };
            plots::draw_file(dir, name, (1000, 800), &fig, format)
        })
    })
}

fn write_all(
    dir: &Path,
    doc: &CompareDoc<'_>,
    done: &[(Run, RunSummary)],
    plot: bool,
) -> Result<(), String> {
    fs::write(dir.join("comparison.md"), markdown(doc))
        .map_err(|e| format!("comparison.md: {e}"))?;
    write_csv(&dir.join("comparison.csv"), &doc.rows)?;
    let json = serde_json::to_string_pretty(doc).map_err(|e| format!("comparison.json: {e}"))?;
    fs::write(dir.join("comparison.json"), json + "\n")
        .map_err(|e| format!("comparison.json: {e}"))?;
    for (run, summary) in done {
        let sub = dir.join(summary.controller);
        fs::create_dir(&sub).map_err(|e| format!("{}: {e}", sub.display()))?;
        write_files(&sub, run, summary, false)?;
    }
    let runs: Vec<&Run> = done.iter().map(|(run, _)| run).collect();
    if plot {
        write_plots(dir, &runs).map_err(|e| format!("{e:#}"))?;
    }
    crate::report_html::write_compare(dir, &runs, &doc.rows, plot)
        .map_err(|e| format!("report.html: {e}"))
}

pub fn compare(
    file: &Path,
    controllers: &str,
    out: &Path,
    force: bool,
    plot: bool,
) -> Result<(), Failure> {
    let scenario = load(file)?;
    let kinds = parse_controllers(controllers)?;
    let dir = OutDir::claim(out, force, crate::outdir::Mode::Replace, &[file])?;
    let model = scenario.model;
    let (compared, rows) = compare::run_all(&scenario, &kinds);
    let mut done = Vec::new();
    let mut gains = Vec::new();
    for c in compared {
        gains.push(gains_doc(&c.spec, c.source, &model, &c.summary));
        done.push((c.run, c.summary));
    }
    let doc = CompareDoc {
        scenario: &scenario.name,
        sample_time_s: scenario.controller.timing.sample_time(),
        ripple_filter: ripple_filter(),
        control_effort: "integral of u^T u dt over the window, u held between samples",
        sensor_pose_noise: scenario.sensor.pose_noise,
        sensor_velocity_noise: scenario.sensor.velocity_noise,
        sensor_seed: scenario.sensor.seed,
        controllers: gains,
        rows,
    };
    let staging = dir.staging()?;
    if let Err(e) = write_all(staging.path(), &doc, &done, plot) {
        return Err(Failure::Run(format!("writing the results failed: {e}")));
    }
    let failed: Vec<String> = doc
        .controllers
        .iter()
        .filter_map(|g| g.failure.as_ref().map(|f| format!("{}: {f}", g.controller)))
        .collect();
    if failed.is_empty() {
        dir.place(staging)?;
        if let Some(note) = dir.stale_partial() {
            eprintln!("{note}");
        }
        out!("{}", markdown(&doc));
        outln!("-> {}", quoted_path(out));
        Ok(())
    } else {
        let note = format!(
            "PARTIAL RESULTS: in the comparison of {}, these runs stopped early:\n{}\n",
            quoted_path(file),
            failed.join("\n")
        );
        let _ = fs::write(staging.path().join("PARTIAL.txt"), &note);
        let kept = dir.place_partial(staging);
        Err(Failure::Run(format!(
            "{}: {}; {}",
            quoted_path(file),
            failed.join("; "),
            match kept {
                Ok(p) => format!("the results are in {} (marked partial)", quoted_path(&p)),
                Err(e) => format!("the partial results could not be kept: {e}"),
            }
        )))
    }
}
