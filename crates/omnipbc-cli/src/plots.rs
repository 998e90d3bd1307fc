//! Plotting primitives shared by every figure (the font bundled in `assets/fonts`, DejaVu
//! Sans, so that no system font is needed; colours; a line panel; PNG and SVG from one
//! drawing; a guard against panics inside the plotting library). The figures themselves are
//! in `run_plots`, `energy_plot`, `compare`, `analyze_cmd` and `sweep_plots`.

use anyhow::{anyhow, Context, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

static FONT: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

/// Registers the bundled font under the family name `sans-serif` (once per process).
pub fn register_font() -> Result<()> {
    let mut result = Ok(());
    REGISTER.call_once(|| {
        result =
            plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).map_err(|_| {
                anyhow!("the bundled font assets/fonts/DejaVuSans.ttf could not be loaded")
            });
    });
    result
}

pub(crate) const COLORS: [RGBColor; 3] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
];
/// Lighter versions of COLORS, for the odometry estimate.
pub(crate) const LIGHT: [RGBColor; 3] = [
    RGBColor(140, 190, 230),
    RGBColor(240, 150, 150),
    RGBColor(150, 215, 150),
];
pub(crate) const GREY: RGBColor = RGBColor(110, 110, 110);
/// The desired (reference) signal: drawn wide and light underneath the actual one, so that
/// both stay visible where they coincide.
pub(crate) const DESIRED: RGBColor = RGBColor(175, 175, 175);

pub(crate) type Series<'a> = (&'a str, RGBColor, Vec<(f64, f64)>);

/// The width in pixels of the legend column right of every line panel (legends sit outside
/// the data).
pub(crate) const LEGEND_WIDTH: u32 = 240;

/// The axis range of `values`: padded 6 % of the span. A flat series (span below round-off,
/// e.g. a heading error of 1e-18 in a run without rotation) gets a range of +-1 display unit
/// around it when it is near zero, +-10 % of its value otherwise, instead of an axis of
/// width 1e-9 labelled `0.0`, `-0.0`.
pub(crate) fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let mag = lo.abs().max(hi.abs());
    if hi - lo <= 1e-9 * mag.max(1.0) {
        let pad = if mag < 1e-6 { 1.0 } else { 0.1 * mag };
        let mid = 0.5 * (lo + hi);
        return (mid - pad, mid + pad);
    }
    let pad = (hi - lo) * 0.06;
    (lo - pad, hi + pad)
}

/// The range of `values` between their `q` and `1 - q` quantiles, padded: a panel whose
/// data has an isolated spike (dV/dt at t = 0) shows the rest. Returns the range and the
/// extreme values outside it, if any.
pub(crate) fn robust_range(
    values: impl Iterator<Item = f64>,
    q: f64,
) -> ((f64, f64), Option<(f64, f64)>) {
    let mut v: Vec<f64> = values.filter(|v| v.is_finite()).collect();
    if v.is_empty() {
        return ((-1.0, 1.0), None);
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let at = |p: f64| v[((p * (n - 1) as f64).round() as usize).min(n - 1)];
    let (lo, hi) = range([at(q), at(1.0 - q)].into_iter());
    let outside = (v[0] < lo || v[n - 1] > hi).then_some((v[0], v[n - 1]));
    ((lo, hi), outside)
}

/// Tick labels with as many decimals as the axis span needs, and no `-0`.
pub(crate) fn tick_label(span: f64) -> impl Fn(&f64) -> String {
    let decimals = if span > 0.0 && span.is_finite() {
        // About ten ticks: a step near span / 12 needs this many decimals.
        (-(span / 12.0).log10()).ceil().clamp(0.0, 9.0) as usize
    } else {
        1
    };
    move |v: &f64| {
        let s = format!("{v:.decimals$}");
        if s.trim_start_matches('-')
            .chars()
            .all(|c| c == '0' || c == '.')
        {
            s.trim_start_matches('-').to_string()
        } else {
            s
        }
    }
}

/// A vertical line across a panel at `x`: an unlabelled window mark (light grey), or a
/// labelled, coloured, dashed reference (the scenario's value, a boundary) with a legend entry.
pub(crate) struct Mark<'a> {
    pub x: f64,
    pub label: Option<&'a str>,
    pub color: RGBColor,
}

/// One line panel: the data, the marks, a legend column at the right.
pub(crate) struct Panel<'a> {
    pub caption: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub series: &'a [Series<'a>],
    pub marks: &'a [Mark<'a>],
    /// A fixed y range (values outside are drawn at its edge); `None`: from the data.
    pub y_range: Option<(f64, f64)>,
}

pub(crate) fn err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("plotting failed: {e:?}")
}

/// Unlabelled window marks at `xs`.
pub(crate) fn window_marks<'a>(xs: &[f64]) -> Vec<Mark<'a>> {
    xs.iter()
        .map(|&x| Mark {
            x,
            label: None,
            color: GREY,
        })
        .collect()
}

/// A line panel with unlabelled window marks at `markers`.
pub(crate) fn line_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series<'_>],
    markers: &[f64],
) -> Result<()> {
    panel(
        area,
        &Panel {
            caption,
            x_label,
            y_label,
            series,
            marks: &window_marks(markers),
            y_range: None,
        },
    )
}

/// Draws `p` on `area`: the chart on the left, its legend in a column at the right.
pub(crate) fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    p: &Panel<'_>,
) -> Result<()> {
    let (w, _) = area.dim_in_pixel();
    let (chart_area, legend_area) = area.split_horizontally(w.saturating_sub(LEGEND_WIDTH));
    let (x0, x1) = range(p.series.iter().flat_map(|s| s.2.iter().map(|q| q.0)));
    let (y0, y1) = p
        .y_range
        .unwrap_or_else(|| range(p.series.iter().flat_map(|s| s.2.iter().map(|q| q.1))));
    let mut chart = ChartBuilder::on(&chart_area)
        .caption(p.caption, ("sans-serif", 19))
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    let (fx, fy) = (tick_label(x1 - x0), tick_label(y1 - y0));
    chart
        .configure_mesh()
        .x_desc(p.x_label)
        .y_desc(p.y_label)
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .light_line_style(RGBColor(240, 240, 240))
        .bold_line_style(RGBColor(218, 218, 218))
        .draw()
        .map_err(err)?;
    let clip = |y: f64| y.clamp(y0, y1);
    for m in p.marks.iter().filter(|m| m.x >= x0 && m.x <= x1) {
        if m.label.is_some() {
            chart
                .draw_series(DashedLineSeries::new(
                    [(m.x, y0), (m.x, y1)],
                    8,
                    5,
                    m.color.stroke_width(2),
                ))
                .map_err(err)?;
        } else {
            chart
                .draw_series(LineSeries::new(
                    [(m.x, y0), (m.x, y1)],
                    m.color.mix(0.35).stroke_width(1),
                ))
                .map_err(err)?;
        }
    }
    for (_, color, pts) in p.series {
        let width = if *color == DESIRED { 6 } else { 2 };
        // A non-finite value breaks the line instead of being drawn somewhere.
        for segment in pts.split(|q| !q.1.is_finite()) {
            let clipped: Vec<(f64, f64)> = segment.iter().map(|&(x, y)| (x, clip(y))).collect();
            let px: Vec<(i32, i32)> = clipped.iter().map(|&q| chart.backend_coord(&q)).collect();
            for piece in sharp_turn_pieces(&px) {
                chart
                    .draw_series(LineSeries::new(
                        clipped[piece].iter().copied(),
                        color.stroke_width(width),
                    ))
                    .map_err(err)?;
            }
        }
    }
    let mut entries: Vec<(&str, RGBColor, bool)> =
        p.series.iter().map(|s| (s.0, s.1, false)).collect();
    entries.extend(
        p.marks
            .iter()
            .filter_map(|m| m.label.map(|l| (l, m.color, true))),
    );
    legend(&legend_area, &entries, 48)
}

/// The index ranges of the pieces a polyline (in pixels) is drawn in: it is cut at every
/// turn sharper than 120 degrees, where the bitmap backend's mitred join of a wide line would
/// shoot a spike far beyond the data (a reversal such as a clipped peak).
pub(crate) fn sharp_turn_pieces(px: &[(i32, i32)]) -> Vec<std::ops::Range<usize>> {
    let mut pieces = Vec::new();
    let mut start = 0;
    let mut last_dir: Option<(f64, f64)> = None;
    for k in 1..px.len() {
        let (dx, dy) = (
            f64::from(px[k].0 - px[k - 1].0),
            f64::from(px[k].1 - px[k - 1].1),
        );
        let n = dx.hypot(dy);
        if n == 0.0 {
            continue;
        }
        let dir = (dx / n, dy / n);
        if let Some(prev) = last_dir {
            if prev.0 * dir.0 + prev.1 * dir.1 < -0.5 {
                pieces.push(start..k);
                start = k - 1;
            }
        }
        last_dir = Some(dir);
    }
    pieces.push(start..px.len());
    pieces
}

/// A legend column: one entry per (label, colour, dashed), from `top` pixels down.
pub(crate) fn legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(&str, RGBColor, bool)],
    top: i32,
) -> Result<()> {
    for (k, (label, color, dashed)) in entries.iter().enumerate() {
        let y = top + 22 * k as i32;
        if *dashed {
            for x in [4, 18] {
                area.draw(&PathElement::new(
                    [(x, y), (x + 9, y)],
                    color.stroke_width(2),
                ))
                .map_err(err)?;
            }
        } else {
            let width = if *color == DESIRED { 6 } else { 3 };
            area.draw(&PathElement::new(
                [(4, y), (28, y)],
                color.stroke_width(width),
            ))
            .map_err(err)?;
        }
        area.draw(&Text::new(
            label.to_string(),
            (34, y - 8),
            ("sans-serif", 14).into_font().color(&BLACK),
        ))
        .map_err(err)?;
    }
    Ok(())
}

/// Runs plotting code so that a panic inside the plotting library (it overflows on some
/// extreme axis ranges) becomes an error: the caller then removes its temporary output and
/// reports it, instead of the process dying with a half-written directory.
pub(crate) fn guarded<T>(what: &str, f: impl FnOnce() -> Result<T>) -> Result<T> {
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    std::panic::set_hook(hook);
    match r {
        Ok(r) => r,
        Err(p) => {
            let msg = p
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| p.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown cause".into());
            Err(anyhow!(
                "plotting {what} failed inside the plotting library ({msg}); pass --no-plots to write the data without plots"
            ))
        }
    }
}

/// Calls `f` on every item of `items` on up to two threads (the cores of the machines this
/// runs on; each thread takes the next item not yet taken, so a long figure does not hold up
/// the others) and returns the first error in the items' order. A panic in `f` reaches the
/// caller with its own message (for [`guarded`]).
pub(crate) fn each_on_cores<T: Sync>(
    items: &[T],
    f: impl Fn(&T) -> Result<()> + Sync,
) -> Result<()> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .clamp(1, 2)
        .min(items.len().max(1));
    let next = AtomicUsize::new(0);
    let work = || {
        let mut done = Vec::new();
        loop {
            let i = next.fetch_add(1, Ordering::Relaxed);
            let Some(item) = items.get(i) else { break };
            done.push((i, f(item)));
        }
        done
    };
    let mut results = std::thread::scope(|scope| {
        let others: Vec<_> = (1..threads).map(|_| scope.spawn(work)).collect();
        let mut all = work();
        for h in others {
            match h.join() {
                Ok(done) => all.extend(done),
                Err(payload) => std::panic::resume_unwind(payload),
            }
        }
        all
    });
    results.sort_by_key(|(i, _)| *i);
    results.into_iter().try_for_each(|(_, r)| r)
}

/// A figure that can be drawn on any plotters backend (PNG and SVG share one drawing).
pub(crate) trait Drawing {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>;
}

/// The two files of a figure.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Format {
    Png,
    Svg,
}

impl Format {
    fn extension(self) -> &'static str {
        match self {
            Format::Png => "png",
            Format::Svg => "svg",
        }
    }
}

/// Draws `fig` into `dir/name.png` and `dir/name.svg`, `size` pixels: the two drawings on
/// the two cores ([`each_on_cores`]).
pub(crate) fn png_and_svg(
    dir: &Path,
    name: &str,
    size: (u32, u32),
    fig: &(impl Drawing + Sync),
) -> Result<()> {
    each_on_cores(&[Format::Png, Format::Svg], |&format| {
        draw_file(dir, name, size, fig, format)
    })
}

/// Draws `fig` into `dir/name.png` or `dir/name.svg`, `size` pixels.
pub(crate) fn draw_file(
    dir: &Path,
    name: &str,
    size: (u32, u32),
    fig: &impl Drawing,
    format: Format,
) -> Result<()> {
    let path = dir.join(format!("{name}.{}", format.extension()));
    match format {
        Format::Png => present(
            BitMapBackend::new(&path, size).into_drawing_area(),
            fig,
            &path,
        ),
        Format::Svg => present(SVGBackend::new(&path, size).into_drawing_area(), fig, &path),
    }
}

/// Draws `fig` on `root` and writes the file, `path`.
fn present<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    fig: &impl Drawing,
    path: &Path,
) -> Result<()> {
    fig.draw(&root)?;
    root.present()
        .map_err(err)
        .with_context(|| format!("writing {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_on_cores_calls_every_item_once_and_returns_the_first_error_in_order() {
        use std::sync::atomic::{AtomicUsize, Ordering};
        let calls: Vec<AtomicUsize> = (0..7).map(|_| AtomicUsize::new(0)).collect();
        let items: Vec<usize> = (0..7).collect();
        let r = each_on_cores(&items, |&i| {
            calls[i].fetch_add(1, Ordering::Relaxed);
            // The later item fails fast, the earlier one slowly: the order decides, not time.
            match i {
                1 => {
                    std::thread::sleep(std::time::Duration::from_millis(20));
                    Err(anyhow!("item 1"))
                }
                4 => Err(anyhow!("item 4")),
                _ => Ok(()),
            }
        });
        assert_eq!(r.unwrap_err().to_string(), "item 1");
        assert!(calls.iter().all(|c| c.load(Ordering::Relaxed) == 1));
        assert!(each_on_cores(&items, |_| Ok(())).is_ok());
        assert!(each_on_cores(&[] as &[usize], |_| Err(anyhow!("none"))).is_ok());
        // A panic in any item reaches `guarded` with its own message.
        let e = guarded("the test", || {
            each_on_cores(&items, |&i| {
                if i == 5 {
                    panic!("figure 5 broke");
                }
                Ok(())
            })
        })
        .unwrap_err();
        assert!(e.to_string().contains("figure 5 broke"), "{e}");
    }

    #[test]
    fn lines_are_cut_at_reversals_only() {
        // A straight run, a reversal at index 2 (down then up), a right angle at index 4.
        let px = [(0, 0), (0, 10), (0, 20), (0, 5), (0, 0), (10, 0)];
        let pieces = sharp_turn_pieces(&px);
        assert_eq!(pieces, vec![0..3, 2..6]);
        // Every point is drawn; consecutive pieces share their cut vertex.
        assert_eq!(pieces.first().unwrap().start, 0);
        assert_eq!(pieces.last().unwrap().end, px.len());
    }

    #[test]
    fn flat_series_get_a_visible_axis() {
        let (lo, hi) = range([1e-18, -1e-18, 0.0].into_iter());
        assert_eq!((lo, hi), (-1.0, 1.0));
        let (lo, hi) = range([5.0, 5.0].into_iter());
        assert!((lo - 4.5).abs() < 1e-12 && (hi - 5.5).abs() < 1e-12);
        let (lo, hi) = range([0.0, 10.0].into_iter());
        assert!((lo + 0.6).abs() < 1e-12 && (hi - 10.6).abs() < 1e-12);
    }

    #[test]
    fn tick_labels_have_no_negative_zero() {
        let f = tick_label(2e-3);
        assert_eq!(f(&-0.0), "0.0000");
        assert_eq!(f(&-1e-7), "0.0000");
        assert_eq!(f(&-0.0005), "-0.0005");
        assert_eq!(tick_label(30.0)(&15.0), "15");
    }

    #[test]
    fn robust_range_leaves_an_isolated_spike_off_scale() {
        let mut v: Vec<f64> = (0..1000).map(|k| (k as f64 * 0.1).sin() * 0.1).collect();
        v[0] = -4.0;
        let ((lo, hi), outside) = robust_range(v.iter().copied(), 0.005);
        assert!(lo > -0.2 && hi < 0.2, "{lo} {hi}");
        assert_eq!(outside.map(|o| o.0), Some(-4.0));
    }
}
