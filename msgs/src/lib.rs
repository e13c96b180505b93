//! ROS 2 message types (placeholder: filled in by the msgs work).
