//! ste-vision: camera input for ste-vln.
//!
//! - [`decode_image`] / [`decode_compressed`]: `sensor_msgs/Image` (rgb8, bgr8, rgba8, bgra8,
//!   mono8, mono16, yuv422, yuv422_yuy2, 16UC1, 32FC1) and `sensor_msgs/CompressedImage`
//!   (jpeg, png, compressedDepth) into [`Rgb8Image`], [`Mono16Image`] or [`DepthImage`] (metres);
//!   bad input is a [`DecodeError`] naming the field, counted by a [`DropCounter`].
//! - [`CameraModel`] from `sensor_msgs/CameraInfo` (plumb_bob, rational_polynomial,
//!   equidistant), [`RayTable`], [`backproject`] and [`depth_to_frame`] (through ste-tf into
//!   `base_footprint`).
//! - [`Panorama`] of [`View`]s and the [`CaptureMode`] plan; [`free_distances`] and
//!   [`waypoint_candidates`].
//!
//! See `crates/vision/README.md` for the API in one page.

pub mod camera;
pub mod compressed;
pub mod error;
pub mod image;
pub mod panorama;
pub mod waypoints;

pub use camera::{
    CameraModel, DepthPoint, Distortion, RayTable, Rectification, backproject, camera_pose,
    depth_to_frame, transform_points,
};
pub use compressed::{
    COMPRESSED_FORMATS, CompressedDepthHeader, decode_compressed, decode_compressed_color,
    decode_compressed_depth, decode_encoded, decode_encoded_rgb8,
};
pub use error::{DecodeError, DropCounter, DropReason};
pub use image::{
    DecodedImage, DepthImage, IMAGE_ENCODINGS, Mono16Image, Rgb8Image, decode_color, decode_depth,
    decode_image,
};
pub use panorama::{CaptureMode, CapturePlan, Panorama, View, wrap_angle};
pub use waypoints::{
    GridView, WaypointCandidate, WaypointParams, depth_obstacles, free_distances, rotate_points,
    waypoint_candidates,
};
