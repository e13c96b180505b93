//! sensor_msgs/CompressedImage decoding (jpeg, png, compressedDepth): the first byte picks the
//! format string, the rest is `data`.
#![no_main]

use libfuzzer_sys::fuzz_target;
use ste_msgs::sensor_msgs::CompressedImage;
use ste_msgs::std_msgs::Header;

const FORMATS: [&str; 10] = [
    "jpeg",
    "png",
    "rgb8; jpeg compressed bgr8",
    "bgr8; png compressed bgr8",
    "mono16; png compressed mono16",
    "16UC1; png compressed 16UC1",
    "16UC1; compressedDepth",
    "32FC1; compressedDepth png",
    "16UC1; compressedDepth rvl",
    "",
];

fuzz_target!(|data: &[u8]| {
    let Some((&sel, rest)) = data.split_first() else { return };
    let msg = CompressedImage {
        header: Header::default(),
        format: FORMATS[sel as usize % FORMATS.len()].into(),
        data: rest.to_vec(),
    };
    match ste_vision::decode_compressed(&msg) {
        Ok(d) => {
            let (w, h) = d.size();
            assert!(w > 0 && h > 0);
            if let ste_vision::DecodedImage::Depth(depth) = &d {
                assert!(depth.data.iter().all(|v| v.is_nan() || (v.is_finite() && *v > 0.0)));
            }
        }
        Err(e) => {
            let _ = e.to_string();
        }
    }
    let _ = ste_vision::decode_encoded(rest);
});
