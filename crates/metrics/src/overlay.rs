//! Overlay figures as in the paper's Fig. 3: a video frame with each method's mask outline drawn in its
//! own colour, and a small legend naming the methods; and [`overlay_grid`], one such panel per method
//! (ground truth and that method), at least half the frame's resolution, in a grid under the frame's label.

use std::path::Path;

use image::{imageops, GrayImage, Luma, Rgb, RgbImage};
use plotters::prelude::*;

use crate::confusion::Threshold;
use crate::error::{MetricsError, Result};
use crate::plot::{ensure_font, FONT};

/// One outline to draw: a method's mask (0/255 or 8-bit probabilities) and its colour.
#[derive(Debug, Clone, Copy)]
pub struct OverlayLayer<'a> {
    /// Legend text.
    pub name: &'a str,
    /// Mask of the frame's size.
    pub mask: &'a GrayImage,
    /// Outline colour.
    pub colour: Rgb<u8>,
}

/// How outlines are drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OverlayOptions {
    /// Outline thickness in pixels, inside the mask.
    pub thickness: u32,
    /// Which mask pixels are tool (`v / 255 > threshold`; 0/255 masks read the same under any threshold < 1).
    pub threshold: Threshold,
    /// Whether to draw the legend in the top-left corner.
    pub legend: bool,
}

impl Default for OverlayOptions {
    fn default() -> Self {
        Self {
            thickness: 2,
            threshold: Threshold::default(),
            legend: true,
        }
    }
}

/// Boundary of a mask: tool pixels within `thickness` pixels (Chebyshev distance) of a background pixel
/// inside the image. The image border does not count as background, so a tool cut by the border is not
/// outlined along it. Returns 255 on the boundary, 0 elsewhere.
pub fn mask_outline(mask: &GrayImage, threshold: Threshold, thickness: u32) -> GrayImage {
    let (w, h) = mask.dimensions();
    let tool: Vec<bool> = mask
        .as_raw()
        .iter()
        .map(|&v| threshold.is_tool(v))
        .collect();
    let r = thickness.max(1) as i64;
    let (wi, hi) = (i64::from(w), i64::from(h));
    let mut out = GrayImage::new(w, h);
    for y in 0..hi {
        for x in 0..wi {
            if !tool[(y * wi + x) as usize] {
                continue;
            }
            let near_background = (y - r).max(0)..=(y + r).min(hi - 1);
            let on_boundary = near_background.into_iter().any(|yy| {
                ((x - r).max(0)..=(x + r).min(wi - 1)).any(|xx| !tool[(yy * wi + xx) as usize])
            });
            if on_boundary {
                out.put_pixel(x as u32, y as u32, image::Luma([255]));
            }
        }
    }
    out
}

/// The frame with every layer's outline drawn over it (later layers on top), plus the legend.
pub fn overlay(
    frame: &RgbImage,
    layers: &[OverlayLayer<'_>],
    opts: &OverlayOptions,
) -> Result<RgbImage> {
    let mut out = frame.clone();
    for layer in layers {
        if layer.mask.dimensions() != frame.dimensions() {
            return Err(MetricsError::SizeMismatch {
                pred_width: layer.mask.width(),
                pred_height: layer.mask.height(),
                gt_width: frame.width(),
                gt_height: frame.height(),
            });
        }
        let outline = mask_outline(layer.mask, opts.threshold, opts.thickness);
        for (o, px) in outline.as_raw().iter().zip(out.pixels_mut()) {
            if *o != 0 {
                *px = layer.colour;
            }
        }
    }
    if opts.legend && !layers.is_empty() {
        draw_legend(&mut out, layers)?;
    }
    Ok(out)
}

fn draw_legend(img: &mut RgbImage, layers: &[OverlayLayer<'_>]) -> Result<()> {
    ensure_font()?;
    let (w, h) = img.dimensions();
    let size = (f64::from(h) / 22.0).clamp(11.0, 20.0);
    let line = (size * 1.35).round() as i32;
    let pad = 4i32;
    let swatch = (size * 0.8).round() as i32;
    let err = |e: DrawingAreaErrorKind<_>| MetricsError::Plot {
        what: "overlay legend".into(),
        message: e.to_string(),
    };
    let root = BitMapBackend::with_buffer(img, (w, h)).into_drawing_area();
    let font = (FONT, size).into_font();
    let text_width = layers
        .iter()
        .map(|l| {
            root.estimate_text_size(l.name, &TextStyle::from(font.clone()))
                .map(|(tw, _)| tw as i32)
        })
        .collect::<std::result::Result<Vec<_>, _>>()
        .map_err(err)?
        .into_iter()
        .max()
        .unwrap_or(0);
    let box_w = pad * 3 + swatch + text_width;
    let box_h = pad * 2 + line * layers.len() as i32;
    root.draw(&Rectangle::new(
        [(pad, pad), (pad + box_w, pad + box_h)],
        BLACK.mix(0.55).filled(),
    ))
    .map_err(err)?;
    for (i, l) in layers.iter().enumerate() {
        let Rgb([r, g, b]) = l.colour;
        let top = pad * 2 + line * i as i32;
        let mid = top + line / 2;
        root.draw(&Rectangle::new(
            [
                (pad * 2, mid - swatch / 2),
                (pad * 2 + swatch, mid + swatch / 2),
            ],
            RGBColor(r, g, b).filled(),
        ))
        .map_err(err)?;
        let style = font
            .clone()
            .color(&WHITE)
            .pos(plotters::style::text_anchor::Pos::new(
                plotters::style::text_anchor::HPos::Left,
                plotters::style::text_anchor::VPos::Center,
            ));
        root.draw(&Text::new(l.name, (pad * 3 + swatch, mid), style))
            .map_err(err)?;
    }
    root.present().map_err(err)?;
    Ok(())
}

/// Draws the overlay and writes it as PNG, atomically.
pub fn write_overlay(
    path: &Path,
    frame: &RgbImage,
    layers: &[OverlayLayer<'_>],
    opts: &OverlayOptions,
) -> Result<()> {
    crate::plot::write_png(path, &overlay(frame, layers, opts)?)
}

/// Layout and colours of an [`overlay_grid`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridOptions {
    /// Panel side as a fraction of the frame's side (`round(width * scale)` × `round(height * scale)`); at
    /// least [`GridOptions::MIN_SCALE`] so that a boundary can be judged, at most [`GridOptions::MAX_SCALE`].
    pub scale: f64,
    /// Panels per row (at least 1); the last row may be partly empty.
    pub columns: usize,
    /// Gap between panels and around the grid, px.
    pub gap_px: u32,
    /// Height of the band above the grid that holds the frame's label, px (at least
    /// [`GridOptions::MIN_TITLE_PX`]).
    pub title_px: u32,
    /// Outline colour of the ground truth.
    pub gt_colour: Rgb<u8>,
    /// Outline colour of the method of each panel.
    pub method_colour: Rgb<u8>,
    /// Figure background (gaps, title band) colour.
    pub background: Rgb<u8>,
    /// Colour of the frame label.
    pub text_colour: Rgb<u8>,
    /// Outline thickness, panel pixels.
    pub thickness: u32,
    /// Which mask pixels are tool, in the masks given (at the frame's resolution).
    pub threshold: Threshold,
}

impl GridOptions {
    /// The smallest panel scale: half the frame's resolution.
    pub const MIN_SCALE: f64 = 0.5;
    /// The largest panel scale.
    pub const MAX_SCALE: f64 = 4.0;
    /// The smallest title band, px.
    pub const MIN_TITLE_PX: u32 = 16;

    /// Checks the options.
    pub fn validate(&self) -> Result<()> {
        let bad = |message: String| {
            Err(MetricsError::Plot {
                what: "overlay grid".into(),
                message,
            })
        };
        if !(Self::MIN_SCALE..=Self::MAX_SCALE).contains(&self.scale) {
            return bad(format!(
                "scale {} is outside [{}, {}] (panels must keep at least half the frame's resolution)",
                self.scale,
                Self::MIN_SCALE,
                Self::MAX_SCALE
            ));
        }
        if self.columns == 0 {
            return bad("0 columns".into());
        }
        if self.title_px < Self::MIN_TITLE_PX {
            return bad(format!(
                "title band of {} px is below {} px",
                self.title_px,
                Self::MIN_TITLE_PX
            ));
        }
        Ok(())
    }

    /// The size of one panel for a frame of `frame_size` (width, height) px.
    pub fn panel_size(&self, (width, height): (u32, u32)) -> (u32, u32) {
        let side = |v: u32| ((f64::from(v) * self.scale).round() as u32).max(1);
        (side(width), side(height))
    }
}

impl Default for GridOptions {
    fn default() -> Self {
        Self {
            scale: Self::MIN_SCALE,
            columns: 2,
            gap_px: 8,
            title_px: 40,
            gt_colour: Rgb([40, 220, 60]),
            method_colour: Rgb([230, 40, 40]),
            background: Rgb([24, 24, 24]),
            text_colour: Rgb([255, 255, 255]),
            thickness: 2,
            threshold: Threshold::default(),
        }
    }
}

/// 0/255 tool mask of `mask` under `threshold`, resized to `size` by majority (the box-filtered mask over
/// one half), so that the outline stays where the boundary is.
fn tool_mask_at(mask: &GrayImage, threshold: Threshold, size: (u32, u32)) -> GrayImage {
    let binary = GrayImage::from_fn(mask.width(), mask.height(), |x, y| {
        Luma([if threshold.is_tool(mask.get_pixel(x, y).0[0]) {
            255
        } else {
            0
        }])
    });
    if binary.dimensions() == size {
        return binary;
    }
    let mut small = imageops::resize(&binary, size.0, size.1, imageops::FilterType::Triangle);
    for p in small.pixels_mut() {
        p.0[0] = if p.0[0] >= 128 { 255 } else { 0 };
    }
    small
}

/// The overlay figure of one frame: one panel per `(method name, mask)` of `panels`, each the frame at
/// [`GridOptions::scale`] (at least half its resolution) with the outline of the ground truth `gt` (in
/// [`GridOptions::gt_colour`], green by default) and of the method's mask (in [`GridOptions::method_colour`],
/// red) drawn over it at the panel's resolution, and a legend naming both in the panel's top-left corner.
/// Panels fill rows of [`GridOptions::columns`] in order, separated and surrounded by
/// [`GridOptions::gap_px`], under a band of [`GridOptions::title_px`] holding `frame_label` (e.g.
/// "video03 · frame 020").
///
/// With `c = min(columns, n)` columns and `r = ceil(n / columns)` rows of panels `pw × ph`
/// ([`GridOptions::panel_size`]), the figure is `c·pw + (c+1)·gap` wide and `title + r·ph + (r+1)·gap` high:
/// 744 × 640 for four panels of a 720×576 frame with the defaults.
///
/// Fails on no panels, a ground truth or mask not of the frame's size, an empty frame, or invalid options.
pub fn overlay_grid(
    frame: &RgbImage,
    gt: &GrayImage,
    panels: &[(&str, &GrayImage)],
    frame_label: &str,
    opts: &GridOptions,
) -> Result<RgbImage> {
    opts.validate()?;
    if panels.is_empty() {
        return Err(MetricsError::Empty(format!(
            "overlay grid of {frame_label:?} (no panels)"
        )));
    }
    let (w, h) = frame.dimensions();
    if w == 0 || h == 0 {
        return Err(MetricsError::Empty(format!(
            "overlay grid of {frame_label:?} (a {w}x{h} frame)"
        )));
    }
    for mask in std::iter::once(gt).chain(panels.iter().map(|(_, m)| *m)) {
        if mask.dimensions() != (w, h) {
            return Err(MetricsError::SizeMismatch {
                pred_width: mask.width(),
                pred_height: mask.height(),
                gt_width: w,
                gt_height: h,
            });
        }
    }
    let (pw, ph) = opts.panel_size((w, h));
    let n = panels.len();
    let cols = opts.columns.min(n);
    let rows = n.div_ceil(opts.columns);
    let gap = opts.gap_px;
    let too_big = || MetricsError::Plot {
        what: "overlay grid".into(),
        message: format!("{n} panels of {pw}x{ph} px do not fit in an image"),
    };
    let grid_w = u32::try_from(cols)
        .ok()
        .and_then(|c| c.checked_mul(pw)?.checked_add((c + 1).checked_mul(gap)?))
        .ok_or_else(too_big)?;
    let grid_h = u32::try_from(rows)
        .ok()
        .and_then(|r| {
            r.checked_mul(ph)?
                .checked_add((r + 1).checked_mul(gap)?)?
                .checked_add(opts.title_px)
        })
        .ok_or_else(too_big)?;
    let mut out = RgbImage::from_pixel(grid_w, grid_h, opts.background);
    draw_label(&mut out, frame_label, opts)?;

    let small_frame = if (pw, ph) == (w, h) {
        frame.clone()
    } else {
        imageops::resize(frame, pw, ph, imageops::FilterType::Triangle)
    };
    let small_gt = tool_mask_at(gt, opts.threshold, (pw, ph));
    let layer_opts = OverlayOptions {
        thickness: opts.thickness,
        // The masks are 0/255 by now.
        threshold: Threshold::default(),
        legend: true,
    };
    for (i, (name, mask)) in panels.iter().enumerate() {
        let small_mask = tool_mask_at(mask, opts.threshold, (pw, ph));
        let layers = [
            OverlayLayer {
                name: "ground truth",
                mask: &small_gt,
                colour: opts.gt_colour,
            },
            OverlayLayer {
                name,
                mask: &small_mask,
                colour: opts.method_colour,
            },
        ];
        let panel = overlay(&small_frame, &layers, &layer_opts)?;
        let (col, row) = ((i % opts.columns) as u32, (i / opts.columns) as u32);
        let x = gap + col * (pw + gap);
        let y = opts.title_px + gap + row * (ph + gap);
        imageops::replace(&mut out, &panel, i64::from(x), i64::from(y));
    }
    Ok(out)
}

/// Draws `label` left-aligned and vertically centred in the title band of `img`.
fn draw_label(img: &mut RgbImage, label: &str, opts: &GridOptions) -> Result<()> {
    if label.is_empty() {
        return Ok(());
    }
    ensure_font()?;
    let (w, h) = img.dimensions();
    let err = |e: DrawingAreaErrorKind<_>| MetricsError::Plot {
        what: "overlay grid label".into(),
        message: e.to_string(),
    };
    let Rgb([r, g, b]) = opts.text_colour;
    let size = f64::from(opts.title_px) * 0.55;
    let root = BitMapBackend::with_buffer(img, (w, h)).into_drawing_area();
    let style = (FONT, size).into_font().color(&RGBColor(r, g, b)).pos(
        plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Left,
            plotters::style::text_anchor::VPos::Center,
        ),
    );
    let at = (
        i32::try_from(opts.gap_px).unwrap_or(i32::MAX),
        i32::try_from(opts.title_px / 2).unwrap_or(i32::MAX),
    );
    root.draw(&Text::new(label, at, style)).map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 0/255 mask of the rectangle [x0, x1) × [y0, y1).
    fn rect(w: u32, h: u32, (x0, y0, x1, y1): (u32, u32, u32, u32)) -> GrayImage {
        GrayImage::from_fn(w, h, |x, y| {
            Luma([if (x0..x1).contains(&x) && (y0..y1).contains(&y) {
                255
            } else {
                0
            }])
        })
    }

    fn frame() -> RgbImage {
        RgbImage::from_fn(720, 576, |x, y| Rgb([(x / 3) as u8, (y / 3) as u8, 90]))
    }

    #[test]
    fn grid_of_four_panels_of_a_720x576_frame_has_the_size_by_hand() {
        let f = frame();
        let gt = rect(720, 576, (200, 200, 500, 400));
        let masks: Vec<GrayImage> = (0..4)
            .map(|i| rect(720, 576, (220 + 10 * i, 180, 520, 420)))
            .collect();
        let names = ["TernausNet", "RASNet", "sim-only", "dual"];
        let panels: Vec<(&str, &GrayImage)> = names.iter().copied().zip(&masks).collect();
        let opts = GridOptions::default();
        let img = overlay_grid(&f, &gt, &panels, "video03 · frame 020", &opts).unwrap();
        // By hand: panels 360×288 (half of 720×576), 2 columns, 2 rows, gaps of 8 around and between,
        // a 40 px title band: 8 + 360 + 8 + 360 + 8 = 744 wide, 40 + 8 + 288 + 8 + 288 + 8 = 640 high.
        assert_eq!(opts.panel_size((720, 576)), (360, 288));
        assert_eq!(img.dimensions(), (744, 640));
        // Five panels wrap into three rows: 40 + 3·288 + 4·8.
        let five: Vec<(&str, &GrayImage)> = panels.iter().copied().chain([("x", &gt)]).collect();
        let img5 = overlay_grid(&f, &gt, &five, "v", &opts).unwrap();
        assert_eq!(img5.dimensions(), (744, 936));
        // Three columns at scale 0.75: 540×432 panels, 4·8 + 3·540 wide, 40 + 2·432 + 3·8 high.
        let wide = GridOptions {
            scale: 0.75,
            columns: 3,
            ..opts
        };
        let img = overlay_grid(&f, &gt, &panels, "v", &wide).unwrap();
        assert_eq!(img.dimensions(), (1652, 928));
    }

    #[test]
    fn panels_show_ground_truth_green_and_the_method_red_at_half_resolution() {
        let f = RgbImage::from_pixel(720, 576, Rgb([90, 90, 90]));
        // Ground truth [200, 500) × [200, 400); method [300, 600) × [100, 400): at half scale
        // [100, 250) × [100, 200) and [150, 300) × [50, 200).
        let gt = rect(720, 576, (200, 200, 500, 400));
        let m0 = rect(720, 576, (300, 100, 600, 400));
        let m1 = rect(720, 576, (0, 0, 0, 0));
        let panels = [("dual", &m0), ("TernausNet", &m1)];
        let opts = GridOptions::default();
        let img = overlay_grid(&f, &gt, &panels, "video03 · frame 020", &opts).unwrap();
        let (red, green) = (opts.method_colour, opts.gt_colour);
        // Panel 0 at (8, 48): method's right edge at panel x = 299 (2 px thick), gt's bottom-left edge.
        let at = |px: u32, py: u32| *img.get_pixel(8 + px, 48 + py);
        assert_eq!(at(299, 120), red);
        assert_eq!(at(298, 120), red);
        assert_eq!(at(297, 120), Rgb([90, 90, 90]), "inside untouched");
        assert_eq!(at(300, 120), Rgb([90, 90, 90]), "outside untouched");
        assert_eq!(at(100, 150), green, "gt's left edge");
        assert_eq!(at(120, 199), green, "gt's bottom edge");
        assert_eq!(at(200, 50), red, "method's top edge");
        // Panel 1 at (8 + 360 + 8, 48): only the ground truth.
        let at1 = |px: u32, py: u32| *img.get_pixel(376 + px, 48 + py);
        assert_eq!(at1(100, 150), green);
        assert!(
            (376..736)
                .flat_map(|x| (48..336).map(move |y| (x, y)))
                .filter(|&(x, y)| *img.get_pixel(x, y) == red)
                .all(|(x, y)| x < 376 + 120 && y < 48 + 60),
            "no red outline in the empty method's panel, only its legend swatch"
        );
        // Labels: the title band holds light text on the background; each panel's legend names its method
        // with the red swatch (the top-left corner of each panel holds red pixels).
        let band_text = (0..744)
            .flat_map(|x| (0..40).map(move |y| (x, y)))
            .filter(|&(x, y)| img.get_pixel(x, y).0.iter().all(|&v| v > 200))
            .count();
        assert!(band_text > 100, "frame label drawn: {band_text} px");
        assert_eq!(*img.get_pixel(740, 20), opts.background);
        for x0 in [8, 376] {
            let swatches = (x0..x0 + 40)
                .flat_map(|x| (48..48 + 60).map(move |y| (x, y)))
                .filter(|&(x, y)| *img.get_pixel(x, y) == red)
                .count();
            assert!(swatches > 20, "legend swatch of panel at x {x0}");
        }
        // Gaps keep the background.
        assert_eq!(*img.get_pixel(4, 200), opts.background);
        assert_eq!(*img.get_pixel(372, 200), opts.background);
    }

    #[test]
    fn bad_input_fails_with_a_clear_error() {
        let f = frame();
        let gt = rect(720, 576, (200, 200, 500, 400));
        let opts = GridOptions::default();
        let err = overlay_grid(&f, &gt, &[], "video03 · frame 020", &opts).unwrap_err();
        assert!(matches!(err, MetricsError::Empty(_)), "{err}");
        assert!(err.to_string().contains("no panels"), "{err}");
        let small = GrayImage::new(360, 288);
        assert!(matches!(
            overlay_grid(&f, &gt, &[("dual", &small)], "v", &opts),
            Err(MetricsError::SizeMismatch { .. })
        ));
        assert!(matches!(
            overlay_grid(&f, &small, &[("dual", &gt)], "v", &opts),
            Err(MetricsError::SizeMismatch { .. })
        ));
        for bad in [
            GridOptions {
                scale: 0.33,
                ..opts
            },
            GridOptions {
                scale: f64::NAN,
                ..opts
            },
            GridOptions { columns: 0, ..opts },
            GridOptions {
                title_px: 4,
                ..opts
            },
        ] {
            let err = overlay_grid(&f, &gt, &[("dual", &gt)], "v", &bad).unwrap_err();
            assert!(matches!(err, MetricsError::Plot { .. }), "{bad:?}: {err}");
        }
        let empty = RgbImage::new(0, 0);
        let none = GrayImage::new(0, 0);
        assert!(overlay_grid(&empty, &none, &[("dual", &none)], "v", &opts).is_err());
    }
}
