//! `visualization_msgs`: [`Marker`], [`MarkerArray`] and their parts [`UVCoordinate`], [`MeshFile`].

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Duration;
use crate::geometry_msgs::{Point, Pose, Vector3};
use crate::sensor_msgs::CompressedImage;
use crate::std_msgs::{ColorRGBA, Header};

/// `visualization_msgs/msg/UVCoordinate`: a texture coordinate, ratios in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct UVCoordinate {
    /// Ratio of the texture width.
    pub u: f32,
    /// Ratio of the texture height.
    pub v: f32,
}

/// `visualization_msgs/msg/MeshFile`: a raw mesh file.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct MeshFile {
    /// File name (its extension selects the parser).
    pub filename: String,
    /// File contents.
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
}

/// `visualization_msgs/msg/Marker`: one shape for RViz / Foxglove.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Marker {
    /// Stamp and frame.
    pub header: Header,
    /// Namespace; with `id` identifies the marker.
    pub ns: String,
    /// Id within `ns`.
    pub id: i32,
    /// Shape: [`Marker::ARROW`] .. [`Marker::TRIANGLE_LIST`].
    pub r#type: i32,
    /// [`Marker::ADD`], [`Marker::DELETE`] or [`Marker::DELETEALL`].
    pub action: i32,
    /// Pose of the shape.
    pub pose: Pose,
    /// Scale [m]; 1 is the default size.
    pub scale: Vector3,
    /// Colour.
    pub color: ColorRGBA,
    /// How long the marker lasts; zero is forever.
    pub lifetime: Duration,
    /// If true, the marker moves with its frame.
    pub frame_locked: bool,
    /// Points of line / list / point shapes.
    pub points: Vec<Point>,
    /// Per-point colours (empty or one per point).
    pub colors: Vec<ColorRGBA>,
    /// Texture resource URI.
    pub texture_resource: String,
    /// Embedded texture.
    pub texture: CompressedImage,
    /// Texture coordinates per point.
    pub uv_coordinates: Vec<UVCoordinate>,
    /// Text of TEXT_VIEW_FACING markers.
    pub text: String,
    /// Mesh resource URI.
    pub mesh_resource: String,
    /// Embedded mesh file.
    pub mesh_file: MeshFile,
    /// Use the mesh's own materials.
    pub mesh_use_embedded_materials: bool,
}

impl Marker {
    /// Shape: arrow.
    pub const ARROW: i32 = 0;
    /// Shape: cube.
    pub const CUBE: i32 = 1;
    /// Shape: sphere.
    pub const SPHERE: i32 = 2;
    /// Shape: cylinder.
    pub const CYLINDER: i32 = 3;
    /// Shape: line strip.
    pub const LINE_STRIP: i32 = 4;
    /// Shape: line list.
    pub const LINE_LIST: i32 = 5;
    /// Shape: cube list.
    pub const CUBE_LIST: i32 = 6;
    /// Shape: sphere list.
    pub const SPHERE_LIST: i32 = 7;
    /// Shape: points.
    pub const POINTS: i32 = 8;
    /// Shape: text facing the viewer.
    pub const TEXT_VIEW_FACING: i32 = 9;
    /// Shape: mesh resource.
    pub const MESH_RESOURCE: i32 = 10;
    /// Shape: triangle list.
    pub const TRIANGLE_LIST: i32 = 11;
    /// Action: add or modify.
    pub const ADD: i32 = 0;
    /// Action: modify (same as add).
    pub const MODIFY: i32 = 0;
    /// Action: delete this marker.
    pub const DELETE: i32 = 2;
    /// Action: delete all markers (of the namespace, or all).
    pub const DELETEALL: i32 = 3;
}

/// `visualization_msgs/msg/MarkerArray`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct MarkerArray {
    /// The markers.
    pub markers: Vec<Marker>,
}

crate::ros_message!(UVCoordinate, "visualization_msgs");
crate::ros_message!(MeshFile, "visualization_msgs");
crate::ros_message!(Marker, "visualization_msgs");
crate::ros_message!(MarkerArray, "visualization_msgs");
