# Deployment on the Leo: host networking so DDS discovery reaches the robot's drivers, host IPC and
# /dev/shm so the navigator and the collision gate share iceoryx2 memory.
services:
  collision_gate:
    image: ste-vln
    build: { context: .., dockerfile: docker/Dockerfile }
    network_mode: host
    ipc: host
    restart: unless-stopped
    environment:
      - ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-0}
      - RUST_LOG=info
    volumes:
      - /dev/shm:/dev/shm
    command: ["collision_gate", "--ros-args", "--params-file", "/opt/ste-vln/params/leo.yaml"]
