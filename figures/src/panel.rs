//! A figure's panels and curves, and how they are drawn: one colour per kind of curve,
//! dashed curves over the measured ones, stacked panels in rows of columns.

use crate::stride;
use plotters::prelude::*;
use std::path::Path;

/// (x, y) pairs of every `stride(n)`-th sample.
pub(crate) fn decimate(x: &[f64], y: &[f64]) -> Vec<(f64, f64)> {
    let k = stride(x.len().min(y.len()));
    x.iter()
        .zip(y)
        .step_by(k)
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .map(|(a, b)| (*a, *b))
        .collect()
}

/// The dashes of a dashed curve, and the gaps between them [px].
pub(crate) const DASH_PX: u32 = 7;
pub(crate) const DASH_GAP_PX: u32 = 5;

/// What a curve is, which sets how it is drawn: one colour for one thing in every
/// panel and figure (issue 41: a swap mark was green in one panel and yellow in the
/// next, while green also meant "loop").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Kind {
    /// Measured: solid, coloured by its place among its panel's measured curves
    /// ([`MEASURED`])
    Measured,
    /// What a measured curve is compared with (a reference q_d, the commanded input,
    /// a replay): dashed, [`REFERENCE`]
    Reference,
    /// A limit (±v_max): dashed, [`LIMIT`]
    Limit,
    /// Swap marks: dashed, [`SWAP`]
    Swap,
}

/// The measured curves' colours, by their place in the panel.
pub(crate) const MEASURED: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];
/// A reference's colour (orange: no text or axis is drawn in it).
pub(crate) const REFERENCE: RGBColor = RGBColor(255, 127, 14);
/// A limit's colour.
pub(crate) const LIMIT: RGBColor = RGBColor(214, 39, 40);
/// The swap marks' colour.
pub(crate) const SWAP: RGBColor = RGBColor(127, 127, 127);

impl Kind {
    /// Its colour; a measured curve's by `measured_index`, its place among the panel's.
    pub(crate) fn colour(self, measured_index: usize) -> RGBColor {
        match self {
            Kind::Measured => MEASURED[measured_index % MEASURED.len()],
            Kind::Reference => REFERENCE,
            Kind::Limit => LIMIT,
            Kind::Swap => SWAP,
        }
    }
}

/// One curve of a panel: all but the measured ones (a reference, a limit, swap marks)
/// are drawn dashed over the measured ones.
pub(crate) struct Series {
    pub(crate) name: String,
    pub(crate) points: Vec<(f64, f64)>,
    pub(crate) kind: Kind,
}

impl Series {
    pub(crate) fn dashed(&self) -> bool {
        self.kind != Kind::Measured
    }
}

/// One panel: a joint's curves.
pub(crate) struct Panel {
    pub(crate) title: String,
    pub(crate) y_label: String,
    pub(crate) series: Vec<Series>,
}

pub(crate) fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-9);
    // Values that cannot be negative (a period, a latency) get no axis below 0: the
    // period figure's lines seemed to dip under 0 µs (issue 41).
    let floor = if lo >= 0.0 { 0.0 } else { f64::NEG_INFINITY };
    ((lo - pad).max(floor), hi + pad)
}

/// Draws `panels` in rows of `columns` (row by row), with the x axis `x_label`, into
/// `path` (`.svg`) and the same path with `.png`.
pub(crate) fn draw(
    path: &Path,
    caption: &str,
    x_label: &str,
    panels: &[Panel],
    columns: usize,
) -> anyhow::Result<()> {
    let columns = columns.max(1);
    let rows = panels.len().div_ceil(columns);
    let size = (
        if columns == 1 {
            1000
        } else {
            700 * columns as u32
        },
        60 + 260 * rows as u32,
    );
    svg_and_png!(path, size, draw_on(caption, x_label, panels, columns))
}

/// [`draw`] on one backend.
pub(crate) fn draw_on<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    caption: &str,
    x_label: &str,
    panels: &[Panel],
    columns: usize,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("drawing: {e}");
    root.fill(&WHITE).map_err(e)?;
    let root = root.titled(caption, ("sans-serif", 22)).map_err(e)?;
    let areas = root.split_evenly((panels.len().div_ceil(columns), columns));
    for (panel, area) in panels.iter().zip(areas.iter()) {
        draw_panel(area, x_label, panel)?;
    }
    root.present().map_err(e)?;
    Ok(())
}

/// One panel of [`draw_on`] in its area.
fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    x_label: &str,
    panel: &Panel,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("drawing: {e}");
    let all = || panel.series.iter().flat_map(|s| s.points.iter());
    let (x0, x1) = range(all().map(|p| p.0));
    let (y0, y1) = range(all().map(|p| p.1));
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 16))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(&panel.y_label)
        .draw()
        .map_err(e)?;
    // The measured curves first, then the dashed ones (references, limits, swap
    // marks) over them: a reference drawn under the measured curve was hidden
    // wherever the two agreed (issue 41). Each takes its kind's colour.
    let solid_then_dashed = panel
        .series
        .iter()
        .filter(|s| !s.dashed())
        .enumerate()
        .chain(panel.series.iter().filter(|s| s.dashed()).map(|s| (0, s)));
    for (i, s) in solid_then_dashed {
        let style = s.kind.colour(i).stroke_width(2);
        let points = s.points.iter().copied();
        let drawn = if s.dashed() {
            chart.draw_series(DashedLineSeries::new(points, DASH_PX, DASH_GAP_PX, style))
        } else {
            chart.draw_series(LineSeries::new(points, style))
        };
        drawn
            .map_err(e)?
            .label(s.name.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(e)?;
    Ok(())
}

/// A curve of `y` against `x`, drawn from every `stride(n)`-th sample.
pub(crate) fn curve(name: &str, x: &[f64], y: &[f64], kind: Kind) -> Series {
    Series {
        name: name.to_string(),
        points: decimate(x, y),
        kind,
    }
}

/// `series` with the swaps at `swaps_s` marked across their range.
pub(crate) fn with_swaps(mut series: Vec<Series>, swaps_s: &[f64]) -> Vec<Series> {
    let (lo, hi) = range(series.iter().flat_map(|s| s.points.iter().map(|p| p.1)));
    series.extend(marks("swap", swaps_s, lo, hi));
    series
}

/// Vertical marks at times `at_s` spanning `[lo, hi]`, as one series (a polyline per
/// mark would count as many series).
pub(crate) fn marks(name: &str, at_s: &[f64], lo: f64, hi: f64) -> Option<Series> {
    if at_s.is_empty() {
        return None;
    }
    let mut points = Vec::new();
    for &t in at_s {
        points.extend([(t, lo), (t, hi), (t, lo)]);
    }
    Some(Series {
        name: name.to_string(),
        points,
        kind: Kind::Swap,
    })
}
