//! `sensor_msgs`: [`LaserScan`], [`Image`], [`CompressedImage`], [`CameraInfo`],
//! [`RegionOfInterest`], [`Imu`].

use serde::{Deserialize, Serialize};

use crate::geometry_msgs::{Quaternion, Vector3};
use crate::std_msgs::Header;

/// `sensor_msgs/msg/LaserScan`: one planar scan of a range finder.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct LaserScan {
    /// Acquisition time of the first ray; frame of the scanner (angles about its +z).
    pub header: Header,
    /// Start angle [rad].
    pub angle_min: f32,
    /// End angle [rad].
    pub angle_max: f32,
    /// Angle between rays [rad].
    pub angle_increment: f32,
    /// Time between rays [s].
    pub time_increment: f32,
    /// Time between scans [s].
    pub scan_time: f32,
    /// Minimum valid range [m].
    pub range_min: f32,
    /// Maximum valid range [m].
    pub range_max: f32,
    /// Ranges [m]; values outside [range_min, range_max] are invalid.
    pub ranges: Vec<f32>,
    /// Intensities (device units), empty or one per range.
    pub intensities: Vec<f32>,
}

/// `sensor_msgs/msg/Image`: an uncompressed image.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Image {
    /// Acquisition time; optical frame of the camera.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Pixel encoding (`rgb8`, `16UC1`, ...).
    pub encoding: String,
    /// Non-zero when multi-byte pixels are big-endian.
    pub is_bigendian: u8,
    /// Row length [bytes].
    pub step: u32,
    /// Pixel data, `step * height` bytes.
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
}

/// `sensor_msgs/msg/CompressedImage`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct CompressedImage {
    /// Acquisition time; optical frame of the camera.
    pub header: Header,
    /// `jpeg`, `png`, ...
    pub format: String,
    /// The compressed bytes.
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
}

/// `sensor_msgs/msg/RegionOfInterest`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct RegionOfInterest {
    /// Leftmost pixel.
    pub x_offset: u32,
    /// Topmost pixel.
    pub y_offset: u32,
    /// Height [px].
    pub height: u32,
    /// Width [px].
    pub width: u32,
    /// True when the ROI should be rectified.
    pub do_rectify: bool,
}

/// `sensor_msgs/msg/CameraInfo`: calibration of a pinhole camera.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct CameraInfo {
    /// Acquisition time; optical frame of the camera.
    pub header: Header,
    /// Image rows.
    pub height: u32,
    /// Image columns.
    pub width: u32,
    /// Distortion model name (`plumb_bob`, ...).
    pub distortion_model: String,
    /// Distortion parameters.
    pub d: Vec<f64>,
    /// Intrinsic matrix, 3x3 row-major.
    pub k: [f64; 9],
    /// Rectification matrix, 3x3 row-major.
    pub r: [f64; 9],
    /// Projection matrix, 3x4 row-major.
    pub p: [f64; 12],
    /// Horizontal binning.
    pub binning_x: u32,
    /// Vertical binning.
    pub binning_y: u32,
    /// Region of interest.
    pub roi: RegionOfInterest,
}

/// `sensor_msgs/msg/Imu`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Imu {
    /// Acquisition time; frame of the IMU.
    pub header: Header,
    /// Orientation.
    pub orientation: Quaternion,
    /// Row-major 3x3 covariance about x, y, z; element 0 = -1 means "no orientation".
    pub orientation_covariance: [f64; 9],
    /// Angular velocity [rad/s].
    pub angular_velocity: Vector3,
    /// Row-major 3x3 covariance.
    pub angular_velocity_covariance: [f64; 9],
    /// Linear acceleration [m/s²].
    pub linear_acceleration: Vector3,
    /// Row-major 3x3 covariance.
    pub linear_acceleration_covariance: [f64; 9],
}

crate::ros_message!(LaserScan, "sensor_msgs");
crate::ros_message!(Image, "sensor_msgs");
crate::ros_message!(CompressedImage, "sensor_msgs");
crate::ros_message!(RegionOfInterest, "sensor_msgs");
crate::ros_message!(CameraInfo, "sensor_msgs");
crate::ros_message!(Imu, "sensor_msgs");
