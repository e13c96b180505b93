//! sensor_msgs/Image decoding: header fields from the first bytes, the rest is `data`.
#![no_main]

use libfuzzer_sys::fuzz_target;
use ste_msgs::sensor_msgs::Image;
use ste_msgs::std_msgs::Header;

const ENCODINGS: [&str; 12] = [
    "rgb8", "bgr8", "rgba8", "bgra8", "mono8", "mono16", "yuv422", "yuv422_yuy2", "16UC1", "32FC1",
    "bayer_rggb8", "",
];

fuzz_target!(|data: &[u8]| {
    if data.len() < 8 {
        return;
    }
    // Small dimensions most of the time so the decoders get past validation.
    let width = u32::from(u16::from_le_bytes([data[0], data[1]]) % 1024);
    let height = u32::from(data[2] % 64);
    let enc = ENCODINGS[data[3] as usize % ENCODINGS.len()];
    let pad = u32::from(data[4] % 16);
    let bpp = [3, 3, 4, 4, 1, 2, 2, 2, 2, 4, 1, 1][data[3] as usize % ENCODINGS.len()];
    let step = if data[5] & 0x80 != 0 {
        u32::from_le_bytes([data[5] & 0x7f, data[6], data[7], 0])
    } else {
        width * bpp + pad
    };
    let img = Image {
        header: Header::default(),
        height,
        width,
        encoding: enc.into(),
        is_bigendian: data[6] % 3,
        step,
        data: data[8..].to_vec(),
    };
    match ste_vision::decode_image(&img) {
        Ok(d) => {
            let (w, h) = d.size();
            assert_eq!((w, h), (width, height));
            if let Some(rgb) = d.into_rgb8() {
                assert_eq!(rgb.data.len(), w as usize * h as usize * 3);
            }
        }
        Err(e) => {
            let _ = e.to_string();
            let _ = e.reason().as_str();
        }
    }
    let _ = ste_vision::decode_color(&img);
    let _ = ste_vision::decode_depth(&img);
});
