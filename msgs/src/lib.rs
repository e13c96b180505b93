//! ROS 2 message types for ste-vln: serde structs in `.msg` field order, their CDR encoding,
//! names, `.msg` texts, rosbag2 schemas and RIHS01 type hashes.
//!
//! One module per ROS package ([`std_msgs`], [`geometry_msgs`], [`sensor_msgs`], [`nav_msgs`],
//! [`tf2_msgs`], [`rosgraph_msgs`], [`rcl_interfaces`], [`diagnostic_msgs`],
//! [`visualization_msgs`], [`builtin_interfaces`]) plus the project's own [`ste_vln_msgs`].
//! The standard `.msg` texts are the Humble files of ros2/common_interfaces, ros2/rcl_interfaces
//! and ros2/geometry2, copied verbatim into `msgs/msg/<pkg>/` (see `msgs/README.md`).
//!
//! Main items:
//! - [`RosMessage`]: implemented by every message struct; type names, definition, schema, hash.
//! - [`to_cdr`] / [`from_cdr`]: XCDR1 with the encapsulation header, the bytes `ros2-client`
//!   publishes and rosbag2 records.
//! - [`definition`], [`schema`], [`type_hash`], [`dds_type`]: the same lookups by name, for
//!   every known type, also under old names without `/msg/`.
//! - [`spec`]: a `.msg` parser (fields, constants, rosbag2's dependency rule).
//! - [`json_text`]: messages as JSON text with NaN / Infinity literals (Python's dialect).
//! - [`random`]: random instances of any message type, for property tests.
//!
//! ```
//! use ste_msgs::{RosMessage, from_cdr, to_cdr, geometry_msgs::Twist};
//! let mut cmd = Twist::default();
//! cmd.linear.x = 0.2;
//! let bytes = to_cdr(&cmd);
//! assert_eq!(&bytes[..4], &[0, 1, 0, 0]);
//! assert_eq!(from_cdr::<Twist>(&bytes).unwrap(), cmd);
//! assert_eq!(Twist::DDS_TYPE, "geometry_msgs::msg::dds_::Twist_");
//! assert!(Twist::type_hash().starts_with("RIHS01_"));
//! ```
//!
//! # Does not
//! - decode messages it has no struct for (the bag crate's schema-driven decoder does that);
//! - talk DDS or read bags;
//! - support XCDR2 / parameter-list encapsulations, `wstring` or `char` fields.
#![deny(missing_docs)]
#![cfg_attr(not(test), deny(clippy::unwrap_used))]

use serde::Serialize;
use serde::de::DeserializeOwned;

pub mod builtin_interfaces;
pub mod cdr;
pub mod diagnostic_msgs;
pub mod geometry_msgs;
pub mod json_text;
pub mod lifecycle_msgs;
pub mod nav_msgs;
pub mod random;
pub mod rcl_interfaces;
pub mod registry;
pub mod rosgraph_msgs;
pub mod sensor_msgs;
pub mod spec;
pub mod std_msgs;
pub mod ste_vln_msgs;
pub mod tf2_msgs;
pub mod visualization_msgs;

pub use cdr::{CdrError, from_cdr, to_cdr, try_to_cdr};
pub use registry::{dds_type, definition, known_types, schema, type_hash};

/// A ROS 2 message type with a Rust struct in this crate.
pub trait RosMessage:
    Serialize + DeserializeOwned + Clone + std::fmt::Debug + PartialEq + Default + Send + Sync + 'static
{
    /// Full ROS name, e.g. `sensor_msgs/msg/LaserScan`.
    const ROS_TYPE: &'static str;
    /// DDS type name, e.g. `sensor_msgs::msg::dds_::LaserScan_`.
    const DDS_TYPE: &'static str;
    /// This type's own `.msg` text, verbatim.
    const DEFINITION: &'static str;

    /// rosbag2 `ros2msg` schema: own text, then each dependency (see [`registry::schema`]).
    fn schema() -> String {
        registry::schema(Self::ROS_TYPE).expect("every RosMessage is in the registry (tested)")
    }

    /// REP-2011 type hash `RIHS01_<hex>`.
    fn type_hash() -> String {
        registry::type_hash(Self::ROS_TYPE).expect("every RosMessage is in the registry (tested)")
    }
}

/// Calls macro `$m` once with the paths of every message struct of this crate, comma separated,
/// e.g. to dispatch on a type name or to run a test over every type:
///
/// ```
/// macro_rules! count { ($($t:ty),*) => { [$(<$t as ste_msgs::RosMessage>::ROS_TYPE),*].len() } }
/// assert_eq!(ste_msgs::for_each_message_type!(count), ste_msgs::known_types().count());
/// ```
#[macro_export]
macro_rules! for_each_message_type {
    ($m:ident) => {
        $m!(
            $crate::builtin_interfaces::Time,
            $crate::builtin_interfaces::Duration,
            $crate::std_msgs::Header,
            $crate::std_msgs::String,
            $crate::std_msgs::Bool,
            $crate::std_msgs::Empty,
            $crate::std_msgs::Float32,
            $crate::std_msgs::ColorRGBA,
            $crate::geometry_msgs::Point,
            $crate::geometry_msgs::Vector3,
            $crate::geometry_msgs::Quaternion,
            $crate::geometry_msgs::Pose,
            $crate::geometry_msgs::PoseStamped,
            $crate::geometry_msgs::PoseWithCovariance,
            $crate::geometry_msgs::PoseWithCovarianceStamped,
            $crate::geometry_msgs::Twist,
            $crate::geometry_msgs::TwistStamped,
            $crate::geometry_msgs::TwistWithCovariance,
            $crate::geometry_msgs::Transform,
            $crate::geometry_msgs::TransformStamped,
            $crate::sensor_msgs::LaserScan,
            $crate::sensor_msgs::Image,
            $crate::sensor_msgs::CompressedImage,
            $crate::sensor_msgs::CameraInfo,
            $crate::sensor_msgs::RegionOfInterest,
            $crate::sensor_msgs::Imu,
            $crate::nav_msgs::Odometry,
            $crate::nav_msgs::OccupancyGrid,
            $crate::nav_msgs::MapMetaData,
            $crate::nav_msgs::Path,
            $crate::tf2_msgs::TFMessage,
            $crate::rosgraph_msgs::Clock,
            $crate::rcl_interfaces::Log,
            $crate::diagnostic_msgs::DiagnosticArray,
            $crate::diagnostic_msgs::DiagnosticStatus,
            $crate::diagnostic_msgs::KeyValue,
            $crate::visualization_msgs::Marker,
            $crate::visualization_msgs::MarkerArray,
            $crate::visualization_msgs::UVCoordinate,
            $crate::visualization_msgs::MeshFile,
            $crate::ste_vln_msgs::NavigatorStatus,
            $crate::ste_vln_msgs::KnowledgeEvent,
            $crate::ste_vln_msgs::RetrievedKnowledge,
            $crate::ste_vln_msgs::GateState,
            $crate::ste_vln_msgs::NavigatorIntent,
            $crate::lifecycle_msgs::State,
            $crate::lifecycle_msgs::Transition,
            $crate::lifecycle_msgs::TransitionDescription,
            $crate::lifecycle_msgs::TransitionEvent
        )
    };
}

/// Implements [`RosMessage`] for a struct named like its ROS type in package `$pkg`, with the
/// definition from `msgs/msg/$pkg/$ty.msg`.
macro_rules! ros_message {
    ($ty:ident, $pkg:literal) => {
        impl $crate::RosMessage for $ty {
            const ROS_TYPE: &'static str = concat!($pkg, "/msg/", stringify!($ty));
            const DDS_TYPE: &'static str = concat!($pkg, "::msg::dds_::", stringify!($ty), "_");
            const DEFINITION: &'static str = include_str!(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/msg/",
                $pkg,
                "/",
                stringify!($ty),
                ".msg"
            ));
        }
    };
}
pub(crate) use ros_message;
