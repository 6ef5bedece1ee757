//! Box plots of per-frame scores, one box per (video, method), in SVG and PNG.
//!
//! Boxes are drawn from the same numpy-linear quartiles as the tables; whiskers reach the most extreme
//! score within 1.5 IQR of the box (Tukey, as matplotlib's default), scores beyond are drawn as outliers.
//! Text is rendered with DejaVu Sans embedded from the `dejavu` crate through plotters' `ab_glyph`
//! backend, so neither SVG nor PNG output needs a system font library.

use std::path::Path;
use std::sync::OnceLock;

use image::{Rgb, RgbImage};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::{MetricsError, Result};
use crate::io::write_atomic;
use crate::report::{Report, Subset};
use crate::stats::{median_sorted, quantile_sorted};

/// Tableau 10, the default method colours: method `i` (its column in the report) gets
/// [`method_colour`]`(i)`.
pub const PALETTE: [Rgb<u8>; 10] = [
    Rgb([31, 119, 180]),
    Rgb([255, 127, 14]),
    Rgb([44, 160, 44]),
    Rgb([214, 39, 40]),
    Rgb([148, 103, 189]),
    Rgb([140, 86, 75]),
    Rgb([227, 119, 194]),
    Rgb([127, 127, 127]),
    Rgb([188, 189, 34]),
    Rgb([23, 190, 207]),
];

/// The colour of the method in column `index` of a report, in every figure (box plots, line plots):
/// [`PALETTE`], cycled.
pub fn method_colour(index: usize) -> Rgb<u8> {
    PALETTE[index % PALETTE.len()]
}

/// The font family name the embedded font is registered under (plotters' default family).
pub(crate) const FONT: &str = "sans-serif";

/// Registers DejaVu Sans with plotters once per process.
pub(crate) fn ensure_font() -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular()).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(MetricsError::Plot {
            what: "font".into(),
            message: "embedded DejaVu Sans could not be parsed".into(),
        })
    }
}

/// Tukey box statistics of one set of scores.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxStats {
    /// First quartile (numpy linear).
    pub q1: f64,
    /// Median (numpy).
    pub median: f64,
    /// Third quartile (numpy linear).
    pub q3: f64,
    /// Lowest score ≥ Q1 − 1.5 IQR.
    pub whisker_low: f64,
    /// Highest score ≤ Q3 + 1.5 IQR.
    pub whisker_high: f64,
    /// Scores outside the whiskers, ascending.
    pub outliers: Vec<f64>,
}

impl BoxStats {
    /// Box statistics of finite, non-empty scores.
    pub fn of(xs: &[f64]) -> Result<Self> {
        crate::stats::check_finite(xs, "box plot")?;
        let mut s = xs.to_vec();
        s.sort_by(f64::total_cmp);
        let q1 = quantile_sorted(&s, 0.25)?;
        let q3 = quantile_sorted(&s, 0.75)?;
        let iqr = q3 - q1;
        let (lo, hi) = (q1 - 1.5 * iqr, q3 + 1.5 * iqr);
        let inside: Vec<f64> = s.iter().copied().filter(|&x| x >= lo && x <= hi).collect();
        let whisker_low = inside.first().copied().unwrap_or(q1).min(q1);
        let whisker_high = inside.last().copied().unwrap_or(q3).max(q3);
        Ok(Self {
            q1,
            median: median_sorted(&s),
            q3,
            whisker_low,
            whisker_high,
            outliers: s.into_iter().filter(|&x| x < lo || x > hi).collect(),
        })
    }
}

/// Size, title and colours of a box plot.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxPlotOptions {
    /// Width in pixels (SVG user units).
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Title; `None` uses `"<metric> (%), <subset label>"`.
    pub title: Option<String>,
    /// Method colours in column order, cycled; empty uses [`method_colour`] (the colours of every figure).
    pub colours: Vec<Rgb<u8>>,
    /// Whether to show outliers as small circles.
    pub outliers: bool,
}

impl Default for BoxPlotOptions {
    fn default() -> Self {
        Self {
            width: 960,
            height: 540,
            title: None,
            colours: Vec::new(),
            outliers: true,
        }
    }
}

struct PlotData {
    title: String,
    y_label: String,
    groups: Vec<String>,
    methods: Vec<String>,
    colours: Vec<RGBColor>,
    /// boxes[group][method], in %.
    boxes: Vec<Vec<BoxStats>>,
    outliers: bool,
}

fn plot_data(report: &Report, subset: &Subset, opts: &BoxPlotOptions) -> Result<PlotData> {
    let groups = report.groups(subset);
    if groups.is_empty() {
        return Err(MetricsError::Empty(format!(
            "box plot of subset {:?}",
            subset.label
        )));
    }
    let methods: Vec<String> = report
        .method_names()
        .into_iter()
        .map(String::from)
        .collect();
    if methods.is_empty() {
        return Err(MetricsError::Empty("box plot: no methods".into()));
    }
    let mut boxes = Vec::with_capacity(groups.len());
    for g in &groups {
        let mut row = Vec::with_capacity(methods.len());
        for m in 0..methods.len() {
            let pct: Vec<f64> = report
                .group_scores(m, g)
                .into_iter()
                .map(|x| x * 100.0)
                .collect();
            row.push(BoxStats::of(&pct)?);
        }
        boxes.push(row);
    }
    let colours = (0..methods.len())
        .map(|m| {
            let Rgb([r, g, b]) = if opts.colours.is_empty() {
                method_colour(m)
            } else {
                opts.colours[m % opts.colours.len()]
            };
            RGBColor(r, g, b)
        })
        .collect();
    Ok(PlotData {
        title: opts
            .title
            .clone()
            .unwrap_or_else(|| format!("{} (%), {}", report.metric(), subset.label)),
        y_label: format!("{} (%)", report.metric()),
        groups: groups.into_iter().map(|g| g.label).collect(),
        methods,
        colours,
        boxes,
        outliers: opts.outliers,
    })
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    d: &PlotData,
) -> std::result::Result<(), String> {
    let e = |err: DrawingAreaErrorKind<DB::ErrorType>| err.to_string();
    root.fill(&WHITE).map_err(e)?;
    let n_groups = d.groups.len();
    let n_methods = d.methods.len();
    let mut chart = ChartBuilder::on(root)
        .caption(&d.title, (FONT, 22))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(56)
        .build_cartesian_2d(-0.5..n_groups as f64 - 0.5, 0.0..100.0)
        .map_err(e)?;
    let groups = d.groups.clone();
    chart
        .configure_mesh()
        .disable_x_mesh()
        // At most one label per unit: plotters then places them on the integers, the group centres.
        .x_labels(n_groups)
        .x_label_formatter(&|x| {
            let g = x.round();
            if (x - g).abs() < 1e-9 && g >= 0.0 {
                groups.get(g as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .y_labels(11)
        .y_label_formatter(&|y| format!("{y:.0}"))
        .light_line_style(TRANSPARENT)
        .y_desc(d.y_label.as_str())
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 15))
        .draw()
        .map_err(e)?;

    let slot = 0.8 / n_methods as f64;
    let half = slot * 0.38;
    for m in 0..n_methods {
        let colour = d.colours[m];
        let fill = colour.mix(0.35).filled();
        let stroke = colour.stroke_width(2);
        let centre = |g: usize| g as f64 - 0.4 + slot * (m as f64 + 0.5);
        let mut shapes: Vec<DynElement<'static, DB, (f64, f64)>> = Vec::new();
        for g in 0..n_groups {
            let b = &d.boxes[g][m];
            let x = centre(g);
            shapes.push(Rectangle::new([(x - half, b.q1), (x + half, b.q3)], fill).into_dyn());
            shapes.push(Rectangle::new([(x - half, b.q1), (x + half, b.q3)], stroke).into_dyn());
            shapes.push(
                PathElement::new(
                    vec![(x - half, b.median), (x + half, b.median)],
                    BLACK.stroke_width(2),
                )
                .into_dyn(),
            );
            for (from, to) in [(b.q3, b.whisker_high), (b.q1, b.whisker_low)] {
                shapes.push(PathElement::new(vec![(x, from), (x, to)], stroke).into_dyn());
                shapes.push(
                    PathElement::new(vec![(x - half * 0.5, to), (x + half * 0.5, to)], stroke)
                        .into_dyn(),
                );
            }
            if d.outliers {
                for &o in &b.outliers {
                    shapes.push(Circle::new((x, o), 2, colour.stroke_width(1)).into_dyn());
                }
            }
        }
        chart
            .draw_series(shapes)
            .map_err(e)?
            .label(d.methods[m].as_str())
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 14, y + 6)], colour.filled()));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FONT, 14))
        .position(SeriesLabelPosition::LowerRight)
        .draw()
        .map_err(e)?;
    root.present().map_err(e)?;
    Ok(())
}

/// The box plot of `subset` as an SVG document.
pub fn box_plot_svg(report: &Report, subset: &Subset, opts: &BoxPlotOptions) -> Result<String> {
    ensure_font()?;
    let d = plot_data(report, subset, opts)?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (opts.width, opts.height)).into_drawing_area();
        draw(&root, &d).map_err(|message| MetricsError::Plot {
            what: "box plot (SVG)".into(),
            message,
        })?;
    }
    Ok(svg)
}

/// The box plot of `subset` as an RGB image.
pub fn box_plot_image(report: &Report, subset: &Subset, opts: &BoxPlotOptions) -> Result<RgbImage> {
    ensure_font()?;
    let d = plot_data(report, subset, opts)?;
    let mut buf = vec![255u8; opts.width as usize * opts.height as usize * 3];
    {
        let root =
            BitMapBackend::with_buffer(&mut buf, (opts.width, opts.height)).into_drawing_area();
        draw(&root, &d).map_err(|message| MetricsError::Plot {
            what: "box plot (PNG)".into(),
            message,
        })?;
    }
    RgbImage::from_raw(opts.width, opts.height, buf).ok_or_else(|| MetricsError::Plot {
        what: "box plot (PNG)".into(),
        message: "buffer size".into(),
    })
}

/// Writes the box plot of `subset` to `path`, SVG or PNG by the extension, atomically.
pub fn write_box_plot(
    report: &Report,
    subset: &Subset,
    path: &Path,
    opts: &BoxPlotOptions,
) -> Result<()> {
    match extension(path).as_deref() {
        Some("svg") => write_atomic(path, box_plot_svg(report, subset, opts)?.as_bytes()),
        Some("png") => write_png(path, &box_plot_image(report, subset, opts)?),
        _ => Err(MetricsError::UnsupportedFormat(path.to_path_buf())),
    }
}

fn extension(path: &Path) -> Option<String> {
    path.extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
}

/// PNG bytes of an RGB image ([`kinseg_io::encode_png`]).
pub fn encode_png(img: &RgbImage) -> Result<Vec<u8>> {
    kinseg_io::encode_png(img).map_err(|source| MetricsError::Image {
        path: "<memory>".into(),
        source,
    })
}

/// Writes an RGB image as PNG, atomically ([`kinseg_io::write_png`]).
pub fn write_png(path: &Path, img: &RgbImage) -> Result<()> {
    kinseg_io::write_png(path, img).map_err(MetricsError::from)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn method_colours_are_the_palette_cycled() {
        for (i, &c) in PALETTE.iter().enumerate() {
            assert_eq!(method_colour(i), c);
            assert_eq!(method_colour(i + PALETTE.len()), c);
        }
        assert_eq!(method_colour(1), Rgb([255, 127, 14]));
    }
}
