//! CameraInfo → camera model → ray table → back-projection of a small depth image, with every
//! CameraInfo number taken from the input (NaN, zero, huge coefficients included).
#![no_main]

use libfuzzer_sys::fuzz_target;
use ste_msgs::sensor_msgs::CameraInfo;
use ste_msgs::std_msgs::Header;
use ste_vision::{backproject, CameraModel, DepthImage, RayTable, Rectification};

fn f(data: &[u8], i: usize) -> f64 {
    let mut b = [0u8; 8];
    for (k, v) in b.iter_mut().enumerate() {
        *v = data.get(i * 8 + k).copied().unwrap_or(0);
    }
    let x = f64::from_le_bytes(b);
    // Half the time a tame value so that the model builds and the iteration runs.
    if data.get(i).is_some_and(|v| v & 1 == 0) && x.is_finite() {
        (x.fract() * 2.0) * if i < 4 { 300.0 } else { 1.0 }
    } else {
        x
    }
}

fuzz_target!(|data: &[u8]| {
    if data.len() < 4 {
        return;
    }
    let (w, h) = (u32::from(data[0] % 24) + 1, u32::from(data[1] % 24) + 1);
    let model = ["plumb_bob", "rational_polynomial", "equidistant", "", "weird"][data[2] as usize % 5];
    let nd = data[3] as usize % 10;
    let body = &data[4..];
    let mut info = CameraInfo {
        header: Header { frame_id: "cam".into(), ..Default::default() },
        width: w,
        height: h,
        distortion_model: model.into(),
        d: (0..nd).map(|i| f(body, 4 + i) * 0.3).collect(),
        ..Default::default()
    };
    info.k = [f(body, 0) + 300.0, 0.0, f(body, 1) + 12.0, 0.0, f(body, 2) + 300.0, f(body, 3) + 12.0, 0.0, 0.0, 1.0];
    info.p = [info.k[0], 0.0, info.k[2], 0.0, 0.0, info.k[4], info.k[5], 0.0, 0.0, 0.0, 1.0, 0.0];
    let rect = if data[2] & 0x80 != 0 { Rectification::Rectified } else { Rectification::Raw };
    let Ok(m) = CameraModel::from_camera_info(&info, rect) else { return };
    let rays = RayTable::new(&m);
    let mm: Vec<u16> = (0..(w * h) as usize)
        .map(|i| u16::from_le_bytes([body.get(2 * i).copied().unwrap_or(0), body.get(2 * i + 1).copied().unwrap_or(3)]))
        .collect();
    let depth = DepthImage::from_millimetres(w, h, &mm);
    if let Ok(pts) = backproject(&depth, &rays, 1, 100.0) {
        for p in pts {
            assert!(p.p.coords.iter().all(|v| v.is_finite()));
        }
    }
    let _ = m.horizontal_fov();
    let _ = m.project(&nalgebra::Point3::new(f(body, 20), f(body, 21), 1.0));
});

