//! Helpers of the navigator's integration tests: skips, the oracle venv, the models, a bag
//! writer for synthetic runs, the private network namespace.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

use ste_msgs::geometry_msgs::{Pose, PoseWithCovariance, Quaternion, TwistWithCovariance};
use ste_msgs::nav_msgs::Odometry;
use ste_msgs::sensor_msgs::{Image, LaserScan};
use ste_msgs::std_msgs::{Header, String as StringMsg};
use ste_rosbag::{BagWriter, TopicSpec, WriterOptions};

/// Repository root.
pub fn repo_root() -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    p.canonicalize().unwrap_or(p)
}

/// True when a missing oracle must fail the test (CI sets `STE_REQUIRE_ORACLES=1`).
pub fn required() -> bool {
    std::env::var("STE_REQUIRE_ORACLES").is_ok_and(|v| v == "1")
}

/// Print `SKIP: why` (or fail under `STE_REQUIRE_ORACLES=1`).
pub fn skip(why: &str) {
    assert!(!required(), "{why} (STE_REQUIRE_ORACLES=1, so this fails)");
    println!("SKIP: {why}");
}

/// The oracle venv's Python, else None (after `skip`).
pub fn python(imports: &str) -> Option<PathBuf> {
    let p = std::env::var_os("STE_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join(".venv/bin/python"));
    if !p.exists() {
        skip(&format!("python oracle venv absent at {}", p.display()));
        return None;
    }
    let o = Command::new(&p)
        .args(["-c", &format!("import {imports}")])
        .output();
    match o {
        Ok(o) if o.status.success() => {}
        Ok(o) => {
            let err = String::from_utf8_lossy(&o.stderr);
            let last = err.lines().last().unwrap_or_default().to_string();
            skip(&format!("python cannot import {imports}: {last}"));
            return None;
        }
        Err(e) => {
            skip(&format!("python {}: {e}", p.display()));
            return None;
        }
    }
    Some(p)
}

/// The MiniLM model directory, else None (after `skip`).
pub fn minilm() -> Option<PathBuf> {
    let d = ste_infer::TextEncoder::default_dir();
    if d.join("model.onnx").exists() || d.join("model.safetensors").exists() {
        Some(d)
    } else {
        skip(&format!(
            "MiniLM absent at {} (run scripts/fetch_models.sh)",
            d.display()
        ));
        None
    }
}

/// The demo KG.
pub fn demo_kg() -> PathBuf {
    repo_root().join("data/demo_kg/demo.kg")
}

/// Whether `unshare -n` works here, else None (after `skip`).
pub fn netns_ok() -> Option<()> {
    let ok = Command::new("unshare")
        .args(["-n", "sh", "-c", "ip link set lo up"])
        .output()
        .is_ok_and(|o| o.status.success());
    if ok {
        Some(())
    } else {
        skip("cannot create a network namespace (unshare -n)");
        None
    }
}

fn header(ns: i64, frame: &str) -> Header {
    Header {
        stamp: ste_msgs::builtin_interfaces::Time::from_nanos(ns),
        frame_id: frame.into(),
    }
}

/// A synthetic run: a robot standing still in an open room for `secs`, with odometry (50 Hz),
/// scans (10 Hz, a wall `wall` m ahead), colour + depth images (15 Hz, 8x6) and the
/// instruction at 1 s (and `extra` more `(time_s, text)`).
pub fn write_run_bag(path: &Path, secs: f64, wall: f32, instruction: &str, extra: &[(f64, &str)]) {
    write_run_bag_with(path, secs, wall, instruction, extra, None)
}

/// An RGB8 image: width, height, packed pixels.
pub type Rgb = (u32, u32, Vec<u8>);

/// [`write_run_bag`] with `colour` as every colour frame (else an 8x6 pattern).
pub fn write_run_bag_with(
    path: &Path,
    secs: f64,
    wall: f32,
    instruction: &str,
    extra: &[(f64, &str)],
    colour: Option<&Rgb>,
) {
    let mut w = BagWriter::create(path, WriterOptions::default()).unwrap();
    w.add_topic(&TopicSpec::of::<StringMsg>("/instruction"))
        .unwrap();
    w.add_topic(&TopicSpec::of::<Odometry>("/odom")).unwrap();
    w.add_topic(&TopicSpec::of::<LaserScan>("/scan")).unwrap();
    w.add_topic(&TopicSpec::of::<Image>("/camera/camera/color/image_raw"))
        .unwrap();
    w.add_topic(&TopicSpec::of::<Image>(
        "/camera/camera/aligned_depth_to_color/image_raw",
    ))
    .unwrap();
    let t0: i64 = 1_700_000_000_000_000_000;
    let ms = 1_000_000i64;
    let mut msgs: Vec<(i64, u8, String)> = vec![(t0 + 1000 * ms, 0, instruction.into())];
    for (t, s) in extra {
        msgs.push((t0 + (t * 1000.0) as i64 * ms, 0, (*s).into()));
    }
    let end = (secs * 1000.0) as i64;
    for k in (0..end).step_by(20) {
        msgs.push((t0 + k * ms, 1, String::new()));
        if k % 100 == 0 {
            msgs.push((t0 + k * ms, 2, String::new()));
        }
        if k % 60 == 0 {
            msgs.push((t0 + k * ms, 3, String::new()));
        }
    }
    msgs.sort_by_key(|m| (m.0, m.1));
    for (t, kind, text) in msgs {
        let log = t as u64;
        match kind {
            0 => w
                .write("/instruction", log, &StringMsg { data: text })
                .unwrap(),
            1 => w
                .write(
                    "/odom",
                    log,
                    &Odometry {
                        header: header(t, "odom"),
                        child_frame_id: "base_footprint".into(),
                        pose: PoseWithCovariance {
                            pose: Pose {
                                orientation: Quaternion::from_yaw(0.0),
                                ..Default::default()
                            },
                            covariance: [0.0; 36],
                        },
                        twist: TwistWithCovariance::default(),
                    },
                )
                .unwrap(),
            2 => {
                let n = 425;
                w.write(
                    "/scan",
                    log,
                    &LaserScan {
                        header: header(t, "laser_frame"),
                        angle_min: -1.85,
                        angle_max: 1.85,
                        angle_increment: 3.7 / (n - 1) as f32,
                        range_min: 0.05,
                        range_max: 12.0,
                        ranges: (0..n)
                            .map(|i| {
                                let a = -1.85 + 3.7 * i as f32 / (n - 1) as f32;
                                if a.cos() > 0.05 {
                                    (wall / a.cos()).min(12.0)
                                } else {
                                    12.0
                                }
                            })
                            .collect(),
                        ..Default::default()
                    },
                )
                .unwrap();
            }
            _ => {
                let (width, height, data) = match colour {
                    Some((w, h, d)) => (*w, *h, d.clone()),
                    None => (8, 6, (0..144).map(|i| (i * 7 % 251) as u8).collect()),
                };
                let img = Image {
                    header: header(t, "camera_color_optical_frame"),
                    height,
                    width,
                    encoding: "rgb8".into(),
                    is_bigendian: 0,
                    step: width * 3,
                    data,
                };
                w.write("/camera/camera/color/image_raw", log, &img)
                    .unwrap();
                let depth = Image {
                    encoding: "16UC1".into(),
                    step: img.width * 2,
                    data: vec![0x10; (img.width * img.height * 2) as usize],
                    ..img
                };
                w.write(
                    "/camera/camera/aligned_depth_to_color/image_raw",
                    log,
                    &depth,
                )
                .unwrap();
            }
        }
    }
    w.finish().unwrap();
}

/// The built `navigator` binary.
pub fn navigator_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_navigator"))
}

/// The view encoder's model directory, else None (after `skip`).
pub fn view_model(m: ste_infer::ViewModel) -> Option<PathBuf> {
    let d = m.default_dir();
    if d.join("model.onnx").exists() {
        Some(d)
    } else {
        skip(&format!(
            "view encoder {m} absent at {} (run scripts/fetch_models.sh)",
            d.display()
        ));
        None
    }
}

/// A binary PPM (P6, 8-bit) of the simulator's textures: real photographs (nodes/sim/textures).
pub fn texture(name: &str) -> Rgb {
    let bytes = std::fs::read(repo_root().join("nodes/sim/textures").join(name)).unwrap();
    // header: P6 <ws> w <ws> h <ws> 255 <one ws>
    let mut fields = Vec::new();
    let mut i = 0;
    while fields.len() < 4 {
        while bytes[i].is_ascii_whitespace() {
            i += 1;
        }
        let start = i;
        while !bytes[i].is_ascii_whitespace() {
            i += 1;
        }
        fields.push(String::from_utf8_lossy(&bytes[start..i]).to_string());
    }
    assert_eq!(fields[0], "P6");
    assert_eq!(fields[3], "255");
    let (w, h): (u32, u32) = (fields[1].parse().unwrap(), fields[2].parse().unwrap());
    let data = bytes[i + 1..i + 1 + (w * h * 3) as usize].to_vec();
    (w, h, data)
}

/// A channel permutation and/or horizontal mirror of an image: another-looking room from the
/// same photograph.
pub fn variant(img: &Rgb, perm: [usize; 3], mirror: bool) -> Rgb {
    let (w, h, d) = img;
    let mut out = Vec::with_capacity(d.len());
    for y in 0..*h as usize {
        for x in 0..*w as usize {
            let sx = if mirror { *w as usize - 1 - x } else { x };
            let p = &d[(y * *w as usize + sx) * 3..][..3];
            out.extend_from_slice(&[p[perm[0]], p[perm[1]], p[perm[2]]]);
        }
    }
    (*w, *h, out)
}

/// The image each room of the demo KG "looks like" in [`real_feature_kg`]: the kitchen is the TUM
/// desk, the hallway the corridor, the bathroom the red lab, the other rooms variants of them and
/// of the floor. (`desk2.ppm`, `lab_red2.ppm` and `wall_corridor2.ppm`, other shots of the same places, are kept out:
/// they are what the camera sees.)
pub fn room_image(room: &str) -> Rgb {
    let desk = texture("desk.ppm");
    let corridor = texture("wall_corridor.ppm");
    let lab = texture("lab_red.ppm");
    let floor = texture("floor.ppm");
    match room {
        "kitchen" => desk,
        "hallway" => corridor,
        "bathroom" => lab,
        "living room" => variant(&lab, [2, 1, 0], true),
        "bedroom" => variant(&corridor, [1, 2, 0], true),
        "dining room" => floor,
        "study" => variant(&floor, [2, 0, 1], true),
        "laundry room" => variant(&lab, [1, 0, 2], false),
        "balcony" => variant(&corridor, [2, 1, 0], false),
        "garage" => variant(&floor, [1, 2, 0], false),
        "staircase" => variant(&corridor, [0, 2, 1], true),
        _ => variant(&lab, [0, 2, 1], true),
    }
}

/// The demo KG (real MiniLM text embeddings, its records and edges) with **real** video
/// features: each node's feature is `encoder`'s feature of its target room's [`room_image`],
/// and `video_encoder` = the encoder's name. Written to `out`.
pub fn real_feature_kg(out: &Path, encoder: &ste_infer::ViewEncoder) -> PathBuf {
    use std::collections::BTreeMap;
    use ste_kg::{Kg, KgData, NodeRecord, WriteOptions};
    let demo = Kg::open(&demo_kg()).unwrap();
    let n = demo.num_nodes();
    let text = demo.text_embeddings().unwrap();
    let mut by_room: BTreeMap<String, Vec<f32>> = BTreeMap::new();
    let mut nodes = Vec::with_capacity(n);
    let mut text_rows = Vec::with_capacity(n * demo.text_dim());
    let mut video = Vec::with_capacity(n * encoder.dim());
    for id in 0..n as u32 {
        let room = demo.target_room(id).to_string();
        let f = by_room.entry(room.clone()).or_insert_with(|| {
            let (w, h, d) = room_image(&room);
            encoder.encode(w as usize, h as usize, &d).unwrap()
        });
        video.extend_from_slice(f);
        text_rows.extend(text.row(id as usize));
        nodes.push(NodeRecord {
            label: demo.label(id),
            video: demo.video(id).to_string(),
            order: demo.order(id),
            source_room: demo.source_room(id).to_string(),
            action: demo.action(id).to_string(),
            target_room: room,
            description: demo.text(id).to_string(),
            clip_s: demo.clip_s(id),
        });
    }
    let mut meta = BTreeMap::new();
    meta.insert("video_encoder".to_string(), encoder.name().to_string());
    meta.insert(
        "text_encoder".to_string(),
        demo.metadata()
            .get("text_encoder")
            .cloned()
            .unwrap_or_default(),
    );
    let data = KgData {
        nodes,
        text_dim: demo.text_dim(),
        video_dim: encoder.dim(),
        text: text_rows,
        video,
        edges: demo.edges(),
        meta,
    };
    let path = out.join("real.kg");
    ste_kg::write_kg(&path, &data, &WriteOptions::default()).unwrap();
    path
}

/// `unshare -n` running `argv` (appended by the caller) in a fresh network namespace whose
/// loopback carries multicast, without `ROS_DOMAIN_ID`: every DDS peer of a test starts here.
pub fn in_netns() -> Command {
    let mut c = Command::new("unshare");
    c.args([
        "-n",
        "sh",
        "-c",
        "ip link set lo up; ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo; exec \"$@\"",
        "sh",
    ])
    .env_remove("ROS_DOMAIN_ID");
    c
}

/// An executable of the workspace beside `navigator` (`cargo test --workspace` builds them),
/// else None (after `skip`).
pub fn sibling(name: &str) -> Option<PathBuf> {
    let p = navigator_bin().with_file_name(format!("{name}{}", std::env::consts::EXE_SUFFIX));
    if p.is_file() {
        Some(p)
    } else {
        skip(&format!(
            "{} is missing: build it with `cargo build -p {name}`",
            p.display()
        ));
        None
    }
}

/// Whether the venv's Python imports `modules` (the rclpy packages
/// tests/oracles/build_interfaces.py generates), else false (after `skip`).
pub fn generated_interfaces(py: &Path, modules: &str) -> bool {
    let ok = Command::new(py)
        .args(["-c", &format!("import rclpy.action, {modules}")])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        skip(&format!(
            "the venv cannot import {modules}: run scripts/setup (tests/oracles/build_interfaces.py)"
        ));
    }
    ok
}

/// Run a live-stack oracle (`sim run` + `collision_gate` + `navigator`, started by the script
/// inside this test's private network namespace): `py SCRIPT SIM GATE NAVIGATOR ROOT OUT_DIR
/// EXTRA...`, logs in `target/<out>/`. Asserts it exits 0 and prints `ok_marker`; on failure
/// the message carries the tails of the navigator's and the simulator's logs.
pub fn run_stack(py: &Path, script: &str, out: &str, extra: &[&str], ok_marker: &str) {
    let (Some(sim), Some(gate)) = (sibling("sim"), sibling("collision_gate")) else {
        return;
    };
    let out_dir = navigator_bin()
        .parent()
        .and_then(|d| d.parent())
        .map_or_else(std::env::temp_dir, |t| t.join(out));
    let o = in_netns()
        .arg(py)
        .arg(repo_root().join("tests/oracles").join(script))
        .arg(sim)
        .arg(gate)
        .arg(navigator_bin())
        .arg(repo_root())
        .arg(&out_dir)
        .args(extra)
        .env("RUST_LOG", "info")
        .output()
        .unwrap_or_else(|e| panic!("run tests/oracles/{script}: {e}"));
    let stdout = String::from_utf8_lossy(&o.stdout);
    let err = String::from_utf8_lossy(&o.stderr);
    let log = |n: &str| {
        let s = std::fs::read_to_string(out_dir.join(format!("{n}.log"))).unwrap_or_default();
        let tail: Vec<&str> = s.lines().rev().take(30).collect();
        tail.into_iter().rev().collect::<Vec<_>>().join("\n")
    };
    assert!(
        o.status.success() && stdout.contains(ok_marker),
        "{script} {extra:?} failed ({}):\n{stdout}\n--- stderr ---\n{err}\n--- navigator.log (tail) ---\n{}\n--- sim.log (tail) ---\n{}",
        o.status,
        log("navigator"),
        log("sim")
    );
    println!("{}", stdout.trim());
}
