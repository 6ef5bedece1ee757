//! kinseg-groundtruth tests: exact threshold semantics, morphology against a brute-force reference, a green-screen
//! scene with known truth, folder jobs and their errors.

#![allow(clippy::unwrap_used)]

use image::{GrayImage, Luma, Rgb, RgbImage};
use kinseg_groundtruth::morphology::{self, Scratch};
use kinseg_groundtruth::{
    agreement_of_folders, l1_threshold, mask_iou, masks_for_folder, FolderJob, GreenScreen,
    GreenScreenParams, GroundTruthError, Shard,
};

/// A small deterministic generator (SplitMix64) for test noise.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn noise(&mut self, amplitude: i32) -> i32 {
        (self.next() % (2 * amplitude as u64 + 1)) as i32 - amplitude
    }
}

fn clamp(v: i32) -> u8 {
    v.clamp(0, 255) as u8
}

#[test]
fn threshold_is_strict_and_sums_all_three_channels() {
    let bg = [10u8, 200, 30, 10, 200, 30, 10, 200, 30];
    // Differences: 30+30+30 = 90 (not > 90), 91, and 255+0+0 on one channel.
    let frame = [40u8, 170, 60, 41, 170, 60, 255, 200, 30];
    let mut out = [7u8; 3];
    l1_threshold(&frame, &bg, 90, &mut out);
    assert_eq!(out, [0, 255, 255]);
    l1_threshold(&frame, &bg, 245, &mut out);
    assert_eq!(out, [0, 0, 0]);
}

fn brute(mask: &[u8], w: usize, h: usize, r: usize, dilate: bool) -> Vec<u8> {
    let mut out = vec![0u8; mask.len()];
    for y in 0..h as i64 {
        for x in 0..w as i64 {
            let mut any = false;
            let mut all = true;
            for dy in -(r as i64)..=r as i64 {
                for dx in -(r as i64)..=r as i64 {
                    let (xx, yy) = (x + dx, y + dy);
                    let inside = xx >= 0 && yy >= 0 && xx < w as i64 && yy < h as i64;
                    // Outside the image: background for dilation, foreground for erosion.
                    let v = if inside {
                        mask[(yy as usize) * w + xx as usize] != 0
                    } else {
                        !dilate
                    };
                    any |= v;
                    all &= v;
                }
            }
            out[(y as usize) * w + x as usize] = if (dilate && any) || (!dilate && all) {
                255
            } else {
                0
            };
        }
    }
    out
}

#[test]
fn morphology_matches_brute_force_windows() {
    let mut rng = Rng(7);
    let mut s = Scratch::default();
    for (w, h) in [(1, 1), (3, 2), (17, 11), (40, 33)] {
        for r in [1, 2, 5, 20] {
            let mask: Vec<u8> = (0..w * h)
                .map(|_| if rng.next() % 3 == 0 { 255 } else { 0 })
                .collect();
            let mut d = mask.clone();
            morphology::dilate(&mut d, w, h, r, &mut s);
            assert_eq!(d, brute(&mask, w, h, r, true), "dilate {w}×{h} r={r}");
            let mut e = mask.clone();
            morphology::erode(&mut e, w, h, r, &mut s);
            assert_eq!(e, brute(&mask, w, h, r, false), "erode {w}×{h} r={r}");
            let mut o = mask.clone();
            morphology::open(&mut o, w, h, r, &mut s);
            assert_eq!(
                o,
                brute(&brute(&mask, w, h, r, false), w, h, r, true),
                "open {w}×{h} r={r}"
            );
        }
    }
}

#[test]
fn small_components_go_and_large_ones_stay_eight_connected() {
    let w = 8;
    #[rustfmt::skip]
    let rows = [
        "##......",
        "##...#..",
        "......#.",
        ".......#",
        "#.......",
        "###.....",
    ];
    let mut mask: Vec<u8> = rows
        .iter()
        .flat_map(|r| r.bytes().map(|b| if b == b'#' { 255 } else { 0 }))
        .collect();
    let h = rows.len();
    // Components: the 2×2 block (4), the diagonal (3, 8-connected), the L at the bottom (4).
    let mut s = Scratch::default();
    let mut m3 = mask.clone();
    morphology::remove_small_components(&mut m3, w, h, 4, &mut s);
    let kept: usize = m3.iter().filter(|&&v| v != 0).count();
    assert_eq!(
        kept, 8,
        "the diagonal (3 px) goes, both 4-px components stay"
    );
    assert_eq!(m3[w + 5], 0);
    morphology::remove_small_components(&mut mask, w, h, 5, &mut s);
    assert!(mask.iter().all(|&v| v == 0));
}

/// A green screen with sensor noise, and a shaded tool of known shape over it.
fn green_scene(seed: u64) -> (RgbImage, RgbImage, GrayImage) {
    let (w, h) = (720, 576);
    let mut rng = Rng(seed);
    let bg = RgbImage::from_fn(w, h, |x, _| Rgb([30, clamp(190 + (x as i32 % 9) - 4), 40]));
    let noisy = |rng: &mut Rng, p: Rgb<u8>| Rgb(p.0.map(|c| clamp(i32::from(c) + rng.noise(4))));
    let mut truth = GrayImage::new(w, h);
    let mut frame = RgbImage::new(w, h);
    for y in 0..h {
        for x in 0..w {
            // A shaft from the left edge and a jaw-like wedge: inside when below one line and above another.
            let (fx, fy) = (x as f64, y as f64);
            let shaft = (fy - (0.3 * fx + 200.0)).abs() < 22.0 && fx < 460.0;
            let jaw = (460.0..540.0).contains(&fx)
                && (fy - (0.3 * fx + 200.0)).abs() < 22.0 - 0.2 * (fx - 460.0);
            let tool = shaft || jaw;
            truth.put_pixel(x, y, Luma([if tool { 255 } else { 0 }]));
            let base = if tool {
                let shade = clamp(110 + ((fx / 7.0).sin() * 40.0) as i32);
                Rgb([shade, shade, clamp(i32::from(shade) + 10)])
            } else {
                *bg.get_pixel(x, y)
            };
            frame.put_pixel(x, y, noisy(&mut rng, base));
        }
    }
    let bg_capture = RgbImage::from_fn(w, h, |x, y| noisy(&mut rng, *bg.get_pixel(x, y)));
    (frame, bg_capture, truth)
}

#[test]
fn green_screen_with_known_truth() {
    let (frame, bg, truth) = green_scene(1);
    let mut gs = GreenScreen::new(GreenScreenParams::default()).unwrap();
    let mut mask = GrayImage::new(1, 1);
    gs.mask_into(&frame, &bg, &mut mask).unwrap();
    let iou = mask_iou(mask.as_raw(), truth.as_raw());
    assert!(iou >= 0.99, "IoU {iou}");
    let mut cleaned = GreenScreen::new(GreenScreenParams {
        open_radius_px: 1,
        close_radius_px: 1,
        min_area_px: 50,
        ..GreenScreenParams::default()
    })
    .unwrap();
    cleaned.mask_into(&frame, &bg, &mut mask).unwrap();
    assert!(mask_iou(mask.as_raw(), truth.as_raw()) >= 0.99);
    let small = RgbImage::new(10, 10);
    assert!(matches!(
        gs.mask_into(&small, &bg, &mut mask),
        Err(GroundTruthError::SizeMismatch { .. })
    ));
    assert!(GreenScreen::new(GreenScreenParams {
        threshold: 800,
        ..Default::default()
    })
    .is_err());
}

#[test]
fn empty_masks_agree() {
    assert_eq!(mask_iou(&[0, 0], &[0, 0]), 1.0);
    assert_eq!(mask_iou(&[0, 0], &[255, 0]), 0.0);
    assert_eq!(mask_iou(&[255, 255, 0, 0], &[255, 0, 255, 0]), 1.0 / 3.0);
}

#[test]
fn folder_job_writes_masks_under_frame_names_and_reports_every_bad_frame() {
    let dir = tempfile::tempdir().unwrap();
    let frames = dir.path().join("frames");
    std::fs::create_dir(&frames).unwrap();
    let (frame, bg, truth) = green_scene(3);
    let bg_path = dir.path().join("bg.png");
    bg.save(&bg_path).unwrap();
    frame.save(frames.join("000.png")).unwrap();
    frame.save(frames.join("001.png")).unwrap();
    let out = dir.path().join("out");
    let summary = masks_for_folder(
        &bg_path,
        &frames,
        &out,
        GreenScreenParams::default(),
        FolderJob::default(),
        &|| {},
    )
    .unwrap();
    assert_eq!(summary.written, 2);
    let m = image::open(out.join("001.png")).unwrap().into_luma8();
    assert!(mask_iou(m.as_raw(), truth.as_raw()) >= 0.99);
    assert!(m.as_raw().iter().all(|&v| v == 0 || v == 255));
    // Leftover temporaries: none.
    assert_eq!(std::fs::read_dir(&out).unwrap().count(), 2);
    // Skip existing.
    let s = masks_for_folder(
        &bg_path,
        &frames,
        &out,
        GreenScreenParams::default(),
        FolderJob {
            skip_existing: true,
            ..FolderJob::default()
        },
        &|| {},
    )
    .unwrap();
    assert_eq!((s.written, s.skipped), (0, 2));
    // Two shards write disjoint halves that together are the whole.
    for k in 0..4 {
        frame.save(frames.join(format!("s{k}.png"))).unwrap();
    }
    let sharded = dir.path().join("sharded");
    for shard_index in 0..2 {
        let job = FolderJob {
            shard: Shard::new(shard_index, 2).unwrap(),
            ..FolderJob::default()
        };
        let s = masks_for_folder(
            &bg_path,
            &frames,
            &sharded,
            GreenScreenParams::default(),
            job,
            &|| {},
        )
        .unwrap();
        assert_eq!(s.written, 3, "shard {shard_index}");
    }
    assert_eq!(std::fs::read_dir(&sharded).unwrap().count(), 6);
    for k in 0..4 {
        std::fs::remove_file(frames.join(format!("s{k}.png"))).unwrap();
    }
    // A corrupt PNG and a frame of another size: both reported, with their paths.
    std::fs::write(frames.join("002.png"), b"\x89PNG\r\n\x1a\nnot really").unwrap();
    RgbImage::new(32, 32).save(frames.join("003.png")).unwrap();
    let e = masks_for_folder(
        &bg_path,
        &frames,
        &out,
        GreenScreenParams::default(),
        FolderJob::default(),
        &|| {},
    )
    .unwrap_err();
    let text = e.to_string();
    assert!(text.starts_with("2 of 4 frames failed"), "{text}");
    assert!(text.contains("002.png: not a readable PNG image"), "{text}");
    assert!(
        text.contains("003.png: size 32×32 differs from") && text.contains("bg.png (720×576)"),
        "{text}"
    );
    assert!(!out.join("002.png").exists() && !out.join("003.png").exists());
    // An empty folder, a missing background.
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let e = masks_for_folder(
        &bg_path,
        &empty,
        &out,
        GreenScreenParams::default(),
        FolderJob::default(),
        &|| {},
    )
    .unwrap_err();
    assert!(e.to_string().contains("no PNG frames"), "{e}");
    let e = masks_for_folder(
        &dir.path().join("nobg.png"),
        &frames,
        &out,
        GreenScreenParams::default(),
        FolderJob::default(),
        &|| {},
    );
    assert!(e.unwrap_err().to_string().contains("nobg.png: cannot read"));
}

#[test]
fn agreement_of_two_captures() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    std::fs::create_dir(&a).unwrap();
    std::fs::create_dir(&b).unwrap();
    let m1 = GrayImage::from_fn(10, 10, |x, _| Luma([if x < 5 { 255 } else { 0 }]));
    let m2 = GrayImage::from_fn(10, 10, |x, _| Luma([if x < 4 { 255 } else { 0 }]));
    m1.save(a.join("000.png")).unwrap();
    m2.save(b.join("000.png")).unwrap();
    m1.save(a.join("001.png")).unwrap();
    m1.save(b.join("001.png")).unwrap();
    let frames = agreement_of_folders(&a, &b).unwrap();
    assert_eq!(frames.len(), 2);
    assert_eq!(frames[0].name, "000.png");
    assert!((frames[0].iou - 0.8).abs() < 1e-15);
    assert_eq!(frames[1].iou, 1.0);
    m1.save(a.join("002.png")).unwrap();
    GrayImage::new(3, 3).save(b.join("003.png")).unwrap();
    let e = agreement_of_folders(&a, &b).unwrap_err().to_string();
    assert!(e.contains("002.png") && e.contains("003.png"), "{e}");
}

/// The raw-buffer entry point gives `mask_into`'s bytes and refuses buffers that do not fit the size.
#[test]
fn mask_pixels_into_equals_mask_into_and_checks_lengths() {
    let (w, h) = (23u32, 17u32);
    let background =
        image::RgbImage::from_fn(w, h, |x, y| image::Rgb([10, (x * 7) as u8, (y * 5) as u8]));
    let frame = image::RgbImage::from_fn(w, h, |x, y| {
        if (5..15).contains(&x) && (3..12).contains(&y) || (x, y) == (20, 2) {
            image::Rgb([200, 40, 90])
        } else {
            *background.get_pixel(x, y)
        }
    });
    let params = kinseg_groundtruth::GreenScreenParams {
        open_radius_px: 1,
        min_area_px: 4,
        ..Default::default()
    };
    let mut g = kinseg_groundtruth::GreenScreen::new(params).unwrap();
    let mut want = image::GrayImage::new(w, h);
    g.mask_into(&frame, &background, &mut want).unwrap();
    let mut got = vec![0u8; (w * h) as usize];
    g.mask_pixels_into(
        frame.as_raw(),
        background.as_raw(),
        w as usize,
        h as usize,
        &mut got,
    )
    .unwrap();
    assert_eq!(got, want.into_raw());
    // The isolated pixel at (20, 2) was opened away; the block stayed.
    assert_eq!(got[(2 * w + 20) as usize], 0);
    assert_eq!(got[(6 * w + 8) as usize], 255);
    let e = g
        .mask_pixels_into(
            frame.as_raw(),
            background.as_raw(),
            w as usize,
            h as usize,
            &mut got[1..],
        )
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        format!(
            "mask: {} bytes, expected {} for 23×17 pixels",
            w * h - 1,
            w * h
        )
    );
    let e = g
        .mask_pixels_into(
            &frame.as_raw()[3..],
            background.as_raw(),
            w as usize,
            h as usize,
            &mut got,
        )
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("frame: "), "{e}");
}

#[test]
fn frames_are_sharded_in_natural_order() {
    let dir = tempfile::tempdir().unwrap();
    let frames = dir.path().join("frames");
    std::fs::create_dir(&frames).unwrap();
    let (frame, bg, _) = green_scene(3);
    let bg_path = dir.path().join("bg.png");
    bg.save(&bg_path).unwrap();
    for name in ["frame_10.png", "frame_9.png", "frame_1.png", "frame_2.PNG"] {
        frame
            .save_with_format(frames.join(name), image::ImageFormat::Png)
            .unwrap();
    }
    std::fs::write(frames.join("notes.txt"), b"not a frame").unwrap();
    // By value, frame_1, frame_2, frame_9, frame_10 (byte-wise frame_10 would come second): shard 1 of 2 has
    // the second and the fourth.
    let out = dir.path().join("out");
    let job = FolderJob {
        shard: Shard::new(1, 2).unwrap(),
        ..FolderJob::default()
    };
    let s = masks_for_folder(
        &bg_path,
        &frames,
        &out,
        GreenScreenParams::default(),
        job,
        &|| {},
    )
    .unwrap();
    assert_eq!(s.written, 2);
    let mut written: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    written.sort();
    assert_eq!(written, ["frame_10.png", "frame_2.PNG"]);
}
