//! `sensor_msgs/CompressedImage` decoding: image_transport's `compressed` (JPEG/PNG colour, grey
//! and 16-bit PNG) and `compressedDepth` (a 12-byte ConfigHeader + PNG) formats.
//!
//! Format strings as image_transport writes them: `jpeg`, `png` (old drivers), or
//! `"<encoding>; jpeg compressed <enc>"`, `"<encoding>; png compressed <enc>"` and
//! `"16UC1; compressedDepth"`, `"32FC1; compressedDepth png"`.

use std::io::Cursor;

use image::{DynamicImage, ImageFormat, ImageReader, Limits};
use ste_msgs::sensor_msgs::CompressedImage;

use crate::error::DecodeError;
use crate::image::{DecodedImage, DepthImage, Mono16Image, Rgb8Image, metres_valid};

/// Formats accepted in `CompressedImage.format`.
pub const COMPRESSED_FORMATS: &str = "jpeg, png, \"<enc>; jpeg compressed <enc>\", \"<enc>; png compressed <enc>\", \"16UC1; compressedDepth [png]\", \"32FC1; compressedDepth [png]\"";

/// Largest side accepted for a compressed image (a D435 streams at most 1920×1080).
pub const MAX_SIDE: u32 = 8192;

/// compressed_depth_image_transport's `ConfigHeader`: `{ int32 format; float depthParam[2]; }`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CompressedDepthHeader {
    /// `compressionFormat` (0 = INV_DEPTH).
    pub format: i32,
    /// `depthQuantA` (32FC1 only).
    pub depth_quant_a: f32,
    /// `depthQuantB` (32FC1 only).
    pub depth_quant_b: f32,
}

/// Size of [`CompressedDepthHeader`] on the wire.
pub const COMPRESSED_DEPTH_HEADER_LEN: usize = 12;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Jpeg,
    Png,
    Depth,
}

fn unknown(format: &str) -> DecodeError {
    DecodeError::UnknownEncoding {
        field: "format",
        value: format.to_string(),
        supported: COMPRESSED_FORMATS,
    }
}

/// `(original encoding, kind)` of a format string.
fn parse_format(format: &str) -> Result<(Option<&str>, Kind), DecodeError> {
    let (enc, rest) = match format.split_once(';') {
        Some((e, r)) => (Some(e.trim()), r.trim()),
        None => (None, format.trim()),
    };
    let word = rest.split_whitespace().next().unwrap_or("");
    let kind = match word {
        "jpeg" | "jpg" | "JPEG" => Kind::Jpeg,
        "png" | "PNG" => Kind::Png,
        "compressedDepth" => {
            // Humble also has "compressedDepth rvl", which is not PNG.
            match rest.split_whitespace().nth(1) {
                None | Some("png") => Kind::Depth,
                Some(_) => return Err(unknown(format)),
            }
        }
        _ => return Err(unknown(format)),
    };
    Ok((enc, kind))
}

fn read_encoded(
    data: &[u8],
    fmt: ImageFormat,
    codec: &'static str,
) -> Result<DynamicImage, DecodeError> {
    let corrupt = |detail: String| DecodeError::Corrupt { codec, detail };
    let mut reader = ImageReader::with_format(Cursor::new(data), fmt);
    let mut limits = Limits::default();
    limits.max_image_width = Some(MAX_SIDE);
    limits.max_image_height = Some(MAX_SIDE);
    limits.max_alloc = Some(256 * 1024 * 1024);
    reader.limits(limits);
    let img = reader.decode().map_err(|e| corrupt(e.to_string()))?;
    if img.width() == 0 || img.height() == 0 {
        return Err(corrupt("zero-sized image".into()));
    }
    Ok(img)
}

fn rgb_of(img: DynamicImage) -> Rgb8Image {
    let rgb = img.into_rgb8();
    Rgb8Image {
        width: rgb.width(),
        height: rgb.height(),
        data: rgb.into_raw(),
    }
}

/// Decodes PNG or JPEG bytes (a file's contents, or `CompressedImage.data`) into RGB8 or, for
/// 16-bit grey PNGs, [`Mono16Image`].
pub fn decode_encoded(data: &[u8]) -> Result<DecodedImage, DecodeError> {
    let fmt = match data {
        [0x89, b'P', b'N', b'G', ..] => ImageFormat::Png,
        [0xFF, 0xD8, ..] => ImageFormat::Jpeg,
        _ => {
            return Err(DecodeError::Corrupt {
                codec: "png/jpeg",
                detail: "data starts with neither the PNG nor the JPEG signature".into(),
            });
        }
    };
    let codec = if fmt == ImageFormat::Png {
        "png"
    } else {
        "jpeg"
    };
    Ok(to_decoded(read_encoded(data, fmt, codec)?))
}

/// Decodes PNG or JPEG bytes into RGB8 (16-bit grey scaled to 8 bits).
pub fn decode_encoded_rgb8(data: &[u8]) -> Result<Rgb8Image, DecodeError> {
    decode_encoded(data)?
        .into_rgb8()
        .ok_or_else(|| DecodeError::Corrupt {
            codec: "png/jpeg",
            detail: "decoded to depth".into(),
        })
}

fn to_decoded(img: DynamicImage) -> DecodedImage {
    match img {
        DynamicImage::ImageLuma16(_) | DynamicImage::ImageLumaA16(_) => {
            let g = img.into_luma16();
            DecodedImage::Mono16(Mono16Image {
                width: g.width(),
                height: g.height(),
                data: g.into_raw(),
            })
        }
        other => DecodedImage::Rgb8(rgb_of(other)),
    }
}

fn decode_depth_png(
    format: &str,
    enc: Option<&str>,
    data: &[u8],
) -> Result<DepthImage, DecodeError> {
    if data.len() < COMPRESSED_DEPTH_HEADER_LEN {
        return Err(DecodeError::DataTooShort {
            field: "compressedDepth header",
            len: data.len() as u64,
            needed: COMPRESSED_DEPTH_HEADER_LEN as u64,
        });
    }
    let header = CompressedDepthHeader {
        format: i32::from_le_bytes([data[0], data[1], data[2], data[3]]),
        depth_quant_a: f32::from_le_bytes([data[4], data[5], data[6], data[7]]),
        depth_quant_b: f32::from_le_bytes([data[8], data[9], data[10], data[11]]),
    };
    let png = &data[COMPRESSED_DEPTH_HEADER_LEN..];
    let img = read_encoded(png, ImageFormat::Png, "compressedDepth")?;
    let corrupt = |detail: String| DecodeError::Corrupt {
        codec: "compressedDepth",
        detail,
    };
    let DynamicImage::ImageLuma16(g) = img else {
        return Err(corrupt(format!(
            "expected a 16-bit grey PNG, got {:?}",
            img.color()
        )));
    };
    let (w, h) = (g.width(), g.height());
    let raw = g.into_raw();
    match enc {
        Some("16UC1") | Some("mono16") => Ok(DepthImage::from_millimetres(w, h, &raw)),
        Some("32FC1") => {
            let (a, b) = (header.depth_quant_a, header.depth_quant_b);
            if !a.is_finite() || !b.is_finite() || a == 0.0 {
                return Err(corrupt(format!(
                    "32FC1 header has unusable depthQuantA = {a}, depthQuantB = {b}"
                )));
            }
            // Inverse of the encoder's `inv = A / depth + B`; 0 marks no data.
            let data = raw
                .iter()
                .map(|&v| {
                    if v == 0 {
                        f32::NAN
                    } else {
                        metres_valid(a / (f32::from(v) - b))
                    }
                })
                .collect();
            Ok(DepthImage {
                width: w,
                height: h,
                data,
            })
        }
        _ => Err(unknown(format)),
    }
}

/// Decodes a `sensor_msgs/CompressedImage` by its `format` ([`COMPRESSED_FORMATS`]).
pub fn decode_compressed(msg: &CompressedImage) -> Result<DecodedImage, DecodeError> {
    let (enc, kind) = parse_format(&msg.format)?;
    match kind {
        Kind::Depth => Ok(DecodedImage::Depth(decode_depth_png(
            &msg.format,
            enc,
            &msg.data,
        )?)),
        Kind::Jpeg | Kind::Png => {
            let (fmt, codec) = if kind == Kind::Png {
                (ImageFormat::Png, "png")
            } else {
                (ImageFormat::Jpeg, "jpeg")
            };
            let img = read_encoded(&msg.data, fmt, codec)?;
            // A 16UC1 image sent through the plain `compressed` transport is depth in mm.
            Ok(match (to_decoded(img), enc) {
                (DecodedImage::Mono16(m), Some("16UC1")) => {
                    DecodedImage::Depth(DepthImage::from_millimetres(m.width, m.height, &m.data))
                }
                (d, _) => d,
            })
        }
    }
}

/// Decodes a colour/grey `CompressedImage` to RGB8 (depth formats are an error naming `format`).
pub fn decode_compressed_color(msg: &CompressedImage) -> Result<Rgb8Image, DecodeError> {
    match decode_compressed(msg)? {
        DecodedImage::Rgb8(i) => Ok(i),
        DecodedImage::Mono16(m) => Ok(m.to_rgb8()),
        DecodedImage::Depth(_) => Err(DecodeError::UnknownEncoding {
            field: "format",
            value: msg.format.clone(),
            supported: "a colour format (jpeg, png)",
        }),
    }
}

/// Decodes a depth `CompressedImage` (`compressedDepth`, or a 16UC1 PNG) to metres.
pub fn decode_compressed_depth(msg: &CompressedImage) -> Result<DepthImage, DecodeError> {
    match decode_compressed(msg)? {
        DecodedImage::Depth(d) => Ok(d),
        _ => Err(DecodeError::UnknownEncoding {
            field: "format",
            value: msg.format.clone(),
            supported: "a depth format (\"16UC1; compressedDepth\", \"32FC1; compressedDepth\", \"16UC1; png compressed 16UC1\")",
        }),
    }
}
