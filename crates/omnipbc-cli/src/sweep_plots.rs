//! Summary plots of a finished sweep: a heat map for a 2-D grid (`heatmap.png/.svg`),
//! histograms otherwise (`histograms.png/.svg`). Both are filled in one pass over
//! `results.csv` into bounded arrays: the histograms' fixed bins, and at most
//! [`MAX_BLOCKS`] x [`MAX_BLOCKS`] blocks of the heat map (a larger grid is drawn in blocks of
//! several points, each coloured by its largest value, as its caption says).

use crate::plots::{err, register_font, COLORS};
use crate::sweep_summary::Summary;
use anyhow::Result;
use omnipbc_sim::sweep::{self, Sampling, SweepSpec};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// The metrics shown.
const SHOWN: [(&str, &str); 3] = [
    ("max_translation_error_m", "max translation error [m]"),
    ("max_heading_error_rad", "max heading error [rad]"),
    ("max_abs_voltage_v", "max |u| [V]"),
];

/// The most blocks of the heat map along each axis.
pub const MAX_BLOCKS: usize = 100;

/// Bins of each histogram.
const BINS: usize = 30;

/// The heat map's data: blocks of `bx` x `by` grid points, each the largest finite value
/// of its points (NaN if none has one), `values[i * ny + j]` for block `i` along the first
/// axis and `j` along the second.
struct Blocks {
    bx: usize,
    by: usize,
    nx: usize,
    ny: usize,
    values: Vec<f64>,
}

/// The histograms' data: for each shown metric, its range and bin counts.
struct Histogram {
    lo: f64,
    hi: f64,
    runs: usize,
    counts: Vec<usize>,
}

/// A perceptually ordered ramp (dark blue to yellow), `t` in [0, 1].
fn ramp(t: f64) -> RGBColor {
    let stops = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    } * (stops.len() - 1) as f64;
    let i = (t.floor() as usize).min(stops.len() - 2);
    let f = t - i as f64;
    let (a, b) = (stops[i], stops[i + 1]);
    let mix = |x: f64, y: f64| (x + (y - x) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// The plotted range of values from `lo` to `hi` (none: `None`).
fn finite_range(extremes: Option<(f64, f64)>) -> (f64, f64) {
    match extremes {
        None => (0.0, 1.0),
        Some((lo, hi)) if hi - lo <= 1e-9 * lo.abs().max(hi.abs()) => {
            // Equal up to round-off (a metric the swept key does not change): one bar in the
            // middle of a visible range, not bars of width 1e-18.
            (
                lo - 0.5 * lo.abs().max(1e-12),
                hi + 0.5 * hi.abs().max(1e-12),
            )
        }
        Some(r) => r,
    }
}

/// The finite minimum and maximum of the column `name`.
fn extremes(summary: &Summary, name: &str) -> Option<(f64, f64)> {
    let c = summary.column(name)?;
    Some((c.min?.0, c.max?.0))
}

fn step(a: &sweep::Axis) -> f64 {
    if a.points > 1 {
        (a.hi - a.lo) / (a.points - 1) as f64
    } else {
        1.0
    }
}

fn heatmap<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    spec: &SweepSpec,
    blocks: &Blocks,
    (z0, z1): (f64, f64),
) -> Result<()> {
    root.fill(&WHITE).map_err(err)?;
    let (ax, ay) = (&spec.axes[0], &spec.axes[1]);
    let (dx, dy) = (step(ax), step(ay));
    let (w, _) = root.dim_in_pixel();
    let (map_area, bar_area) = root.split_horizontally(w - 170);
    colour_bar(&bar_area, z0, z1, SHOWN[0].1)?;
    let mut chart = ChartBuilder::on(&map_area)
        .caption(
            if blocks.bx * blocks.by > 1 {
                format!(
                    "{} over the grid: blocks of {} x {} points, each its largest",
                    SHOWN[0].1, blocks.bx, blocks.by
                )
            } else {
                format!("{} over the grid", SHOWN[0].1)
            },
            ("sans-serif", 20),
        )
        .margin(16)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(
            (ax.lo - 0.5 * dx)..(ax.hi + 0.5 * dx),
            (ay.lo - 0.5 * dy)..(ay.hi + 0.5 * dy),
        )
        .map_err(err)?;
    let (fx, fy) = (
        crate::plots::tick_label(ax.hi - ax.lo),
        crate::plots::tick_label(ay.hi - ay.lo),
    );
    chart
        .configure_mesh()
        .disable_mesh()
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .x_desc(ax.key.as_str())
        .y_desc(ay.key.as_str())
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .draw()
        .map_err(err)?;
    chart
        .draw_series((0..blocks.nx * blocks.ny).map(|b| {
            let (i, j) = (b / blocks.ny, b % blocks.ny);
            let v = blocks.values[b];
            let color = if v.is_finite() {
                ramp((v - z0) / (z1 - z0))
            } else {
                RGBColor(200, 200, 200)
            };
            let (x0, x1) = (i * blocks.bx, ((i + 1) * blocks.bx).min(ax.points) - 1);
            let (y0, y1) = (j * blocks.by, ((j + 1) * blocks.by).min(ay.points) - 1);
            Rectangle::new(
                [
                    (ax.grid_value(x0) - 0.5 * dx, ay.grid_value(y0) - 0.5 * dy),
                    (ax.grid_value(x1) + 0.5 * dx, ay.grid_value(y1) + 0.5 * dy),
                ],
                color.filled(),
            )
        }))
        .map_err(err)?;
    Ok(())
}

/// The colour bar of the heat map: the ramp from `z0` (bottom) to `z1` (top), with its axis.
fn colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    z0: f64,
    z1: f64,
    label: &str,
) -> Result<()> {
    let mut chart = ChartBuilder::on(area)
        .margin_top(50)
        .margin_bottom(61)
        .margin_right(10)
        .y_label_area_size(100)
        .build_cartesian_2d(0.0..1.0, z0..z1)
        .map_err(err)?;
    let fy = crate::plots::tick_label(z1 - z0);
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc(label)
        .y_label_formatter(&fy)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .draw()
        .map_err(err)?;
    let n = 100;
    chart
        .draw_series((0..n).map(|k| {
            let (a, b) = (k as f64 / n as f64, (k + 1) as f64 / n as f64);
            Rectangle::new(
                [(0.0, z0 + a * (z1 - z0)), (1.0, z0 + b * (z1 - z0))],
                ramp(0.5 * (a + b)).filled(),
            )
        }))
        .map_err(err)?;
    Ok(())
}

fn histograms<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    hists: &[Histogram],
) -> Result<()> {
    root.fill(&WHITE).map_err(err)?;
    let panels = root.split_evenly((SHOWN.len(), 1));
    for (k, (((_, label), area), h)) in SHOWN.iter().zip(panels.iter()).zip(hists).enumerate() {
        let (lo, hi, counts) = (h.lo, h.hi, &h.counts);
        let w = (hi - lo) / BINS as f64;
        let top = counts.iter().copied().max().unwrap_or(1).max(1) as u32;
        let fx = crate::plots::tick_label(hi - lo);
        let mut chart = ChartBuilder::on(area)
            .caption(format!("{label}: {} runs", h.runs), ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(lo..hi, 0u32..top + 1 + top / 12)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(*label)
            .y_desc("runs [count]")
            .x_label_formatter(&fx)
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(err)?;
        let c = COLORS[k % COLORS.len()];
        chart
            .draw_series(counts.iter().enumerate().map(|(i, n)| {
                let x0 = lo + w * i as f64;
                Rectangle::new([(x0, 0), (x0 + w, *n as u32)], c.mix(0.8).filled())
            }))
            .map_err(err)?;
    }
    Ok(())
}

/// What the figure draws.
enum Figure<'a> {
    Heatmap {
        spec: &'a SweepSpec,
        blocks: Blocks,
        range: (f64, f64),
    },
    Histograms(Vec<Histogram>),
}

impl crate::plots::Drawing for Figure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        match self {
            Figure::Heatmap {
                spec,
                blocks,
                range,
            } => heatmap(root, spec, blocks, *range),
            Figure::Histograms(h) => histograms(root, h),
        }
    }
}

/// The heat map's blocks, filled from one pass over `results.csv` (runs in the sweep's
/// order: the second axis varies fastest).
fn blocks(dir: &Path, spec: &SweepSpec, z: Option<usize>) -> Result<Blocks> {
    let (ax, ay) = (&spec.axes[0], &spec.axes[1]);
    let (bx, by) = (
        ax.points.div_ceil(MAX_BLOCKS).max(1),
        ay.points.div_ceil(MAX_BLOCKS).max(1),
    );
    let (nx, ny) = (ax.points.div_ceil(bx), ay.points.div_ceil(by));
    let mut values = vec![f64::NAN; nx * ny];
    for row in sweep::Results::open(dir)? {
        let row = row?;
        let run = row.first().copied().unwrap_or(f64::NAN);
        let v = z.and_then(|j| row.get(j).copied()).unwrap_or(f64::NAN);
        if !(run >= 0.0 && run.fract() == 0.0 && v.is_finite()) {
            continue;
        }
        let run = run as usize;
        let (i, j) = ((run / ay.points) % ax.points, run % ay.points);
        let b = &mut values[(i / bx) * ny + j / by];
        // A block with no value yet holds NaN.
        if b.is_nan() || v > *b {
            *b = v;
        }
    }
    Ok(Blocks {
        bx,
        by,
        nx,
        ny,
        values,
    })
}

/// The histograms of the shown metrics, filled from one pass over `results.csv`.
fn histograms_of(dir: &Path, summary: &Summary) -> Result<Vec<Histogram>> {
    let mut hists: Vec<(Option<usize>, Histogram)> = SHOWN
        .iter()
        .map(|(name, _)| {
            let (lo, hi) = finite_range(extremes(summary, name));
            let h = Histogram {
                lo,
                hi,
                runs: 0,
                counts: vec![0; BINS],
            };
            (summary.header.iter().position(|h| h == name), h)
        })
        .collect();
    for row in sweep::Results::open(dir)? {
        let row = row?;
        for (j, h) in &mut hists {
            let Some(x) = j
                .and_then(|j| row.get(j).copied())
                .filter(|x| x.is_finite())
            else {
                continue;
            };
            let w = (h.hi - h.lo) / BINS as f64;
            h.counts[(((x - h.lo) / w) as usize).min(BINS - 1)] += 1;
            h.runs += 1;
        }
    }
    Ok(hists.into_iter().map(|(_, h)| h).collect())
}

/// Writes the summary plots of the finished sweep in `dir`; returns the figure's name and
/// what it shows, for the page.
pub fn write(dir: &Path, spec: &SweepSpec, summary: &Summary) -> Result<(&'static str, String)> {
    crate::plots::guarded("the sweep summary", || {
        register_font()?;
        let grid2 = matches!(spec.sampling, Sampling::Grid) && spec.axes.len() == 2;
        if grid2 {
            let z = summary.header.iter().position(|h| h == SHOWN[0].0);
            let blocks = blocks(dir, spec, z)?;
            let note = if blocks.bx * blocks.by > 1 {
                format!(
                    "The heat map shows the {} x {} grid in {} x {} blocks of {} x {} points, \
each coloured by the largest {} of its runs.",
                    spec.axes[0].points,
                    spec.axes[1].points,
                    blocks.nx,
                    blocks.ny,
                    blocks.bx,
                    blocks.by,
                    SHOWN[0].1
                )
            } else {
                format!(
                    "The heat map shows every run of the {} x {} grid.",
                    spec.axes[0].points, spec.axes[1].points
                )
            };
            let fig = Figure::Heatmap {
                spec,
                blocks,
                range: finite_range(extremes(summary, SHOWN[0].0)),
            };
            crate::plots::png_and_svg(dir, "heatmap", (900, 800), &fig)?;
            Ok(("heatmap", note))
        } else {
            let fig = Figure::Histograms(histograms_of(dir, summary)?);
            crate::plots::png_and_svg(dir, "histograms", (1000, 1000), &fig)?;
            Ok((
                "histograms",
                format!(
                    "The histograms count every run with a value ({BINS} bins from the \
smallest to the largest)."
                ),
            ))
        }
    })
}

#[cfg(test)]
mod tests {
    use super::{blocks, MAX_BLOCKS};
    use omnipbc_sim::sweep::{Axis, Sampling, SweepSpec};
    use std::fmt::Write as _;

    /// A 201 x 2 grid (runs in the sweep's order, the second axis fastest) whose value is the
    /// run index, except the runs with first-axis point 198 to 200 and second-axis point 1,
    /// which have none: blocks of 3 x 1 points, each the largest run index in it, and the
    /// block with no value NaN.
    #[test]
    fn heat_map_blocks_hold_the_largest_value_of_their_points() {
        let axis = |key: &str, points| Axis {
            key: key.into(),
            lo: 0.0,
            hi: 1.0,
            points,
        };
        let spec = SweepSpec {
            file: "grid.toml".into(),
            base: String::new(),
            axes: vec![axis("a", 201), axis("b", 2)],
            sampling: Sampling::Grid,
            seed: 1,
            seed_key: None,
        };
        let dir = tempfile::tempdir().unwrap();
        let mut text = String::from("run,z\n");
        for run in 0..402 {
            let (k0, k1) = (run / 2, run % 2);
            if k0 >= 198 && k1 == 1 {
                let _ = writeln!(text, "{run},");
            } else {
                let _ = writeln!(text, "{run},{run}");
            }
        }
        std::fs::write(dir.path().join("results.csv"), text).unwrap();
        let b = blocks(dir.path(), &spec, Some(1)).unwrap();
        assert_eq!((b.bx, b.by, b.nx, b.ny), (3, 1, 67, 2));
        assert!(b.nx <= MAX_BLOCKS && b.ny <= MAX_BLOCKS);
        for i in 0..67 {
            for j in 0..2 {
                let v = b.values[i * 2 + j];
                if i == 66 && j == 1 {
                    assert!(v.is_nan(), "block ({i}, {j}): {v}");
                } else {
                    // The largest first-axis point of block i is 3 i + 2 (200 at most).
                    let k0 = (3 * i + 2).min(200);
                    assert_eq!(v, (k0 * 2 + j) as f64, "block ({i}, {j})");
                }
            }
        }
    }
}
