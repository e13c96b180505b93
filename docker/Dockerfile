# ste-vln image on a ROS 2 Humble base (the Leo runs Humble), for machines that reach a container
# hub. Without one, scripts/rootfs-build makes the image from Debian packages alone (see
# docker/README.md). Build from the repository root:
#   scripts/fetch_models.sh            # models into .cache/models (copied into the image)
#   docker build -f docker/Dockerfile -t ste-vln .
#   docker compose -f docker/compose.yaml up            # navigator + collision_gate
#   docker compose -f docker/compose.yaml --profile sim up   # + the simulator, for a desk test
# The executables are pure Rust (ros2-client/RustDDS); the ROS base adds `ros2` (launch, topic,
# bag) for debugging on the robot: `ros2 launch ste_vln ste_vln.launch.xml` works inside.
ARG ROS_DISTRO=humble

# The Rust toolchain itself runs on any glibc >= 2.17, so it is copied onto the ROS base and the
# executables link against Ubuntu 22.04's glibc (a newer build host's would not load on Humble).
FROM rust:1.91-slim AS rust

FROM ros:${ROS_DISTRO}-ros-base AS build
RUN apt-get update && apt-get install -y --no-install-recommends build-essential pkg-config \
    && rm -rf /var/lib/apt/lists/*
COPY --from=rust /usr/local/cargo /usr/local/cargo
COPY --from=rust /usr/local/rustup /usr/local/rustup
ENV CARGO_HOME=/usr/local/cargo RUSTUP_HOME=/usr/local/rustup PATH=/usr/local/cargo/bin:$PATH
WORKDIR /src
COPY . .
# `humble`: the Humble GID format in ros2-client (ste-node's feature; jazzy is the default).
RUN cargo build --release --locked --no-default-features --features ste-node/humble \
        -p collision_gate -p navigator -p bag -p kg -p sim \
    && scripts/ste-vln-ament /opt/ste-vln/install target/release

FROM ros:${ROS_DISTRO}-ros-base
COPY --from=build /opt/ste-vln/install /opt/ste-vln/install
RUN for e in collision_gate navigator bag kg sim; do \
      [ -x /opt/ste-vln/install/lib/ste_vln/$e ] && ln -s /opt/ste-vln/install/lib/ste_vln/$e /usr/local/bin/$e; \
    done; true
COPY params/ /opt/ste-vln/params/
COPY data/ /opt/ste-vln/data/
COPY launch/ /opt/ste-vln/launch/
COPY bags/office/ /opt/ste-vln/bags/office/
COPY nodes/sim/worlds/ /opt/ste-vln/worlds/
COPY scripts/ste-vln-up /opt/ste-vln/scripts/
COPY .cache/models/all-MiniLM-L6-v2/ /opt/ste-vln/models/all-MiniLM-L6-v2/
WORKDIR /opt/ste-vln
ENV ROS_DOMAIN_ID=0 AMENT_PREFIX_PATH=/opt/ste-vln/install:/opt/ros/humble

CMD ["/opt/ste-vln/scripts/ste-vln-up", "params_file:=/opt/ste-vln/params/leo.yaml"]
