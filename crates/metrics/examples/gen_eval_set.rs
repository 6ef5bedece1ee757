//! Writes a synthetic `kinseg eval` data set: `OUT/pred/<video>/<frame>.png` (8-bit probability maps) and
//! `OUT/gt/<video>/<frame>.png` (0/255 masks), 256×320, deterministic. Used to time `kinseg eval`; the
//! images are not committed.
//!
//! `cargo run --release -p kinseg-metrics --example gen_eval_set -- OUT [VIDEOS] [FRAMES_PER_VIDEO]`
//! (defaults 4 videos × 1000 frames).

use std::path::PathBuf;

use image::{GrayImage, Luma};
use rayon::prelude::*;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let out = PathBuf::from(
        args.next()
            .ok_or("usage: gen_eval_set OUT [VIDEOS] [FRAMES]")?,
    );
    let videos: usize = args.next().map_or(Ok(4), |s| s.parse())?;
    let frames: usize = args.next().map_or(Ok(1000), |s| s.parse())?;
    let (w, h) = (320u32, 256u32);
    let jobs: Vec<(usize, usize)> = (0..videos)
        .flat_map(|v| (0..frames).map(move |f| (v, f)))
        .collect();
    jobs.par_iter()
        .try_for_each(|&(v, f)| -> Result<(), String> {
            // A tool-like disc moving with time; the prediction is a blurred, shifted version.
            let t = f as f64 * 0.05 + v as f64;
            let (cx, cy) = (160.0 + 80.0 * t.sin(), 128.0 + 50.0 * (0.7 * t).cos());
            let r = 45.0 + 10.0 * (1.3 * t).sin();
            let gt = GrayImage::from_fn(w, h, |x, y| {
                let d = ((x as f64 - cx).powi(2) + (y as f64 - cy).powi(2)).sqrt();
                Luma([if d < r { 255 } else { 0 }])
            });
            let (px, py) = (cx + 4.0 * (2.0 * t).sin(), cy + 3.0);
            let pred = GrayImage::from_fn(w, h, |x, y| {
                let d = ((x as f64 - px).powi(2) + (y as f64 - py).powi(2)).sqrt();
                let p = 1.0 / (1.0 + ((d - r) / 3.0).exp());
                Luma([(p * 255.0).round() as u8])
            });
            let name = format!("video_{}/{:05}.png", v + 1, f);
            for (dir, img) in [("gt", &gt), ("pred", &pred)] {
                let path = out.join(dir).join(&name);
                if let Some(parent) = path.parent() {
                    std::fs::create_dir_all(parent).map_err(|e| e.to_string())?;
                }
                img.save(&path)
                    .map_err(|e| format!("{}: {e}", path.display()))?;
            }
            Ok(())
        })?;
    println!("wrote {} frame pairs under {}", jobs.len(), out.display());
    Ok(())
}
