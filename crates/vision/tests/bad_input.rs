//! Bad camera input is a typed error naming the field, counted by reason; never a panic.

use ste_msgs::sensor_msgs::{CameraInfo, CompressedImage, Image};
use ste_msgs::std_msgs::Header;
use ste_vision::*;

fn img(enc: &str, w: u32, h: u32, step: u32, len: usize) -> Image {
    Image {
        header: Header::default(),
        height: h,
        width: w,
        encoding: enc.into(),
        is_bigendian: 0,
        step,
        data: vec![7; len],
    }
}

#[test]
fn wrong_step_names_step() {
    let e = decode_image(&img("rgb8", 4, 2, 11, 100)).unwrap_err();
    assert!(
        matches!(
            e,
            DecodeError::BadStep {
                step: 11,
                min: 12,
                ..
            }
        ),
        "{e:?}"
    );
    assert!(e.to_string().contains("step = 11"), "{e}");
    let e = decode_image(&img("32FC1", 4, 2, 15, 100)).unwrap_err();
    assert!(matches!(e, DecodeError::BadStep { min: 16, .. }), "{e:?}");
}

#[test]
fn short_data_names_height_times_step() {
    let e = decode_image(&img("bgr8", 4, 3, 14, 41)).unwrap_err();
    assert!(
        matches!(
            e,
            DecodeError::DataTooShort {
                len: 41,
                needed: 42,
                ..
            }
        ),
        "{e:?}"
    );
    assert!(e.to_string().contains("height × step"));
    // Exactly height × step is fine, padding ignored.
    let d = decode_image(&img("bgr8", 4, 3, 14, 42)).unwrap();
    assert_eq!(d.size(), (4, 3));
    // A huge declared size with tiny data is an error, not an allocation.
    let e = decode_image(&img("rgb8", u32::MAX, u32::MAX, u32::MAX, 10)).unwrap_err();
    assert!(
        matches!(
            e,
            DecodeError::BadStep { .. } | DecodeError::DataTooShort { .. }
        ),
        "{e:?}"
    );
}

#[test]
fn unknown_encoding_names_encoding() {
    let e = decode_image(&img("bayer_rggb8", 2, 2, 2, 4)).unwrap_err();
    match &e {
        DecodeError::UnknownEncoding { field, value, .. } => {
            assert_eq!((*field, value.as_str()), ("encoding", "bayer_rggb8"));
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(e.reason(), DropReason::UnknownEncoding);
    let e = decode_compressed(&CompressedImage {
        header: Header::default(),
        format: "theora".into(),
        data: vec![1, 2],
    })
    .unwrap_err();
    assert!(
        matches!(
            e,
            DecodeError::UnknownEncoding {
                field: "format",
                ..
            }
        ),
        "{e:?}"
    );
    let e = decode_compressed(&CompressedImage {
        header: Header::default(),
        format: "16UC1; compressedDepth rvl".into(),
        data: vec![0; 40],
    })
    .unwrap_err();
    assert!(
        matches!(
            e,
            DecodeError::UnknownEncoding {
                field: "format",
                ..
            }
        ),
        "{e:?}"
    );
    // Depth asked of a colour image and vice versa.
    assert!(matches!(
        decode_depth(&img("rgb8", 1, 1, 3, 3)),
        Err(DecodeError::UnknownEncoding { .. })
    ));
    assert!(matches!(
        decode_color(&img("16UC1", 1, 1, 2, 2)),
        Err(DecodeError::UnknownEncoding { .. })
    ));
}

#[test]
fn zero_size_odd_yuv_and_bad_endianness() {
    assert!(matches!(
        decode_image(&img("rgb8", 0, 2, 0, 0)),
        Err(DecodeError::BadDimension { field: "width", .. })
    ));
    assert!(matches!(
        decode_image(&img("rgb8", 2, 0, 6, 0)),
        Err(DecodeError::BadDimension {
            field: "height",
            ..
        })
    ));
    assert!(matches!(
        decode_image(&img("yuv422", 3, 1, 6, 6)),
        Err(DecodeError::BadDimension { field: "width", .. })
    ));
    let mut i = img("mono16", 1, 1, 2, 2);
    i.is_bigendian = 2;
    assert!(matches!(
        decode_image(&i),
        Err(DecodeError::BadEndianness(2))
    ));
}

#[test]
fn corrupt_jpeg_and_png_are_errors() {
    for (format, data) in [
        (
            "jpeg",
            vec![0xFF, 0xD8, 0xFF, 0xE0, 0, 16, b'J', b'F', b'I', b'F', 0, 1],
        ),
        ("png", b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR garbage".to_vec()),
        ("rgb8; jpeg compressed bgr8", vec![]),
        ("png", vec![1, 2, 3]),
    ] {
        let e = decode_compressed(&CompressedImage {
            header: Header::default(),
            format: format.into(),
            data,
        })
        .unwrap_err();
        assert!(matches!(e, DecodeError::Corrupt { .. }), "{format}: {e:?}");
        assert!(e.to_string().contains("in data"), "{e}");
    }
    // compressedDepth shorter than its header, and a header + junk.
    let e = decode_compressed(&CompressedImage {
        header: Header::default(),
        format: "16UC1; compressedDepth".into(),
        data: vec![0; 5],
    })
    .unwrap_err();
    assert!(
        matches!(
            e,
            DecodeError::DataTooShort {
                field: "compressedDepth header",
                len: 5,
                needed: 12
            }
        ),
        "{e:?}"
    );
    let e = decode_compressed(&CompressedImage {
        header: Header::default(),
        format: "32FC1; compressedDepth".into(),
        data: vec![0; 30],
    })
    .unwrap_err();
    assert!(
        matches!(
            e,
            DecodeError::Corrupt {
                codec: "compressedDepth",
                ..
            }
        ),
        "{e:?}"
    );
    assert!(matches!(
        decode_encoded(b"GIF89a"),
        Err(DecodeError::Corrupt { .. })
    ));
}

#[test]
fn nan_and_zero_depth_are_invalid_pixels_not_errors() {
    let mut d = img("32FC1", 4, 1, 16, 16);
    let vals = [f32::NAN, 0.0, 1.5, f32::INFINITY];
    d.data = vals.iter().flat_map(|v| v.to_le_bytes()).collect();
    let depth = decode_depth(&d).unwrap();
    assert_eq!(depth.valid_count(), 1);
    assert_eq!(depth.depth(2, 0), Some(1.5));
    assert_eq!(depth.depth(0, 0), None);
    assert_eq!(depth.depth(1, 0), None);
    let mut d = img("16UC1", 2, 1, 4, 4);
    d.data = [0u16, 1234].iter().flat_map(|v| v.to_le_bytes()).collect();
    let depth = decode_depth(&d).unwrap();
    assert_eq!(depth.depth(0, 0), None);
    assert!((depth.depth(1, 0).unwrap() - 1.234).abs() < 1e-6);
    d.is_bigendian = 1;
    d.data = [0u16, 1234].iter().flat_map(|v| v.to_be_bytes()).collect();
    assert!((decode_depth(&d).unwrap().depth(1, 0).unwrap() - 1.234).abs() < 1e-6);
}

fn caminfo() -> CameraInfo {
    let mut c = CameraInfo {
        width: 4,
        height: 2,
        distortion_model: "plumb_bob".into(),
        d: vec![0.1, 0.0, 0.0, 0.0, 0.0],
        ..Default::default()
    };
    c.k = [500.0, 0.0, 2.0, 0.0, 500.0, 1.0, 0.0, 0.0, 1.0];
    c.p = [
        500.0, 0.0, 2.0, 0.0, 0.0, 500.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0,
    ];
    c
}

#[test]
fn camera_info_errors_name_the_field() {
    let mut c = caminfo();
    c.k[0] = 0.0;
    let e = CameraModel::from_camera_info(&c, Rectification::Raw).unwrap_err();
    assert!(
        matches!(e, DecodeError::BadCameraInfo { field: "k[0]", .. }),
        "{e:?}"
    );
    assert!(
        e.to_string().contains("camera_info.k[0]")
            && e.to_string().contains("focal length is zero"),
        "{e}"
    );
    let mut c = caminfo();
    c.p[5] = 0.0;
    let e = CameraModel::from_camera_info(&c, Rectification::Rectified).unwrap_err();
    assert!(
        matches!(e, DecodeError::BadCameraInfo { field: "p[5]", .. }),
        "{e:?}"
    );
    let mut c = caminfo();
    c.k[4] = f64::NAN;
    assert!(matches!(
        CameraModel::from_camera_info(&c, Rectification::Raw),
        Err(DecodeError::BadCameraInfo { field: "k[4]", .. })
    ));
    let mut c = caminfo();
    c.d = vec![0.1; 6];
    assert!(matches!(
        CameraModel::from_camera_info(&c, Rectification::Raw),
        Err(DecodeError::BadCameraInfo { field: "d", .. })
    ));
    let mut c = caminfo();
    c.distortion_model = "kannala_brandt_8".into();
    assert!(matches!(
        CameraModel::from_camera_info(&c, Rectification::Raw),
        Err(DecodeError::BadCameraInfo {
            field: "distortion_model",
            ..
        })
    ));
    let mut c = caminfo();
    c.width = 0;
    assert!(matches!(
        CameraModel::from_camera_info(&c, Rectification::Raw),
        Err(DecodeError::BadCameraInfo { field: "width", .. })
    ));
    // An image of another size than its CameraInfo.
    let model = CameraModel::from_camera_info(&caminfo(), Rectification::Raw).unwrap();
    let rays = RayTable::new(&model);
    let depth = DepthImage::from_millimetres(3, 2, &[1000; 6]);
    let e = backproject(&depth, &rays, 1, 10.0).unwrap_err();
    assert!(
        matches!(
            e,
            DecodeError::CameraMismatch {
                field: "width",
                image: 3,
                camera_info: 4
            }
        ),
        "{e:?}"
    );
    // A missing TF is a Transform error naming both frames.
    let depth = DepthImage::from_millimetres(4, 2, &[1000; 8]);
    let e = depth_to_frame(
        &depth,
        &rays,
        &ste_tf::TfBuffer::default(),
        "base_footprint",
        ste_tf::Stamp(0),
        1,
        10.0,
    )
    .unwrap_err();
    assert!(
        matches!(e, DecodeError::Transform { .. }) && e.to_string().contains("base_footprint"),
        "{e}"
    );
}

#[test]
fn counter_counts_drops_by_reason() {
    let mut c = DropCounter::default();
    assert!(c.count(decode_image(&img("rgb8", 4, 2, 11, 100))).is_none());
    assert!(c.count(decode_image(&img("rgb8", 4, 2, 12, 10))).is_none());
    assert!(c.count(decode_image(&img("rgb8", 4, 2, 12, 24))).is_some());
    assert!(c.count(decode_image(&img("rgb8", 4, 2, 12, 23))).is_none());
    assert_eq!(c.accepted(), 1);
    assert_eq!(c.dropped(DropReason::BadStep), 1);
    assert_eq!(c.dropped(DropReason::DataTooShort), 2);
    assert_eq!(c.dropped_total(), 3);
    let keys: Vec<&str> = c.iter().map(|(r, _)| r.as_str()).collect();
    assert_eq!(keys, ["bad_step", "data_too_short"]);
    assert!(c.last_error().unwrap().contains("data too short"));
}

#[test]
fn huge_rays_give_no_infinite_points() {
    // Fuzz finding (camera_backproject): a lens model whose rays overflow f32 after × depth.
    let mut c = caminfo();
    c.k = [1e-6, 0.0, 2.0, 0.0, 1e-6, 1.0, 0.0, 0.0, 1.0];
    c.d = vec![0.0; 5];
    let model = CameraModel::from_camera_info(&c, Rectification::Raw).unwrap();
    let mut rays = RayTable::new(&model);
    rays.rays[0] = [3e38, 0.0];
    let depth = DepthImage::from_millimetres(4, 2, &[60000; 8]);
    let pts = backproject(&depth, &rays, 1, 100.0).unwrap();
    assert!(pts.iter().all(|p| p.p.coords.iter().all(|v| v.is_finite())));
    assert_eq!(pts.len(), 7, "only the overflowing pixel is skipped");
}
