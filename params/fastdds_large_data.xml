<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile for ROS 2 processes (rclpy, rclcpp with rmw_fastrtps) that READ large messages
  (640x480 images, point clouds, occupancy grids) published over UDP by ste-vln's Rust nodes
  (RustDDS). Use it on the reading side:

    export FASTRTPS_DEFAULT_PROFILES_FILE=/path/to/params/fastdds_large_data.xml   # Humble
    export FASTDDS_DEFAULT_PROFILES_FILE=/path/to/params/fastdds_large_data.xml    # Jazzy and later

  Why: Fast DDS leaves its UDP sockets at the kernel default receive buffer (net.core.rmem_default,
  212992 bytes on most Linux systems). One 921.6 kB image arrives as a burst of DATA_FRAG datagrams,
  the buffer overflows before the reader drains it, and the sample waits for fragment repair; at a
  camera rate the writer's keep-last history moves on first and samples are lost (measured: 44 of
  180 images at 60 Hz). Between two Fast DDS processes on one host this never shows, because they
  talk over shared memory. With 4 MiB socket buffers every image arrives (180 of 180 at 60 Hz,
  BENCHMARKS.md). The kernel caps the request at net.core.rmem_max (raise it with
  `sysctl -w net.core.rmem_max=4194304` where it is lower). Our Rust nodes already ask for 8 MiB.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="ste_vln_large_data" is_default_profile="true">
    <rtps>
      <sendSocketBufferSize>4194304</sendSocketBufferSize>
      <listenSocketBufferSize>4194304</listenSocketBufferSize>
    </rtps>
  </participant>
</profiles>
