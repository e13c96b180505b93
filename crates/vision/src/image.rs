//! `sensor_msgs/Image` decoding into [`Rgb8Image`], [`Mono16Image`] and [`DepthImage`].

use ste_msgs::sensor_msgs::Image;

use crate::error::DecodeError;

/// An 8-bit RGB image, rows packed (`data.len() == width * height * 3`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rgb8Image {
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// R, G, B per pixel, row-major, no padding.
    pub data: Vec<u8>,
}

impl Rgb8Image {
    /// Pixel (x, y) as `[r, g, b]`; `None` outside the image.
    pub fn pixel(&self, x: u32, y: u32) -> Option<[u8; 3]> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let i = (y as usize * self.width as usize + x as usize) * 3;
        Some([self.data[i], self.data[i + 1], self.data[i + 2]])
    }
}

/// A 16-bit single-channel image (`mono16`, 16-bit PNGs), kept at full depth.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Mono16Image {
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// One value per pixel, row-major.
    pub data: Vec<u16>,
}

impl Mono16Image {
    /// Grey RGB8 view (value / 256, rounded, as cv_bridge's mono16 → rgb8).
    pub fn to_rgb8(&self) -> Rgb8Image {
        let mut data = Vec::with_capacity(self.data.len() * 3);
        for &v in &self.data {
            let g = ((u32::from(v) + 128) >> 8).min(255) as u8;
            data.extend_from_slice(&[g, g, g]);
        }
        Rgb8Image {
            width: self.width,
            height: self.height,
            data,
        }
    }
}

/// A depth image in metres; invalid pixels (zero, NaN, ±inf, negative in the source) are NaN.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthImage {
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// Metres per pixel, row-major; NaN where the sensor had no measurement.
    pub data: Vec<f32>,
}

impl DepthImage {
    /// Depth at (x, y) in metres, `None` outside the image or where invalid.
    pub fn depth(&self, x: u32, y: u32) -> Option<f32> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let d = self.data[y as usize * self.width as usize + x as usize];
        d.is_finite().then_some(d)
    }
    /// Number of valid pixels.
    pub fn valid_count(&self) -> usize {
        self.data.iter().filter(|d| d.is_finite()).count()
    }
    /// From 16UC1 millimetres (0 = no data).
    pub fn from_millimetres(width: u32, height: u32, mm: &[u16]) -> Self {
        DepthImage {
            width,
            height,
            data: mm.iter().map(|&v| mm_to_m(v)).collect(),
        }
    }
}

pub(crate) fn mm_to_m(v: u16) -> f32 {
    if v == 0 {
        f32::NAN
    } else {
        f32::from(v) * 0.001
    }
}

pub(crate) fn metres_valid(v: f32) -> f32 {
    if v.is_finite() && v > 0.0 {
        v
    } else {
        f32::NAN
    }
}

/// What an image decodes to.
#[derive(Debug, Clone, PartialEq)]
pub enum DecodedImage {
    /// Colour or 8-bit grey, as RGB8.
    Rgb8(Rgb8Image),
    /// 16-bit grey (`mono16`).
    Mono16(Mono16Image),
    /// Depth in metres (`16UC1`, `32FC1`, compressedDepth).
    Depth(DepthImage),
}

impl DecodedImage {
    /// An RGB8 view: colour as is, mono16 scaled; `None` for depth.
    pub fn into_rgb8(self) -> Option<Rgb8Image> {
        match self {
            DecodedImage::Rgb8(i) => Some(i),
            DecodedImage::Mono16(m) => Some(m.to_rgb8()),
            DecodedImage::Depth(_) => None,
        }
    }
    /// Width × height.
    pub fn size(&self) -> (u32, u32) {
        match self {
            DecodedImage::Rgb8(i) => (i.width, i.height),
            DecodedImage::Mono16(i) => (i.width, i.height),
            DecodedImage::Depth(i) => (i.width, i.height),
        }
    }
}

/// The `sensor_msgs/Image` encodings this crate decodes (sensor_msgs/image_encodings.hpp names).
pub const IMAGE_ENCODINGS: &str =
    "rgb8, bgr8, rgba8, bgra8, mono8, mono16, yuv422 (UYVY), yuv422_yuy2 (YUYV), 16UC1, 32FC1";

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Enc {
    Rgb8,
    Bgr8,
    Rgba8,
    Bgra8,
    Mono8,
    Mono16,
    Uyvy,
    Yuyv,
    Depth16,
    Depth32,
}

impl Enc {
    fn parse(s: &str) -> Option<Enc> {
        Some(match s {
            "rgb8" | "8UC3" => Enc::Rgb8,
            "bgr8" => Enc::Bgr8,
            "rgba8" | "8UC4" => Enc::Rgba8,
            "bgra8" => Enc::Bgra8,
            "mono8" | "8UC1" => Enc::Mono8,
            "mono16" => Enc::Mono16,
            "yuv422" | "uyvy" | "UYVY" => Enc::Uyvy,
            "yuv422_yuy2" | "yuyv" | "YUYV" => Enc::Yuyv,
            "16UC1" => Enc::Depth16,
            "32FC1" => Enc::Depth32,
            _ => return None,
        })
    }
    fn bytes_per_pixel(self) -> u64 {
        match self {
            Enc::Mono8 => 1,
            Enc::Mono16 | Enc::Depth16 | Enc::Uyvy | Enc::Yuyv => 2,
            Enc::Rgb8 | Enc::Bgr8 => 3,
            Enc::Rgba8 | Enc::Bgra8 | Enc::Depth32 => 4,
        }
    }
}

/// Validated geometry of a raw image: the rows of `data`, each `row_bytes` long.
struct Rows<'a> {
    data: &'a [u8],
    step: usize,
    row_bytes: usize,
    height: usize,
}

impl<'a> Rows<'a> {
    fn row(&self, y: usize) -> &'a [u8] {
        &self.data[y * self.step..y * self.step + self.row_bytes]
    }
}

fn check(img: &Image, enc: Enc) -> Result<Rows<'_>, DecodeError> {
    if img.width == 0 {
        return Err(DecodeError::BadDimension {
            field: "width",
            value: 0,
            why: "must be > 0",
        });
    }
    if img.height == 0 {
        return Err(DecodeError::BadDimension {
            field: "height",
            value: 0,
            why: "must be > 0",
        });
    }
    if matches!(enc, Enc::Uyvy | Enc::Yuyv) && !img.width.is_multiple_of(2) {
        return Err(DecodeError::BadDimension {
            field: "width",
            value: u64::from(img.width),
            why: "4:2:2 images need an even width",
        });
    }
    if img.is_bigendian > 1 {
        return Err(DecodeError::BadEndianness(img.is_bigendian));
    }
    let row_bytes = u64::from(img.width) * enc.bytes_per_pixel();
    if u64::from(img.step) < row_bytes {
        return Err(DecodeError::BadStep {
            step: img.step,
            width: img.width,
            encoding: img.encoding.clone(),
            min: row_bytes,
        });
    }
    // The last row needs only its pixels, but ROS defines size as height × step: require it.
    let needed = u64::from(img.height) * u64::from(img.step);
    if (img.data.len() as u64) < needed {
        return Err(DecodeError::DataTooShort {
            field: "height × step",
            len: img.data.len() as u64,
            needed,
        });
    }
    Ok(Rows {
        data: &img.data,
        step: img.step as usize,
        row_bytes: row_bytes as usize,
        height: img.height as usize,
    })
}

/// OpenCV's BT.601 video-range YUV → RGB in 20-bit fixed point (cvtColor's YUV422 path, which
/// cv_bridge uses for `yuv422`/`yuv422_yuy2`), so results match it exactly.
fn yuv_to_rgb(y: u8, u: u8, v: u8) -> [u8; 3] {
    const CY: i32 = 1_220_542;
    const CUB: i32 = 2_116_026;
    const CUG: i32 = -409_993;
    const CVG: i32 = -852_492;
    const CVR: i32 = 1_673_527;
    const ROUND: i32 = 1 << 19;
    let yy = (i32::from(y) - 16).max(0) * CY;
    let u = i32::from(u) - 128;
    let v = i32::from(v) - 128;
    let sat = |x: i32| (x >> 20).clamp(0, 255) as u8;
    [
        sat(yy + CVR * v + ROUND),
        sat(yy + CVG * v + CUG * u + ROUND),
        sat(yy + CUB * u + ROUND),
    ]
}

fn u16_at(b: &[u8], big: bool) -> u16 {
    let a = [b[0], b[1]];
    if big {
        u16::from_be_bytes(a)
    } else {
        u16::from_le_bytes(a)
    }
}

fn f32_at(b: &[u8], big: bool) -> f32 {
    let a = [b[0], b[1], b[2], b[3]];
    if big {
        f32::from_be_bytes(a)
    } else {
        f32::from_le_bytes(a)
    }
}

/// Decodes a `sensor_msgs/Image` of any supported encoding ([`IMAGE_ENCODINGS`]).
pub fn decode_image(img: &Image) -> Result<DecodedImage, DecodeError> {
    let enc = Enc::parse(&img.encoding).ok_or_else(|| DecodeError::UnknownEncoding {
        field: "encoding",
        value: img.encoding.clone(),
        supported: IMAGE_ENCODINGS,
    })?;
    let rows = check(img, enc)?;
    let (w, h) = (img.width, img.height);
    let big = img.is_bigendian == 1;
    let n = w as usize * h as usize;
    let rgb = |data| {
        DecodedImage::Rgb8(Rgb8Image {
            width: w,
            height: h,
            data,
        })
    };
    Ok(match enc {
        Enc::Rgb8 | Enc::Bgr8 | Enc::Rgba8 | Enc::Bgra8 | Enc::Mono8 => {
            let mut out = Vec::with_capacity(n * 3);
            for y in 0..rows.height {
                let r = rows.row(y);
                match enc {
                    Enc::Rgb8 => out.extend_from_slice(r),
                    Enc::Bgr8 => r
                        .chunks_exact(3)
                        .for_each(|p| out.extend_from_slice(&[p[2], p[1], p[0]])),
                    Enc::Rgba8 => r
                        .chunks_exact(4)
                        .for_each(|p| out.extend_from_slice(&p[..3])),
                    Enc::Bgra8 => r
                        .chunks_exact(4)
                        .for_each(|p| out.extend_from_slice(&[p[2], p[1], p[0]])),
                    _ => r.iter().for_each(|&g| out.extend_from_slice(&[g, g, g])),
                }
            }
            rgb(out)
        }
        Enc::Uyvy | Enc::Yuyv => {
            let mut out = Vec::with_capacity(n * 3);
            for y in 0..rows.height {
                for m in rows.row(y).chunks_exact(4) {
                    let (u, y0, v, y1) = if enc == Enc::Uyvy {
                        (m[0], m[1], m[2], m[3])
                    } else {
                        (m[1], m[0], m[3], m[2])
                    };
                    out.extend_from_slice(&yuv_to_rgb(y0, u, v));
                    out.extend_from_slice(&yuv_to_rgb(y1, u, v));
                }
            }
            rgb(out)
        }
        Enc::Mono16 | Enc::Depth16 => {
            let mut out = Vec::with_capacity(n);
            for y in 0..rows.height {
                out.extend(rows.row(y).chunks_exact(2).map(|b| u16_at(b, big)));
            }
            if enc == Enc::Mono16 {
                DecodedImage::Mono16(Mono16Image {
                    width: w,
                    height: h,
                    data: out,
                })
            } else {
                DecodedImage::Depth(DepthImage::from_millimetres(w, h, &out))
            }
        }
        Enc::Depth32 => {
            let mut out = Vec::with_capacity(n);
            for y in 0..rows.height {
                out.extend(
                    rows.row(y)
                        .chunks_exact(4)
                        .map(|b| metres_valid(f32_at(b, big))),
                );
            }
            DecodedImage::Depth(DepthImage {
                width: w,
                height: h,
                data: out,
            })
        }
    })
}

/// Decodes a colour/grey `Image` to RGB8 (depth encodings are an error naming `encoding`).
pub fn decode_color(img: &Image) -> Result<Rgb8Image, DecodeError> {
    match decode_image(img)? {
        DecodedImage::Rgb8(i) => Ok(i),
        DecodedImage::Mono16(m) => Ok(m.to_rgb8()),
        DecodedImage::Depth(_) => Err(DecodeError::UnknownEncoding {
            field: "encoding",
            value: img.encoding.clone(),
            supported: "a colour or grey encoding (rgb8, bgr8, rgba8, bgra8, mono8, mono16, yuv422, yuv422_yuy2)",
        }),
    }
}

/// Decodes a depth `Image` (`16UC1` mm or `32FC1` m) to metres.
pub fn decode_depth(img: &Image) -> Result<DepthImage, DecodeError> {
    match decode_image(img)? {
        DecodedImage::Depth(d) => Ok(d),
        _ => Err(DecodeError::UnknownEncoding {
            field: "encoding",
            value: img.encoding.clone(),
            supported: "a depth encoding (16UC1 millimetres, 32FC1 metres)",
        }),
    }
}
