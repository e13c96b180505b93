//! ste-vln: language-commanded navigation for ROS 2 (placeholder facade).
pub use ste_msgs as msgs;
pub use ste_rosbag as rosbag;
