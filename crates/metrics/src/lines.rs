//! Line plots of a score against a swept parameter (one line per method), in SVG and PNG: the
//! kinematic-noise study's figure. Same font, palette and atomic writing as the box plots.

use std::path::Path;

use image::{Rgb, RgbImage};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::{MetricsError, Result};
use crate::io::write_atomic;
use crate::plot::{ensure_font, write_png, FONT, PALETTE};

/// One line: a name and its (x, y) points, drawn in the given order.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    /// Legend entry.
    pub name: String,
    /// Points (x, y); y in the plot's units (e.g. %).
    pub points: Vec<(f64, f64)>,
}

/// Titles and size of a line plot.
#[derive(Debug, Clone, PartialEq)]
pub struct LinePlotOptions {
    /// Title above the plot.
    pub title: String,
    /// X axis label.
    pub x_label: String,
    /// Y axis label.
    pub y_label: String,
    /// Y range.
    pub y_range: (f64, f64),
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
}

impl Default for LinePlotOptions {
    fn default() -> Self {
        Self {
            title: String::new(),
            x_label: String::new(),
            y_label: String::new(),
            y_range: (0.0, 100.0),
            width: 800,
            height: 500,
        }
    }
}

fn check(series: &[Curve]) -> Result<(f64, f64)> {
    let xs: Vec<f64> = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0))
        .collect();
    if xs.is_empty() {
        return Err(MetricsError::Empty("line plot: no points".into()));
    }
    if let Some(bad) = series
        .iter()
        .flat_map(|s| s.points.iter())
        .find(|(x, y)| !x.is_finite() || !y.is_finite())
    {
        return Err(MetricsError::Plot {
            what: "line plot".into(),
            message: format!("non-finite point {bad:?}"),
        });
    }
    let lo = xs.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    Ok(if hi > lo {
        (lo, hi)
    } else {
        (lo - 1.0, hi + 1.0)
    })
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    series: &[Curve],
    x_range: (f64, f64),
    opts: &LinePlotOptions,
) -> std::result::Result<(), String> {
    let e = |err: DrawingAreaErrorKind<DB::ErrorType>| err.to_string();
    root.fill(&WHITE).map_err(e)?;
    let pad = (x_range.1 - x_range.0) * 0.04;
    let mut chart = ChartBuilder::on(root)
        .caption(&opts.title, (FONT, 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(
            (x_range.0 - pad)..(x_range.1 + pad),
            opts.y_range.0..opts.y_range.1,
        )
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc(opts.x_label.as_str())
        .y_desc(opts.y_label.as_str())
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 15))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(e)?;
    for (i, s) in series.iter().enumerate() {
        let Rgb([r, g, b]) = PALETTE[i % PALETTE.len()];
        let colour = RGBColor(r, g, b);
        chart
            .draw_series(std::iter::once(PathElement::new(
                s.points.clone(),
                colour.stroke_width(3),
            )))
            .map_err(e)?
            .label(s.name.as_str())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 16, y)], colour.stroke_width(3))
            });
        chart
            .draw_series(s.points.iter().map(|&p| Circle::new(p, 4, colour.filled())))
            .map_err(e)?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FONT, 14))
        .position(SeriesLabelPosition::LowerLeft)
        .draw()
        .map_err(e)?;
    root.present().map_err(e)?;
    Ok(())
}

/// The line plot as an SVG document.
pub fn line_plot_svg(series: &[Curve], opts: &LinePlotOptions) -> Result<String> {
    ensure_font()?;
    let x_range = check(series)?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (opts.width, opts.height)).into_drawing_area();
        draw(&root, series, x_range, opts).map_err(|message| MetricsError::Plot {
            what: "line plot (SVG)".into(),
            message,
        })?;
    }
    Ok(svg)
}

/// The line plot as an RGB image.
pub fn line_plot_image(series: &[Curve], opts: &LinePlotOptions) -> Result<RgbImage> {
    ensure_font()?;
    let x_range = check(series)?;
    let mut buf = vec![255u8; opts.width as usize * opts.height as usize * 3];
    {
        let root =
            BitMapBackend::with_buffer(&mut buf, (opts.width, opts.height)).into_drawing_area();
        draw(&root, series, x_range, opts).map_err(|message| MetricsError::Plot {
            what: "line plot (PNG)".into(),
            message,
        })?;
    }
    RgbImage::from_raw(opts.width, opts.height, buf).ok_or_else(|| MetricsError::Plot {
        what: "line plot (PNG)".into(),
        message: "buffer size".into(),
    })
}

/// Writes the line plot to `path`, SVG or PNG by the extension, atomically.
pub fn write_line_plot(path: &Path, series: &[Curve], opts: &LinePlotOptions) -> Result<()> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("svg") => write_atomic(path, line_plot_svg(series, opts)?.as_bytes()),
        Some("png") => write_png(path, &line_plot_image(series, opts)?),
        _ => Err(MetricsError::UnsupportedFormat(path.to_path_buf())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn curves() -> Vec<Curve> {
        vec![
            Curve {
                name: "dual".into(),
                points: vec![(0.0, 80.0), (2.0, 75.0), (5.0, 60.0), (10.0, 40.0)],
            },
            Curve {
                name: "sim-only".into(),
                points: vec![(0.0, 70.0), (2.0, 55.0), (5.0, 30.0), (10.0, 10.0)],
            },
        ]
    }

    #[test]
    fn svg_names_every_curve_and_axis() {
        let opts = LinePlotOptions {
            title: "noise".into(),
            x_label: "added base error (mm)".into(),
            y_label: "median IoU (%)".into(),
            ..LinePlotOptions::default()
        };
        let svg = line_plot_svg(&curves(), &opts).unwrap();
        for text in [
            "dual",
            "sim-only",
            "added base error (mm)",
            "median IoU (%)",
            "noise",
        ] {
            assert!(svg.contains(text), "{text} missing");
        }
        // One marker per point.
        assert_eq!(svg.matches("<circle").count(), 8);
    }

    #[test]
    fn png_has_the_requested_size_and_bad_points_fail() {
        let img = line_plot_image(&curves(), &LinePlotOptions::default()).unwrap();
        assert_eq!(img.dimensions(), (800, 500));
        let bad = vec![Curve {
            name: "x".into(),
            points: vec![(0.0, f64::NAN)],
        }];
        assert!(line_plot_svg(&bad, &LinePlotOptions::default()).is_err());
        assert!(line_plot_svg(&[], &LinePlotOptions::default()).is_err());
    }
}
