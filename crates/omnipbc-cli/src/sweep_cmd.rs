//! `omnipbc sweep` and `omnipbc sweep-merge`: the command line over
//! [`omnipbc_sim::sweep`], with a progress bar and the summary plots.

use crate::ranges::parse_range;
use crate::{sweep_plots, Failure};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use omnipbc_sim::sweep::{self, Axis, Options, Prepared, Sampling, Shard, SweepError, SweepSpec};
use omnipbc_sim::text::quoted_path;
use std::fs;
use std::path::{Path, PathBuf};

/// The library's error in the words of the command line: the flags the user typed.
fn failure(e: SweepError) -> Failure {
    match e {
        SweepError::Io { .. } => Failure::Run(e.to_string()),
        SweepError::NoAxes => Failure::Input(format!("{e} --set or --sample")),
        SweepError::RunCount { grid, .. } => Failure::Input(format!(
            "{}: {e} (fewer points or runs, or several sweeps)",
            if grid { "--set" } else { "--runs" }
        )),
        SweepError::Shard { .. } => Failure::Input(format!("--shard: {e}")),
        SweepError::Threads { .. } => Failure::Input(format!("--threads {e}")),
        SweepError::DifferentSweep { .. } => {
            Failure::Input(format!("{e} (pass --force to start over)"))
        }
        _ => Failure::Input(e.to_string()),
    }
}

/// `key=A..B:N` (grid) or `key=A..B` (sampled).
fn parse_axis(flag: &str, text: &str, grid: bool) -> Result<Axis, Failure> {
    let expected = if grid { "KEY=A..B:N" } else { "KEY=A..B" };
    let bad = || Failure::Input(format!("{flag}: found \"{text}\", expected {expected}"));
    let (key, rest) = text.split_once('=').ok_or_else(bad)?;
    let key = key.trim();
    if key.is_empty() {
        return Err(bad());
    }
    let (range, points) = if grid {
        let (r, n) = rest.rsplit_once(':').ok_or_else(bad)?;
        let n: usize = n.trim().parse().map_err(|_| bad())?;
        if n == 0 {
            return Err(bad());
        }
        (r, n)
    } else {
        (rest, 0)
    };
    let (lo, hi) = match range.split_once("..") {
        // A single point (lo == hi) is allowed in a grid: `key=A..A:1`.
        Some((a, b)) if a.trim() == b.trim() => {
            let v: f64 = a.trim().parse().map_err(|_| bad())?;
            (v, v)
        }
        _ => {
            let r = parse_range(&format!("{flag} {key}"), range, false)?;
            (r.lo, r.hi)
        }
    };
    Ok(Axis {
        key: key.to_string(),
        lo,
        hi,
        points,
    })
}

fn parse_shard(text: &str) -> Result<Shard, Failure> {
    let bad = || {
        Failure::Input(format!(
            "--shard: found \"{text}\", expected i/N with 0 <= i < N"
        ))
    };
    let (i, n) = text.split_once('/').ok_or_else(bad)?;
    let index: usize = i.trim().parse().map_err(|_| bad())?;
    let count: usize = n.trim().parse().map_err(|_| bad())?;
    if count == 0 || index >= count {
        return Err(bad());
    }
    Ok(Shard { index, count })
}

/// The arguments of `omnipbc sweep`.
#[derive(clap::Args)]
pub struct SweepCli {
    /// The base scenario file (TOML).
    pub file: PathBuf,
    /// A grid axis KEY=A..B:N (repeat for a product grid), e.g. controller.kp[0]=5..40:8.
    #[arg(long = "set", value_name = "KEY=A..B:N")]
    pub set: Vec<String>,
    /// A Latin-hypercube axis KEY=A..B (repeatable), e.g. plant.true.mass=30..36.
    #[arg(long = "sample", value_name = "KEY=A..B")]
    pub sample: Vec<String>,
    /// The number of Latin-hypercube runs.
    #[arg(long)]
    pub runs: Option<usize>,
    /// The sweep's seed (Latin hypercube and per-run seeds).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// A scenario key that receives each run's seed (for scenarios with random parts).
    #[arg(long)]
    pub seed_key: Option<String>,
    /// The sweep directory; an unfinished sweep there is resumed.
    #[arg(long)]
    pub out: PathBuf,
    /// Run only shard i of N (runs with index % N == i).
    #[arg(long, value_name = "i/N")]
    pub shard: Option<String>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Discard an existing sweep in DIR instead of resuming it.
    #[arg(long)]
    pub force: bool,
    #[arg(long)]
    pub no_plots: bool,
}

pub fn sweep(a: SweepCli) -> Result<(), Failure> {
    let base = fs::read_to_string(&a.file)
        .map_err(|e| Failure::Input(format!("{}: cannot read the file: {e}", a.file.display())))?;
    let (axes, sampling) = match (a.set.is_empty(), a.sample.is_empty(), a.runs) {
        (false, true, None) => (
            a.set
                .iter()
                .map(|t| parse_axis("--set", t, true))
                .collect::<Result<Vec<_>, _>>()?,
            Sampling::Grid,
        ),
        (true, false, Some(runs)) if runs > 0 => (
            a.sample
                .iter()
                .map(|t| parse_axis("--sample", t, false))
                .collect::<Result<Vec<_>, _>>()?,
            Sampling::LatinHypercube { runs },
        ),
        (true, false, _) => {
            return Err(Failure::Input(
                "--sample: found no --runs N (N > 0), expected the number of Latin-hypercube runs".into(),
            ))
        }
        (false, true, Some(_)) => {
            return Err(Failure::Input(
                "--runs: found it with --set, expected --runs only with --sample (a grid has N1 x N2 x .. runs)".into(),
            ))
        }
        (false, false, _) => {
            return Err(Failure::Input(
                "found both --set and --sample, expected one kind of sweep".into(),
            ))
        }
        (true, true, _) => {
            return Err(Failure::Input(
                "found neither --set KEY=A..B:N nor --sample KEY=A..B, expected at least one".into(),
            ))
        }
    };
    let shard = match &a.shard {
        Some(t) => parse_shard(t)?,
        None => Shard::ALL,
    };
    if a.threads == Some(0) {
        return Err(Failure::Input(
            "--threads: found 0, expected at least 1".into(),
        ));
    }
    let spec = SweepSpec {
        file: a.file.display().to_string(),
        base,
        axes,
        sampling,
        seed: a.seed,
        seed_key: a.seed_key,
    };
    // Every run's scenario is validated before the first run, on the sweep's threads.
    let prep = sweep::with_threads(a.threads, || Prepared::new(spec))
        .and_then(|p| p)
        .map_err(failure)?;
    let claim = crate::outdir::OutDir::claim(
        &a.out,
        a.force,
        crate::outdir::Mode::Resume {
            resume_file: sweep::SPEC_FILE,
        },
        &[&a.file],
    )?;
    let dir = claim.in_place()?;
    let shard_runs = (0..prep.spec.total_runs())
        .filter(|i| shard.contains(*i))
        .count();
    let bar = ProgressBar::with_draw_target(Some(shard_runs as u64), ProgressDrawTarget::stderr());
    if let Ok(style) =
        ProgressStyle::with_template("{bar:40} {pos}/{len} runs  {elapsed} elapsed, eta {eta}")
    {
        bar.set_style(style);
    }
    // The journal's rows, counted line by line (it is not held).
    let already = fs::File::open(sweep::journal_path(dir))
        .map(|f| {
            std::io::BufRead::split(std::io::BufReader::new(f), b'\n')
                .count()
                .saturating_sub(1)
        })
        .unwrap_or(0);
    if !a.force {
        bar.set_position(already.min(shard_runs) as u64);
    }
    let on_row = || bar.inc(1);
    let progress = sweep::execute(
        &prep,
        dir,
        &Options {
            shard,
            threads: a.threads,
            on_row: &on_row,
            stop_after: None,
            restart: a.force,
        },
    )
    .map_err(failure)?;
    bar.finish_and_clear();
    outln!(
        "{}: {} runs of shard {}/{} ({} resumed, {} run now) -> {}",
        a.file.display(),
        progress.shard_runs,
        shard.index,
        shard.count,
        progress.resumed,
        progress.ran,
        quoted_path(&sweep::results_path(&a.out))
    );
    if progress.complete && shard == Shard::ALL {
        summary(dir, &prep.spec, !a.no_plots)?;
    }
    Ok(())
}

/// The summary of a finished sweep in `dir`: the plots (if `plots`) and report.html, from
/// passes over results.csv that keep only bounded aggregates (`sweep_summary`).
fn summary(dir: &Path, spec: &SweepSpec, plots: bool) -> Result<(), Failure> {
    let stats = crate::sweep_summary::read(dir, spec.total_runs())
        .map_err(|e| Failure::Run(format!("{e}")))?;
    let figure = if plots {
        Some(sweep_plots::write(dir, spec, &stats).map_err(|e| Failure::Run(format!("{e:#}")))?)
    } else {
        None
    };
    let title = Path::new(&spec.file)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| spec.file.clone());
    crate::report_html::write_sweep(dir, &title, &stats, figure).map_err(|e| {
        Failure::Run(format!(
            "writing {} failed: {e}",
            quoted_path(&dir.join("report.html"))
        ))
    })
}

pub fn merge(dirs: &[PathBuf], out: &Path, force: bool, plots: bool) -> Result<(), Failure> {
    let inputs: Vec<&Path> = dirs.iter().map(PathBuf::as_path).collect();
    let claim = crate::outdir::OutDir::claim(out, force, crate::outdir::Mode::Replace, &inputs)?;
    let staging = claim.staging()?;
    let spec = sweep::merge(dirs, staging.path()).map_err(failure)?;
    summary(staging.path(), &spec, plots)?;
    claim.place(staging)?;
    outln!(
        "merged {} shards, {} runs -> {}",
        dirs.len(),
        spec.total_runs(),
        quoted_path(&sweep::results_path(out))
    );
    Ok(())
}
