# ste-vln on the Leo: navigator + collision_gate, each in its own container of one image.
# Host networking so DDS discovery reaches the robot's drivers; host IPC and /dev/shm so the
# navigator and the gate share iceoryx2 memory (the velocity intent and liveness).
#   docker compose -f docker/compose.yaml up                  # the robot
#   docker compose -f docker/compose.yaml --profile sim up    # desk test: + simulated sensors
#   IMAGE=ste-vln:debian docker compose -f docker/compose.yaml up   # the Debian-only image
x-ste-vln: &ste-vln
  image: ${IMAGE:-ste-vln}
  network_mode: host
  ipc: host
  restart: unless-stopped
  working_dir: /opt/ste-vln
  environment:
    - ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-0}
    - RUST_LOG=${RUST_LOG:-info}
  volumes:
    - /dev/shm:/dev/shm

services:
  collision_gate:
    <<: *ste-vln
    build: { context: .., dockerfile: docker/Dockerfile }
    command: ["collision_gate", "--ros-args", "-r", "__node:=collision_gate",
              "--params-file", "/opt/ste-vln/params/leo.yaml",
              "-p", "use_sim_time:=${USE_SIM_TIME:-false}"]

  navigator:
    <<: *ste-vln
    depends_on: [collision_gate]
    command: ["navigator", "--ros-args", "-r", "__node:=navigator",
              "--params-file", "/opt/ste-vln/params/leo.yaml",
              "-p", "use_sim_time:=${USE_SIM_TIME:-false}",
              "-p", "kg_file:=/opt/ste-vln/data/demo_kg/demo.kg",
              "-p", "text_encoder_dir:=/opt/ste-vln/models/all-MiniLM-L6-v2"]

  # Desk test without the robot: the simulator's scripted tour of the office world (LaserScan,
  # odometry, camera) played into the graph with /clock, over and over. Run with USE_SIM_TIME=true.
  sim:
    <<: *ste-vln
    profiles: [sim]
    restart: "no"
    command: ["sh", "-c", "sim tour --world /opt/ste-vln/worlds/office.yaml --out /tmp/tour.mcap && exec bag play /tmp/tour.mcap --loop --clock 100 --delay 2 --disable-keyboard-controls"]
