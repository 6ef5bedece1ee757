//! PNG in and out.
//!
//! Reading: [`read_gray`] and [`read_rgb`] decode a file as PNG (whatever its name) and convert other colour
//! types with the `image` crate's own conversions (`into_luma8`: Rec. 709 luma of RGB, rounded, alpha dropped; 16-bit
//! samples scaled to 8 bits; `into_rgb8`: grey replicated, alpha dropped). [`read_image`] decodes any format the
//! build supports (PNG, JPEG), recognised from the file's first bytes, and returns it as stored.
//!
//! Writing: [`write_png`] encodes in memory with one setting, the `image` crate's fast compression and adaptive
//! filter (the bytes of `PngEncoder::new` and `ImageBuffer::write_to` in image 0.25), then writes atomically
//! ([`crate::write_atomic`]).

use std::path::Path;

use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{DynamicImage, EncodableLayout, GrayImage, ImageBuffer, PixelWithColorType, RgbImage};

use crate::atomic::write_atomic;
use crate::error::{IoError, Result};

fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|source| IoError::Read {
        path: path.to_path_buf(),
        source,
    })
}

fn decode_error(path: &Path) -> impl FnOnce(image::ImageError) -> IoError + '_ {
    move |e| IoError::Decode {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

fn read_png(path: &Path) -> Result<DynamicImage> {
    let bytes = read_bytes(path)?;
    image::load_from_memory_with_format(&bytes, image::ImageFormat::Png).map_err(decode_error(path))
}

/// Reads an image in any format the build decodes (PNG, JPEG), recognised from its content, as stored.
pub fn read_image(path: &Path) -> Result<DynamicImage> {
    let bytes = read_bytes(path)?;
    image::load_from_memory(&bytes).map_err(decode_error(path))
}

/// Reads a PNG as 8-bit grey (other colour types converted, see the [module docs](self)).
pub fn read_gray(path: &Path) -> Result<GrayImage> {
    Ok(read_png(path)?.into_luma8())
}

/// Reads a PNG as 8-bit RGB (other colour types converted, see the [module docs](self)).
pub fn read_rgb(path: &Path) -> Result<RgbImage> {
    Ok(read_png(path)?.into_rgb8())
}

/// The PNG bytes of an image (8- or 16-bit grey, grey + alpha, RGB, RGBA), with the crate's one encoder
/// setting. Errors are the encoder's (e.g. a buffer shorter than its size).
pub fn encode_png<P>(img: &ImageBuffer<P, Vec<P::Subpixel>>) -> image::ImageResult<Vec<u8>>
where
    P: PixelWithColorType,
    [P::Subpixel]: EncodableLayout,
{
    let mut bytes = Vec::with_capacity(img.as_raw().as_bytes().len() / 4 + 1024);
    let encoder =
        PngEncoder::new_with_quality(&mut bytes, CompressionType::Fast, FilterType::Adaptive);
    img.write_with_encoder(encoder)?;
    Ok(bytes)
}

/// Writes an image as PNG ([`encode_png`]), atomically ([`crate::write_atomic`]).
pub fn write_png<P>(path: &Path, img: &ImageBuffer<P, Vec<P::Subpixel>>) -> Result<()>
where
    P: PixelWithColorType,
    [P::Subpixel]: EncodableLayout,
{
    let bytes = encode_png(img).map_err(|e| IoError::Encode {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    write_atomic(path, &bytes)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may panic
mod tests {
    use super::*;
    use image::{ImageFormat, Luma, LumaA, Rgb, Rgba};

    fn ramp_rgb() -> RgbImage {
        RgbImage::from_fn(7, 5, |x, y| {
            Rgb([x as u8 * 30, y as u8 * 50, 200 - x as u8])
        })
    }

    /// The bytes the image crate's own writer produces (`write_to` with the PNG format).
    fn crate_bytes<P>(img: &ImageBuffer<P, Vec<P::Subpixel>>) -> Vec<u8>
    where
        P: PixelWithColorType,
        [P::Subpixel]: EncodableLayout,
    {
        let mut c = std::io::Cursor::new(Vec::new());
        img.write_to(&mut c, ImageFormat::Png).unwrap();
        c.into_inner()
    }

    #[test]
    fn written_bytes_are_the_image_crates_default_png() {
        let dir = tempfile::tempdir().unwrap();
        let rgb = ramp_rgb();
        let gray = GrayImage::from_fn(9, 4, |x, y| Luma([if (x + y) % 3 == 0 { 255 } else { 0 }]));
        let depth: ImageBuffer<Luma<u16>, Vec<u16>> =
            ImageBuffer::from_fn(3, 2, |x, y| Luma([(x * 1000 + y * 60000) as u16]));
        let (pr, pg, pd) = (
            dir.path().join("rgb.png"),
            dir.path().join("gray.png"),
            dir.path().join("depth.png"),
        );
        write_png(&pr, &rgb).unwrap();
        write_png(&pg, &gray).unwrap();
        write_png(&pd, &depth).unwrap();
        assert_eq!(std::fs::read(&pr).unwrap(), crate_bytes(&rgb));
        assert_eq!(std::fs::read(&pg).unwrap(), crate_bytes(&gray));
        assert_eq!(std::fs::read(&pd).unwrap(), crate_bytes(&depth));
        // And they read back as written.
        assert_eq!(read_rgb(&pr).unwrap(), rgb);
        assert_eq!(read_gray(&pg).unwrap(), gray);
        assert_eq!(
            read_image(&pd).unwrap().into_luma16().as_raw(),
            depth.as_raw()
        );
    }

    #[test]
    fn colour_types_convert_as_the_image_crate_does() {
        let dir = tempfile::tempdir().unwrap();
        // RGB → grey: Rec. 709 luma 0.2126 R + 0.7152 G + 0.0722 B, rounded; computed by hand here.
        let rgb = RgbImage::from_raw(3, 1, vec![255, 0, 0, 0, 255, 0, 10, 20, 30]).unwrap();
        let p = dir.path().join("rgb.png");
        write_png(&p, &rgb).unwrap();
        // 0.2126·255 = 54.2, 0.7152·255 = 182.4, 2.126 + 14.304 + 2.166 = 18.6.
        assert_eq!(read_gray(&p).unwrap().as_raw(), &[54, 182, 19]);
        // Grey + alpha → grey keeps the grey; RGBA → RGB drops alpha; grey → RGB replicates.
        let la = ImageBuffer::<LumaA<u8>, Vec<u8>>::from_raw(2, 1, vec![7, 0, 200, 255]).unwrap();
        let p = dir.path().join("la.png");
        write_png(&p, &la).unwrap();
        assert_eq!(read_gray(&p).unwrap().as_raw(), &[7, 200]);
        assert_eq!(read_rgb(&p).unwrap().as_raw(), &[7, 7, 7, 200, 200, 200]);
        let rgba = ImageBuffer::<Rgba<u8>, Vec<u8>>::from_raw(1, 1, vec![1, 2, 3, 4]).unwrap();
        let p = dir.path().join("rgba.png");
        write_png(&p, &rgba).unwrap();
        assert_eq!(read_rgb(&p).unwrap().as_raw(), &[1, 2, 3]);
        // 16-bit grey → 8-bit: v · 255 / 65535 (exact here): 65535 → 255, 257 → 1.
        let g16 = ImageBuffer::<Luma<u16>, Vec<u16>>::from_raw(2, 1, vec![65535, 257]).unwrap();
        let p = dir.path().join("g16.png");
        write_png(&p, &g16).unwrap();
        assert_eq!(read_gray(&p).unwrap().as_raw(), &[255, 1]);
    }

    #[test]
    fn errors_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("missing.png");
        let e = read_gray(&missing).unwrap_err();
        assert!(matches!(e, IoError::Read { .. }), "{e:?}");
        assert!(e.to_string().contains("missing.png: cannot read"), "{e}");
        let garbage = dir.path().join("garbage.png");
        std::fs::write(&garbage, b"garbage").unwrap();
        let e = read_rgb(&garbage).unwrap_err();
        assert!(
            e.to_string()
                .contains("garbage.png: not a readable PNG image"),
            "{e}"
        );
        let e = read_image(&garbage).unwrap_err();
        assert!(matches!(e, IoError::Decode { .. }), "{e:?}");
        // A JPEG is an image, but not a PNG.
        let jpeg = dir.path().join("frame.png");
        let mut bytes = std::io::Cursor::new(Vec::new());
        ramp_rgb().write_to(&mut bytes, ImageFormat::Jpeg).unwrap();
        std::fs::write(&jpeg, bytes.into_inner()).unwrap();
        assert!(matches!(read_rgb(&jpeg), Err(IoError::Decode { .. })));
        let img = read_image(&jpeg).unwrap();
        assert_eq!((img.width(), img.height()), (7, 5));
    }
}
