//! `omnipbc`: the command line over omnipbc-core and omnipbc-sim. No physics here: it parses
//! arguments, loads scenarios, calls the simulator and writes files.

/// `print!` to standard output through [`stdout_write`]: a closed pipe (`omnipbc model FILE |
/// head`) ends the process quietly instead of panicking as `print!` does.
macro_rules! out {
    ($($arg:tt)*) => { $crate::stdout_write(format_args!($($arg)*), false) };
}

/// `println!` through [`stdout_write`] (see [`out!`]).
macro_rules! outln {
    ($($arg:tt)*) => { $crate::stdout_write(format_args!($($arg)*), true) };
}

mod analyze_cmd;
mod compare;
mod energy_plot;
mod export_c;
mod identify_cmd;
mod mcap_out;
mod model_cmd;
mod out;
mod outdir;
mod plots;
mod ranges;
mod report_html;
mod run_plots;
mod sweep_cmd;
mod sweep_plots;
mod sweep_summary;
mod tune_cmd;

use clap::{Parser, Subcommand};

/// Writes `args` (and a newline) to standard output. Every output directory is complete by
/// the time a command prints, so when the reader has gone (a closed pipe) the process ends
/// here with status 0, as `head` expects of the command before it; another write error is
/// reported and ends it with status 1.
pub(crate) fn stdout_write(args: std::fmt::Arguments<'_>, newline: bool) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    let written = out
        .write_fmt(args)
        .and_then(|()| {
            if newline {
                out.write_all(b"\n")
            } else {
                Ok(())
            }
        })
        .and_then(|()| out.flush());
    match written {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => std::process::exit(0),
        Err(e) => {
            eprintln!("error: writing to standard output: {e}");
            std::process::exit(1)
        }
    }
}
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "omnipbc",
    version,
    about = "Passivity-based control of an omnidirectional mobile robot (Ren, Sun, Ma): model, simulation, analysis"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate a scenario; write timeseries.csv, metrics.json, plots and report.html into DIR.
    Run {
        /// The scenario file (TOML).
        file: PathBuf,
        /// The output directory (created; must not exist or be empty unless --force).
        #[arg(long)]
        out: PathBuf,
        /// Replace an existing non-empty output directory (only an earlier omnipbc output).
        #[arg(long)]
        force: bool,
        /// Skip the plots (CSV and JSON only).
        #[arg(long)]
        no_plots: bool,
        /// Also write run.mcap, the run for Foxglove (docs/report.md).
        #[arg(long)]
        mcap: bool,
    },
    /// Run one scenario under several controllers (gains matched, or from [compare.<kind>]
    /// tables); write a table (Markdown, CSV, JSON) and overlay plots into DIR.
    Compare {
        /// The scenario file (TOML).
        file: PathBuf,
        /// Comma-separated controller kinds.
        #[arg(long, default_value_t = omnipbc_sim::compare::default_controllers())]
        controllers: String,
        /// The output directory (created; must not exist or be empty unless --force).
        #[arg(long)]
        out: PathBuf,
        /// Replace an existing non-empty output directory (only an earlier omnipbc output).
        #[arg(long)]
        force: bool,
        /// Skip the plots.
        #[arg(long)]
        no_plots: bool,
    },
    /// Print the derived model of the scenario's robot and its closed-loop poles.
    Model {
        /// The scenario file (TOML).
        file: PathBuf,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
        /// Design target: damping ratio per axis (default 1, critical damping).
        #[arg(long, conflicts_with = "target_settling_time")]
        target_damping_ratio: Option<f64>,
        /// Design target: 2 % settling time per axis, s.
        #[arg(long)]
        target_settling_time: Option<f64>,
    },
    /// Analyses of the scenario's robot (docs/analysis.md).
    Analyze {
        #[command(subcommand)]
        what: analyze_cmd::Analyze,
    },
    /// Runs of a scenario over a grid (--set) or a Latin hypercube (--sample) of numeric keys;
    /// one CSV row per run, resumable, shardable (docs/analysis.md).
    Sweep(sweep_cmd::SweepCli),
    /// Chooses the controller's gains by the scenario's [tune] table: the worst case (or a
    /// quantile) of a weighted error over a set of plants, under the voltage limit; resumable
    /// (docs/tune.md).
    Tune(tune_cmd::TuneCli),
    /// Merges the finished shards of one sweep into DIR (rows equal to the unsharded sweep).
    SweepMerge {
        /// The shard directories (each with spec.json and results.csv).
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// The output directory (created; must not exist or be empty unless --force).
        #[arg(long)]
        out: PathBuf,
        /// Replace an existing non-empty output directory (only an earlier omnipbc output).
        #[arg(long)]
        force: bool,
        #[arg(long)]
        no_plots: bool,
    },
    /// Write the scenario's passivity controller (eq. 11) as portable C99 (header and source,
    /// the robot's constants folded in) into DIR (docs/embedded.md).
    ExportC {
        /// The scenario file (TOML).
        file: PathBuf,
        /// The output directory (created; must not exist or be empty unless --force).
        #[arg(long)]
        out: PathBuf,
        /// Replace an existing non-empty output directory (only an earlier omnipbc output).
        #[arg(long)]
        force: bool,
        /// `float` arithmetic (the default: single-precision FPUs such as the Cortex-M4F).
        #[arg(long, conflicts_with = "double")]
        float: bool,
        /// `double` arithmetic.
        #[arg(long)]
        double: bool,
    },
    /// Identify the model of eq. (5) (M11 = M22, D11 = D22, M33, D33) from a log (CSV: t,
    /// u1..u3 and x, y, theta or phi1..phi3); write the estimates with 95 % intervals, the
    /// held-out fit, a plot and the identified scenario into DIR (docs/identify.md).
    Identify {
        /// The log (CSV, SI units).
        log: PathBuf,
        /// The robot's scenario file (TOML): its [robot] supplies mass, wheel radius, contact
        /// radii, torque constant, back-EMF, resistance, gear ratio and the voltage limit.
        #[arg(long)]
        robot: PathBuf,
        /// The output directory (created; must not exist or be empty unless --force).
        #[arg(long)]
        out: PathBuf,
        /// Replace an existing non-empty output directory (only an earlier omnipbc output).
        #[arg(long)]
        force: bool,
        /// The fraction of the log, at its end, held out for validation.
        #[arg(long, default_value_t = 0.3)]
        holdout: f64,
        /// The state-variable filter's bandwidth, rad/s (default: twice the robot file's
        /// fastest pole D/M, at most half the Nyquist frequency).
        #[arg(long)]
        filter_bandwidth: Option<f64>,
        /// Also estimate a Coulomb voltage kS per wheel (as SysId's kS).
        #[arg(long)]
        coulomb: bool,
        /// Report the estimates without subtracting the estimator's own bias (measured on the
        /// identified model's noise-free simulated log).
        #[arg(long)]
        no_bias_correction: bool,
        /// Accept a log that identifies translation or rotation only; the other keeps the
        /// robot file's values (without it, such a log is an error).
        #[arg(long)]
        partial: bool,
        /// Refine the estimates by output error (simulate the model over the log's voltages and
        /// minimise the velocity error by Levenberg-Marquardt); reported in identified.json.
        #[arg(long)]
        refine: bool,
        /// The heading that turns a logged pose's increments into the body frame: `previous`
        /// inverts Euler odometry exactly, `midpoint` suits a pose sampled from the true path
        /// (motion capture). Default: `previous` when the robot file's [measurement] kind is
        /// "odometry", else `midpoint`.
        #[arg(long, value_parser = ["previous", "midpoint"])]
        pose_heading: Option<String>,
        /// Skip the plot.
        #[arg(long)]
        no_plots: bool,
    },
    /// Write an excitation experiment for the scenario's robot (ramps and steps per direction,
    /// forwards and backwards, then a validation block) as a voltage sequence into DIR;
    /// --simulate also writes the log the scenario's plant produces (docs/identify.md).
    Excite {
        /// The scenario file (TOML).
        file: PathBuf,
        /// The output directory (created; must not exist or be empty unless --force).
        #[arg(long)]
        out: PathBuf,
        /// Replace an existing non-empty output directory (only an earlier omnipbc output).
        #[arg(long)]
        force: bool,
        /// The largest wheel voltage as a fraction of the voltage limit.
        #[arg(long, default_value_t = 0.5)]
        amplitude: f64,
        /// Seed of the validation block's random levels (and of the multisine's phases, the
        /// PRBS's start).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// The estimation part: ramps and steps per direction (SysId), a maximum-length PRBS
        /// or a random-phase multisine in all directions at once (docs/identify.md).
        #[arg(long, default_value = "steps", value_parser = ["steps", "prbs", "multisine"])]
        signal: String,
        /// Simulate the experiment on the scenario's plant and write log.csv.
        #[arg(long)]
        simulate: bool,
    },
}

/// A failure and the exit status it maps to.
pub enum Failure {
    /// Exit 2: the input is invalid; nothing was written.
    Input(String),
    /// Exit 1: the run (or writing its results) failed.
    Run(String),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run {
            file,
            out,
            force,
            no_plots,
            mcap,
        } => out::run(&file, &out, force, !no_plots, mcap),
        Command::Model {
            file,
            json,
            target_damping_ratio,
            target_settling_time,
        } => model_cmd::model(&file, json, target_damping_ratio, target_settling_time),
        Command::Analyze { what } => analyze_cmd::dispatch(what),
        Command::Sweep(a) => sweep_cmd::sweep(a),
        Command::Tune(a) => tune_cmd::tune(&a.file, &a.out, a.force, !a.no_plots),
        Command::SweepMerge {
            dirs,
            out,
            force,
            no_plots,
        } => sweep_cmd::merge(&dirs, &out, force, !no_plots),
        Command::Compare {
            file,
            controllers,
            out,
            force,
            no_plots,
        } => compare::compare(&file, &controllers, &out, force, !no_plots),
        Command::ExportC {
            file,
            out,
            force,
            float: _,
            double,
        } => export_c::export_c(
            &file,
            &out,
            force,
            if double {
                export_c::Precision::Double
            } else {
                export_c::Precision::Float
            },
        ),
        Command::Identify {
            log,
            robot,
            out,
            force,
            holdout,
            filter_bandwidth,
            coulomb,
            no_bias_correction,
            partial,
            refine,
            pose_heading,
            no_plots,
        } => identify_cmd::identify(
            &log,
            &robot,
            &out,
            force,
            holdout,
            filter_bandwidth,
            coulomb,
            no_bias_correction,
            partial,
            refine,
            pose_heading.map(|h| match h.as_str() {
                "previous" => omnipbc_sim::identify::PoseHeading::Previous,
                _ => omnipbc_sim::identify::PoseHeading::Midpoint,
            }),
            !no_plots,
        ),
        Command::Excite {
            file,
            out,
            force,
            amplitude,
            seed,
            signal,
            simulate,
        } => identify_cmd::excite(
            &file,
            &out,
            force,
            amplitude,
            seed,
            match signal.as_str() {
                "prbs" => omnipbc_sim::identify::excite::Signal::Prbs,
                "multisine" => omnipbc_sim::identify::excite::Signal::Multisine,
                _ => omnipbc_sim::identify::excite::Signal::Steps,
            },
            simulate,
        ),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Input(msg)) => {
            eprintln!("error: {msg}");
            ExitCode::from(2)
        }
        Err(Failure::Run(msg)) => {
            eprintln!("error: {msg}");
            ExitCode::from(1)
        }
    }
}
