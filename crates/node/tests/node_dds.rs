//! ste-node against real ROS 2 peers: rclpy + Fast DDS and Cyclone DDS, each run inside a private
//! network namespace created by the test. The Python oracles decode/encode with their own type
//! support, so exact-value agreement checks our CDR and type names independently.

mod node_support;
use node_support::*;

fn s(v: &[&str]) -> Vec<String> {
    v.iter().map(|x| x.to_string()).collect()
}

#[test]
fn rclpy_every_type_both_directions_exact() {
    let (Some(py), Some(())) = (python(), netns_ok()) else {
        return;
    };
    let out = run_ok(
        &s(&[
            &py.display().to_string(),
            &oracle("node_rclpy.py"),
            "types",
            &peer(),
            "interop",
        ]),
        &[],
    );
    for k in [
        "scan",
        "image_rgb",
        "image_depth",
        "odom",
        "string",
        "twist",
        "twist_stamped",
        "pose",
        "grid",
    ] {
        assert!(out.contains(&format!("ok rclpy->rust {k}\n")), "{k}");
        assert!(out.contains(&format!("ok rust->rclpy {k}\n")), "{k}");
    }
}

#[test]
fn rclpy_graph_remap_params_rosout_and_sigterm_zero() {
    let (Some(py), Some(())) = (python(), netns_ok()) else {
        return;
    };
    let dir = tempfile::tempdir().expect("tempdir");
    let file = dir.path().join("peer.yaml");
    std::fs::write(
        &file,
        "/**:\n  ros__parameters:\n    enabled: true\n/robot1/peer2:\n  ros__parameters:\n    max_speed: 0.75\n    min_points: 7\n",
    )
    .expect("write params");
    let out = run_ok(
        &s(&[
            &py.display().to_string(),
            &oracle("node_rclpy.py"),
            "graph",
            &peer(),
            "interop",
            "--ros-args",
            "-r",
            "__ns:=/robot1",
            "-r",
            "__node:=peer2",
            "-r",
            "rs2py/string:=/chatter",
            "-p",
            "label:=from-cli",
            "--params-file",
            &file.display().to_string(),
        ]),
        &[],
    );
    for k in ["ok graph", "ok params", "ok rosout", "ok shutdown", "PASS"] {
        assert!(out.contains(k), "{k}");
    }
}

#[test]
fn use_sim_time_follows_clock() {
    let (Some(py), Some(())) = (python(), netns_ok()) else {
        return;
    };
    let out = run_ok(
        &s(&[
            &py.display().to_string(),
            &oracle("node_rclpy.py"),
            "simtime",
            &peer(),
            "interop",
            "--ros-args",
            "-p",
            "use_sim_time:=true",
        ]),
        &[],
    );
    assert!(out.contains("ok simtime"));
}

#[test]
fn domain_42_both_sides_connects() {
    let (Some(py), Some(())) = (python(), netns_ok()) else {
        return;
    };
    let out = run_ok(
        &s(&[
            &py.display().to_string(),
            &oracle("node_rclpy.py"),
            "connect",
            &peer(),
            "interop",
        ]),
        &[("ROS_DOMAIN_ID", "42")],
    );
    assert!(out.contains("ok connect"));
}

#[test]
fn mismatched_domain_does_not_connect() {
    let (Some(py), Some(())) = (python(), netns_ok()) else {
        return;
    };
    let out = run_ok(
        &s(&[
            &py.display().to_string(),
            &oracle("node_rclpy.py"),
            "noconnect",
            &peer(),
            "interop",
        ]),
        &[("ROS_DOMAIN_ID", "43"), ("PEER_ROS_DOMAIN_ID", "42")],
    );
    assert!(out.contains("ok noconnect"));
}

/// A latched publisher (transient local, keep last 1) that nobody listened to keeps a bounded
/// history: a late rclpy reader gets the newest 65 of 200 at most, newest last (RustDDS alone
/// kept every sample of a durable writer while no reader was matched, and sent them all;
/// vendor/ros2-client patch 5).
#[test]
fn late_reader_of_a_latched_topic_gets_a_bounded_history() {
    let (Some(py), Some(())) = (python(), netns_ok()) else {
        return;
    };
    let out = run_ok(
        &s(&[
            &py.display().to_string(),
            &oracle("node_rclpy.py"),
            "latched",
            &peer(),
            "latched",
            "200",
        ]),
        &[],
    );
    assert!(out.contains("ok latched history bounded"), "{out}");
}

#[test]
fn params_file_typo_and_bad_domain_fail_startup() {
    let Some(()) = netns_ok() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let file = dir.path().join("typo.yaml");
    std::fs::write(
        &file,
        "ste_peer:\n  ros__parameters:\n    max_speed: 0.2\n    max_sped: 0.3\n",
    )
    .expect("write");
    let o = in_netns(
        &s(&[
            &peer(),
            "interop",
            "--ros-args",
            "--params-file",
            &file.display().to_string(),
        ]),
        &[],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "a typo must fail start-up");
    let want = format!(
        "{}:4: unknown parameter `max_sped` for node /ste_peer",
        file.display()
    );
    assert!(err.contains(&want), "stderr lacks `{want}`:\n{err}");
    let bad = dir.path().join("range.yaml");
    std::fs::write(&bad, "/**:\n  ros__parameters:\n    min_points: 0\n").expect("write");
    let o = in_netns(
        &s(&[
            &peer(),
            "interop",
            "--ros-args",
            "--params-file",
            &bad.display().to_string(),
        ]),
        &[],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains(":3: parameter `min_points`: expected a value in [1, 100], got 0"),
        "{err}"
    );
    let o = in_netns(&s(&[&peer(), "interop"]), &[("ROS_DOMAIN_ID", "abc")]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("ROS_DOMAIN_ID=`abc`"), "{err}");
}

#[test]
fn cyclone_every_type_both_directions_and_malformed_dropped() {
    let (Some(py), Some(())) = (python(), netns_ok()) else {
        return;
    };
    let out = run_ok(
        &s(&[
            &py.display().to_string(),
            &oracle("node_cyclone.py"),
            &peer(),
            "interop",
        ]),
        &[],
    );
    for k in [
        "scan",
        "image_rgb",
        "image_depth",
        "odom",
        "string",
        "twist",
        "twist_stamped",
        "pose",
        "grid",
    ] {
        assert!(out.contains(&format!("ok cyclone->rust {k}\n")), "{k}");
        assert!(out.contains(&format!("ok rust->cyclone {k}\n")), "{k}");
    }
    assert!(out.contains("ok malformed dropped and counted"));
}

/// Rust → rclpy (Fast DDS, over UDP: no shared memory between the two stacks) 640×480 rgb8 images,
/// reliable, at a camera rate: every image arrives in order with exact bytes when the Fast DDS
/// reader uses the shipped `params/fastdds_large_data.xml` (4 MiB socket buffers). Without it
/// Fast DDS keeps the kernel's default receive buffer and drops most of each fragment burst.
#[test]
fn rclpy_receives_every_image_at_camera_rate_with_shipped_profile() {
    let (Some(py), Some(())) = (python(), netns_ok()) else {
        return;
    };
    let profile = repo_root()
        .join("params/fastdds_large_data.xml")
        .display()
        .to_string();
    let out = run_ok(
        &s(&[
            &py.display().to_string(),
            &oracle("node_rclpy.py"),
            "stream",
            &peer(),
            "bench-flood",
            "image",
            "2",
            "30",
        ]),
        &[
            ("FASTRTPS_DEFAULT_PROFILES_FILE", &profile),
            ("FASTDDS_DEFAULT_PROFILES_FILE", &profile),
        ],
    );
    assert!(out.contains("ok rust->rclpy image stream 60/60"), "{out}");
}
