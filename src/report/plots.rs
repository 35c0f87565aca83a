//! Generic plot builders → standalone SVG documents (plotters' SVG backend: vector, text as
//! `<text>` elements, no font files — plotters is built without `ttf`/`ab_glyph`, so it only
//! estimates text extents). Line plots with optional log axes, shaded bands (confidence
//! intervals), shaded x spans (e.g. GNSS outages) and a legend; the report's figures, and any
//! stage's figures, are built from these.

use plotters::prelude::*;

/// Figure size [px] (the SVG has a `viewBox`, so it scales).
const SIZE: (u32, u32) = (720, 430);

/// Margin around the chart and the heights/widths of the x and y label areas [px].
const MARGIN: u32 = 12;
const X_LABEL_AREA: u32 = 44;
const Y_LABEL_AREA: u32 = 72;

/// Colour-blind-safe palette (Okabe–Ito, without yellow), cycled by [`Series::colour`].
const PALETTE: [(u8, u8, u8); 7] = [
    (0, 114, 178),
    (213, 94, 0),
    (0, 158, 115),
    (204, 121, 167),
    (86, 180, 233),
    (230, 159, 0),
    (0, 0, 0),
];

/// Why a plot could not be drawn.
#[derive(Debug, thiserror::Error)]
#[error("plot `{title}`: {message}")]
pub struct PlotError {
    pub title: String,
    pub message: String,
}

/// An axis: its label (with the unit) and whether it is logarithmic.
#[derive(Clone, Debug)]
pub struct PlotAxis {
    pub label: String,
    pub log: bool,
}

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stroke {
    Solid,
    Dashed,
    /// A solid line twice as wide (highlighted stretches, e.g. outages on a track).
    Thick,
    /// Markers only, no line.
    Markers,
}

/// A curve: (x, y) points in the axes' units.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend entry (empty: not in the legend).
    pub label: String,
    pub points: Vec<(f64, f64)>,
    /// Index into the palette.
    pub colour: usize,
    pub stroke: Stroke,
}

/// A shaded region between `lo` and `hi` along `x` (a confidence interval, a noise band).
#[derive(Clone, Debug)]
pub struct Band {
    /// Legend entry (empty: not in the legend).
    pub label: String,
    pub x: Vec<f64>,
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    pub colour: usize,
}

/// A line plot.
#[derive(Clone, Debug)]
pub struct Plot {
    /// Used in error messages only (the caption is the report's).
    pub title: String,
    pub x: PlotAxis,
    pub y: PlotAxis,
    pub series: Vec<Series>,
    pub bands: Vec<Band>,
    /// Shaded x intervals [x units], e.g. outages on a time axis.
    pub spans: Vec<(f64, f64)>,
    /// One x unit as long on the page as one y unit (maps, tracks); linear axes only.
    pub equal_scale: bool,
}

impl Series {
    /// A series from parallel x and y slices.
    pub fn new(
        label: impl Into<String>,
        x: &[f64],
        y: &[f64],
        colour: usize,
        stroke: Stroke,
    ) -> Series {
        Series {
            label: label.into(),
            points: x.iter().copied().zip(y.iter().copied()).collect(),
            colour,
            stroke,
        }
    }
}

impl Plot {
    /// An empty plot with these axes.
    pub fn new(title: impl Into<String>, x: PlotAxis, y: PlotAxis) -> Plot {
        Plot {
            title: title.into(),
            x,
            y,
            series: Vec::new(),
            bands: Vec::new(),
            spans: Vec::new(),
            equal_scale: false,
        }
    }

    /// The SVG document.
    pub fn to_svg(&self) -> Result<String, PlotError> {
        let mut svg = String::new();
        self.draw(&mut svg).map_err(|message| PlotError {
            title: self.title.clone(),
            message,
        })?;
        Ok(svg)
    }

    fn draw(&self, out: &mut String) -> Result<(), String> {
        let tx = transform(self.x.log);
        let ty = transform(self.y.log);
        let xs = self
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.0))
            .chain(self.bands.iter().flat_map(|b| b.x.iter().copied()));
        let ys = self
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.1))
            .chain(
                self.bands
                    .iter()
                    .flat_map(|b| b.lo.iter().chain(&b.hi).copied()),
            );
        let xr = range(xs.filter_map(tx)).ok_or("no finite x value to plot")?;
        let yr = range(ys.filter_map(ty)).ok_or("no finite y value to plot")?;
        let (xr, yr) = if self.equal_scale {
            equal_scale(xr, yr)
        } else {
            (xr, yr)
        };
        let e = |e: DrawingAreaErrorKind<_>| e.to_string();
        let root = SVGBackend::with_string(out, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(e)?;
        let mut chart = ChartBuilder::on(&root)
            .margin(MARGIN)
            .x_label_area_size(X_LABEL_AREA)
            .y_label_area_size(Y_LABEL_AREA)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
            .map_err(e)?;
        let (lx, ly) = (self.x.log, self.y.log);
        let fx = move |v: &f64| tick(*v, lx);
        let fy = move |v: &f64| tick(*v, ly);
        chart
            .configure_mesh()
            .x_desc(self.x.label.as_str())
            .y_desc(self.y.label.as_str())
            .x_label_formatter(&fx)
            .y_label_formatter(&fy)
            .x_labels(ticks(xr, lx))
            .y_labels(ticks(yr, ly))
            .label_style(("sans-serif", 13))
            .axis_desc_style(("sans-serif", 14))
            .light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(210, 210, 210))
            .draw()
            .map_err(e)?;
        let grey = RGBColor(120, 120, 120).mix(0.18);
        for &(a, b) in &self.spans {
            if let (Some(a), Some(b)) = (tx(a), tx(b)) {
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(a, yr.0), (b, yr.1)],
                        grey.filled(),
                    )))
                    .map_err(e)?;
            }
        }
        for band in &self.bands {
            let c = colour(band.colour);
            let upper: Vec<(f64, f64)> = points(&band.x, &band.hi, tx, ty);
            let mut lower: Vec<(f64, f64)> = points(&band.x, &band.lo, tx, ty);
            lower.reverse();
            let drawn = chart
                .draw_series(std::iter::once(Polygon::new(
                    upper.into_iter().chain(lower).collect::<Vec<_>>(),
                    c.mix(0.18).filled(),
                )))
                .map_err(e)?;
            if !band.label.is_empty() {
                drawn.label(band.label.as_str()).legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 20, y + 5)], c.mix(0.25).filled())
                });
            }
        }
        for s in &self.series {
            let c = colour(s.colour);
            let style = c.stroke_width(2);
            let xs: Vec<f64> = s.points.iter().map(|p| p.0).collect();
            let ys: Vec<f64> = s.points.iter().map(|p| p.1).collect();
            let pts = points(&xs, &ys, tx, ty);
            let drawn = match s.stroke {
                Stroke::Solid => chart.draw_series(LineSeries::new(pts, style)),
                Stroke::Dashed => chart.draw_series(DashedLineSeries::new(pts, 7, 5, style)),
                Stroke::Thick => chart.draw_series(LineSeries::new(pts, c.stroke_width(4))),
                Stroke::Markers => {
                    chart.draw_series(pts.into_iter().map(|p| Circle::new(p, 3, c.filled())))
                }
            }
            .map_err(e)?;
            if !s.label.is_empty() {
                let anno = drawn.label(s.label.as_str());
                if s.stroke == Stroke::Markers {
                    anno.legend(move |(x, y)| Circle::new((x + 10, y), 3, c.filled()));
                } else {
                    let width = if s.stroke == Stroke::Thick { 4 } else { 2 };
                    anno.legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(width))
                    });
                }
            }
        }
        let labelled = self.series.iter().any(|s| !s.label.is_empty())
            || self.bands.iter().any(|b| !b.label.is_empty());
        if labelled {
            chart
                .configure_series_labels()
                .label_font(("sans-serif", 12))
                .background_style(WHITE.mix(0.85))
                .border_style(RGBColor(160, 160, 160))
                .position(SeriesLabelPosition::UpperRight)
                .draw()
                .map_err(e)?;
        }
        root.present().map_err(e)?;
        Ok(())
    }
}

/// The palette colour `k` (cycled).
fn colour(k: usize) -> RGBColor {
    let (r, g, b) = PALETTE[k % PALETTE.len()];
    RGBColor(r, g, b)
}

/// The map from data to plot coordinates: log10 on log axes (non-positive values dropped).
fn transform(log: bool) -> impl Fn(f64) -> Option<f64> + Copy {
    move |v: f64| {
        let t = if log {
            if v > 0.0 { v.log10() } else { f64::NAN }
        } else {
            v
        };
        t.is_finite().then_some(t)
    }
}

/// Transformed finite points.
fn points(
    x: &[f64],
    y: &[f64],
    tx: impl Fn(f64) -> Option<f64>,
    ty: impl Fn(f64) -> Option<f64>,
) -> Vec<(f64, f64)> {
    x.iter()
        .zip(y)
        .filter_map(|(&a, &b)| Some((tx(a)?, ty(b)?)))
        .collect()
}

/// The padded range of the values (a unit range around a single value).
fn range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if !(lo.is_finite() && hi.is_finite()) {
        return None;
    }
    let pad = if hi > lo { 0.04 * (hi - lo) } else { 0.5 };
    Some((lo - pad, hi + pad))
}

/// The x and y ranges widened about their centres so that a unit of either spans as many
/// pixels of the plotting area (the figure less its margins and label areas).
fn equal_scale(x: (f64, f64), y: (f64, f64)) -> ((f64, f64), (f64, f64)) {
    let w = f64::from(SIZE.0 - 2 * MARGIN - Y_LABEL_AREA);
    let h = f64::from(SIZE.1 - 2 * MARGIN - X_LABEL_AREA);
    let per_px = ((x.1 - x.0) / w).max((y.1 - y.0) / h);
    let widen = |r: (f64, f64), px: f64| {
        let (c, half) = (0.5 * (r.0 + r.1), 0.5 * per_px * px);
        (c - half, c + half)
    };
    (widen(x, w), widen(y, h))
}

/// How many tick labels to ask for: one per decade on log axes, else ten.
fn ticks(r: (f64, f64), log: bool) -> usize {
    if log {
        ((r.1 - r.0).ceil() as usize + 1).clamp(2, 12)
    } else {
        10
    }
}

/// A tick label: `10^k` (superscript) at whole decades of a log axis and nothing between,
/// else a short plain number.
fn tick(v: f64, log: bool) -> String {
    if log {
        if (v - v.round()).abs() > 1e-6 {
            return String::new();
        }
        let k = v.round() as i64;
        let sup: String = k
            .to_string()
            .chars()
            .map(|c| match c {
                '-' => '⁻',
                d => ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'][d as usize - '0' as usize],
            })
            .collect();
        return format!("10{sup}");
    }
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e5).contains(&a) {
        format!("{v:.1e}")
    } else {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        if s == "-0" {
            "0".to_owned()
        } else {
            s.to_owned()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn log_plot() -> Plot {
        let x: Vec<f64> = (0..20).map(|k| 0.01 * 2f64.powi(k)).collect();
        let y: Vec<f64> = x.iter().map(|t| 0.1 / t.sqrt()).collect();
        let mut p = Plot::new(
            "adev",
            PlotAxis {
                label: "τ [s]".into(),
                log: true,
            },
            PlotAxis {
                label: "σ(τ) [rad/s]".into(),
                log: true,
            },
        );
        p.series
            .push(Series::new("x axis", &x, &y, 0, Stroke::Solid));
        p.series.push(Series::new("", &x, &y, 1, Stroke::Dashed));
        p.bands.push(Band {
            label: "95 % CI".into(),
            x: x.clone(),
            lo: y.iter().map(|v| v * 0.9).collect(),
            hi: y.iter().map(|v| v * 1.1).collect(),
            colour: 0,
        });
        p.spans.push((1.0, 2.0));
        p
    }

    #[test]
    fn svg_is_vector_with_text_elements_and_labels() {
        let svg = log_plot().to_svg().unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert!(svg.contains("viewBox=\"0 0 720 430\""));
        assert!(svg.contains("<text") && svg.contains("τ [s]"));
        assert!(svg.contains("x axis") && svg.contains("95 % CI"));
        // τ spans 0.01 … 5243 s: the decades 10⁻² … 10³ are labelled.
        for label in ["10⁻²", "10⁻¹", "10⁰", "10¹", "10²", "10³"] {
            assert!(svg.contains(label), "{label}");
        }
        assert!(!svg.contains("<image") && !svg.contains("href"));
    }

    #[test]
    fn log_axes_drop_non_positive_values_and_empty_plots_fail() {
        let mut p = log_plot();
        p.series[0].points.push((-1.0, 0.0));
        assert!(p.to_svg().is_ok());
        let empty = Plot::new("e", p.x.clone(), p.y.clone());
        let err = empty.to_svg().unwrap_err();
        assert!(err.to_string().contains("plot `e`: no finite x value"));
    }

    #[test]
    fn equal_scales_give_both_axes_the_same_metres_per_pixel() {
        // A 100 m × 100 m square in the 624 px × 362 px plotting area: the y range stays,
        // the x range widens to 100 × 624 / 362 m about its centre.
        let (x, y) = equal_scale((0.0, 100.0), (-50.0, 50.0));
        assert_eq!(y, (-50.0, 50.0));
        let half = 50.0 * 624.0 / 362.0;
        assert!((x.0 - (50.0 - half)).abs() < 1e-9 && (x.1 - (50.0 + half)).abs() < 1e-9);
        // A long east-west track: x stays, y widens.
        let (x, y) = equal_scale((0.0, 1000.0), (0.0, 10.0));
        assert_eq!(x, (0.0, 1000.0));
        assert!(((y.1 - y.0) - 1000.0 * 362.0 / 624.0).abs() < 1e-9);
        assert!((y.0 + y.1 - 10.0).abs() < 1e-9);
        let mut p = Plot::new(
            "track",
            PlotAxis {
                label: "east [m]".into(),
                log: false,
            },
            PlotAxis {
                label: "north [m]".into(),
                log: false,
            },
        );
        p.equal_scale = true;
        p.series.push(Series::new(
            "in outage",
            &[0.0, 10.0],
            &[0.0, 5.0],
            0,
            Stroke::Thick,
        ));
        let svg = p.to_svg().unwrap();
        assert!(svg.contains("stroke-width=\"4\"") && svg.contains("in outage"));
    }

    #[test]
    fn tick_labels() {
        assert_eq!(tick(-3.0, true), "10⁻³");
        assert_eq!(tick(12.0, true), "10¹²");
        assert_eq!(tick(0.5, true), "");
        assert_eq!(tick(0.25, false), "0.25");
        assert_eq!(tick(-0.0, false), "0");
        assert_eq!(tick(2e-5, false), "2.0e-5");
    }
}
