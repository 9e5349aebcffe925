//! Charts of the command line's results, with one palette: a line chart made of [`Line`]s
//! and [`Band`]s ([`LineChart`]), panels stacked in one PNG written atomically
//! ([`save_png`]), and the charts of `eval`, `sweep`, `curve` and `plot-loss` built from plain
//! numbers ([`eval_chart`], [`eval_panels`], [`sweep_chart`], [`curve_chart`], [`loss_chart`], [`rl_charts`]).

mod results;
mod rl;

pub use results::{
    CurvePoint, EvalSeries, LossRow, curve_chart, eval_chart, eval_panels, loss_chart, sweep_chart,
};
pub use rl::{RlCurveRow, rl_charts};

use crate::RenderError;
use crate::draw::{self, FONT, de};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// The one palette of the charts: a colour per role, and the ten series colours (Tableau 10)
/// for many policies.
pub mod palette {
    use plotters::style::RGBColor;
    /// The main series (a mean, a training loss).
    pub const PRIMARY: RGBColor = RGBColor(30, 80, 230);
    /// The second series (a median, a validation loss).
    pub const SECONDARY: RGBColor = RGBColor(230, 120, 0);
    /// A third series (the weight average, the perfect predictor).
    pub const TERTIARY: RGBColor = RGBColor(0, 150, 70);
    /// A reference level (the teacher).
    pub const REFERENCE: RGBColor = RGBColor(110, 110, 110);
    /// The `k`-th of many series (policies of one table).
    pub fn series(k: usize) -> RGBColor {
        crate::draw::SERIES[k % crate::draw::SERIES.len()]
    }
}

/// One series of a line chart (an empty label leaves it out of the legend).
#[derive(Clone, Debug)]
pub struct Line {
    /// Its legend entry.
    pub label: String,
    /// Its points, in x order.
    pub points: Vec<(f64, f64)>,
    /// Its colour.
    pub colour: RGBColor,
    /// Its stroke width in pixels.
    pub width: u32,
    /// Whether each point gets a dot.
    pub markers: bool,
}

impl Line {
    /// A line without markers.
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>, colour: RGBColor, width: u32) -> Self {
        Self {
            label: label.into(),
            points,
            colour,
            width,
            markers: false,
        }
    }

    /// The same line with a dot on each point.
    pub fn with_markers(mut self) -> Self {
        self.markers = true;
        self
    }
}

/// A shaded band between two curves (a spread around a mean).
#[derive(Clone, Debug)]
pub struct Band {
    /// Its legend entry.
    pub label: String,
    /// `(x, low, high)`, in x order.
    pub points: Vec<(f64, f64, f64)>,
    /// Its colour (drawn at 15% opacity).
    pub colour: RGBColor,
}

/// Where a chart's legend goes.
#[derive(Clone, Copy, Debug)]
pub enum Legend {
    /// Top left.
    UpperLeft,
    /// Top right.
    UpperRight,
}

/// A line chart: axes, bands, lines and a legend.
#[derive(Clone, Debug)]
pub struct LineChart {
    /// The caption above it.
    pub caption: String,
    /// The caption's font size.
    pub caption_size: u32,
    /// The x axis' description.
    pub x_desc: String,
    /// The y axis' description.
    pub y_desc: String,
    /// The x range.
    pub x: (f64, f64),
    /// The y range.
    pub y: (f64, f64),
    /// A logarithmic y axis.
    pub log_y: bool,
    /// Decimals of the x and y tick labels.
    pub decimals: (usize, usize),
    /// Tick labels of x in thousands (`12k`).
    pub x_thousands: bool,
    /// Shaded bands, drawn first.
    pub bands: Vec<Band>,
    /// Lines, drawn in order.
    pub lines: Vec<Line>,
    /// The legend's corner.
    pub legend: Legend,
}

impl LineChart {
    /// An empty chart on the given ranges.
    pub fn new(caption: impl Into<String>, x_desc: &str, y_desc: &str, x: (f64, f64), y: (f64, f64)) -> Self {
        Self {
            caption: caption.into(),
            caption_size: 18,
            x_desc: x_desc.into(),
            y_desc: y_desc.into(),
            x,
            y,
            log_y: false,
            decimals: (1, 0),
            x_thousands: false,
            bands: Vec::new(),
            lines: Vec::new(),
            legend: Legend::UpperRight,
        }
    }

    /// Draws the chart on `area`.
    pub fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), RenderError> {
        let (dx, dy) = self.decimals;
        let thousands = self.x_thousands;
        let x_fmt = move |v: &f64| {
            if thousands {
                format!("{:.0}k", v / 1000.0)
            } else {
                format!("{v:.dx$}")
            }
        };
        let y_fmt = move |v: &f64| format!("{v:.dy$}");
        let mut builder = ChartBuilder::on(area);
        builder
            .caption(&self.caption, (FONT, self.caption_size))
            .margin(14)
            .x_label_area_size(40)
            .y_label_area_size(60);
        // The two axis kinds are two chart types; each is configured the same way.
        macro_rules! finish {
            ($chart:expr) => {{
                let mut chart = $chart.map_err(de)?;
                chart
                    .configure_mesh()
                    .x_desc(&self.x_desc)
                    .y_desc(&self.y_desc)
                    .x_label_formatter(&x_fmt)
                    .y_label_formatter(&y_fmt)
                    .label_style((FONT, 13))
                    .draw()
                    .map_err(de)?;
                self.series(&mut chart)
            }};
        }
        let xs = self.x.0..self.x.1;
        if self.log_y {
            finish!(builder.build_cartesian_2d(xs, (self.y.0..self.y.1).log_scale()))
        } else {
            finish!(builder.build_cartesian_2d(xs, self.y.0..self.y.1))
        }
    }

    fn series<'a, DB: DrawingBackend + 'a, X, Y>(
        &self,
        chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    ) -> Result<(), RenderError>
    where
        X: Ranged<ValueType = f64>,
        Y: Ranged<ValueType = f64>,
    {
        for band in &self.bands {
            let shade = band.colour.mix(0.15);
            let outline: Vec<(f64, f64)> = band
                .points
                .iter()
                .map(|&(x, _, hi)| (x, hi))
                .chain(band.points.iter().rev().map(|&(x, lo, _)| (x, lo)))
                .collect();
            chart
                .draw_series(std::iter::once(Polygon::new(outline, shade)))
                .map_err(de)?
                .label(&band.label)
                .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 18, y + 5)], shade.filled()));
        }
        for line in &self.lines {
            let style = line.colour.stroke_width(line.width);
            let drawn = chart
                .draw_series(LineSeries::new(line.points.iter().copied(), style))
                .map_err(de)?;
            if !line.label.is_empty() {
                drawn
                    .label(&line.label)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], style));
            }
            if line.markers {
                let fill = line.colour.filled();
                chart
                    .draw_series(line.points.iter().map(|&p| Circle::new(p, 4, fill)))
                    .map_err(de)?;
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .label_font((FONT, 13))
            .position(match self.legend {
                Legend::UpperLeft => SeriesLabelPosition::UpperLeft,
                Legend::UpperRight => SeriesLabelPosition::UpperRight,
            })
            .draw()
            .map_err(de)
    }
}

/// Writes `panels`, stacked top to bottom, each `width x panel_height` pixels, as the PNG
/// `path`: drawn into a temporary file beside it and renamed into place, so a failure never
/// leaves a half-written picture.
pub fn save_png(path: &Path, width: u32, panel_height: u32, panels: &[LineChart]) -> Result<(), RenderError> {
    draw::init_fonts();
    gridnav_files::write_via_temp(path, |tmp| {
        let height = panel_height * panels.len().max(1) as u32;
        let area = BitMapBackend::new(tmp, (width, height)).into_drawing_area();
        area.fill(&WHITE).map_err(de)?;
        for (panel, chart) in area.split_evenly((panels.len().max(1), 1)).iter().zip(panels) {
            chart.draw(panel)?;
        }
        area.present().map_err(de)
    })
}
