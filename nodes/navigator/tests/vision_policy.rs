//! The navigator with its real parts: camera frames decoded by ste-vision, view features from
//! ste-infer's EfficientNet-Lite0, fine retrieval on them, ste-policy's baseline and exported
//! policy. The KG is the demo KG's text and graph with real video features made from real
//! photographs (tests/support `real_feature_kg`); skipped with a message when the models are
//! absent (failing under STE_REQUIRE_ORACLES=1).

mod support;

use std::path::{Path, PathBuf};
use std::process::Command;

use navigator::core::{CameraFrame, Input, Navigator, Odom, Outputs, ScanData, State};
use navigator::params::NavigatorParams;
use ste_infer::ViewModel;
use ste_msgs::ste_vln_msgs::{NavigatorStatus, RetrievedKnowledge};
use ste_rosbag::{Bag, Filter};
use support::*;

fn encoder() -> Option<ste_infer::ViewEncoder> {
    view_model(ViewModel::EfficientNetLite0)?;
    Some(ste_infer::ViewEncoder::load(ViewModel::EfficientNetLite0).unwrap())
}

fn run_replay(input: &Path, output: &Path, params: &[String]) -> (bool, String) {
    let mut args: Vec<String> = vec![
        "replay".into(),
        "--input".into(),
        input.display().to_string(),
        "--output".into(),
        output.display().to_string(),
        "--params-file".into(),
        repo_root().join("params/leo.yaml").display().to_string(),
        "--ros-args".into(),
    ];
    for p in params {
        args.push("-p".into());
        args.push(p.clone());
    }
    let o = Command::new(navigator_bin()).args(&args).output().unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    (o.status.success(), text)
}

struct Out {
    states: Vec<u8>,
    messages: Vec<String>,
    knowledge: Vec<RetrievedKnowledge>,
    goals: usize,
}

fn read_out(path: &Path) -> Out {
    let bag = Bag::open(path).unwrap();
    let mut o = Out {
        states: Vec::new(),
        messages: Vec::new(),
        knowledge: Vec::new(),
        goals: 0,
    };
    for m in bag.messages(&Filter::all()).unwrap() {
        let m = m.unwrap();
        match &*m.topic {
            "/ste_vln/status" => {
                let s: NavigatorStatus = bag.decode_typed(&m).unwrap();
                if o.states.last() != Some(&s.state) {
                    o.states.push(s.state);
                    o.messages.push(s.message);
                }
            }
            "/ste_vln/knowledge" => o.knowledge.push(bag.decode_typed(&m).unwrap()),
            "/goal_pose" => o.goals += 1,
            _ => {}
        }
    }
    o
}

const THIRSTY: &str = "I am thirsty, find the water for me";

fn forward(kg: &Path) -> Vec<String> {
    vec![
        format!("kg_file:={}", kg.display()),
        "panorama_mode:=forward".into(),
        "waypoint_timeout:=2.0".into(),
        // STOP where it is chosen: a replayed robot cannot drive a final approach (the core's
        // own test covers the approach)
        "goal_approach_standoff:=0.0".into(),
    ]
}

/// Replay over bags whose camera shows a real photograph: at the goal (another photo of the lab
/// the bathroom's events were made from, EfficientNet cosine 0.86) the baseline stops; elsewhere
/// (a corridor, cosine 0.28 to the kitchen's desk) it keeps deciding; both with fine retrieval on
/// the frames' features each decision.
#[test]
fn replay_sees_with_real_view_features_and_stops_at_the_goal() {
    let Some(_) = minilm() else { return };
    let Some(enc) = encoder() else { return };
    let dir = tempfile::tempdir().unwrap();
    let kg = real_feature_kg(dir.path(), &enc);

    // at the goal: "find the sink" points at the bathroom (demo KG); the camera sees lab_red2,
    // the bathroom's KG features come from lab_red
    let at_goal = dir.path().join("goal.mcap");
    write_run_bag_with(
        &at_goal,
        6.0,
        3.0,
        "find the sink",
        &[],
        Some(&texture("lab_red2.ppm")),
    );
    std::fs::create_dir_all(dir.path().join("a")).unwrap();
    std::fs::create_dir_all(dir.path().join("b")).unwrap();
    let out = dir.path().join("a/out.mcap");
    let (ok, log) = run_replay(&at_goal, &out, &forward(&kg));
    assert!(ok, "{log}");
    // deterministic with the view encoder too (same file name: the bag's metadata names it)
    let again = dir.path().join("b/out.mcap");
    assert!(run_replay(&at_goal, &again, &forward(&kg)).0);
    assert!(
        std::fs::read(&out).unwrap() == std::fs::read(&again).unwrap(),
        "two replays with real view features differ"
    );
    assert!(log.contains("view encoder loaded"), "{log}");
    let o = read_out(&out);
    // coarse (seeds in the bathroom), then fine with the view feature: predicted next events
    assert!(o.knowledge.len() >= 2, "{:?}", o.knowledge.len());
    assert_eq!(o.knowledge[0].seeds[0].target_room, "bathroom");
    let fine = &o.knowledge[1];
    assert!(
        !fine.predicted_events.is_empty(),
        "no fine events: {fine:?}"
    );
    assert_ne!(
        fine.augmented_instruction, o.knowledge[0].augmented_instruction,
        "fine retrieval did not change the augmentation"
    );
    assert_eq!(
        *o.states.last().unwrap(),
        NavigatorStatus::ARRIVED,
        "{:?}",
        o.messages
    );
    assert!(
        o.messages
            .iter()
            .any(|m| m.contains("policy chose STOP at step 0")),
        "{:?}",
        o.messages
    );
    assert_eq!(o.goals, 0, "stopped where it stood");

    // elsewhere: a corridor; the baseline does not stop and keeps choosing waypoints
    let away = dir.path().join("away.mcap");
    write_run_bag_with(
        &away,
        7.5,
        3.0,
        THIRSTY,
        &[],
        Some(&texture("wall_corridor2.ppm")),
    );
    let out = dir.path().join("away_out.mcap");
    let (ok, log) = run_replay(&away, &out, &forward(&kg));
    assert!(ok, "{log}");
    let o = read_out(&out);
    assert!(
        !o.states.contains(&NavigatorStatus::ARRIVED),
        "{:?}",
        o.messages
    );
    assert!(o.goals >= 2, "{} goal poses: {:?}", o.goals, o.messages);
    assert!(o.knowledge.len() >= 2 && !o.knowledge[1].predicted_events.is_empty());
}

/// A KG from another view encoder, a bad policy_dir, a policy for another encoder: refused at
/// start with both names or the path and the reason.
#[test]
fn mismatches_and_bad_policies_are_refused_at_start() {
    let Some(_) = minilm() else { return };
    let Some(enc) = encoder() else { return };
    let dir = tempfile::tempdir().unwrap();
    let kg = real_feature_kg(dir.path(), &enc);
    let input = dir.path().join("run.mcap");
    write_run_bag(&input, 1.5, 3.0, "find the sink", &[]);
    let output = dir.path().join("o.mcap");
    let refused = |extra: &[String]| {
        let (ok, log) = run_replay(&input, &output, extra);
        assert!(!ok, "started: {log}");
        log
    };
    let kg_p = format!("kg_file:={}", kg.display());

    // the KG's video features are EfficientNet's, the navigator runs DINOv2
    let e = refused(&[kg_p.clone(), "view_encoder:=dinov2-small".into()]);
    assert!(
        e.contains("efficientnet-lite0")
            && e.contains("dinov2-small")
            && e.contains(&kg.display().to_string()),
        "{e}"
    );

    // policy_dir: missing, without a manifest, with a truncated model, with a lying manifest
    let e = refused(&[kg_p.clone(), "policy_dir:=/nonexistent/policy".into()]);
    assert!(
        e.contains("/nonexistent/policy") && e.contains("no such directory"),
        "{e}"
    );
    let empty = dir.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let e = refused(&[kg_p.clone(), format!("policy_dir:={}", empty.display())]);
    assert!(
        e.contains(&empty.display().to_string()) && e.contains("manifest.json"),
        "{e}"
    );
    let models = repo_root().join("crates/policy/models");
    let truncated = dir.path().join("truncated");
    std::fs::create_dir_all(&truncated).unwrap();
    std::fs::copy(
        models.join("random_init.manifest.json"),
        truncated.join("random_init.manifest.json"),
    )
    .unwrap();
    let onnx = std::fs::read(models.join("random_init.onnx")).unwrap();
    std::fs::write(truncated.join("random_init.onnx"), &onnx[..onnx.len() / 3]).unwrap();
    let e = refused(&[kg_p.clone(), format!("policy_dir:={}", truncated.display())]);
    assert!(
        e.contains(&truncated.display().to_string()) && e.contains("sha256"),
        "{e}"
    );
    let lying = dir.path().join("lying");
    std::fs::create_dir_all(&lying).unwrap();
    let manifest = std::fs::read_to_string(models.join("random_init.manifest.json")).unwrap();
    std::fs::write(
        lying.join("random_init.manifest.json"),
        manifest.replace("\"d_model\": 128", "\"d_model\": 96"),
    )
    .unwrap();
    std::fs::write(lying.join("random_init.onnx"), &onnx).unwrap();
    let e = refused(&[kg_p.clone(), format!("policy_dir:={}", lying.display())]);
    assert!(
        e.contains(&lying.display().to_string()) && e.contains("d_model"),
        "{e}"
    );

    // the committed random_init policy takes EfficientNet features: refused without them
    let e = refused(&[
        kg_p.clone(),
        format!("policy_dir:={}", models.display()),
        "view_encoder:=none".into(),
    ]);
    assert!(
        e.contains("random_init.manifest.json")
            && e.contains("efficientnet-lite0")
            && e.contains("view_encoder: none"),
        "{e}"
    );
    // and with the demo KG, whose video features are synthetic
    let e = refused(&[
        format!("kg_file:={}", demo_kg().display()),
        format!("policy_dir:={}", models.display()),
    ]);
    assert!(e.contains("synthetic"), "{e}");
}

const MS: i64 = 1_000_000;

fn scan(wall: f64) -> ScanData {
    let n = 425;
    ScanData {
        angle_min: -1.85,
        angle_increment: 3.7 / (n - 1) as f64,
        range_min: 0.05,
        range_max: 12.0,
        ranges: (0..n)
            .map(|i| {
                let a = -1.85 + 3.7 * i as f64 / (n - 1) as f64;
                if a.cos() > 0.05 {
                    (wall / a.cos()).min(12.0) as f32
                } else {
                    12.0
                }
            })
            .collect(),
    }
}

/// Drives a core through `Navigator::handle` only (as the simulator's agent does): odometry at
/// rest, scans, colour frames of `img`, the instruction at 1 s, ticks; returns every output.
fn drive(nav: &mut Navigator, img: &Rgb, secs: f64) -> Vec<Outputs> {
    let mut log = Vec::new();
    let colour = navigator::components::RgbImage {
        width: img.0,
        height: img.1,
        data: img.2.clone(),
    };
    let t0 = 1_000 * MS;
    for k in 0..(secs * 100.0) as i64 {
        let now = t0 + k * 10 * MS;
        if k % 2 == 0 {
            log.push(nav.handle(now, Input::Odometry(Odom::default())));
        }
        if k % 10 == 0 {
            log.push(nav.handle(now, Input::Scan(scan(3.0))));
        }
        if k % 7 == 0 {
            log.push(nav.handle(
                now,
                Input::Camera(CameraFrame {
                    colour: Some(colour.clone()),
                }),
            ));
        }
        if k == 100 {
            log.push(nav.handle(now, Input::Instruction(THIRSTY.into())));
        }
        if k % 5 == 0 {
            log.push(nav.handle(now, Input::Tick));
        }
    }
    log
}

/// The committed exported policy (random weights, EfficientNet-Lite0 contract) loads through
/// `policy_dir` and its scores make the decisions of a core driven only through `handle`.
#[test]
fn exported_random_init_policy_loads_and_decides() {
    let Some(_) = minilm() else { return };
    let Some(enc) = encoder() else { return };
    let dir = tempfile::tempdir().unwrap();
    let kg: PathBuf = real_feature_kg(dir.path(), &enc);
    let p = NavigatorParams {
        kg_file: kg.display().to_string(),
        policy_dir: "crates/policy/models".into(),
        panorama_mode: navigator::params::PanoramaMode::Forward,
        waypoint_timeout: 2.0,
        ..NavigatorParams::default()
    };
    let mut nav = navigator::setup::navigator(&p).unwrap();
    let (name, baseline) = nav.policy_name();
    assert_eq!(name, "exported:random_init.onnx");
    assert!(!baseline);
    assert!(nav.message().contains("view encoder efficientnet-lite0"));
    let log = drive(&mut nav, &texture("desk2.ppm"), 4.0);
    assert!(nav.counters().decisions >= 1, "{}", nav.message());
    // the decision is the policy's: a waypoint (goal pose) or STOP, never a policy failure
    let decided = log.iter().any(|o| o.goal_pose.is_some()) || nav.state() == State::Arrived;
    assert!(decided, "{}", nav.message());
    assert_ne!(nav.state(), State::Failed, "{}", nav.message());
    // fine retrieval ran on the view feature (the knowledge after the decision has next events)
    let fine = log
        .iter()
        .filter_map(|o| o.knowledge.as_ref())
        .nth(1)
        .expect("a fine retrieval");
    assert!(!fine.predicted_events.is_empty());
}
