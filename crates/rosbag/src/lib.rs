//! rosbag2 bags (placeholder: filled in by the bag work).
