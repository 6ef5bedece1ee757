//! Overlay figures as in the paper's Fig. 3: a video frame with each method's mask outline drawn in its
//! own colour, and a small legend naming the methods.

use std::path::Path;

use image::{GrayImage, Rgb, RgbImage};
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
