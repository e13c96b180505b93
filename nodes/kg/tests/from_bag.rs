//! `kg build --from-bag` on a simulator tour (driven and recorded by `sim::tour`, the same code as
//! `sim tour --rooms pantry`) and on a bag of the real TUM frames with their ground-truth poses,
//! then `kg verify` and `kg query`; the graph's `video_encoder` refused
//! for another encoder; `kg embed-image --json` on real camera images against the independent
//! numpy/OpenCV/onnxruntime reference (`tests/oracles/view_reference.py`).
//!
//! Needs the models of `scripts/fetch_models.sh` (MiniLM, EfficientNet-Lite0, DINOv2-small); the
//! embed-image test also needs `../shared/data/real-rgbd` and the oracle venv. Missing ones print
//! `SKIP: ...` and pass, unless `STE_REQUIRE_ORACLES=1`, which makes them fail.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// True (after printing why) when the test must be skipped; panics under STE_REQUIRE_ORACLES=1.
fn skip(what: &str) -> bool {
    if std::env::var("STE_REQUIRE_ORACLES").is_ok_and(|v| v == "1") {
        panic!("{what} (STE_REQUIRE_ORACLES=1, so this fails)");
    }
    eprintln!("SKIP: {what}");
    true
}

fn models_missing(names: &[&str]) -> Option<String> {
    let base = std::env::var_os("STE_VIEW_MODEL_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo().join(".cache/models"));
    let mut missing = Vec::new();
    for n in names {
        if !base.join(n).join("model.onnx").is_file() {
            missing.push(base.join(n).display().to_string());
        }
    }
    let minilm = repo().join(".cache/models/all-MiniLM-L6-v2");
    if std::env::var_os("STE_MODEL_DIR").is_none() && !minilm.is_dir() {
        missing.push(minilm.display().to_string());
    }
    (!missing.is_empty()).then(|| {
        format!(
            "models not fetched (run scripts/fetch_models.sh): {}",
            missing.join(", ")
        )
    })
}

fn kg(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_kg"))
        .args(args)
        .output()
        .expect("run kg")
}

fn ok(o: &Output, what: &str) -> String {
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{what} failed: {err}");
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// `kg build --from-bag BAG --rooms ROOMS --out OUT --sample-hz 0 EXTRA...`, then `kg verify`
/// (must say OK) and `kg info --json` (a real, non-synthetic EfficientNet-Lite0 graph). Returns
/// the build's log and the info.
fn build_verified(
    bag: &Path,
    rooms: &Path,
    out: &Path,
    extra: &[&str],
) -> (String, serde_json::Value) {
    let (b, r, o) = (
        bag.to_str().unwrap(),
        rooms.to_str().unwrap(),
        out.to_str().unwrap(),
    );
    let mut args = vec![
        "build",
        "--from-bag",
        b,
        "--rooms",
        r,
        "--out",
        o,
        "--sample-hz",
        "0",
    ];
    args.extend_from_slice(extra);
    let built = kg(&args);
    let log = String::from_utf8_lossy(&built.stderr).into_owned();
    assert!(built.status.success(), "kg build --from-bag: {log}");
    let v = ok(&kg(&["verify", "--kg", o]), "kg verify");
    assert!(v.starts_with("OK "), "{v}");
    let info: serde_json::Value =
        serde_json::from_str(&ok(&kg(&["info", "--kg", o, "--json"]), "kg info")).unwrap();
    let meta = &info["metadata"];
    assert_eq!(meta["video_encoder"], "efficientnet-lite0", "{info}");
    assert_eq!(meta["synthetic"], "false", "{info}");
    assert_eq!(meta["video_dim"], "1280", "{info}");
    (log, info)
}

#[test]
fn tour_bag_to_graph_verify_query_and_encoder_check() {
    if let Some(m) = models_missing(&["efficientnet-lite0"]) {
        skip(&m);
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("tour.mcap");
    let rooms = dir.path().join("ROOMS.yaml");
    let world = sim::world::World::office();
    // from the corridor to the pantry, around it, and to each of its five objects; 1 Hz camera
    let t = sim::tour::tour(&world, &bag, 1.0, &["pantry".to_string()]).unwrap();
    assert_eq!(t.collisions, 0);
    assert_eq!(t.visited, vec!["pantry".to_string()]);
    assert!(
        t.objects_visited.iter().any(|o| o == "water dispenser"),
        "{:?}",
        t.objects_visited
    );
    std::fs::write(&rooms, sim::tour::rooms_yaml(&world)).unwrap();
    let out = dir.path().join("office.kg");
    let o = out.to_str().unwrap();
    let (log, info) = build_verified(&bag, &rooms, &out, &[]);
    assert!(log.contains("water dispenser"), "{log}");
    assert!(info["stats"]["events"].as_u64().unwrap() >= 1, "{info}");
    assert!(info["stats"]["scenes"].as_u64().unwrap() >= 5, "{info}");

    // the graph read back independently of the tool: a chain in time order, Events exactly at
    // the room changes, the corridor before the pantry
    let g = ste_kg::Kg::open(&out).unwrap();
    let n = g.num_nodes() as u32;
    assert_eq!(
        g.edges(),
        (1..n).map(|i| (i - 1, i)).collect::<Vec<_>>(),
        "succession edges in order"
    );
    for i in 0..n {
        let is_event = g.label(i) == ste_kg::Label::Event;
        assert_eq!(is_event, g.source_room(i) != g.target_room(i), "node {i}");
        if i > 0 {
            let (a, b) = (g.clip_s(i - 1).unwrap(), g.clip_s(i).unwrap());
            assert!(b.1 >= a.1 - 1e-3, "node {i} out of time order");
        }
    }
    assert_eq!(g.source_room(0), "corridor");
    assert_eq!(g.target_room(n - 1), "pantry");
    let first_event = (0..n)
        .find(|&i| g.label(i) == ste_kg::Label::Event)
        .unwrap();
    assert_eq!(
        (g.source_room(first_event), g.target_room(first_event)),
        ("corridor", "pantry")
    );
    // every pantry object is named in some close-up Scene within 1.5 m
    for obj in [
        "water dispenser",
        "coffee machine",
        "sink",
        "fridge",
        "microwave",
    ] {
        let close = (0..n).any(|i| {
            let t = g.text(i);
            t.split("; ").any(|part| {
                part.contains(obj)
                    && part
                        .rsplit(", ")
                        .next()
                        .and_then(|d| d.trim_end_matches(" m").parse::<f64>().ok())
                        .is_some_and(|d| d <= 1.5)
            })
        });
        assert!(close, "no close-up Scene of the {obj}");
    }

    let q: serde_json::Value = serde_json::from_str(&ok(
        &kg(&[
            "query",
            "--kg",
            o,
            "--json",
            "I am thirsty, find the water for me",
        ]),
        "kg query",
    ))
    .unwrap();
    let top = &q["seeds"][0];
    assert_eq!(top["target_room"], "pantry", "{q}");
    assert!(
        top["text"].as_str().unwrap().contains("water dispenser"),
        "{q}"
    );

    // retrieval refuses the graph for another running encoder, naming both
    g.check_video_encoder("efficientnet-lite0").unwrap();
    let e = g.check_video_encoder("dinov2-small").unwrap_err();
    assert!(matches!(e, ste_kg::KgError::VideoEncoderMismatch { .. }));
    let m = e.to_string();
    assert!(
        m.contains("efficientnet-lite0") && m.contains("dinov2-small"),
        "{m}"
    );
}

#[test]
fn embed_image_json_matches_the_python_reference() {
    let data = repo().join("../shared/data/real-rgbd");
    if !data.is_dir() {
        skip(&format!("{} is absent", data.display()));
        return;
    }
    if let Some(m) = models_missing(&["efficientnet-lite0", "dinov2-small"]) {
        skip(&m);
        return;
    }
    let py = repo().join(".venv/bin/python");
    if !py.is_file() {
        skip("the oracle venv (.venv) is absent: run scripts/setup");
        return;
    }
    let mut images: Vec<PathBuf> = Vec::new();
    let mut tum: Vec<PathBuf> = std::fs::read_dir(data.join("tum-fr1-rpy/rgb"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    tum.sort();
    images.extend(tum.into_iter().step_by(10).take(2)); // PNG
    images.push(data.join("rtabmap/rgbd/rgb/17.jpg")); // JPEG
    let paths: Vec<&str> = images.iter().map(|p| p.to_str().unwrap()).collect();
    for model in ["efficientnet-lite0", "dinov2-small"] {
        let mut args = vec!["embed-image", "--json", "--encoder", model];
        args.extend(&paths);
        let ours = ok(&kg(&args), "kg embed-image");
        let onnx = repo().join(".cache/models").join(model).join("model.onnx");
        let refr = Command::new(&py)
            .arg(repo().join("tests/oracles/view_reference.py"))
            .arg(model)
            .arg(&onnx)
            .args(&paths)
            .output()
            .unwrap();
        let refr = ok(&refr, "view_reference.py");
        let (ours, refr): (Vec<&str>, Vec<&str>) = (ours.lines().collect(), refr.lines().collect());
        assert_eq!(ours.len(), images.len());
        assert_eq!(refr.len(), images.len());
        for (a, b) in ours.iter().zip(&refr) {
            let a: serde_json::Value = serde_json::from_str(a).unwrap();
            let b: serde_json::Value = serde_json::from_str(b).unwrap();
            assert_eq!(a["path"], b["path"]);
            assert_eq!(a["encoder"], model);
            let dim = a["dim"].as_u64().unwrap() as usize;
            assert_eq!(dim, if model == "dinov2-small" { 384 } else { 1280 });
            let va: Vec<f64> = serde_json::from_value(a["embedding"].clone()).unwrap();
            let vb: Vec<f64> = serde_json::from_value(b["embedding"].clone()).unwrap();
            assert_eq!((va.len(), vb.len()), (dim, dim));
            let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
            assert!((norm(&va) - 1.0).abs() < 1e-5, "not unit: {}", norm(&va));
            let cos = va.iter().zip(&vb).map(|(x, y)| x * y).sum::<f64>() / norm(&va) / norm(&vb);
            assert!(cos >= 0.9999, "{model} {}: cosine {cos}", a["path"]);
        }
    }
    // a file that is not an image is an error naming it
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("broken.png");
    std::fs::write(&bad, b"not a png at all").unwrap();
    let o = kg(&["embed-image", "--json", bad.to_str().unwrap()]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("broken.png"), "{err}");
}

/// `kg build --from-bag` on a bag assembled from the real TUM RGB-D frames (freiburg1_rpy, 30
/// colour frames, `../shared/data/real-rgbd/tum-fr1-rpy`): each PNG as it was recorded
/// (`sensor_msgs/CompressedImage`, `png`) at its own stamp, and the motion-capture ground truth
/// at that stamp as `/tf` (`world` → `openni_rgb_optical_frame`). Rooms as time spans of the bag
/// (the sequence is one desk: the first second is called `desk`, the rest `lab`). The graph must
/// verify, have real EfficientNet-Lite0 features (not synthetic), the Event exactly at the span
/// change, the frames in time order, and `kg query` must retrieve from it.
#[test]
fn tum_frames_with_ground_truth_poses_build_a_graph() {
    use ste_msgs::geometry_msgs::{Quaternion, Transform, TransformStamped, Vector3};
    use ste_msgs::sensor_msgs::CompressedImage;
    use ste_msgs::std_msgs::Header;
    use ste_msgs::tf2_msgs::TFMessage;
    use ste_rosbag::{BagWriter, TopicSpec, WriterOptions};

    let tum = repo().join("../shared/data/real-rgbd/tum-fr1-rpy");
    if !tum.is_dir() {
        skip(&format!("{} is absent", tum.display()));
        return;
    }
    if let Some(m) = models_missing(&["efficientnet-lite0"]) {
        skip(&m);
        return;
    }
    let read = |f: &str| std::fs::read_to_string(tum.join(f)).unwrap();
    let rows = |text: String| -> Vec<Vec<String>> {
        text.lines()
            .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
            .map(|l| l.split_whitespace().map(String::from).collect())
            .collect()
    };
    // (stamp s, [tx ty tz qx qy qz qw])
    let truth: Vec<(f64, Vec<f64>)> = rows(read("groundtruth.txt"))
        .into_iter()
        .map(|r| {
            let v: Vec<f64> = r.iter().map(|x| x.parse().unwrap()).collect();
            (v[0], v[1..8].to_vec())
        })
        .collect();
    let frames: Vec<(f64, PathBuf)> = rows(read("associations.txt"))
        .into_iter()
        .map(|r| (r[0].parse().unwrap(), tum.join(&r[1])))
        .collect();
    assert_eq!(frames.len(), 30);
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("tum.mcap");
    let mut w = BagWriter::create(&bag, WriterOptions::default()).unwrap();
    let cam = "/camera/camera/color/image_raw/compressed";
    w.add_topic(&TopicSpec::of::<CompressedImage>(cam)).unwrap();
    w.add_topic(&TopicSpec::of::<TFMessage>("/tf")).unwrap();
    let stamp = |t: f64| ste_msgs::builtin_interfaces::Time {
        sec: t.floor() as i32,
        nanosec: ((t - t.floor()) * 1e9).round().min(999_999_999.0) as u32,
    };
    let t0 = frames[0].0;
    for (t, png) in &frames {
        // the ground-truth pose nearest the frame (the trajectory runs at 100 Hz)
        let (_, p) = truth
            .iter()
            .min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs()))
            .unwrap();
        let log = (t * 1e9) as u64;
        let tf = TFMessage {
            transforms: vec![TransformStamped {
                header: Header {
                    stamp: stamp(*t),
                    frame_id: "world".into(),
                },
                child_frame_id: "openni_rgb_optical_frame".into(),
                transform: Transform {
                    translation: Vector3 {
                        x: p[0],
                        y: p[1],
                        z: p[2],
                    },
                    rotation: Quaternion {
                        x: p[3],
                        y: p[4],
                        z: p[5],
                        w: p[6],
                    },
                },
            }],
        };
        w.write("/tf", log, &tf).unwrap();
        let img = CompressedImage {
            header: Header {
                stamp: stamp(*t),
                frame_id: "openni_rgb_optical_frame".into(),
            },
            format: "png".into(),
            data: std::fs::read(png).unwrap(),
        };
        w.write(cam, log + 1, &img).unwrap();
    }
    w.finish().unwrap();
    let span = frames[29].0 - t0;
    let rooms = dir.path().join("ROOMS.yaml");
    std::fs::write(
        &rooms,
        format!(
            "frame_id: world\nrooms:\n  - {{name: desk, spans: [[0.0, 1.0]]}}\n  - {{name: lab, spans: [[1.0, {:.3}]]}}\n",
            span + 1.0
        ),
    )
    .unwrap();
    let out = dir.path().join("tum.kg");
    let o = out.to_str().unwrap();
    // fr1 colour intrinsics: fx = 517.3 px over 640 px → 63.5° horizontal field of view
    let (log, _) = build_verified(&bag, &rooms, &out, &["--hfov-deg", "63.5"]);
    assert!(
        !log.contains("using /odom poses"),
        "the poses must come from /tf: {log}"
    );

    let g = ste_kg::Kg::open(&out).unwrap();
    let n = g.num_nodes() as u32;
    assert!(n >= 2, "{n} nodes");
    assert_eq!(g.source_room(0), "desk");
    assert_eq!(g.target_room(n - 1), "lab");
    let events: Vec<u32> = (0..n)
        .filter(|&i| g.label(i) == ste_kg::Label::Event)
        .collect();
    assert_eq!(events.len(), 1, "one room change, one Event: {events:?}");
    assert_eq!(
        (g.source_room(events[0]), g.target_room(events[0])),
        ("desk", "lab")
    );
    for i in 1..n {
        let (a, b) = (g.clip_s(i - 1).unwrap(), g.clip_s(i).unwrap());
        assert!(b.1 >= a.1 - 1e-3, "node {i} out of time order");
    }
    let q: serde_json::Value = serde_json::from_str(&ok(
        &kg(&["query", "--kg", o, "--json", "go to the lab"]),
        "kg query",
    ))
    .unwrap();
    let seeds = q["seeds"].as_array().expect("seeds");
    assert!(!seeds.is_empty(), "{q}");
    assert!(
        seeds
            .iter()
            .any(|s| s["target_room"] == "lab" || s["source_room"] == "lab"),
        "{q}"
    );
}
