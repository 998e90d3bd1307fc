//! The figures of one run (`trajectory`, `pose`, `velocities`, `errors`, `voltages`,
//! `energy`), each written as PNG and SVG with the primitives of [`crate::plots`].

use crate::plots::{
    draw_file, err, guarded, legend, line_panel, range, register_font, tick_label, Drawing, Format,
    Series, COLORS, DESIRED, LEGEND_WIDTH, LIGHT,
};
use anyhow::Result;
use omnipbc_sim::metrics::tracking_error;
use omnipbc_sim::report::Run;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

fn trajectory<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, run: &Run) -> Result<()> {
    root.fill(&WHITE).map_err(err)?;
    let rec = &run.records;
    // Odometry runs: the estimate the controller read is drawn beside the true path (the
    // paper's Fig. 9 shows the estimate; the true path it could not observe).
    let odometry = odometry(run);
    let est = |r: &omnipbc_sim::sim::Record| {
        if odometry {
            (r.measurement.q.x, r.measurement.q.y)
        } else {
            (r.q.x, r.q.y)
        }
    };
    let xs = rec.iter().flat_map(|r| [r.q.x, r.reference.q.x, est(r).0]);
    let ys = rec.iter().flat_map(|r| [r.q.y, r.reference.q.y, est(r).1]);
    let (mut x0, mut x1) = range(xs);
    let (mut y0, mut y1) = range(ys);
    // Equal scales on both axes.
    let half = 0.5 * (x1 - x0).max(y1 - y0);
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    (x0, x1, y0, y1) = (cx - half, cx + half, cy - half, cy + half);
    let (w, _) = root.dim_in_pixel();
    let (plot_area, legend_area) = root.split_horizontally(w - LEGEND_WIDTH);
    let mut chart = ChartBuilder::on(&plot_area)
        .caption(
            format!("{}: path in the plane", run.scenario.name),
            ("sans-serif", 22),
        )
        .margin(16)
        .x_label_area_size(45)
        .y_label_area_size(65)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    let (fx, fy) = (tick_label(x1 - x0), tick_label(y1 - y0));
    chart
        .configure_mesh()
        .x_desc("x [m]")
        .y_desc("y [m]")
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(err)?;
    chart
        .draw_series(LineSeries::new(
            rec.iter().map(|r| (r.reference.q.x, r.reference.q.y)),
            DESIRED.stroke_width(6),
        ))
        .map_err(err)?;
    chart
        .draw_series(LineSeries::new(
            rec.iter().map(|r| (r.q.x, r.q.y)),
            COLORS[0].stroke_width(2),
        ))
        .map_err(err)?;
    if odometry {
        chart
            .draw_series(LineSeries::new(
                rec.iter().map(est),
                COLORS[1].stroke_width(2),
            ))
            .map_err(err)?;
    }
    if let Some(first) = rec.first() {
        chart
            .draw_series([Circle::new((first.q.x, first.q.y), 5, COLORS[2].filled())])
            .map_err(err)?;
    }
    let mut entries = vec![
        ("desired", DESIRED, false),
        (
            if odometry { "actual (true)" } else { "actual" },
            COLORS[0],
            false,
        ),
    ];
    if odometry {
        entries.push(("odometry estimate", COLORS[1], false));
    }
    entries.push(("start (green dot)", COLORS[2], false));
    legend(&legend_area, &entries, 60)
}

fn odometry(run: &Run) -> bool {
    matches!(
        run.scenario.measurement,
        omnipbc_sim::hardware::MeasurementSpec::Odometry { .. }
    )
}

type Pick = fn(&omnipbc_sim::sim::Record) -> nalgebra::Vector3<f64>;

/// A desired and an actual signal (and an estimate, when given), three components each.
struct Signals {
    /// The figure's word for them ("Pose", "Velocity").
    caption: &'static str,
    /// The components' names (also the legend stems).
    names: [&'static str; 3],
    /// The components' axis labels, with units.
    units: [&'static str; 3],
    desired: Pick,
    actual: Pick,
    estimate: Option<Pick>,
}

/// Three panels (x, y, theta components) of `sig` over time.
fn desired_vs_actual<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    run: &Run,
    sig: Signals,
) -> Result<()> {
    let Signals {
        caption,
        names,
        units,
        desired,
        actual,
        estimate,
    } = sig;
    root.fill(&WHITE).map_err(err)?;
    let panels = root.split_evenly((3, 1));
    let rec = &run.records;
    let marks = window_marks(run);
    for i in 0..3 {
        let labels = [
            format!("{} desired", names[i]),
            format!("{} actual", names[i]),
            format!("{} odometry", names[i]),
        ];
        let pts = |f: Pick| -> Vec<(f64, f64)> { rec.iter().map(|r| (r.t, f(r)[i])).collect() };
        let mut s: Vec<Series<'_>> = vec![
            (&labels[0], DESIRED, pts(desired)),
            (&labels[1], COLORS[0], pts(actual)),
        ];
        if let Some(f) = estimate {
            s.push((&labels[2], COLORS[1], pts(f)));
        }
        line_panel(
            &panels[i],
            &format!("{caption} {}: desired and actual", names[i]),
            "t [s]",
            units[i],
            &s,
            &marks,
        )?;
    }
    Ok(())
}

/// x, y, theta desired and actual over time (and the odometry estimate the controller read,
/// when the run has one): the signals of the paper's Figs. 3, 4, 9 and 10.
fn pose<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, run: &Run) -> Result<()> {
    let estimate: Option<Pick> = odometry(run).then_some(|r| r.measurement.q);
    desired_vs_actual(
        root,
        run,
        Signals {
            caption: "Pose",
            names: ["x", "y", "theta"],
            units: ["x [m]", "y [m]", "theta [rad]"],
            desired: |r| r.reference.q,
            actual: |r| r.q,
            estimate,
        },
    )
}

/// x', y', theta' desired and actual over time: the paper's Fig. 6.
fn velocities<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, run: &Run) -> Result<()> {
    desired_vs_actual(
        root,
        run,
        Signals {
            caption: "Velocity",
            names: ["x'", "y'", "theta'"],
            units: ["x' [m/s]", "y' [m/s]", "theta' [rad/s]"],
            desired: |r| r.reference.q_dot,
            actual: |r| r.q_dot,
            estimate: None,
        },
    )
}

pub(crate) fn window_marks(run: &Run) -> Vec<f64> {
    let mut m: Vec<f64> = run
        .scenario
        .windows
        .iter()
        .flat_map(|w| [w[0], w[1]])
        .collect();
    m.sort_by(f64::total_cmp);
    m.dedup();
    m
}

/// True for runs of the wheels plant with the switched contact: their error figure gets a
/// contact-radius panel.
fn switched(run: &Run) -> bool {
    run.contact.as_ref().is_some_and(|c| c.switched)
}

/// The contact radius of each wheel as a staircase over the rows, mm.
fn contact_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, run: &Run) -> Result<()> {
    let Some(log) = &run.contact else {
        return Ok(());
    };
    let rec = &run.records;
    let series: Vec<Series<'_>> = (0..3)
        .map(|i| {
            let mut pts = Vec::with_capacity(2 * rec.len());
            for (k, r) in rec.iter().enumerate() {
                let l = 1e3 * log.radii[k][i];
                pts.push((r.t, l));
                if let Some(next) = rec.get(k + 1) {
                    pts.push((next.t, l));
                }
            }
            (["L1", "L2", "L3"][i], COLORS[i], pts)
        })
        .collect();
    line_panel(
        area,
        "Contact radius of each wheel (switched contact)",
        "t [s]",
        "L_i [mm]",
        &series,
        &window_marks(run),
    )
}

fn errors<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, run: &Run) -> Result<()> {
    root.fill(&WHITE).map_err(err)?;
    let panels = root.split_evenly((if switched(run) { 3 } else { 2 }, 1));
    if switched(run) {
        contact_panel(&panels[2], run)?;
    }
    let e: Vec<(f64, nalgebra::Vector3<f64>)> = run
        .records
        .iter()
        .map(|r| (r.t, tracking_error(r)))
        .collect();
    // With odometry, also the error the controller saw (q_hat - q_d), as the paper plots it.
    let estimated = run.records.iter().any(|r| r.measurement.q != r.q);
    let e_hat: Vec<(f64, nalgebra::Vector3<f64>)> = run
        .records
        .iter()
        .map(|r| {
            let seen = omnipbc_sim::Record {
                q: r.measurement.q,
                ..*r
            };
            (r.t, tracking_error(&seen))
        })
        .collect();
    let pick = |v: &[(f64, nalgebra::Vector3<f64>)], i: usize| -> Vec<(f64, f64)> {
        v.iter().map(|(t, e)| (*t, 1e3 * e[i])).collect()
    };
    let marks = window_marks(run);
    let mut translation = vec![
        ("e_x", COLORS[0], pick(&e, 0)),
        ("e_y", COLORS[1], pick(&e, 1)),
    ];
    let mut heading = vec![("e_theta", COLORS[2], pick(&e, 2))];
    if estimated {
        translation.push(("e_x (estimate)", LIGHT[0], pick(&e_hat, 0)));
        translation.push(("e_y (estimate)", LIGHT[1], pick(&e_hat, 1)));
        heading.push(("e_theta (estimate)", LIGHT[2], pick(&e_hat, 2)));
    }
    line_panel(
        &panels[0],
        "Translation error e = q - q_d",
        "t [s]",
        "error [mm]",
        &translation,
        &marks,
    )?;
    line_panel(
        &panels[1],
        "Heading error",
        "t [s]",
        "e_theta [mrad]",
        &heading,
        &marks,
    )
}

fn voltages<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, run: &Run) -> Result<()> {
    root.fill(&WHITE).map_err(err)?;
    let s: Vec<Series<'_>> = (0..3)
        .map(|i| {
            (
                ["u1", "u2", "u3"][i],
                COLORS[i],
                run.records.iter().map(|r| (r.t, r.u[i])).collect(),
            )
        })
        .collect();
    line_panel(
        root,
        "Motor voltages (applied)",
        "t [s]",
        "u [V]",
        &s,
        &window_marks(run),
    )
}

#[derive(Clone, Copy)]
enum Figure {
    Trajectory,
    Pose,
    Velocities,
    Errors,
    Voltages,
    Energy,
}

fn draw<DB: DrawingBackend>(fig: Figure, root: &DrawingArea<DB, Shift>, run: &Run) -> Result<()> {
    match fig {
        Figure::Trajectory => trajectory(root, run),
        Figure::Pose => pose(root, run),
        Figure::Velocities => velocities(root, run),
        Figure::Errors => errors(root, run),
        Figure::Voltages => voltages(root, run),
        Figure::Energy => crate::energy_plot::energy(root, run, &window_marks(run)),
    }
}

struct RunFigure<'a>(Figure, &'a Run);

impl Drawing for RunFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        draw(self.0, root, self.1)
    }
}

/// Writes `trajectory`, `pose`, `velocities`, `errors`, `voltages` and `energy` as PNG and
/// SVG into `dir`.
pub fn write_all(dir: &Path, run: &Run) -> Result<()> {
    guarded("the run", || {
        register_font()?;
        let errors_height = if switched(run) { 1200 } else { 800 };
        let figures = [
            ("trajectory", (800 + LEGEND_WIDTH, 800), Figure::Trajectory),
            ("pose", (1000, 1000), Figure::Pose),
            ("velocities", (1000, 1000), Figure::Velocities),
            ("errors", (1000, errors_height), Figure::Errors),
            ("voltages", (1000, 500), Figure::Voltages),
            ("energy", (1000, 1300), Figure::Energy),
        ];
        // The twelve files are independent drawings: on the two cores, each thread taking the
        // next one.
        let files: Vec<_> = figures
            .iter()
            .flat_map(|&f| [(f, Format::Png), (f, Format::Svg)])
            .collect();
        crate::plots::each_on_cores(&files, |&((name, size, fig), format)| {
            draw_file(dir, name, size, &RunFigure(fig, run), format)
        })
    })
}
