//! `omnipbc tune FILE --out DIR`: the command line over [`omnipbc_sim::tune`] (docs/tune.md),
//! with a progress bar, the tuned scenario, the cost history, the before/after comparison
//! and the tuned gains' closed-loop poles.

use crate::{compare, plots, Failure};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use omnipbc_sim::analysis::{settling_time, AXES};
use omnipbc_sim::compare::rows;
use omnipbc_sim::report::{self, Run};
use omnipbc_sim::scenario::checks::linear_equivalent;
use omnipbc_sim::text::quoted_path;
use omnipbc_sim::tune::{self, Evaluation, Options, Outcome, TuneError, Tuner};
use serde_json::json;
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};

fn failure(e: TuneError) -> Failure {
    match e {
        TuneError::Io { .. }
        | TuneError::Optimiser(_)
        | TuneError::File {
            source: omnipbc_sim::sweep::SweepError::Io { .. },
        } => Failure::Run(e.to_string()),
        TuneError::DifferentTune { .. } => {
            Failure::Input(format!("{e} (pass --force to start over)"))
        }
        _ => Failure::Input(e.to_string()),
    }
}

/// `omnipbc tune`.
pub fn tune(file: &Path, out: &Path, force: bool, plot: bool) -> Result<(), Failure> {
    let name = quoted_path(file);
    let text = fs::read_to_string(file).map_err(|e| {
        Failure::Input(format!(
            "{name}: found a file that cannot be read ({e}), expected a readable scenario file"
        ))
    })?;
    let tuner = Tuner::new(&text, &name).map_err(failure)?;
    let claim = crate::outdir::OutDir::claim(
        out,
        force,
        crate::outdir::Mode::Resume {
            resume_file: tune::TUNE_FILE,
        },
        &[file],
    )?;
    let dir = claim.in_place()?;
    let budget = tuner.table.budget as u64;
    let bar = ProgressBar::with_draw_target(Some(budget), ProgressDrawTarget::stderr());
    if let Ok(style) = ProgressStyle::with_template(
        "{bar:40} {pos}/{len} evaluations  best {msg}  {elapsed} elapsed",
    ) {
        bar.set_style(style);
    }
    let on_eval = |k: usize, best: f64| {
        bar.set_position(k as u64 + 1);
        bar.set_message(format!("{best:.6e}"));
    };
    let outcome = tune::execute(
        &tuner,
        dir,
        &Options {
            on_eval: &on_eval,
            stop_after: None,
            restart: force,
        },
    )
    .map_err(failure)?;
    bar.finish_and_clear();
    write_results(&tuner, &outcome, dir, plot).map_err(Failure::Run)?;
    let best = &outcome.evals[outcome.best];
    let before = before(&tuner, &outcome).map_err(failure)?;
    eprintln!(
        "{}: {} evaluations ({} resumed), objective {:.4e} -> {:.4e}, peak command {:.2} V -> {:.2} V{} -> {}",
        tuner.file,
        outcome.evals.len(),
        outcome.resumed,
        before.objective,
        best.objective,
        before.peak_command_v,
        best.peak_command_v,
        if best.violation > 0.0 {
            format!(", INFEASIBLE (violation {:.3e})", best.violation)
        } else {
            String::new()
        },
        dir.display()
    );
    Ok(())
}

/// The evaluation of the scenario's own gains (the journal's, else evaluated now).
fn before(tuner: &Tuner, o: &Outcome) -> Result<Evaluation, TuneError> {
    let s = tuner.start();
    match o.evals.iter().find(|e| e.point == s) {
        Some(e) => Ok(e.clone()),
        None => tuner.evaluate(&s),
    }
}

fn w(path: &Path, text: &str) -> Result<(), String> {
    fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))
}

fn write_results(tuner: &Tuner, o: &Outcome, dir: &Path, plot: bool) -> Result<(), String> {
    let best = &o.evals[o.best];
    let before = before(tuner, o).map_err(|e| e.to_string())?;
    // The cost history.
    let mut h = String::from("eval,");
    let labels: Vec<String> = tuner.table.gains.iter().map(|g| g.label()).collect();
    let _ = writeln!(
        h,
        "{},objective,violation,merit,best_merit",
        labels.join(",")
    );
    let mut running = f64::INFINITY;
    for (k, e) in o.evals.iter().enumerate() {
        running = running.min(e.merit);
        let g: Vec<String> = e.gains.iter().map(f64::to_string).collect();
        let _ = writeln!(
            h,
            "{k},{},{},{},{},{running}",
            g.join(","),
            e.objective,
            e.violation,
            e.merit
        );
    }
    w(&dir.join("history.csv"), &h)?;
    // The tuned scenario.
    let tuned = tune::tuned_text(&tuner.text, &tuner.table.gains, &best.gains)?;
    w(&dir.join("tuned.toml"), &tuned)?;
    // Before and after, on the scenario as written and on the tuned gains' worst plant.
    let plants = [("nominal", 0usize), ("worst", best.worst_plant)];
    let mut csv = String::from("plant,gains,start,end,max_translation_error_m,rms_translation_error_m,max_heading_error_rad,rms_heading_error_rad,max_abs_voltage_v,control_effort_v2s,voltage_ripple_v\n");
    let mut runs: Vec<(&str, Run, Run)> = Vec::new();
    for (plant, i) in plants {
        let mut pair = Vec::new();
        for (label, gains) in [("before", &before.gains), ("after", &best.gains)] {
            let s = tuner.scenario(gains, i).map_err(|e| e.to_string())?;
            let run = report::run(&s);
            for r in rows(&run.metrics()) {
                let _ = writeln!(
                    csv,
                    "{plant},{label},{},{},{},{},{},{},{},{},{}",
                    r.start,
                    r.end,
                    r.max_translation_error_m,
                    r.rms_translation_error_m,
                    r.max_heading_error_rad,
                    r.rms_heading_error_rad,
                    r.max_abs_voltage_v,
                    r.control_effort_v2s,
                    r.voltage_ripple_v
                );
            }
            pair.push(run);
        }
        let after = pair.pop().ok_or("no run")?;
        let bef = pair.pop().ok_or("no run")?;
        runs.push((plant, bef, after));
    }
    w(&dir.join("comparison.csv"), &csv)?;
    // The tuned gains' closed-loop poles (the nominal linear equivalent).
    let s = tuner.scenario(&best.gains, 0).map_err(|e| e.to_string())?;
    let poles = match linear_equivalent(&s, &s.model) {
        Ok(le) => {
            let p = le.poles();
            json!({
                "equation": le.equation,
                "axes": AXES.iter().zip(p.iter()).map(|(a, p)| json!({
                    "axis": a,
                    "slow": [p.slow.re, p.slow.im],
                    "fast": [p.fast.re, p.fast.im],
                    "damping_ratio": p.damping_ratio,
                    "natural_frequency_rad_s": p.natural_frequency,
                    "settling_time_s": settling_time(p),
                })).collect::<Vec<_>>(),
            })
        }
        Err(n) => json!({ "none": n.reason }),
    };
    let eval_doc = |e: &Evaluation| {
        json!({
            "gains": tuner.table.gains.iter().zip(&e.gains).map(|(g, x)| json!({
                "key": g.label(), "value": x })).collect::<Vec<_>>(),
            "objective": e.objective,
            "worst_plant": e.worst_plant,
            "peak_command_v": e.peak_command_v,
            "damping_ratio": e.damping_ratio,
            "settling_time_s": e.settling_time_s,
            "violation": e.violation,
            "feasible": e.violation == 0.0,
        })
    };
    let doc = json!({
        "scenario": tuner.file,
        "evaluations": o.evals.len(),
        "budget": tuner.table.budget,
        "plants": tuner.plants().iter().map(|p| p.iter().map(|(k, v)| json!({ "key": k, "value": v })).collect::<Vec<_>>()).collect::<Vec<_>>(),
        "before": eval_doc(&before),
        "after": eval_doc(best),
        "after_eval": o.best,
        "poles": poles,
    });
    let json = serde_json::to_string_pretty(&doc).map_err(|e| e.to_string())?;
    w(&dir.join("result.json"), &(json + "\n"))?;
    if plot {
        for (plant, bef, after) in &runs {
            let sub = dir.join(plant);
            fs::create_dir_all(&sub).map_err(|e| format!("{}: {e}", sub.display()))?;
            compare::write_overlays(&sub, &[bef, after], &["before", "after"])
                .map_err(|e| format!("{e:#}"))?;
        }
        history_plot(dir, o).map_err(|e| format!("{e:#}"))?;
    }
    Ok(())
}

struct History<'a>(&'a Outcome);

impl plots::Drawing for History<'_> {
    fn draw<DB: plotters::prelude::DrawingBackend>(
        &self,
        root: &plotters::prelude::DrawingArea<DB, plotters::coord::Shift>,
    ) -> anyhow::Result<()> {
        use plotters::prelude::*;
        root.fill(&WHITE).map_err(plots::err)?;
        let feasible: Vec<(f64, f64)> = self
            .0
            .evals
            .iter()
            .enumerate()
            .filter(|(_, e)| e.violation == 0.0)
            .map(|(k, e)| (k as f64, e.objective))
            .collect();
        let mut best = Vec::new();
        let mut running = f64::INFINITY;
        for (k, e) in self.0.evals.iter().enumerate() {
            if e.violation == 0.0 {
                running = running.min(e.objective);
            }
            if running.is_finite() {
                best.push((k as f64, running));
            }
        }
        plots::line_panel(
            root,
            "cost history (feasible evaluations)",
            "evaluation",
            "objective over the set",
            &[
                ("evaluated", plots::COLORS[0], feasible),
                ("best so far", plots::COLORS[1], best),
            ],
            &[],
        )
    }
}

fn history_plot(dir: &Path, o: &Outcome) -> anyhow::Result<()> {
    plots::guarded("the cost history", || {
        plots::register_font()?;
        plots::png_and_svg(dir, "history", (1000, 600), &History(o))
    })
}

/// The arguments of `omnipbc tune`.
#[derive(clap::Args)]
pub struct TuneCli {
    /// The scenario file (TOML) with a [tune] table.
    pub file: PathBuf,
    /// The tune directory (created; resumed if it holds the same tune).
    #[arg(long)]
    pub out: PathBuf,
    /// Discard an earlier tune in DIR (only an earlier omnipbc output) and start over.
    #[arg(long)]
    pub force: bool,
    /// Write the tables without the plots.
    #[arg(long)]
    pub no_plots: bool,
}
