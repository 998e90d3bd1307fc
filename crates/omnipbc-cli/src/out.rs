//! `omnipbc run`: outputs written into a staging directory and placed at the end, under the
//! output-directory policy of [`crate::outdir`].

use crate::outdir::OutDir;
use crate::{run_plots, Failure};
use omnipbc_sim::report::{self, Run};
use omnipbc_sim::scenario::Scenario;
use omnipbc_sim::summary::RunSummary;
use omnipbc_sim::text::{quoted, quoted_path};
use std::fs;
use std::path::Path;

/// Loads a scenario, printing its warnings; an invalid one is an input failure.
pub fn load(file: &Path) -> Result<Scenario, Failure> {
    let (s, warnings) = Scenario::load(file).map_err(|e| Failure::Input(e.to_string()))?;
    for w in warnings {
        eprintln!("warning: {}: {w}", file.display());
    }
    Ok(s)
}

pub(crate) fn write_files(
    dir: &Path,
    run: &Run,
    summary: &RunSummary,
    plot: bool,
) -> Result<(), String> {
    write_timeseries(dir, run)?;
    write_files_with(dir, run, summary, plot)
}

/// Writes `timeseries.csv` into `dir`, formatted as it is written ([`Run::write_timeseries`]).
fn write_timeseries(dir: &Path, run: &Run) -> Result<(), String> {
    let csv_path = dir.join("timeseries.csv");
    fs::File::create(&csv_path)
        .and_then(|f| run.write_timeseries(f))
        .map_err(|e| format!("{}: {e}", csv_path.display()))
}

/// Writes `metrics.json` and the plots: the file on a second thread while the plots are
/// drawn (their six figures themselves on the two cores, [`run_plots::write_all`]).
fn write_files_with(dir: &Path, run: &Run, summary: &RunSummary, plot: bool) -> Result<(), String> {
    let files = || -> Result<(), String> {
        let json_path = dir.join("metrics.json");
        let doc = omnipbc_sim::summary::metrics_json(summary)
            .map_err(|e| format!("metrics.json: {e}"))?;
        fs::write(&json_path, doc).map_err(|e| format!("{}: {e}", json_path.display()))
    };
    let plots = || -> Result<(), String> {
        if !plot {
            return Ok(());
        }
        if let Err(e) = run_plots::write_all(dir, run) {
            if run.failure.is_none() {
                return Err(format!("{e:#}"));
            }
            // A partial run keeps its data even when its (often extreme) values cannot be
            // plotted; PARTIAL.txt says so.
            let _ = fs::write(dir.join("PLOTS-MISSING.txt"), format!("{e:#}\n"));
        }
        Ok(())
    };
    let (a, b) = both(files, plots);
    a.and(b)
}

/// `a` on a second thread while `b` runs on this one (a scoped thread: nothing spins
/// while waiting, as an idle thread pool would on a loaded machine).
fn both<A: Send, B>(a: impl FnOnce() -> A + Send, b: impl FnOnce() -> B) -> (A, B) {
    std::thread::scope(|scope| {
        let ha = scope.spawn(a);
        let rb = b();
        (
            ha.join().unwrap_or_else(|p| std::panic::resume_unwind(p)),
            rb,
        )
    })
}

pub fn run(file: &Path, out: &Path, force: bool, plot: bool, mcap: bool) -> Result<(), Failure> {
    let scenario = load(file)?;
    let dir = OutDir::claim(out, force, crate::outdir::Mode::Replace, &[file])?;
    let run = report::run(&scenario);
    let staging = dir.staging()?;
    // The checks, and timeseries.csv's hundred thousand numbers, on the two cores at once;
    // whichever of the two ends first then forms report.html's data (which needs neither).
    let page_data = std::sync::OnceLock::new();
    let page_json = || page_data.get_or_init(|| crate::report_html::run_data(&run));
    let (summary, csv) = both(
        || {
            let summary = run.metrics();
            page_json();
            summary
        },
        || {
            let csv = write_timeseries(staging.path(), &run);
            page_json();
            csv
        },
    );
    if let Some(st) = summary.stability.filter(|st| !st.identity_holds) {
        eprintln!(
            "note: {}: the eq. (12) residual |dV/dt + e'^T (D + K_d) e'| exceeds round-off: max {:.3e}, relative {:.3e} > {:.0e} (the plant differs from the controller's model, or the voltage limit acted)",
            quoted_path(file),
            st.rate_residual_max_abs,
            st.rate_residual_relative,
            omnipbc_sim::metrics::ROUND_OFF_RELATIVE
        );
    }
    if let Some(p) = summary.passivity.filter(|p| !p.inequality_holds) {
        eprintln!(
            "note: {}: the passivity inequality of eq. (9) fails: the storage rose {:.3e} J above the supplied energy (at t = {:.3} s; tolerance {:.3e} J): the plant has an energy source",
            quoted_path(file),
            -p.min_margin,
            p.min_margin_t,
            p.inequality_tolerance
        );
    }
    let written = csv.and_then(|()| {
        let sp = staging.path();
        // metrics.json (and the plots) beside report.html and run.mcap, on the two cores.
        let (files, page) = both(
            || write_files_with(sp, &run, &summary, plot),
            || -> Result<(), String> {
                crate::report_html::write_run(sp, &run, &summary, plot, page_json())
                    .map_err(|e| format!("{}: {e}", sp.join("report.html").display()))?;
                if mcap {
                    crate::mcap_out::write(&sp.join("run.mcap"), &run)?;
                }
                Ok(())
            },
        );
        files.and(page)
    });
    if let Err(e) = written {
        return Err(Failure::Run(format!("writing the results failed: {e}")));
    }
    match &run.failure {
        None => {
            dir.place(staging)?;
            if let Some(note) = dir.stale_partial() {
                eprintln!("{note}");
            }
            let m = &summary;
            outln!(
                "{}: {} samples, max translation error {:.3e} m, max heading error {:.3e} rad, max |u| {:.2} V -> {}",
                quoted(&scenario.name),
                run.records.len(),
                m.whole.max_translation_error_m,
                m.whole.max_heading_error_rad,
                m.whole.max_abs_voltage_v,
                quoted_path(out)
            );
            Ok(())
        }
        Some(f) => {
            let note = format!(
                "PARTIAL RESULTS: the run of {} stopped at t = {} s of {} s.\nCause: {}\n",
                quoted_path(file),
                f.t,
                scenario.duration,
                f.cause
            );
            let _ = fs::write(staging.path().join("PARTIAL.txt"), &note);
            let kept = dir.place_partial(staging);
            Err(Failure::Run(format!(
                "{}: the run failed at t = {} s: {}; {}",
                quoted_path(file),
                f.t,
                f.cause,
                match kept {
                    Ok(p) => format!(
                        "the results up to then are in {} (marked partial)",
                        quoted_path(&p)
                    ),
                    Err(e) => format!("the partial results could not be kept: {e}"),
                }
            )))
        }
    }
}
