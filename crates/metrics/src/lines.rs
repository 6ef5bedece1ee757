//! Multi-panel line plots of a score against a swept parameter, in SVG and PNG: the kinematic-noise
//! study's figure, one [`Panel`] per condition and one [`Curve`] per method.
//!
//! Every curve carries a colour index into the method palette ([`method_colour`], the box plots' colours),
//! so a method has one colour in every figure. [`CurveStyle::Solid`] curves are drawn as lines with a marker
//! at each point; [`CurveStyle::DashedReference`] curves (e.g. a method whose score does not depend on the
//! swept parameter) as dashed lines without markers, beneath the solid ones. One legend for the whole
//! figure, naming each method once, sits in its own column right of the panels, so no curve ever hides a
//! swatch. Panels share the x range (all points of all panels) and the y range, so they read side by side.
//!
//! Same font ([`ensure_font`](crate::plot)), palette and atomic writing as the box plots. In SVG a dashed
//! curve is one `<polyline>` with `stroke-dasharray`; in PNG it is drawn as dashes.

use std::path::Path;

use image::{Rgb, RgbImage};
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

use crate::error::{MetricsError, Result};
use crate::io::write_atomic;
use crate::plot::{ensure_font, method_colour, write_png, FONT};

/// How a [`Curve`] is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CurveStyle {
    /// A solid line with a filled marker at each point (a measured curve).
    #[default]
    Solid,
    /// A dashed line without markers, drawn beneath the solid curves (a reference, e.g. a method the swept
    /// parameter does not affect: its points form a horizontal line).
    DashedReference,
}

/// One line of a panel: a name, its (x, y) points in the given order, its style and colour.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    /// Legend entry; curves of the same name in several panels share one entry (and must share style and
    /// colour).
    pub name: String,
    /// Points (x, y), drawn in this order; y in the plot's units (e.g. %).
    pub points: Vec<(f64, f64)>,
    /// Solid with markers, or dashed reference.
    pub style: CurveStyle,
    /// Index into the method palette ([`method_colour`]): the method's column in the report, as in the box plots.
    pub colour: usize,
}

impl Curve {
    /// A solid curve with markers.
    pub fn solid(name: impl Into<String>, points: Vec<(f64, f64)>, colour: usize) -> Self {
        Self {
            name: name.into(),
            points,
            style: CurveStyle::Solid,
            colour,
        }
    }

    /// A dashed reference curve.
    pub fn reference(name: impl Into<String>, points: Vec<(f64, f64)>, colour: usize) -> Self {
        Self {
            name: name.into(),
            points,
            style: CurveStyle::DashedReference,
            colour,
        }
    }
}

/// One panel of a line plot: a title (e.g. the condition) and its curves.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// Caption above the panel.
    pub title: String,
    /// The panel's curves; at least one, each with at least one point.
    pub curves: Vec<Curve>,
}

/// Titles, ranges, layout and size of a line plot.
#[derive(Debug, Clone, PartialEq)]
pub struct LinePlotOptions {
    /// Title above the whole figure; empty for none.
    pub title: String,
    /// X axis label (every panel).
    pub x_label: String,
    /// Y axis label (panels of the first column).
    pub y_label: String,
    /// Y range, shared by all panels.
    pub y_range: (f64, f64),
    /// Width of the whole figure (panels and legend), px.
    pub width: u32,
    /// Height of the whole figure, px.
    pub height: u32,
    /// Panels per row; `None` puts all panels in one row.
    pub columns: Option<usize>,
    /// Heading of the legend (e.g. what the dashed lines mean); empty for none.
    pub legend_title: String,
}

impl Default for LinePlotOptions {
    fn default() -> Self {
        Self {
            title: String::new(),
            x_label: String::new(),
            y_label: String::new(),
            y_range: (0.0, 100.0),
            width: 1200,
            height: 500,
            columns: None,
            legend_title: String::new(),
        }
    }
}

/// Stroke width of curves and legend swatches, px.
const STROKE_PX: u32 = 3;
/// Dash and gap of reference curves, px (SVG `stroke-dasharray` and PNG dashes alike).
const DASH_PX: (u32, u32) = (10, 6);
/// Legend font size, px.
const LEGEND_FONT_PX: u32 = 15;
/// Legend line height, swatch length and padding, px.
const LEGEND_LINE_PX: i32 = 24;
const LEGEND_SWATCH_PX: i32 = 34;
const LEGEND_PAD_PX: i32 = 10;
/// Smallest area a panel may get, px.
const MIN_PANEL_PX: (u32, u32) = (160, 140);
/// An opacity no other element uses: dashed paths are drawn with it into the SVG and then given
/// `stroke-dasharray` (plotters' SVG backend has no dash style). Exactly representable, so it prints the same.
const DASH_MARK_ALPHA: f64 = 0.998_046_875;

/// One legend entry: a method named once for the whole figure.
#[derive(Debug, Clone, PartialEq)]
struct Entry {
    name: String,
    style: CurveStyle,
    colour: usize,
}

/// What the drawing needs once the input is checked.
struct Layout {
    x_range: (f64, f64),
    entries: Vec<Entry>,
    rows: usize,
    columns: usize,
    dashed_paths: usize,
}

fn invalid(message: String) -> MetricsError {
    MetricsError::Plot {
        what: "line plot".into(),
        message,
    }
}

fn check(panels: &[Panel], opts: &LinePlotOptions) -> Result<Layout> {
    if panels.is_empty() {
        return Err(MetricsError::Empty("line plot (no panels)".into()));
    }
    let (y0, y1) = opts.y_range;
    if !(y0.is_finite() && y1.is_finite() && y0 < y1) {
        return Err(invalid(format!(
            "y range {:?} is not increasing",
            opts.y_range
        )));
    }
    let columns = match opts.columns {
        None => panels.len(),
        Some(0) => return Err(invalid("0 columns".into())),
        Some(c) => c.min(panels.len()),
    };
    let rows = panels.len().div_ceil(columns);
    let mut entries: Vec<Entry> = Vec::new();
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let mut dashed_paths = 0;
    for p in panels {
        if p.curves.is_empty() {
            return Err(MetricsError::Empty(format!(
                "line plot panel {:?} (no curves)",
                p.title
            )));
        }
        for c in &p.curves {
            if c.points.is_empty() {
                return Err(MetricsError::Empty(format!(
                    "line plot curve {:?} of panel {:?} (no points)",
                    c.name, p.title
                )));
            }
            if let Some(bad) = c
                .points
                .iter()
                .find(|(x, y)| !x.is_finite() || !y.is_finite())
            {
                return Err(invalid(format!(
                    "curve {:?} of panel {:?}: non-finite point {bad:?}",
                    c.name, p.title
                )));
            }
            for &(x, _) in &c.points {
                lo = lo.min(x);
                hi = hi.max(x);
            }
            let entry = Entry {
                name: c.name.clone(),
                style: c.style,
                colour: c.colour,
            };
            match entries.iter().find(|e| e.name == c.name) {
                None => {
                    if c.style == CurveStyle::DashedReference {
                        dashed_paths += 1;
                    }
                    entries.push(entry);
                }
                Some(e) if *e == entry => {}
                Some(e) => {
                    return Err(invalid(format!(
                        "curve {:?} is {:?} in colour {} in one panel but {:?} in colour {} in panel {:?}",
                        c.name, e.style, e.colour, c.style, c.colour, p.title
                    )))
                }
            }
            if c.style == CurveStyle::DashedReference {
                dashed_paths += 1;
            }
        }
    }
    let x_range = if hi > lo {
        (lo, hi)
    } else {
        (lo - 1.0, hi + 1.0)
    };
    Ok(Layout {
        x_range,
        entries,
        rows,
        columns,
        dashed_paths,
    })
}

/// `points` without the interior points that lie on the segment between their neighbours, so that dashes run
/// evenly along a straight reference line (a dash pattern restarts at every vertex).
fn without_collinear(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::with_capacity(points.len());
    for (i, &p) in points.iter().enumerate() {
        if let (Some(&a), Some(&c)) = (out.last(), points.get(i + 1)) {
            let (u, v) = ((p.0 - a.0, p.1 - a.1), (c.0 - p.0, c.1 - p.1));
            if u.0 * v.1 == u.1 * v.0 && u.0 * v.0 + u.1 * v.1 >= 0.0 {
                continue;
            }
        }
        out.push(p);
    }
    out
}

/// A tick label without a spurious ".0" (0, 2.5, 10).
fn tick(v: f64) -> String {
    let r = v.round();
    if (v - r).abs() < 1e-9 {
        format!("{r:.0}")
    } else {
        format!("{}", (v * 1e6).round() / 1e6)
    }
}

fn rgb(colour: usize) -> RGBColor {
    let Rgb([r, g, b]) = method_colour(colour);
    RGBColor(r, g, b)
}

/// How dashed paths reach the backend.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Dashes {
    /// One path in the marker opacity, turned into `stroke-dasharray` afterwards (SVG).
    Marked,
    /// Drawn as dashes (bitmaps).
    Drawn,
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    panels: &[Panel],
    layout: &Layout,
    opts: &LinePlotOptions,
    dashes: Dashes,
) -> std::result::Result<(), String> {
    let e = |err: DrawingAreaErrorKind<DB::ErrorType>| err.to_string();
    root.fill(&WHITE).map_err(e)?;
    let body = if opts.title.is_empty() {
        root.clone()
    } else {
        root.titled(&opts.title, (FONT, 22)).map_err(e)?
    };

    // The legend's column: as wide as its longest line.
    let legend_font = (FONT, LEGEND_FONT_PX).into_font();
    let text_w = |s: &str| -> std::result::Result<i32, String> {
        root.estimate_text_size(s, &TextStyle::from(legend_font.clone()))
            .map(|(w, _)| w as i32)
            .map_err(e)
    };
    let mut widest = text_w(&opts.legend_title)?;
    for en in &layout.entries {
        widest = widest.max(LEGEND_SWATCH_PX + LEGEND_PAD_PX + text_w(&en.name)?);
    }
    let legend_w = widest + 2 * LEGEND_PAD_PX;
    let legend_lines = layout.entries.len() as i32 + i32::from(!opts.legend_title.is_empty());
    let legend_h = legend_lines * LEGEND_LINE_PX + 2 * LEGEND_PAD_PX;
    let (body_w, body_h) = body.dim_in_pixel();
    let plots_w = body_w as i32 - legend_w - 2 * LEGEND_PAD_PX;
    let (min_w, min_h) = MIN_PANEL_PX;
    if plots_w < (min_w as usize * layout.columns) as i32
        || body_h < min_h * layout.rows as u32
        || legend_h + 2 * LEGEND_PAD_PX > body_h as i32
    {
        return Err(format!(
            "{}x{} px is too small for {} panel(s) in {} row(s) and a legend of {} entries \
             {legend_w} px wide (each panel needs at least {min_w}x{min_h} px)",
            opts.width,
            opts.height,
            panels.len(),
            layout.rows,
            layout.entries.len()
        ));
    }
    let (plots, legend_col) = body.split_horizontally(plots_w);

    let pad = (layout.x_range.1 - layout.x_range.0) * 0.04;
    let x_axis = (layout.x_range.0 - pad)..(layout.x_range.1 + pad);
    let y_axis = opts.y_range.0..opts.y_range.1;
    for (i, (area, panel)) in plots
        .split_evenly((layout.rows, layout.columns))
        .iter()
        .zip(panels)
        .enumerate()
    {
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, (FONT, 18))
            .margin(10)
            .x_label_area_size(42)
            .y_label_area_size(58)
            .build_cartesian_2d(x_axis.clone(), y_axis.clone())
            .map_err(e)?;
        let y_desc = if i % layout.columns == 0 {
            opts.y_label.as_str()
        } else {
            ""
        };
        chart
            .configure_mesh()
            .x_desc(opts.x_label.as_str())
            .y_desc(y_desc)
            .x_label_formatter(&|x| tick(*x))
            .y_label_formatter(&|y| tick(*y))
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 15))
            .bold_line_style(RGBColor(225, 225, 225))
            .light_line_style(TRANSPARENT)
            .draw()
            .map_err(e)?;
        // References beneath, measured curves on top, each group in the given order.
        for c in panel
            .curves
            .iter()
            .filter(|c| c.style == CurveStyle::DashedReference)
        {
            let colour = rgb(c.colour);
            match dashes {
                Dashes::Marked => chart.draw_series(std::iter::once(PathElement::new(
                    without_collinear(&c.points),
                    colour.mix(DASH_MARK_ALPHA).stroke_width(STROKE_PX),
                ))),
                Dashes::Drawn => chart.draw_series(std::iter::once(DashedPathElement::new(
                    without_collinear(&c.points),
                    DASH_PX.0,
                    DASH_PX.1,
                    colour.stroke_width(STROKE_PX),
                ))),
            }
            .map_err(e)?;
        }
        for c in panel.curves.iter().filter(|c| c.style == CurveStyle::Solid) {
            let colour = rgb(c.colour);
            chart
                .draw_series(std::iter::once(PathElement::new(
                    c.points.clone(),
                    colour.stroke_width(STROKE_PX),
                )))
                .map_err(e)?;
            chart
                .draw_series(c.points.iter().map(|&p| Circle::new(p, 4, colour.filled())))
                .map_err(e)?;
        }
    }

    // The legend, in its own column beside the panels, vertically centred on them.
    let top = ((body_h as i32 - legend_h) / 2).max(LEGEND_PAD_PX);
    let (x0, y0) = (LEGEND_PAD_PX, top);
    legend_col
        .draw(&Rectangle::new(
            [(x0, y0), (x0 + legend_w, y0 + legend_h)],
            RGBColor(120, 120, 120).stroke_width(1),
        ))
        .map_err(e)?;
    let left = plotters::style::text_anchor::Pos::new(
        plotters::style::text_anchor::HPos::Left,
        plotters::style::text_anchor::VPos::Center,
    );
    let mut mid = y0 + LEGEND_PAD_PX + LEGEND_LINE_PX / 2;
    if !opts.legend_title.is_empty() {
        legend_col
            .draw(&Text::new(
                opts.legend_title.as_str(),
                (x0 + LEGEND_PAD_PX, mid),
                legend_font.clone().color(&RGBColor(60, 60, 60)).pos(left),
            ))
            .map_err(e)?;
        mid += LEGEND_LINE_PX;
    }
    for en in &layout.entries {
        let colour = rgb(en.colour);
        let (sx0, sx1) = (x0 + LEGEND_PAD_PX, x0 + LEGEND_PAD_PX + LEGEND_SWATCH_PX);
        let swatch = vec![(sx0, mid), (sx1, mid)];
        match (en.style, dashes) {
            (CurveStyle::Solid, _) => {
                legend_col
                    .draw(&PathElement::new(swatch, colour.stroke_width(STROKE_PX)))
                    .map_err(e)?;
                legend_col
                    .draw(&Circle::new(((sx0 + sx1) / 2, mid), 4, colour.filled()))
                    .map_err(e)?;
            }
            (CurveStyle::DashedReference, Dashes::Marked) => legend_col
                .draw(&PathElement::new(
                    swatch,
                    colour.mix(DASH_MARK_ALPHA).stroke_width(STROKE_PX),
                ))
                .map_err(e)?,
            (CurveStyle::DashedReference, Dashes::Drawn) => legend_col
                .draw(&DashedPathElement::new(
                    swatch,
                    DASH_PX.0,
                    DASH_PX.1,
                    colour.stroke_width(STROKE_PX),
                ))
                .map_err(e)?,
        }
        legend_col
            .draw(&Text::new(
                en.name.as_str(),
                (sx1 + LEGEND_PAD_PX, mid),
                legend_font.clone().color(&BLACK).pos(left),
            ))
            .map_err(e)?;
        mid += LEGEND_LINE_PX;
    }
    root.present().map_err(e)?;
    Ok(())
}

/// The line plot as an SVG document: one `<polyline>` per curve and per legend swatch, dashed ones with
/// `stroke-dasharray`, colours `#RRGGBB` of [`method_colour`].
pub fn line_plot_svg(panels: &[Panel], opts: &LinePlotOptions) -> Result<String> {
    ensure_font()?;
    let layout = check(panels, opts)?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (opts.width, opts.height)).into_drawing_area();
        draw(&root, panels, &layout, opts, Dashes::Marked).map_err(|message| {
            MetricsError::Plot {
                what: "line plot (SVG)".into(),
                message,
            }
        })?;
    }
    let mark = format!("opacity=\"{DASH_MARK_ALPHA}\"");
    let found = svg.matches(&mark).count();
    if found != layout.dashed_paths {
        return Err(MetricsError::Plot {
            what: "line plot (SVG)".into(),
            message: format!(
                "internal: {found} dashed paths marked in the SVG, {} drawn",
                layout.dashed_paths
            ),
        });
    }
    let dashed = format!(
        "opacity=\"1\" stroke-dasharray=\"{} {}\"",
        DASH_PX.0, DASH_PX.1
    );
    Ok(svg.replace(&mark, &dashed))
}

/// The line plot as an RGB image of `opts.width` × `opts.height` pixels.
pub fn line_plot_image(panels: &[Panel], opts: &LinePlotOptions) -> Result<RgbImage> {
    ensure_font()?;
    let layout = check(panels, opts)?;
    let mut buf = vec![255u8; opts.width as usize * opts.height as usize * 3];
    {
        let root =
            BitMapBackend::with_buffer(&mut buf, (opts.width, opts.height)).into_drawing_area();
        draw(&root, panels, &layout, opts, Dashes::Drawn).map_err(|message| {
            MetricsError::Plot {
                what: "line plot (PNG)".into(),
                message,
            }
        })?;
    }
    RgbImage::from_raw(opts.width, opts.height, buf).ok_or_else(|| MetricsError::Plot {
        what: "line plot (PNG)".into(),
        message: "buffer size".into(),
    })
}

/// Writes the line plot to `path`, SVG or PNG by the extension, atomically.
pub fn write_line_plot(path: &Path, panels: &[Panel], opts: &LinePlotOptions) -> Result<()> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("svg") => write_atomic(path, line_plot_svg(panels, opts)?.as_bytes()),
        Some("png") => write_png(path, &line_plot_image(panels, opts)?),
        _ => Err(MetricsError::UnsupportedFormat(path.to_path_buf())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plot::PALETTE;

    const LEVELS: [f64; 4] = [0.0, 2.0, 5.0, 10.0];

    /// The noise study's shape: two conditions; two sim-mask methods (colours 0 and 2) falling with the
    /// error, one image-only method (colour 1) flat.
    fn panels() -> Vec<Panel> {
        let panel = |title: &str, drop: f64| Panel {
            title: title.into(),
            curves: vec![
                Curve::solid(
                    "dual",
                    LEVELS.iter().map(|&l| (l, 80.0 - drop * l)).collect(),
                    0,
                ),
                Curve::reference("TernausNet", LEVELS.iter().map(|&l| (l, 62.0)).collect(), 1),
                Curve::solid(
                    "sim-only",
                    LEVELS.iter().map(|&l| (l, 70.0 - 2.0 * drop * l)).collect(),
                    2,
                ),
            ],
        };
        vec![panel("clean", 3.0), panel("smoke", 4.0)]
    }

    fn opts() -> LinePlotOptions {
        LinePlotOptions {
            title: "median IoU against added base error".into(),
            x_label: "added base error (mm)".into(),
            y_label: "median IoU (%)".into(),
            legend_title: "dashed: image only".into(),
            ..LinePlotOptions::default()
        }
    }

    fn hex(c: Rgb<u8>) -> String {
        format!("#{:02X}{:02X}{:02X}", c.0[0], c.0[1], c.0[2])
    }

    /// The `<polyline …/>` elements of an SVG.
    fn polylines(svg: &str) -> Vec<&str> {
        svg.match_indices("<polyline")
            .map(|(at, _)| {
                let rest = &svg[at..];
                &rest[..rest.find("/>").map_or(rest.len(), |end| end + 2)]
            })
            .collect()
    }

    /// The contents of the `<text>` elements of an SVG, trimmed.
    fn texts(svg: &str) -> Vec<&str> {
        svg.split("<text")
            .skip(1)
            .filter_map(|t| Some(t[t.find('>')? + 1..t.find("</text>")?].trim()))
            .collect()
    }

    /// The value of attribute `name` of an element's text.
    fn attr<'a>(element: &'a str, name: &str) -> &'a str {
        let key = format!(" {name}=\"");
        let at = element.find(&key).unwrap() + key.len();
        &element[at..at + element[at..].find('"').unwrap()]
    }

    /// The points of a polyline.
    fn points(polyline: &str) -> Vec<(i32, i32)> {
        attr(polyline, "points")
            .split_whitespace()
            .map(|p| {
                let (x, y) = p.split_once(',').unwrap();
                (x.parse().unwrap(), y.parse().unwrap())
            })
            .collect()
    }

    #[test]
    fn svg_has_one_panel_per_condition_and_one_polyline_per_curve() {
        let svg = line_plot_svg(&panels(), &opts()).unwrap();
        let t = texts(&svg);
        let count = |s: &str| t.iter().filter(|&&x| x == s).count();
        // One caption per panel, one legend entry per method (although each has a curve in both panels).
        for text in [
            "clean",
            "smoke",
            "dual",
            "TernausNet",
            "sim-only",
            "dashed: image only",
            "median IoU against added base error",
        ] {
            assert_eq!(count(text), 1, "{text} in {t:?}");
        }
        assert_eq!(
            count("added base error (mm)"),
            2,
            "x label under both panels"
        );
        assert_eq!(
            count("median IoU (%)"),
            1,
            "y label left of the first column"
        );
        // Markers on the solid curves only: 2 curves x 4 points x 2 panels, plus one per solid swatch.
        assert_eq!(svg.matches("<circle").count(), 2 * 4 * 2 + 2);
        // Per method: one polyline per panel plus its legend swatch, in the exact palette colour; dashed
        // exactly for the reference method.
        let lines = polylines(&svg);
        for (name, colour, dashed) in [
            ("dual", 0, false),
            ("TernausNet", 1, true),
            ("sim-only", 2, false),
        ] {
            let stroke = hex(PALETTE[colour]);
            let mine: Vec<&&str> = lines
                .iter()
                .filter(|l| attr(l, "stroke") == stroke)
                .collect();
            assert_eq!(mine.len(), 2 + 1, "{name}: {mine:?}");
            for l in mine {
                assert_eq!(attr(l, "stroke-width"), "3", "{name}: {l}");
                assert_eq!(
                    l.contains("stroke-dasharray=\"10 6\""),
                    dashed,
                    "{name}: {l}"
                );
                assert_eq!(attr(l, "opacity"), "1", "{name}: {l}");
            }
        }
        assert_eq!(svg.matches("stroke-dasharray").count(), 2 + 1);
        // Deterministic.
        assert_eq!(line_plot_svg(&panels(), &opts()).unwrap(), svg);
    }

    #[test]
    fn png_draws_each_method_in_its_palette_colour_and_the_legend_beside_the_panels() {
        let o = opts();
        let img = line_plot_image(&panels(), &o).unwrap();
        assert_eq!(img.dimensions(), (1200, 500));
        for c in &PALETTE[..3] {
            assert!(img.pixels().any(|p| p == c), "colour {c:?} present");
        }
        assert!(!img.pixels().any(|p| *p == PALETTE[3]), "no fourth method");
        // The legend's box lies right of every curve, so no curve crosses a swatch; the PNG (same layout)
        // shows each swatch's start in the method's exact colour.
        let svg = line_plot_svg(&panels(), &o).unwrap();
        let legend = svg
            .split("<rect")
            .skip(1)
            .map(|r| &r[..r.find("/>").unwrap()])
            .find(|r| attr(r, "fill") == "none")
            .unwrap();
        let legend_x: i32 = attr(legend, "x").parse().unwrap();
        let (curves, swatches): (Vec<&str>, Vec<&str>) = polylines(&svg)
            .into_iter()
            .filter(|l| attr(l, "stroke-width") == "3")
            .partition(|l| points(l).iter().all(|&(x, _)| x < legend_x));
        assert_eq!((curves.len(), swatches.len()), (6, 3));
        for (sw, colour) in swatches.iter().zip(&PALETTE) {
            assert_eq!(attr(sw, "stroke"), hex(*colour));
            let (x0, y) = points(sw)[0];
            assert!(x0 > legend_x);
            assert_eq!(img.get_pixel(x0 as u32 + 2, y as u32), colour, "{sw}");
        }
    }

    #[test]
    fn straight_runs_lose_their_interior_points() {
        let flat = [(0.0, 62.0), (2.0, 62.0), (5.0, 62.0), (10.0, 62.0)];
        assert_eq!(without_collinear(&flat), [(0.0, 62.0), (10.0, 62.0)]);
        let bent = [(0.0, 1.0), (1.0, 2.0), (2.0, 3.0), (3.0, 3.0), (4.0, 3.0)];
        assert_eq!(
            without_collinear(&bent),
            [(0.0, 1.0), (2.0, 3.0), (4.0, 3.0)]
        );
        // Turning back is a vertex; a single point stays.
        let back = [(0.0, 0.0), (2.0, 0.0), (1.0, 0.0)];
        assert_eq!(without_collinear(&back), back);
        assert_eq!(without_collinear(&[(1.0, 1.0)]), [(1.0, 1.0)]);
    }

    #[test]
    fn bad_input_fails_with_a_clear_error() {
        let o = LinePlotOptions::default();
        let err = line_plot_svg(&[], &o).unwrap_err();
        assert!(matches!(err, MetricsError::Empty(_)), "{err}");
        let empty_panel = [Panel {
            title: "smoke".into(),
            curves: vec![],
        }];
        let err = line_plot_image(&empty_panel, &o).unwrap_err().to_string();
        assert!(
            err.contains("\"smoke\"") && err.contains("no curves"),
            "{err}"
        );
        let no_points = [Panel {
            title: "clean".into(),
            curves: vec![Curve::solid("dual", vec![], 0)],
        }];
        let err = line_plot_svg(&no_points, &o).unwrap_err().to_string();
        assert!(
            err.contains("\"dual\"") && err.contains("no points"),
            "{err}"
        );
        let nan = [Panel {
            title: "clean".into(),
            curves: vec![Curve::solid("x", vec![(0.0, f64::NAN)], 0)],
        }];
        assert!(line_plot_svg(&nan, &o).is_err());
        // The same method in two colours would make the legend lie.
        let mut two = panels();
        two[1].curves[0].colour = 5;
        let err = line_plot_svg(&two, &o).unwrap_err().to_string();
        assert!(err.contains("\"dual\""), "{err}");
        let mut restyled = panels();
        restyled[1].curves[1].style = CurveStyle::Solid;
        assert!(line_plot_svg(&restyled, &o).is_err());
        for bad in [
            LinePlotOptions {
                columns: Some(0),
                ..o.clone()
            },
            LinePlotOptions {
                y_range: (100.0, 0.0),
                ..o.clone()
            },
            LinePlotOptions {
                width: 200,
                height: 100,
                ..o.clone()
            },
        ] {
            assert!(line_plot_image(&panels(), &bad).is_err(), "{bad:?}");
        }
        assert!(matches!(
            write_line_plot(Path::new("/tmp/x.jpg"), &panels(), &o),
            Err(MetricsError::UnsupportedFormat(_))
        ));
    }

    #[test]
    fn panels_can_wrap_into_rows_and_files_are_written() {
        let mut three = panels();
        three.push(Panel {
            title: "occluded".into(),
            curves: vec![Curve::solid("dual", vec![(0.0, 50.0), (10.0, 20.0)], 0)],
        });
        let o = LinePlotOptions {
            columns: Some(2),
            height: 800,
            ..opts()
        };
        let dir = tempfile::tempdir().unwrap();
        for ext in ["svg", "png"] {
            let path = dir.path().join(format!("noise.{ext}"));
            write_line_plot(&path, &three, &o).unwrap();
            assert!(std::fs::metadata(&path).unwrap().len() > 1000);
        }
        let back = image::open(dir.path().join("noise.png")).unwrap().to_rgb8();
        assert_eq!(back.dimensions(), (1200, 800));
        let svg = std::fs::read_to_string(dir.path().join("noise.svg")).unwrap();
        assert!(texts(&svg).contains(&"occluded"));
    }
}
