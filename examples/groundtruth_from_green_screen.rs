//! Green-screen ground truth through the library API, on a capture the example makes itself: a noisy green
//! background, and frames with a grey bar (the "tool") over it. Shows the caller-owned buffers: one
//! `GreenScreen` and one mask reused for every frame.
//!
//! ```sh
//! cargo run --release --example groundtruth_from_green_screen
//! ```

use image::{GrayImage, Rgb, RgbImage};
use kinseg_groundtruth::{mask_iou, GreenScreen, GreenScreenParams};

fn main() -> anyhow::Result<()> {
    let (w, h) = (320u32, 256u32);
    // Deterministic "sensor noise" of ±4 levels.
    let noise = |x: u32, y: u32, k: u32| {
        ((x.wrapping_mul(73_856_093) ^ y.wrapping_mul(19_349_663) ^ k.wrapping_mul(83_492_791)) % 9)
            as i32
            - 4
    };
    let shade = |v: i32| v.clamp(0, 255) as u8;
    let background = RgbImage::from_fn(w, h, |x, y| {
        Rgb([
            shade(30 + noise(x, y, 0)),
            shade(190 + noise(x, y, 1)),
            shade(60 + noise(x, y, 2)),
        ])
    });
    let mut builder = GreenScreen::new(GreenScreenParams {
        open_radius_px: 1,
        min_area_px: 30,
        ..GreenScreenParams::default()
    })?;
    let mut mask = GrayImage::new(w, h);
    for frame_index in 0..5u32 {
        let bar_end = 80 + 40 * frame_index;
        let truth = GrayImage::from_fn(w, h, |x, y| {
            image::Luma([if (110..140).contains(&y) && x < bar_end {
                255
            } else {
                0
            }])
        });
        let frame = RgbImage::from_fn(w, h, |x, y| {
            let k = 3 + frame_index;
            if truth.get_pixel(x, y).0[0] != 0 {
                Rgb([
                    shade(120 + noise(x, y, k)),
                    shade(122 + noise(x, y, k + 1)),
                    shade(128 + noise(x, y, k + 2)),
                ])
            } else {
                Rgb([
                    shade(30 + noise(x, y, k)),
                    shade(190 + noise(x, y, k + 1)),
                    shade(60 + noise(x, y, k + 2)),
                ])
            }
        });
        builder.mask_into(&frame, &background, &mut mask)?;
        let iou = mask_iou(mask.as_raw(), truth.as_raw());
        println!("frame {frame_index}: IoU against the known tool region {iou:.4}");
        anyhow::ensure!(iou > 0.99, "frame {frame_index}: IoU {iou} below 0.99");
    }
    Ok(())
}
