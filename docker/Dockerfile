# ste-vln image for the NXROBO Leo (ROS 2 Humble, Fast DDS on the robot's side).
# Build from the repository root:  docker build -f docker/Dockerfile -t ste-vln .
# The executables are pure Rust (ros2-client/RustDDS): no ROS installation is needed inside the image.
FROM rust:1.91-bookworm AS build
WORKDIR /src
COPY . .
# `humble` selects the Humble GID format in ros2-client (the Leo runs Humble).
RUN cargo build --release --locked --features ste-node/humble \
        -p collision_gate -p bag -p kg \
    && mkdir -p /out \
    && cp target/release/collision_gate target/release/bag target/release/kg /out/

FROM debian:bookworm-slim
RUN apt-get update && apt-get install -y --no-install-recommends ca-certificates && rm -rf /var/lib/apt/lists/*
COPY --from=build /out/ /usr/local/bin/
COPY params/ /opt/ste-vln/params/
COPY data/ /opt/ste-vln/data/
WORKDIR /opt/ste-vln
ENV ROS_DOMAIN_ID=0
CMD ["collision_gate", "--ros-args", "--params-file", "/opt/ste-vln/params/leo.yaml"]
