//! `ingest::decode_image`: every encoding a dVRK recording's camera topics carry, decoded to RGB, against values
//! computed by hand (raw) or written by an independent encoder (Pillow, `tests/fixtures/images/make_images.py`).

use std::path::Path;

use kinseg_data::ingest::decode_image;
use kinseg_kinematics::readers::rosmsg::ImagePayload;

fn raw(width: u32, height: u32, encoding: &str, step: u32, data: Vec<u8>) -> ImagePayload {
    ImagePayload::Raw {
        width,
        height,
        encoding: encoding.into(),
        is_bigendian: false,
        step,
        data,
    }
}

fn compressed(file: &str, format: &str) -> ImagePayload {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/images")
        .join(file);
    ImagePayload::Compressed {
        format: format.into(),
        data: std::fs::read(path).unwrap(),
    }
}

#[test]
fn raw_encodings_decode_to_rgb_with_row_padding() {
    // 2×2, step 8 (2 padding bytes per row for rgb8/bgr8).
    let rgb = vec![1, 2, 3, 4, 5, 6, 0, 0, 7, 8, 9, 10, 11, 12, 0, 0];
    let img = decode_image(&raw(2, 2, "rgb8", 8, rgb.clone()), "m").unwrap();
    assert_eq!(img.as_raw(), &[1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]);
    let img = decode_image(&raw(2, 2, "bgr8", 8, rgb), "m").unwrap();
    assert_eq!(img.as_raw(), &[3, 2, 1, 6, 5, 4, 9, 8, 7, 12, 11, 10]);
    let bgra = vec![1, 2, 3, 255, 4, 5, 6, 255];
    let img = decode_image(&raw(2, 1, "bgra8", 8, bgra), "m").unwrap();
    assert_eq!(img.as_raw(), &[3, 2, 1, 6, 5, 4]);
    let mono = vec![9, 200, 0, 7, 13, 0];
    let img = decode_image(&raw(2, 2, "mono8", 3, mono), "m").unwrap();
    assert_eq!(img.as_raw(), &[9, 9, 9, 200, 200, 200, 7, 7, 7, 13, 13, 13]);
    // mono16 little-endian: the high byte (0x1234 → 0x12).
    let img = decode_image(&raw(1, 1, "mono16", 2, vec![0x34, 0x12]), "m").unwrap();
    assert_eq!(img.as_raw(), &[0x12, 0x12, 0x12]);
}

#[test]
fn compressed_png_and_jpeg_from_an_independent_encoder() {
    let img = decode_image(&compressed("halves.png", "png"), "m").unwrap();
    assert_eq!(img.dimensions(), (6, 4));
    assert_eq!(img.get_pixel(0, 0).0, [10, 20, 30]);
    assert_eq!(img.get_pixel(5, 3).0, [250, 128, 0]);
    // The format string is the publisher's (image_transport writes "rgb8; jpeg compressed bgr8"): the bytes decide.
    let img = decode_image(&compressed("flat.jpg", "rgb8; jpeg compressed bgr8"), "m").unwrap();
    assert_eq!(img.dimensions(), (16, 8));
    for p in img.pixels() {
        for (got, want) in p.0.iter().zip([200u8, 100, 50]) {
            assert!(got.abs_diff(want) <= 3, "{:?}", p.0);
        }
    }
}

#[test]
fn malformed_images_are_errors_naming_the_message() {
    let short = raw(2, 2, "rgb8", 6, vec![0; 11]);
    let e = decode_image(&short, "rec.bag: /cam message 3")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("rec.bag: /cam message 3") && e.contains("11 bytes") && e.contains("12"),
        "{e}"
    );
    let e = decode_image(&raw(2, 1, "rgb8", 5, vec![0; 6]), "m")
        .unwrap_err()
        .to_string();
    assert!(e.contains("step 5") && e.contains("6 bytes"), "{e}");
    let e = decode_image(&raw(1, 1, "bayer_rggb8", 1, vec![0]), "m")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("bayer_rggb8") && e.contains("not supported"),
        "{e}"
    );
    let e = decode_image(&raw(0, 1, "rgb8", 0, vec![]), "m")
        .unwrap_err()
        .to_string();
    assert!(e.contains("0×1"), "{e}");
    let bad = ImagePayload::Compressed {
        format: "jpeg".into(),
        data: vec![0xff, 0xd8, 0xff, 0x00, 0x01],
    };
    let e = decode_image(&bad, "m").unwrap_err().to_string();
    assert!(e.contains("jpeg") && e.contains("does not decode"), "{e}");
}
