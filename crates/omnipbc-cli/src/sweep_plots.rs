//! Summary plots of a finished sweep: a heat map for a 2-D grid (`heatmap.png/.svg`),
//! histograms otherwise (`histograms.png/.svg`).

use crate::plots::{err, register_font, COLORS};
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

fn column(header: &[String], rows: &[Vec<f64>], name: &str) -> Vec<f64> {
    match header.iter().position(|h| h == name) {
        Some(j) => rows
            .iter()
            .map(|r| r.get(j).copied().unwrap_or(f64::NAN))
            .collect(),
        None => vec![],
    }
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

fn finite_range(v: &[f64]) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for x in v.iter().filter(|x| x.is_finite()) {
        lo = lo.min(*x);
        hi = hi.max(*x);
    }
    if !lo.is_finite() {
        (0.0, 1.0)
    } else if hi - lo <= 1e-9 * lo.abs().max(hi.abs()) {
        // Equal up to round-off (a metric the swept key does not change): one bar in the
        // middle of a visible range, not bars of width 1e-18.
        (
            lo - 0.5 * lo.abs().max(1e-12),
            hi + 0.5 * hi.abs().max(1e-12),
        )
    } else {
        (lo, hi)
    }
}

fn heatmap<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    spec: &SweepSpec,
    header: &[String],
    rows: &[Vec<f64>],
) -> Result<()> {
    root.fill(&WHITE).map_err(err)?;
    let (ax, ay) = (&spec.axes[0], &spec.axes[1]);
    let xs = column(header, rows, &ax.key);
    let ys = column(header, rows, &ay.key);
    let z = column(header, rows, SHOWN[0].0);
    let step = |a: &sweep::Axis| {
        if a.points > 1 {
            (a.hi - a.lo) / (a.points - 1) as f64
        } else {
            1.0
        }
    };
    let (dx, dy) = (step(ax), step(ay));
    let (z0, z1) = finite_range(&z);
    let (w, _) = root.dim_in_pixel();
    let (map_area, bar_area) = root.split_horizontally(w - 170);
    colour_bar(&bar_area, z0, z1, SHOWN[0].1)?;
    let mut chart = ChartBuilder::on(&map_area)
        .caption(format!("{} over the grid", SHOWN[0].1), ("sans-serif", 20))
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
        .draw_series(xs.iter().zip(&ys).zip(&z).map(|((x, y), v)| {
            let color = if v.is_finite() {
                ramp((v - z0) / (z1 - z0))
            } else {
                RGBColor(200, 200, 200)
            };
            Rectangle::new(
                [(x - 0.5 * dx, y - 0.5 * dy), (x + 0.5 * dx, y + 0.5 * dy)],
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
    header: &[String],
    rows: &[Vec<f64>],
) -> Result<()> {
    root.fill(&WHITE).map_err(err)?;
    let panels = root.split_evenly((SHOWN.len(), 1));
    for (k, ((name, label), area)) in SHOWN.iter().zip(panels.iter()).enumerate() {
        let v: Vec<f64> = column(header, rows, name)
            .into_iter()
            .filter(|x| x.is_finite())
            .collect();
        let (lo, hi) = finite_range(&v);
        let bins = 30usize;
        let w = (hi - lo) / bins as f64;
        let mut counts = vec![0usize; bins];
        for x in &v {
            counts[(((x - lo) / w) as usize).min(bins - 1)] += 1;
        }
        let top = counts.iter().copied().max().unwrap_or(1).max(1) as u32;
        let fx = crate::plots::tick_label(hi - lo);
        let mut chart = ChartBuilder::on(area)
            .caption(format!("{label}: {} runs", v.len()), ("sans-serif", 20))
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

struct Summary<'a> {
    grid2: bool,
    spec: &'a SweepSpec,
    header: &'a [String],
    rows: &'a [Vec<f64>],
}

impl crate::plots::Drawing for Summary<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        if self.grid2 {
            heatmap(root, self.spec, self.header, self.rows)
        } else {
            histograms(root, self.header, self.rows)
        }
    }
}

/// Writes the summary plots of the finished sweep in `dir`; returns the figure's name.
pub fn write(dir: &Path, spec: &SweepSpec) -> Result<&'static str> {
    crate::plots::guarded("the sweep summary", || {
        register_font()?;
        let (header, rows) = sweep::read_results(dir).map_err(|e| anyhow::anyhow!("{e}"))?;
        let grid2 = matches!(spec.sampling, Sampling::Grid) && spec.axes.len() == 2;
        let name = if grid2 { "heatmap" } else { "histograms" };
        let size = if grid2 { (900, 800) } else { (1000, 1000) };
        let fig = Summary {
            grid2,
            spec,
            header: &header,
            rows: &rows,
        };
        crate::plots::png_and_svg(dir, name, size, &fig)?;
        Ok(name)
    })
}
