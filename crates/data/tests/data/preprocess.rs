//! Crop and resize.

use image::{GrayImage, Luma, Rgb, RgbImage};
use kinseg_data::{Crop, Preprocess, DVRK_SD_CROP};

#[test]
fn default_is_the_dvrk_crop_to_256_by_320() {
    let p = Preprocess::for_frame_size(720, 576);
    assert_eq!(p.crop, Some(DVRK_SD_CROP));
    assert_eq!((p.height, p.width), (256, 320));
    let aspect_in = f64::from(DVRK_SD_CROP.height) / f64::from(DVRK_SD_CROP.width);
    assert!((aspect_in - 0.8).abs() < 0.001);
    assert_eq!(Preprocess::for_frame_size(1280, 1024).crop, None);
    let frame = RgbImage::from_pixel(720, 576, Rgb([10, 20, 30]));
    let out = p.frame(&frame).unwrap();
    assert_eq!(out.dimensions(), (320, 256));
    assert!(out.pixels().all(|px| px.0 == [10, 20, 30]));
}

#[test]
fn masks_resize_by_nearest_and_stay_binary() {
    // A 2× downscale of a checkerboard of 2×2 blocks by nearest with pixel centres picks the block at
    // input (2·o + 1): exactly the blocks' pattern.
    let mask = GrayImage::from_fn(64, 32, |x, y| {
        Luma([if ((x / 2) + (y / 2)) % 2 == 0 { 255 } else { 0 }])
    });
    let p = Preprocess {
        crop: None,
        height: 16,
        width: 32,
    };
    let out = p.mask(&mask).unwrap();
    for y in 0..16 {
        for x in 0..32 {
            assert_eq!(
                out.get_pixel(x, y).0[0],
                if (x + y) % 2 == 0 { 255 } else { 0 }
            );
        }
    }
    // With a crop: the crop's top-left block lands at the output's top-left.
    let marker = GrayImage::from_fn(100, 100, |x, y| {
        Luma([if (40..50).contains(&x) && (20..30).contains(&y) {
            255
        } else {
            0
        }])
    });
    let p = Preprocess {
        crop: Some(Crop {
            x: 40,
            y: 20,
            width: 50,
            height: 50,
        }),
        height: 10,
        width: 10,
    };
    let out = p.mask(&marker).unwrap();
    assert_eq!(out.get_pixel(0, 0).0[0], 255);
    assert_eq!(out.get_pixel(1, 1).0[0], 255);
    assert_eq!(out.get_pixel(2, 2).0[0], 0);
    assert!(out.pixels().all(|px| px.0[0] == 0 || px.0[0] == 255));
}

#[test]
fn crops_that_do_not_fit_are_refused() {
    let p = Preprocess::default();
    let e = p.frame(&RgbImage::new(320, 256)).unwrap_err().to_string();
    assert!(
        e.contains("crop 648×518 at (36, 29) does not fit a 320×256 image"),
        "{e}"
    );
    let p = Preprocess {
        crop: Some(Crop {
            x: u32::MAX,
            y: 0,
            width: 2,
            height: 2,
        }),
        height: 4,
        width: 4,
    };
    assert!(p.mask(&GrayImage::new(8, 8)).is_err());
    let p = Preprocess {
        crop: None,
        height: 0,
        width: 4,
    };
    assert!(p.mask(&GrayImage::new(8, 8)).is_err());
}
