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

pub(crate) type Series<'a> = (&'a str, RGBColor, Vec<(f64, f64)>);

pub(crate) fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    // Pad by 6 % of the span, and by enough of the magnitude that a flat series (or one whose
    // span is below the values' round-off) still gets an axis of non-zero width.
    let pad = ((hi - lo) * 0.06)
        .max(1e-9)
        .max(1e-6 * lo.abs().max(hi.abs()));
    (lo - pad, hi + pad)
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

pub(crate) fn err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("plotting failed: {e:?}")
}

pub(crate) fn line_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series<'_>],
    markers: &[f64],
) -> Result<()> {
    let (x0, x1) = range(series.iter().flat_map(|s| s.2.iter().map(|p| p.0)));
    let (y0, y1) = range(series.iter().flat_map(|s| s.2.iter().map(|p| p.1)));
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(err)?;
    for &t in markers {
        chart
            .draw_series(LineSeries::new(
                [(t, y0), (t, y1)],
                GREY.mix(0.35).stroke_width(1),
            ))
            .map_err(err)?;
    }
    for (name, color, pts) in series {
        let c = *color;
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))
            .map_err(err)?
            .label(*name)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font(("sans-serif", 15))
        .background_style(WHITE.mix(0.85))
        .border_style(GREY)
        .draw()
        .map_err(err)?;
    Ok(())
}

/// A figure that can be drawn on any plotters backend (PNG and SVG share one drawing).
pub(crate) trait Drawing {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>;
}

/// Draws `fig` into `dir/name.png` and `dir/name.svg`, `size` pixels.
pub(crate) fn png_and_svg(
    dir: &Path,
    name: &str,
    size: (u32, u32),
    fig: &impl Drawing,
) -> Result<()> {
    let png_path = dir.join(format!("{name}.png"));
    {
        let root = BitMapBackend::new(&png_path, size).into_drawing_area();
        fig.draw(&root)?;
        root.present()
            .map_err(err)
            .with_context(|| format!("writing {}", png_path.display()))?;
    }
    let svg_path = dir.join(format!("{name}.svg"));
    {
        let root = SVGBackend::new(&svg_path, size).into_drawing_area();
        fig.draw(&root)?;
        root.present()
            .map_err(err)
            .with_context(|| format!("writing {}", svg_path.display()))?;
    }
    Ok(())
}
