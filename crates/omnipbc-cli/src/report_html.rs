//! `report.html`: one self-contained page per `run`, `compare` and `sweep` output (no network:
//! the CSS and JavaScript are inlined from `assets/report.css` and `assets/report.js`, the data
//! as one JSON object). A run's and a comparison's page animate the robot drawn to scale from
//! its parameters over the desired and actual paths, with play/pause, a time slider and a
//! speed, beside the metrics per window and the time plots with a cursor (docs/report.md).
//!
//! The data are decimated to what a screen shows: the animation keeps at most
//! [`MAX_FRAMES`] rows of the CSV (every k-th row, the last always), the plots keep the
//! minimum and maximum of each of [`PLOT_BUCKETS`] time buckets (peaks survive).

use omnipbc_core::params::{ContactRadius, RobotParams};
use omnipbc_sim::metrics::{tracking_error, ErrorMetrics};
use omnipbc_sim::report::Run;
use omnipbc_sim::summary::RunSummary;
use serde::Serialize;
use std::fmt::Write as _;
use std::fs;
use std::path::Path;

/// The most animation frames (rows of the CSV) a report keeps.
pub const MAX_FRAMES: usize = 1000;
/// The time buckets of a plot line (each keeps its minimum and maximum).
pub const PLOT_BUCKETS: usize = 400;

const CSS: &str = include_str!("../assets/report.css");
const JS: &str = include_str!("../assets/report.js");

/// The angles of the three wheels in the body frame, rad: the columns of `B_0` of eq. (5) are
/// the drive directions `(-sin a_i, cos a_i)` of wheels at `a = pi/6, 5 pi/6, 3 pi/2`.
pub const WHEEL_ANGLES: [f64; 3] = [
    std::f64::consts::PI / 6.0,
    5.0 * std::f64::consts::PI / 6.0,
    1.5 * std::f64::consts::PI,
];

/// One plot line: its colour, name and decimated (t, value) points. The page's data are
/// these structs serialised by serde_json (no `Value` tree), their fields declared in byte
/// order, as a serde_json map would list its keys.
#[derive(Serialize)]
struct Line<'a> {
    color: &'a str,
    name: String,
    t: Vec<f64>,
    v: Vec<f64>,
}

/// A plot: its lines, whether they are steps (written only when they are), title and unit.
#[derive(Serialize)]
struct Plot<'a> {
    lines: Vec<Line<'a>>,
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    step: bool,
    title: &'a str,
    unit: &'a str,
}

/// What the page draws the robot from.
#[derive(Serialize)]
struct RobotData {
    contact_inner: f64,
    contact_outer: f64,
    voltage_limit: Option<f64>,
    wheel_angles: [f64; 3],
    wheel_radius: f64,
}

/// The animated robot of one run: its frames (rows of timeseries.csv).
#[derive(Serialize)]
struct Track<'a> {
    #[serde(rename = "L")]
    l: Option<[Vec<f64>; 3]>,
    color: &'a str,
    complete: bool,
    name: &'a str,
    row: Vec<usize>,
    t: Vec<f64>,
    theta: Vec<f64>,
    u: [Vec<f64>; 3],
    x: Vec<f64>,
    x_d: Vec<f64>,
    /// The odometry's pose estimate; `null` for a sensor that measures the pose.
    x_hat: Option<Vec<f64>>,
    y: Vec<f64>,
    y_d: Vec<f64>,
    y_hat: Option<Vec<f64>>,
}

/// The data of a run's or a comparison's page.
#[derive(Serialize)]
struct PageData<'a> {
    kind: &'a str,
    plots: Vec<Plot<'a>>,
    robot: RobotData,
    title: &'a str,
    tracks: Vec<Track<'a>>,
}

/// `data` as compact JSON, with `</` written `<\/` so that no string ends the script element
/// early (serde_json writes non-finite numbers as `null`).
fn to_json(data: &impl Serialize) -> String {
    let json = serde_json::to_string(data).unwrap_or_else(|_| "null".to_string());
    // The data are numbers but for a few names: a look for `</` (a vectorised search) spares
    // the copy that `replace` makes of the whole text where there is none.
    if json.contains("</") {
        json.replace("</", "<\\/")
    } else {
        json
    }
}

/// `v` rounded to `decimals` places (a non-finite value stays non-finite: `null`).
fn rounded(v: impl Iterator<Item = f64>, decimals: i32) -> Vec<f64> {
    let scale = 10f64.powi(decimals);
    v.map(|x| (x * scale).round() / scale).collect()
}

/// The rows the animation keeps: every k-th, and the last.
pub fn frame_rows(n: usize) -> Vec<usize> {
    if n == 0 {
        return vec![];
    }
    let stride = n.div_ceil(MAX_FRAMES).max(1);
    let mut rows: Vec<usize> = (0..n).step_by(stride).collect();
    if rows.last() != Some(&(n - 1)) {
        rows.push(n - 1);
    }
    rows
}

/// The minimum and maximum of `v` in each of `buckets` equal runs of rows, in row order:
/// (row, value) pairs. A series shorter than twice the buckets is kept whole.
pub fn min_max(v: &[f64], buckets: usize) -> Vec<(usize, f64)> {
    if v.len() <= 2 * buckets {
        return v.iter().copied().enumerate().collect();
    }
    let mut out = Vec::with_capacity(2 * buckets);
    for b in 0..buckets {
        let (lo, hi) = (b * v.len() / buckets, (b + 1) * v.len() / buckets);
        let (mut kmin, mut kmax) = (lo, lo);
        for k in lo..hi {
            if v[k] < v[kmin] || !v[kmin].is_finite() {
                kmin = k;
            }
            if v[k] > v[kmax] || !v[kmax].is_finite() {
                kmax = k;
            }
        }
        let (a, b) = if kmin <= kmax {
            (kmin, kmax)
        } else {
            (kmax, kmin)
        };
        out.push((a, v[a]));
        if b != a {
            out.push((b, v[b]));
        }
    }
    out
}

/// One plot line from its (t, value) samples, decimated.
fn line<'a>(
    name: impl Into<String>,
    color: &'a str,
    t: &[f64],
    v: &[f64],
    decimals: i32,
) -> Line<'a> {
    let pts = min_max(v, PLOT_BUCKETS);
    Line {
        color,
        name: name.into(),
        t: rounded(pts.iter().map(|(k, _)| t[*k]), 4),
        v: rounded(pts.iter().map(|(_, y)| *y), decimals),
    }
}

/// A plot of `lines`.
fn plot<'a>(title: &'a str, unit: &'a str, step: bool, lines: Vec<Line<'a>>) -> Plot<'a> {
    Plot {
        lines,
        step,
        title,
        unit,
    }
}

const PALETTE: [&str; 6] = [
    "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b",
];
const DESIRED: &str = "#aaaaaa";

fn robot_data(robot: &RobotParams<f64>, voltage_limit: Option<f64>) -> RobotData {
    let (contact_inner, contact_outer) = match robot.contact() {
        ContactRadius::Single(l) => (l, l),
        ContactRadius::Dual { inner, outer } => (inner, outer),
    };
    RobotData {
        contact_inner,
        contact_outer,
        voltage_limit,
        wheel_angles: WHEEL_ANGLES,
        wheel_radius: robot.wheel_radius(),
    }
}

/// The animated robot of one run: its frames (rows of timeseries.csv).
fn track<'a>(name: &'a str, color: &'a str, run: &Run) -> Track<'a> {
    let rec = &run.records;
    let rows = frame_rows(rec.len());
    let col = |f: &dyn Fn(usize) -> f64, d: i32| rounded(rows.iter().map(|&k| f(k)), d);
    let odometry = matches!(
        run.scenario.measurement,
        omnipbc_sim::hardware::MeasurementSpec::Odometry { .. }
    );
    let estimate = |i: usize| odometry.then(|| col(&|k| rec[k].measurement.q[i], 5));
    Track {
        l: run
            .contact
            .as_ref()
            .map(|c| core::array::from_fn(|i| col(&|k| c.radii[k][i], 5))),
        color,
        complete: run.failure.is_none(),
        name,
        t: col(&|k| rec[k].t, 6),
        theta: col(&|k| rec[k].q.z, 6),
        u: core::array::from_fn(|i| col(&|k| rec[k].u[i], 3)),
        x: col(&|k| rec[k].q.x, 6),
        x_d: col(&|k| rec[k].reference.q.x, 5),
        x_hat: estimate(0),
        y: col(&|k| rec[k].q.y, 6),
        y_d: col(&|k| rec[k].reference.q.y, 5),
        y_hat: estimate(1),
        row: rows,
    }
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A table: header cells and rows of cells (already text), escaped here.
fn table(head: &[&str], rows: &[Vec<String>]) -> String {
    let mut h = String::new();
    table_into(&mut h, head, rows.iter().map(|r| r.iter()));
    h
}

/// [`table`] appended to `h`, its rows taken one at a time from `rows`.
fn table_into<C: std::fmt::Display>(
    h: &mut String,
    head: &[&str],
    rows: impl Iterator<Item = impl Iterator<Item = C>>,
) {
    h.push_str("<table><thead><tr>");
    for c in head {
        let _ = write!(h, "<th>{}</th>", esc(c));
    }
    h.push_str("</tr></thead><tbody>");
    for r in rows {
        h.push_str("<tr>");
        for c in r {
            let _ = write!(h, "<td>{}</td>", esc(&c.to_string()));
        }
        h.push_str("</tr>");
    }
    h.push_str("</tbody></table>");
}

const METRIC_HEAD: [&str; 9] = [
    "window [s]",
    "max |e_xy| [mm]",
    "RMS |e_xy| [mm]",
    "max |e_theta| [mrad]",
    "RMS e_theta [mrad]",
    "final |e_xy| [mm]",
    "final |e_theta| [mrad]",
    "max |u| [V]",
    "samples",
];

/// `x * scale` with `decimals`; "-" for what metrics.json writes as null (NaN, infinity).
fn fixed(x: f64, scale: f64, decimals: usize) -> String {
    if x.is_finite() {
        format!("{:.*}", decimals, x * scale)
    } else {
        "-".into()
    }
}

/// One row of the metrics table (the whole run or a window).
fn metric_row(label: String, m: &ErrorMetrics) -> Vec<String> {
    vec![
        label,
        fixed(m.max_translation_error_m, 1e3, 3),
        fixed(m.rms_translation_error_m, 1e3, 3),
        fixed(m.max_heading_error_rad, 1e3, 3),
        fixed(m.rms_heading_error_rad, 1e3, 3),
        fixed(m.final_translation_error_m, 1e3, 3),
        fixed(m.final_heading_error_rad, 1e3, 3),
        fixed(m.max_abs_voltage_v, 1.0, 2),
        m.samples.to_string(),
    ]
}

/// The metrics table of a run, read from its summary (the numbers of metrics.json).
fn metrics_rows(run: &Run, summary: &RunSummary) -> Vec<Vec<String>> {
    let whole = format!("whole run 0 .. {}", run.scenario.duration);
    let mut rows = vec![metric_row(whole, &summary.whole)];
    for w in &summary.windows {
        let label = format!("{} .. {}", fixed(w.start, 1.0, 2), fixed(w.end, 1.0, 2));
        rows.push(metric_row(label, &w.metrics));
    }
    rows
}

/// `log10 V` of eq. (12) at every row (NaN where `V` is not positive or not defined).
fn log10_lyapunov(run: &Run) -> Vec<f64> {
    run.lyapunov
        .iter()
        .map(|l| if l.v > 0.0 { l.v.log10() } else { f64::NAN })
        .collect()
}

/// The time plots of one run.
fn run_plots(run: &Run) -> Vec<Plot<'static>> {
    let rec = &run.records;
    let t: Vec<f64> = rec.iter().map(|r| r.t).collect();
    let e: Vec<_> = rec.iter().map(tracking_error).collect();
    let s = |f: &dyn Fn(usize) -> f64| -> Vec<f64> { (0..rec.len()).map(f).collect() };
    let mut plots = vec![
        plot(
            "Tracking error e = q - q_d",
            "mm (e_theta: mrad)",
            false,
            vec![
                line("e_x [mm]", PALETTE[0], &t, &s(&|k| 1e3 * e[k].x), 4),
                line("e_y [mm]", PALETTE[1], &t, &s(&|k| 1e3 * e[k].y), 4),
                line("e_theta [mrad]", PALETTE[2], &t, &s(&|k| 1e3 * e[k].z), 4),
            ],
        ),
        plot(
            "Motor voltages (applied)",
            "V",
            false,
            (0..3)
                .map(|i| {
                    line(
                        format!("u{}", i + 1),
                        PALETTE[i],
                        &t,
                        &s(&|k| rec[k].u[i]),
                        3,
                    )
                })
                .collect(),
        ),
        plot(
            "Velocity: desired and actual (Fig. 6)",
            "m/s (theta': rad/s)",
            false,
            vec![
                line("x_d'", DESIRED, &t, &s(&|k| rec[k].reference.q_dot.x), 4),
                line("x'", PALETTE[0], &t, &s(&|k| rec[k].q_dot.x), 4),
                line("y_d'", DESIRED, &t, &s(&|k| rec[k].reference.q_dot.y), 4),
                line("y'", PALETTE[1], &t, &s(&|k| rec[k].q_dot.y), 4),
                line(
                    "theta_d'",
                    DESIRED,
                    &t,
                    &s(&|k| rec[k].reference.q_dot.z),
                    4,
                ),
                line("theta'", PALETTE[2], &t, &s(&|k| rec[k].q_dot.z), 4),
            ],
        ),
    ];
    if let Some(c) = &run.contact {
        plots.push(plot(
            "Contact radius of each wheel",
            "mm",
            true,
            (0..3)
                .map(|i| {
                    let v = s(&|k| 1e3 * c.radii[k][i]);
                    line(format!("L{}", i + 1), PALETTE[i], &t, &v, 2)
                })
                .collect(),
        ));
    }
    let v = log10_lyapunov(run);
    if v.iter().any(|x| x.is_finite()) {
        plots.push(plot(
            "Lyapunov function of eq. (12), log10 (V / 1 V m)",
            "log10 V",
            false,
            vec![line("log10 V", PALETTE[0], &t, &v, 3)],
        ));
    }
    plots
}

/// The data of a run's page (its one track and its time plots).
pub fn run_data(run: &Run) -> String {
    let s = &run.scenario;
    let robot = s.true_robot.unwrap_or(s.robot);
    to_json(&PageData {
        kind: "run",
        plots: run_plots(run),
        robot: robot_data(&robot, s.voltage_limit),
        title: &s.name,
        tracks: vec![track(&s.name, PALETTE[0], run)],
    })
}

/// The data of a comparison's page: every run's track, the error and voltage plots.
fn compare_data(runs: &[&Run]) -> String {
    let Some(first) = runs.first() else {
        return String::new();
    };
    let s = &first.scenario;
    let robot = s.true_robot.unwrap_or(s.robot);
    let per = |f: &dyn Fn(&Run, usize) -> f64, d: i32| -> Vec<Line<'static>> {
        runs.iter()
            .enumerate()
            .map(|(i, r)| {
                let t: Vec<f64> = r.records.iter().map(|x| x.t).collect();
                let v: Vec<f64> = (0..r.records.len()).map(|k| f(r, k)).collect();
                let name = r.scenario.controller.law.name();
                line(name, PALETTE[i % PALETTE.len()], &t, &v, d)
            })
            .collect()
    };
    let plots = vec![
        plot(
            "Translation error |e_xy|",
            "mm",
            false,
            per(
                &|r, k| 1e3 * omnipbc_sim::compare::translation_error(&r.records[k]),
                4,
            ),
        ),
        plot(
            "Heading error e_theta",
            "mrad",
            false,
            per(&|r, k| 1e3 * tracking_error(&r.records[k]).z, 4),
        ),
        plot(
            "Wheel 1 voltage (applied)",
            "V",
            false,
            per(&|r, k| r.records[k].u.x, 3),
        ),
    ];
    to_json(&PageData {
        kind: "compare",
        plots,
        robot: robot_data(&robot, s.voltage_limit),
        title: &s.name,
        tracks: runs
            .iter()
            .enumerate()
            .map(|(i, r)| {
                track(
                    r.scenario.controller.law.name(),
                    PALETTE[i % PALETTE.len()],
                    r,
                )
            })
            .collect(),
    })
}

/// Writes the page around `body`, with `data` (from [`to_json`], which holds no `</`),
/// to `w`.
fn write_page(
    w: &mut impl std::io::Write,
    title: &str,
    body: &str,
    data: &str,
) -> std::io::Result<()> {
    write!(
        w,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\
<title>{}</title><style>{CSS}</style></head><body>\n{body}\n\
<script id=\"data\" type=\"application/json\">{data}</script>\n<script>{JS}</script>\n</body></html>\n",
        esc(title)
    )
}

/// Writes the page to `path` as it is formatted (the page is not held whole a second time).
fn write_page_file(path: &Path, title: &str, body: &str, data: &str) -> std::io::Result<()> {
    let mut f = std::io::BufWriter::new(fs::File::create(path)?);
    write_page(&mut f, title, body, data)?;
    std::io::Write::flush(&mut f)
}

fn stage_html() -> &'static str {
    r#"<section id="player"><svg id="stage" role="img" aria-label="the robot on its path"></svg>
<div id="controls"><button id="play" type="button">Play</button>
<input id="slider" type="range" min="0" max="0" value="0" step="1" aria-label="time">
<span id="time">t = 0 s</span>
<label>speed <select id="speed"><option value="0.25">0.25x</option><option value="0.5">0.5x</option>
<option value="1" selected>1x</option><option value="2">2x</option><option value="4">4x</option><option value="10">10x</option></select></label></div>
<div id="legend"></div><div id="bars"></div></section>
<section id="plots"></section>"#
}

fn figures_html(names: &[&str]) -> String {
    let links: Vec<String> = names
        .iter()
        .map(|n| format!("<a href=\"{n}.svg\">{n}</a>"))
        .collect();
    format!(
        "<p class=\"files\">Static figures beside this file: {}.</p>",
        links.join(", ")
    )
}

/// Writes `dir/report.html` for one run, with the page's data `data` formed by [`run_data`]
/// (most of the work, and independent of the summary: `omnipbc run` forms it beside the
/// checks).
pub fn write_run(
    dir: &Path,
    run: &Run,
    summary: &RunSummary,
    plots: bool,
    data: &str,
) -> std::io::Result<()> {
    let s = &run.scenario;
    let mut body = format!(
        "<h1>{}</h1><p class=\"sub\">omnipbc run: {} samples, {} s, controller {}{}</p>",
        esc(&s.name),
        run.records.len(),
        s.duration,
        run.scenario.controller.law.name(),
        match &run.failure {
            Some(f) => format!(", stopped early at t = {} s: {}", f.t, esc(&f.cause)),
            None => String::new(),
        }
    );
    body.push_str(stage_html());
    body.push_str("<h2>Metrics per window</h2>");
    body.push_str(&table(&METRIC_HEAD, &metrics_rows(run, summary)));
    if plots {
        body.push_str(&figures_html(&[
            "trajectory",
            "pose",
            "velocities",
            "errors",
            "voltages",
            "energy",
        ]));
    }
    write_page_file(&dir.join("report.html"), &s.name, &body, data)
}

/// Writes `dir/report.html` for a comparison: every controller's robot on one stage.
pub fn write_compare(
    dir: &Path,
    runs: &[&Run],
    rows: &[omnipbc_sim::compare::CompareRow],
    plots: bool,
) -> std::io::Result<()> {
    let Some(first) = runs.first() else {
        return Ok(());
    };
    let s = &first.scenario;
    let data = compare_data(runs);
    let mut body = format!(
        "<h1>{}: comparison</h1><p class=\"sub\">omnipbc compare: {} controllers on one stage</p>",
        esc(&s.name),
        runs.len()
    );
    body.push_str(stage_html());
    body.push_str("<h2>Metrics per window</h2>");
    let head = [
        "controller",
        "window [s]",
        "max |e_xy| [mm]",
        "RMS |e_xy| [mm]",
        "max |e_theta| [mrad]",
        "RMS e_theta [mrad]",
        "max |u| [V]",
        "effort [V^2 s]",
        "ripple [V]",
    ];
    let cells: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            vec![
                r.controller.to_string(),
                format!("{:.2} .. {:.2}", r.start, r.end),
                format!("{:.3}", 1e3 * r.max_translation_error_m),
                format!("{:.3}", 1e3 * r.rms_translation_error_m),
                format!("{:.3}", 1e3 * r.max_heading_error_rad),
                format!("{:.3}", 1e3 * r.rms_heading_error_rad),
                format!("{:.2}", r.max_abs_voltage_v),
                format!("{:.1}", r.control_effort_v2s),
                format!("{:.4}", r.voltage_ripple_v),
            ]
        })
        .collect();
    body.push_str(&table(&head, &cells));
    if plots {
        body.push_str(&figures_html(&["errors", "voltages"]));
    }
    write_page_file(
        &dir.join("report.html"),
        &format!("{}: comparison", s.name),
        &body,
        &data,
    )
}

/// A number of the sweep's tables: six decimals, "-" for none (NaN).
fn sweep_cell(v: f64) -> String {
    if v.is_nan() {
        "-".into()
    } else {
        format!("{v:.6}")
    }
}

/// Writes `dir/report.html` for a finished sweep: each column's exact statistics over every
/// run, the listed runs (all of them up to [`crate::sweep_summary::MAX_LISTED`]; beyond,
/// every k-th, the last and each column's extremes, as the page says), and the summary
/// figure (inline SVG, when it was drawn) with its note.
pub fn write_sweep(
    dir: &Path,
    title: &str,
    summary: &crate::sweep_summary::Summary,
    figure: Option<(&str, String)>,
) -> std::io::Result<()> {
    let s = summary;
    let mut body = format!(
        "<h1>{}: sweep</h1><p class=\"sub\">omnipbc sweep: {} runs</p>",
        esc(title),
        s.rows,
    );
    if let Some((name, note)) = figure {
        let svg = fs::read_to_string(dir.join(format!("{name}.svg")))?;
        // The SVG file's XML declaration is not valid inside HTML.
        let start = svg.find("<svg").unwrap_or(0);
        body.push_str("<div class=\"figure\">");
        body.push_str(&svg[start..]);
        body.push_str("</div>");
        let _ = write!(body, "<p class=\"note\">{}</p>", esc(&note));
    }
    let _ = write!(
        body,
        "<h2>Statistics</h2><p>Over all {} runs, exact (each column's finite values; the run of \
the minimum and of the maximum is the first one holding it; seeds are not summarised).</p><div class=\"scroll\" id=\"stats\">",
        s.rows
    );
    let stats: Vec<Vec<String>> = s
        .header
        .iter()
        .zip(&s.columns)
        .filter_map(|(name, c)| Some((name, c.as_ref()?)))
        .map(|(name, c)| {
            let at = |e: Option<(f64, usize)>| match e {
                Some((v, r)) => (sweep_cell(v), r.to_string()),
                None => ("-".into(), "-".into()),
            };
            let ((min, min_run), (max, max_run)) = (at(c.min), at(c.max));
            vec![
                name.clone(),
                c.count.to_string(),
                min,
                min_run,
                sweep_cell(c.mean()),
                max,
                max_run,
            ]
        })
        .collect();
    body.push_str(&table(
        &[
            "column",
            "runs with a value",
            "min",
            "run of min",
            "mean",
            "max",
            "run of max",
        ],
        &stats,
    ));
    body.push_str("</div><h2>Results</h2>");
    if s.listed.len() < s.rows {
        let _ = write!(
            body,
            "<p>{} of the {} runs listed: runs 0, {k}, {}, ... (one in {k}), the last, and the \
runs holding each column's minimum and maximum (results.csv holds all).</p>",
            s.listed.len(),
            s.rows,
            2 * s.stride,
            k = s.stride,
        );
    }
    let head: Vec<&str> = s.header.iter().map(String::as_str).collect();
    body.push_str("<div class=\"scroll\" id=\"results\">");
    table_into(
        &mut body,
        &head,
        s.listed.iter().map(|l| {
            // The seed as written (an f64 would round it), the numbers with six decimals.
            l.values.iter().enumerate().map(|(j, v)| {
                if s.header.get(j).map(String::as_str) == Some(crate::sweep_summary::SEED) {
                    l.seed.clone()
                } else {
                    format!("{v:.6}")
                }
            })
        }),
    );
    body.push_str("</div>");
    #[derive(Serialize)]
    struct SweepData<'a> {
        kind: &'a str,
        title: &'a str,
    }
    let data = to_json(&SweepData {
        kind: "sweep",
        title,
    });
    write_page_file(
        &dir.join("report.html"),
        &format!("{title}: sweep"),
        &body,
        &data,
    )
}

/// The page data as the serde_json `Value` tree the page's structs replace: an independent
/// reference for the tests (serde_json sorts the keys, formats the numbers and escapes the
/// strings itself).
#[cfg(test)]
mod serde_reference {
    use super::{frame_rows, min_max, DESIRED, PALETTE, PLOT_BUCKETS, WHEEL_ANGLES};
    use omnipbc_core::params::{ContactRadius, RobotParams};
    use omnipbc_sim::metrics::tracking_error;
    use omnipbc_sim::report::Run;
    use serde_json::{json, Value};

    /// `v` rounded to `decimals` places (non-finite values become JSON `null`).
    fn round(v: f64, decimals: i32) -> Value {
        if !v.is_finite() {
            return Value::Null;
        }
        let s = 10f64.powi(decimals);
        json!((v * s).round() / s)
    }

    /// One plot line: its name, colour and decimated (t, value) points.
    fn line(name: &str, color: &str, t: &[f64], v: &[f64], decimals: i32) -> Value {
        let pts = min_max(v, PLOT_BUCKETS);
        json!({
            "name": name,
            "color": color,
            "t": pts.iter().map(|(k, _)| round(t[*k], 4)).collect::<Vec<_>>(),
            "v": pts.iter().map(|(_, y)| round(*y, decimals)).collect::<Vec<_>>(),
        })
    }

    fn robot_json(robot: &RobotParams<f64>, voltage_limit: Option<f64>) -> Value {
        let (inner, outer) = match robot.contact() {
            ContactRadius::Single(l) => (l, l),
            ContactRadius::Dual { inner, outer } => (inner, outer),
        };
        json!({
            "wheel_radius": robot.wheel_radius(),
            "contact_inner": inner,
            "contact_outer": outer,
            "wheel_angles": WHEEL_ANGLES,
            "voltage_limit": voltage_limit,
        })
    }

    /// The animated robot of one run: its frames (rows of timeseries.csv).
    fn track(name: &str, color: &str, run: &Run) -> Value {
        let rec = &run.records;
        let rows = frame_rows(rec.len());
        let col = |f: &dyn Fn(usize) -> f64, d: i32| -> Vec<Value> {
            rows.iter().map(|&k| round(f(k), d)).collect()
        };
        let odometry = matches!(
            run.scenario.measurement,
            omnipbc_sim::hardware::MeasurementSpec::Odometry { .. }
        );
        let radii = run.contact.as_ref().map(|c| {
            (0..3)
                .map(|i| col(&|k| c.radii[k][i], 5))
                .collect::<Vec<_>>()
        });
        json!({
            "name": name,
            "color": color,
            "row": rows,
            "t": col(&|k| rec[k].t, 6),
            "x": col(&|k| rec[k].q.x, 6),
            "y": col(&|k| rec[k].q.y, 6),
            "theta": col(&|k| rec[k].q.z, 6),
            "x_d": col(&|k| rec[k].reference.q.x, 5),
            "y_d": col(&|k| rec[k].reference.q.y, 5),
            "x_hat": odometry.then(|| col(&|k| rec[k].measurement.q.x, 5)),
            "y_hat": odometry.then(|| col(&|k| rec[k].measurement.q.y, 5)),
            "u": (0..3).map(|i| col(&|k| rec[k].u[i], 3)).collect::<Vec<_>>(),
            "L": radii,
            "complete": run.failure.is_none(),
        })
    }

    /// The time plots of one run.
    fn run_plots(run: &Run) -> Vec<Value> {
        let rec = &run.records;
        let t: Vec<f64> = rec.iter().map(|r| r.t).collect();
        let e: Vec<_> = rec.iter().map(tracking_error).collect();
        let s = |f: &dyn Fn(usize) -> f64| -> Vec<f64> { (0..rec.len()).map(f).collect() };
        let mut plots = vec![
            json!({"title": "Tracking error e = q - q_d", "unit": "mm (e_theta: mrad)", "lines": [
                line("e_x [mm]", PALETTE[0], &t, &s(&|k| 1e3 * e[k].x), 4),
                line("e_y [mm]", PALETTE[1], &t, &s(&|k| 1e3 * e[k].y), 4),
                line("e_theta [mrad]", PALETTE[2], &t, &s(&|k| 1e3 * e[k].z), 4),
            ]}),
            json!({"title": "Motor voltages (applied)", "unit": "V", "lines": (0..3).map(|i|
            line(&format!("u{}", i + 1), PALETTE[i], &t, &s(&|k| rec[k].u[i]), 3)).collect::<Vec<_>>()}),
            json!({"title": "Velocity: desired and actual (Fig. 6)", "unit": "m/s (theta': rad/s)", "lines": [
                line("x_d'", DESIRED, &t, &s(&|k| rec[k].reference.q_dot.x), 4),
                line("x'", PALETTE[0], &t, &s(&|k| rec[k].q_dot.x), 4),
                line("y_d'", DESIRED, &t, &s(&|k| rec[k].reference.q_dot.y), 4),
                line("y'", PALETTE[1], &t, &s(&|k| rec[k].q_dot.y), 4),
                line("theta_d'", DESIRED, &t, &s(&|k| rec[k].reference.q_dot.z), 4),
                line("theta'", PALETTE[2], &t, &s(&|k| rec[k].q_dot.z), 4),
            ]}),
        ];
        if let Some(c) = &run.contact {
            plots.push(
                json!({"title": "Contact radius of each wheel", "unit": "mm", "step": true,
            "lines": (0..3).map(|i| line(&format!("L{}", i + 1), PALETTE[i], &t,
                &s(&|k| 1e3 * c.radii[k][i]), 2)).collect::<Vec<_>>()}),
            );
        }
        let v = super::log10_lyapunov(run);
        if v.iter().any(|x| x.is_finite()) {
            plots.push(
            json!({"title": "Lyapunov function of eq. (12), log10 (V / 1 V m)", "unit": "log10 V",
            "lines": [line("log10 V", PALETTE[0], &t, &v, 3)]}),
        );
        }
        plots
    }

    /// A run's page data.
    pub fn run_data(run: &Run) -> String {
        let s = &run.scenario;
        let robot = s.true_robot.unwrap_or(s.robot);
        let data = json!({
            "kind": "run",
            "title": s.name,
            "robot": robot_json(&robot, s.voltage_limit),
            "tracks": [track(&s.name, PALETTE[0], run)],
            "plots": run_plots(run),
        });
        data.to_string().replace("</", "<\\/")
    }

    /// A comparison's page data.
    pub fn compare_data(runs: &[&Run]) -> String {
        let s = &runs[0].scenario;
        let robot = s.true_robot.unwrap_or(s.robot);
        let tracks: Vec<Value> = runs
            .iter()
            .enumerate()
            .map(|(i, r)| {
                track(
                    r.scenario.controller.law.name(),
                    PALETTE[i % PALETTE.len()],
                    r,
                )
            })
            .collect();
        let per = |f: &dyn Fn(&Run, usize) -> f64, d: i32| -> Vec<Value> {
            runs.iter()
                .enumerate()
                .map(|(i, r)| {
                    let t: Vec<f64> = r.records.iter().map(|x| x.t).collect();
                    let v: Vec<f64> = (0..r.records.len()).map(|k| f(r, k)).collect();
                    line(
                        r.scenario.controller.law.name(),
                        PALETTE[i % PALETTE.len()],
                        &t,
                        &v,
                        d,
                    )
                })
                .collect()
        };
        let plots_json = vec![
            json!({"title": "Translation error |e_xy|", "unit": "mm",
                "lines": per(&|r, k| 1e3 * omnipbc_sim::compare::translation_error(&r.records[k]), 4)}),
            json!({"title": "Heading error e_theta", "unit": "mrad",
                "lines": per(&|r, k| 1e3 * tracking_error(&r.records[k]).z, 4)}),
            json!({"title": "Wheel 1 voltage (applied)", "unit": "V",
                "lines": per(&|r, k| r.records[k].u.x, 3)}),
        ];
        let data = json!({
            "kind": "compare",
            "title": s.name,
            "robot": robot_json(&robot, s.voltage_limit),
            "tracks": tracks,
            "plots": plots_json,
        });
        data.to_string().replace("</", "<\\/")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_keep_first_and_last_rows_and_at_most_the_cap() {
        for n in [1, 2, 999, 1000, 1001, 3001, 10_000] {
            let r = frame_rows(n);
            assert_eq!(r[0], 0);
            assert_eq!(*r.last().unwrap(), n - 1);
            assert!(r.len() <= MAX_FRAMES + 1, "{n}: {}", r.len());
            assert!(r.windows(2).all(|w| w[0] < w[1]));
        }
    }

    #[test]
    fn min_max_decimation_keeps_every_peak() {
        // A spike at an arbitrary row survives decimation; uniform striding would drop it.
        let mut v: Vec<f64> = (0..10_000).map(|k| (k as f64 * 0.01).sin()).collect();
        v[4321] = 7.0;
        v[8765] = -9.0;
        let d = min_max(&v, 100);
        assert!(d.len() <= 200);
        assert!(d.contains(&(4321, 7.0)));
        assert!(d.contains(&(8765, -9.0)));
        assert!(d.windows(2).all(|w| w[0].0 < w[1].0));
    }

    #[test]
    fn wheel_angles_give_the_drive_directions_of_b0() {
        // Columns of B_0 (eq. 5): (-1/2, sqrt3/2), (-1/2, -sqrt3/2), (1, 0).
        let cols = [
            (-0.5, 0.75f64.sqrt()),
            (-0.5, -(0.75f64.sqrt())),
            (1.0, 0.0),
        ];
        for (a, c) in WHEEL_ANGLES.iter().zip(cols) {
            assert!((-a.sin() - c.0).abs() < 1e-12 && (a.cos() - c.1).abs() < 1e-12);
        }
    }

    /// Every scenario of `scenarios/`, run.
    fn scenario_runs() -> Vec<Run> {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
        let mut files: Vec<_> = fs::read_dir(&dir)
            .expect("scenarios/")
            .map(|e| e.expect("entry").path())
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .collect();
        files.sort();
        assert!(files.len() >= 2, "{files:?}");
        files
            .iter()
            .map(|f| {
                let (s, _) = omnipbc_sim::scenario::Scenario::load(f).expect("a valid scenario");
                omnipbc_sim::report::run(&s)
            })
            .collect()
    }

    #[test]
    fn page_data_is_what_serde_json_writes_for_every_scenario() {
        let runs = scenario_runs();
        // Nominal, switched contact (wheels plant) and odometry runs among them.
        assert!(runs.iter().any(|r| r.contact.is_none()));
        assert!(runs.iter().any(|r| r.contact.is_some()));
        for run in &runs {
            assert_eq!(
                run_data(run),
                serde_reference::run_data(run),
                "{}",
                run.scenario.name
            );
        }
        // A name that needs escaping, in a run's and a comparison's data.
        let mut odd = runs[0].clone();
        odd.scenario.name = "a \"b\" \\ </script>\n\u{1}\u{1f} é".into();
        assert_eq!(run_data(&odd), serde_reference::run_data(&odd));
        let all: Vec<&Run> = std::iter::once(&odd).chain(&runs).collect();
        assert_eq!(compare_data(&all), serde_reference::compare_data(&all));
    }

    #[test]
    fn script_end_tags_in_names_are_escaped() {
        let data = to_json(&serde_json::json!({"title": "</script><b>"}));
        let mut html = Vec::new();
        super::write_page(&mut html, "a</script>", "", &data).unwrap();
        let html = String::from_utf8(html).unwrap();
        assert_eq!(html.matches("</script>").count(), 2, "{html}");
    }
}
