//! `std_msgs`: [`Header`], [`String`], [`Bool`], [`Empty`], [`Float32`], [`ColorRGBA`].

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Time;

/// `std_msgs/msg/Header`: timestamp and coordinate frame of stamped data.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct Header {
    /// Sensor (acquisition) time.
    pub stamp: Time,
    /// TF frame the data is expressed in.
    pub frame_id: std::string::String,
}

/// `std_msgs/msg/String`.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct String {
    /// The text (UTF-8).
    pub data: std::string::String,
}

/// `std_msgs/msg/Bool`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct Bool {
    /// The value.
    pub data: bool,
}

/// `std_msgs/msg/Empty`. On the wire an empty struct carries the single `uint8` member
/// `structure_needs_at_least_one_member` that rosidl adds (value 0 when written by us).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct Empty {
    /// The dummy member rosidl generates for empty messages; not part of the `.msg` text.
    pub structure_needs_at_least_one_member: u8,
}

/// `std_msgs/msg/Float32`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Float32 {
    /// The value.
    pub data: f32,
}

/// `std_msgs/msg/ColorRGBA`: a colour, components in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ColorRGBA {
    /// Red.
    pub r: f32,
    /// Green.
    pub g: f32,
    /// Blue.
    pub b: f32,
    /// Alpha (opacity).
    pub a: f32,
}

crate::ros_message!(Header, "std_msgs");
crate::ros_message!(String, "std_msgs");
crate::ros_message!(Bool, "std_msgs");
crate::ros_message!(Empty, "std_msgs");
crate::ros_message!(Float32, "std_msgs");
crate::ros_message!(ColorRGBA, "std_msgs");
