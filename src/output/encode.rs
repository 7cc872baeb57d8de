//! Image files as bytes: PNG through `image`, OpenEXR through `exr`. Encoded in memory so
//! that the SHA-256 is taken from exactly the bytes written, and every encoder runs single
//! threaded with a fixed block order: the same pixels always give the same bytes.

use std::io::Cursor;

use exr::prelude::*;
use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ImageBuffer, Luma};

use crate::error::{Error, Result};

/// Grey PNG: 8-bit when `bits` is 8, else 16-bit with the values unscaled (12-bit data keeps
/// 0..4095).
pub fn png_grey(dn: &[u16], width: u32, height: u32, bits: u8) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    let encoder = PngEncoder::new_with_quality(&mut out, CompressionType::Default, FilterType::Adaptive);
    let done = if bits == 8 {
        let px: Vec<u8> = dn.iter().map(|&d| d.min(255) as u8).collect();
        ImageBuffer::<Luma<u8>, _>::from_raw(width, height, px)
            .expect("buffer matches the size")
            .write_with_encoder(encoder)
    } else {
        ImageBuffer::<Luma<u16>, _>::from_raw(width, height, dn.to_vec())
            .expect("buffer matches the size")
            .write_with_encoder(encoder)
    };
    done.map_err(|e| Error::other(format!("PNG encoding failed: {e}")))?;
    Ok(out)
}

/// 8-bit grey PNG of raw bytes (the class mask).
pub fn png_u8(px: &[u8], width: u32, height: u32) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    let encoder = PngEncoder::new_with_quality(&mut out, CompressionType::Default, FilterType::Adaptive);
    ImageBuffer::<Luma<u8>, _>::from_raw(width, height, px.to_vec())
        .expect("buffer matches the size")
        .write_with_encoder(encoder)
        .map_err(|e| Error::other(format!("PNG encoding failed: {e}")))?;
    Ok(out)
}

/// ZIP scan lines in increasing order: lossless, read by every OpenEXR reader, deterministic.
const EXR_ENCODING: Encoding =
    Encoding { compression: Compression::ZIP16, blocks: Blocks::ScanLines, line_order: LineOrder::Increasing };

/// One float32 channel named `Y`.
pub fn exr_y(values: &[f32], width: u32, height: u32) -> Result<Vec<u8>> {
    let w = width as usize;
    let channels =
        SpecificChannels::build().with_channel("Y").with_pixel_fn(|p: Vec2<usize>| (values[p.y() * w + p.x()],));
    let image = Image::from_encoded_channels((w, height as usize), EXR_ENCODING, channels);
    let mut out = Cursor::new(Vec::new());
    image
        .write()
        .non_parallel()
        .to_buffered(&mut out)
        .map_err(|e| Error::other(format!("EXR encoding failed: {e}")))?;
    Ok(out.into_inner())
}

/// Two float32 channels, named `a` and `b` (EXR stores channels sorted by name).
pub fn exr_two(a: (&str, &[f32]), b: (&str, &[f32]), width: u32, height: u32) -> Result<Vec<u8>> {
    let w = width as usize;
    let channels = SpecificChannels::build()
        .with_channel(a.0)
        .with_channel(b.0)
        .with_pixel_fn(|p: Vec2<usize>| (a.1[p.y() * w + p.x()], b.1[p.y() * w + p.x()]));
    let image = Image::from_encoded_channels((w, height as usize), EXR_ENCODING, channels);
    let mut out = Cursor::new(Vec::new());
    image
        .write()
        .non_parallel()
        .to_buffered(&mut out)
        .map_err(|e| Error::other(format!("EXR encoding failed: {e}")))?;
    Ok(out.into_inner())
}

/// Three float32 channels `R`, `G`, `B` holding x, y, z. (EXR stores channels sorted by name,
/// so OpenCV's imread returns them as B, G, R = z, y, x.)
pub fn exr_rgb(values: &[[f32; 3]], width: u32, height: u32) -> Result<Vec<u8>> {
    let w = width as usize;
    let channels = SpecificChannels::rgb(|p: Vec2<usize>| {
        let v = values[p.y() * w + p.x()];
        (v[0], v[1], v[2])
    });
    let image = Image::from_encoded_channels((w, height as usize), EXR_ENCODING, channels);
    let mut out = Cursor::new(Vec::new());
    image
        .write()
        .non_parallel()
        .to_buffered(&mut out)
        .map_err(|e| Error::other(format!("EXR encoding failed: {e}")))?;
    Ok(out.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exr_round_trips_nan_and_values_and_is_deterministic() {
        let v = [1.5f32, f32::NAN, -2.0, 1e-7, 3.25, 0.0];
        let bytes = exr_y(&v, 3, 2).unwrap();
        assert_eq!(bytes, exr_y(&v, 3, 2).unwrap());
        let img = read_first_flat_layer_from_file_bytes(&bytes);
        let ch = &img.layer_data.channel_data.list[0];
        assert_eq!(ch.name, Text::from("Y"));
        let back: Vec<f32> = ch.sample_data.values_as_f32().collect();
        assert_eq!(back[0], 1.5);
        assert!(back[1].is_nan());
        assert_eq!(&back[2..], &v[2..]);
    }

    fn read_first_flat_layer_from_file_bytes(bytes: &[u8]) -> Image<Layer<AnyChannels<FlatSamples>>> {
        read()
            .no_deep_data()
            .largest_resolution_level()
            .all_channels()
            .first_valid_layer()
            .all_attributes()
            .from_buffered(Cursor::new(bytes))
            .unwrap()
    }

    #[test]
    fn png_sixteen_bit_keeps_values() {
        let dn = [0u16, 4095, 65535, 12];
        let bytes = png_grey(&dn, 2, 2, 16).unwrap();
        let img = image::load_from_memory(&bytes).unwrap().into_luma16();
        assert_eq!(img.into_raw(), dn.to_vec());
        let bytes8 = png_grey(&[0, 255, 128, 7], 2, 2, 8).unwrap();
        assert_eq!(image::load_from_memory(&bytes8).unwrap().into_luma8().into_raw(), vec![0, 255, 128, 7]);
    }
}
