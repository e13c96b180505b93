//! Replay tests: the real LiDAR bags with synthetic command streams (nothing passes that the oracle
//! says collides), byte-for-byte determinism of `collision_gate replay`, and CLI errors.
//!
//! Oracle (independent of ste-gate's geometry): for every gated `/cmd_vel` in the output bag, the
//! raw returns of the latest scan (in the base frame, hits below `range_min` included) are tested
//! against the Leo footprint grown by `footprint_padding - grid_resolution/√2` (a raw point that
//! close to the footprint has its cell centre inside the padded footprint the gate checks), along
//! the trajectory the robot follows after the output: `reaction_time` at the output, then braking at
//! `max_decel` with the curvature kept, sampled every 1 ms, with winding-number point-in-polygon.
//! Checked: `collision_gate::replay::replay` and the `collision_gate replay` binary. The
//! `/collision_gate/grid` output is checked cell by cell against the scans, odometry and
//! `/tf_static` laser pose it was built from (the oracle places returns with its own arithmetic).

use std::path::{Path, PathBuf};
use std::process::Command;

use ste_msgs::geometry_msgs::{Twist, Vector3};
use ste_msgs::sensor_msgs::LaserScan;
use ste_rosbag::{Bag, BagWriter, Filter, TopicSpec, WriterOptions};

fn require() -> bool {
    std::env::var("STE_REQUIRE_ORACLES").is_ok_and(|v| v == "1")
}

fn shared_dir() -> Option<PathBuf> {
    let p = std::env::var_os("STE_SHARED_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared"));
    if p.is_dir() {
        Some(p)
    } else {
        assert!(
            !require(),
            "shared dir absent at {} (STE_REQUIRE_ORACLES=1)",
            p.display()
        );
        println!("SKIP: shared dir absent at {}", p.display());
        None
    }
}

fn mumble_bags() -> Vec<PathBuf> {
    let Some(shared) = shared_dir() else {
        return Vec::new();
    };
    let mut out = Vec::new();
    let root = shared.join("bags/real/mumble");
    let Ok(dirs) = std::fs::read_dir(&root) else {
        assert!(!require(), "no {}", root.display());
        println!("SKIP: no {}", root.display());
        return out;
    };
    for d in dirs.flatten() {
        if let Ok(files) = std::fs::read_dir(d.path().join("mcap")) {
            for f in files.flatten() {
                if f.path().extension().is_some_and(|e| e == "mcap") {
                    out.push(f.path());
                }
            }
        }
    }
    out.sort();
    out
}

fn twist(v: f64, w: f64) -> Twist {
    Twist {
        linear: Vector3 {
            x: v,
            y: 0.0,
            z: 0.0,
        },
        angular: Vector3 {
            x: 0.0,
            y: 0.0,
            z: w,
        },
    }
}

/// Copies the first `seconds` of `/scan` from `src` and adds a synthetic `/cmd_vel_nav` stream at
/// 10 Hz (forward, arcs, turns in place, reverse, over-limit values; a fixed LCG picks them).
fn synth_input(src: &Path, dst: &Path, seconds: f64) -> usize {
    let bag = Bag::open(src).expect("open real bag");
    let mut w = BagWriter::create(dst, WriterOptions::default()).expect("create");
    let scan_info = bag
        .info()
        .topics
        .iter()
        .find(|t| t.name == "/scan")
        .expect("/scan")
        .clone();
    w.add_topic(&TopicSpec {
        name: "/scan".into(),
        type_name: "sensor_msgs/msg/LaserScan".into(),
        schema: scan_info.definition.map(|d| d.text).unwrap_or_default(),
        type_hash: String::new(),
        qos: scan_info.offered_qos_profiles.clone(),
    })
    .expect("topic");
    let mut first = None;
    let mut next_cmd = 0u64;
    let mut lcg: u64 = 0x2545_f491_4f6c_dd1d;
    let mut current = (0.2, 0.0);
    let mut scans = 0;
    for m in bag.messages(&Filter::topics(["/scan"])).expect("messages") {
        let m = m.expect("message");
        let t0 = *first.get_or_insert(m.log_time_ns);
        if (m.log_time_ns - t0) as f64 * 1e-9 > seconds {
            break;
        }
        while next_cmd <= m.log_time_ns - t0 {
            if next_cmd.is_multiple_of(1_000_000_000) {
                lcg = lcg
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let menu = [
                    (0.26, 0.0),
                    (0.2, 0.3),
                    (0.2, -0.3),
                    (0.0, 0.4),
                    (0.0, -0.4),
                    (-0.2, 0.0),
                    (0.5, 0.1),
                    (0.1, 0.8),
                ];
                current = menu[(lcg >> 33) as usize % menu.len()];
            }
            w.write("/cmd_vel_nav", t0 + next_cmd, &twist(current.0, current.1))
                .expect("cmd");
            next_cmd += 100_000_000;
        }
        w.write_raw("/scan", m.log_time_ns, m.publish_time_ns, &m.data)
            .expect("scan");
        scans += 1;
    }
    w.finish().expect("finish");
    scans
}

fn inside(poly: &[(f64, f64)], x: f64, y: f64) -> bool {
    let mut wn = 0i32;
    for i in 0..poly.len() {
        let (x1, y1) = poly[i];
        let (x2, y2) = poly[(i + 1) % poly.len()];
        let l = (x2 - x1) * (y - y1) - (x - x1) * (y2 - y1);
        if y1 <= y {
            if y2 > y && l > 0.0 {
                wn += 1;
            }
        } else if y2 <= y && l < 0.0 {
            wn -= 1;
        }
    }
    wn != 0
}

/// First 1 ms sample at which a point enters `poly` while the robot runs `out` for `reaction` s and
/// then brakes at `decel` (curvature kept).
fn contact(
    poly: &[(f64, f64)],
    pts: &[(f64, f64)],
    v: f64,
    w: f64,
    reaction: f64,
    decel: f64,
) -> Option<f64> {
    let ts = (v.abs() / decel).max(w.abs() / decel);
    if ts == 0.0 {
        return None;
    }
    let reach = 0.5 + v.abs() * (reaction + ts) + 0.5 * w.abs() * (reaction + ts);
    let near: Vec<_> = pts
        .iter()
        .copied()
        .filter(|(x, y)| x.hypot(*y) < reach)
        .collect();
    let total = reaction + ts;
    let n = (total / 1e-3).ceil() as usize;
    for k in 0..=n {
        let t = (k as f64 * 1e-3).min(total);
        let tau = if t <= reaction {
            t
        } else {
            let s = t - reaction;
            reaction + s - s * s / (2.0 * ts)
        };
        let th = w * tau;
        let (px, py) = if w.abs() < 1e-12 {
            (v * tau, 0.0)
        } else {
            (v / w * th.sin(), v / w * (1.0 - th.cos()))
        };
        let (s, c) = th.sin_cos();
        for (x, y) in &near {
            let (dx, dy) = (x - px, y - py);
            if inside(poly, c * dx + s * dy, -s * dx + c * dy) {
                return Some(t);
            }
        }
    }
    None
}

fn scan_points(m: &LaserScan, laser: (f64, f64)) -> Vec<(f64, f64)> {
    m.ranges
        .iter()
        .enumerate()
        .filter_map(|(i, &r)| {
            let r = f64::from(r);
            if !r.is_finite() || r <= 0.0 || r > f64::from(m.range_max) {
                return None;
            }
            let a = f64::from(m.angle_min) + i as f64 * f64::from(m.angle_increment);
            Some((laser.0 + r * a.cos(), laser.1 + r * a.sin()))
        })
        .collect()
}

#[test]
fn replay_real_mumble_bags_nothing_passes_that_collides() {
    let bags = mumble_bags();
    if bags.is_empty() {
        return;
    }
    let p = ste_gate::GateParams::default();
    let margin = p.footprint_padding - p.grid_resolution * std::f64::consts::FRAC_1_SQRT_2;
    let (hx, hy) = (0.352 + margin, 0.27 + margin);
    let poly = [(hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)];
    let laser = (p.laser_translation[0], p.laser_translation[1]);
    let dir = tempfile::tempdir().expect("tempdir");
    let (mut moving, mut checked, mut zero_for_obstacle) = (0usize, 0usize, 0usize);
    for (i, src) in bags.iter().enumerate() {
        let input = dir.path().join(format!("in{i}.mcap"));
        let output = dir.path().join(format!("out{i}.mcap"));
        let scans = synth_input(src, &input, 15.0);
        assert!(scans > 20, "{}: only {scans} scans", src.display());
        let summary =
            collision_gate::replay::replay(&ste_node::RosArgs::default(), &input, &output)
                .expect("replay");
        println!("{}:\n{summary}", src.display());
        assert_eq!(summary.undecodable, 0);
        zero_for_obstacle += summary.obstacle_stops as usize;
        let out = Bag::open(&output).expect("open output");
        let mut latest: Option<Vec<(f64, f64)>> = None;
        let mut cache: Option<(usize, (u64, u64))> = None;
        let mut scan_no = 0usize;
        for m in out
            .messages(&Filter::topics(["/scan", "/cmd_vel"]))
            .expect("messages")
        {
            let m = m.expect("message");
            if &*m.topic == "/scan" {
                let s: LaserScan = out.decode_typed(&m).expect("scan");
                latest = Some(scan_points(&s, laser));
                scan_no += 1;
                continue;
            }
            let tw: Twist = out.decode_typed(&m).expect("twist");
            let (v, w) = (tw.linear.x, tw.angular.z);
            assert!(
                v.abs() <= 0.26 + 1e-12 && w.abs() <= 0.4 + 1e-12,
                "limits broken: {v} {w}"
            );
            if v == 0.0 && w == 0.0 {
                continue;
            }
            let key = (scan_no, (v.to_bits(), w.to_bits()));
            if cache == Some(key) {
                continue;
            }
            cache = Some(key);
            let pts = latest.as_ref().expect("no motion before the first scan");
            moving += 1;
            checked += 1;
            let hit = contact(&poly, pts, v, w, p.reaction_time, 0.2);
            assert!(
                hit.is_none(),
                "{}: output ({v}, {w}) at {} collides at {hit:?}",
                src.display(),
                m.log_time_ns
            );
        }
    }
    println!("checked {checked} distinct moving outputs, {zero_for_obstacle} obstacle stops");
    assert!(
        moving > 50,
        "too few moving outputs ({moving}): the test would be vacuous"
    );
    assert!(
        zero_for_obstacle > 0,
        "no obstacle stop in real scenes: the test would be vacuous"
    );
}

fn small_input(dir: &Path) -> Option<PathBuf> {
    let src = mumble_bags().into_iter().next()?;
    let input = dir.join("in.mcap");
    synth_input(&src, &input, 5.0);
    Some(input)
}

#[test]
fn replay_binary_is_deterministic_and_prints_a_summary() {
    let dir = tempfile::tempdir().expect("tempdir");
    let Some(input) = small_input(dir.path()) else {
        return;
    };
    let params = dir.path().join("p.yaml");
    std::fs::write(&params, include_str!("../../../params/leo.yaml")).expect("params");
    let mut outputs = Vec::new();
    for k in 0..2 {
        // Same file name in two directories: the rosbag2 metadata record names the file.
        let run_dir = dir.path().join(format!("run{k}"));
        std::fs::create_dir_all(&run_dir).expect("mkdir");
        let out = run_dir.join("out.mcap");
        let run = Command::new(env!("CARGO_BIN_EXE_collision_gate"))
            .args(["replay", "--input"])
            .arg(&input)
            .arg("--output")
            .arg(&out)
            .arg("--params-file")
            .arg(&params)
            .output()
            .expect("run");
        let stdout = String::from_utf8_lossy(&run.stdout);
        assert!(
            run.status.success(),
            "{stdout}{}",
            String::from_utf8_lossy(&run.stderr)
        );
        assert!(
            stdout.contains("collision_gate replay ->") && stdout.contains("/cmd_vel"),
            "{stdout}"
        );
        outputs.push(std::fs::read(&out).expect("read"));
    }
    assert_eq!(outputs[0], outputs[1], "two replays differ");
    let bag = Bag::open(dir.path().join("run0/out.mcap")).expect("open");
    let names: Vec<_> = bag.info().topics.iter().map(|t| t.name.clone()).collect();
    for t in ["/scan", "/cmd_vel_nav", "/cmd_vel", "/collision_gate/state"] {
        assert!(names.iter().any(|n| n == t), "{t} missing from {names:?}");
    }
}

#[test]
fn replay_binary_rejects_bad_params_and_inputs() {
    let dir = tempfile::tempdir().expect("tempdir");
    let params = dir.path().join("bad.yaml");
    std::fs::write(
        &params,
        "collision_gate:\n  ros__parameters:\n    footprint: [0.0, 0.0, 1.0, 0.0, 2.0, 0.0]\n",
    )
    .expect("write");
    let run = Command::new(env!("CARGO_BIN_EXE_collision_gate"))
        .args(["replay", "--input", "nope.mcap", "--output"])
        .arg(dir.path().join("o.mcap"))
        .arg("--params-file")
        .arg(&params)
        .output()
        .expect("run");
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success());
    assert!(err.contains("collision_gate.footprint"), "{err}");
    let run = Command::new(env!("CARGO_BIN_EXE_collision_gate"))
        .args(["replay", "--input"])
        .arg(dir.path().join("missing.mcap"))
        .arg("--output")
        .arg(dir.path().join("o.mcap"))
        .output()
        .expect("run");
    assert!(!run.status.success());
    assert!(String::from_utf8_lossy(&run.stderr).contains("missing.mcap"));
}

fn run_replay(input: &Path, output: &Path, extra: &[&str]) -> std::process::Output {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    Command::new(env!("CARGO_BIN_EXE_collision_gate"))
        .args(["replay", "--input"])
        .arg(input)
        .arg("--output")
        .arg(output)
        .arg("--params-file")
        .arg(root.join("params/leo.yaml"))
        .args(extra)
        .output()
        .expect("run")
}

/// [`run_replay`] that must succeed (its stderr is the failure message).
fn replay_ok(input: &Path, output: &Path, extra: &[&str]) {
    let run = run_replay(input, output, extra);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
}

/// `collision_gate replay ... --ros-args -p k:=v -r from:=to` reads parameters as the live node
/// does: `-p` overrides the params file, `-r` renames the topic parameters, a bad value is named,
/// and an empty `--ros-args` changes nothing (same bytes). On the bundled office bag.
#[test]
fn replay_binary_takes_ros_args_like_the_live_node() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let input = root.join("bags/office/office.mcap");
    let dir = tempfile::tempdir().expect("tempdir");
    // -p: a lower speed limit is applied to every gated command, and reached.
    let out = dir.path().join("slow.mcap");
    replay_ok(
        &input,
        &out,
        &["--ros-args", "-p", "max_velocity:=[0.1, 0.0, 0.4]"],
    );
    let bag = Bag::open(&out).expect("open");
    let mut at_limit = 0;
    for m in bag
        .messages(&Filter::topics(["/cmd_vel"]))
        .expect("messages")
    {
        let tw: Twist = bag.decode_typed(&m.expect("message")).expect("twist");
        assert!(
            tw.linear.x <= 0.1 + 1e-12,
            "-p max_velocity ignored: {tw:?}"
        );
        at_limit += usize::from((tw.linear.x - 0.1).abs() < 1e-12);
    }
    assert!(
        at_limit > 10,
        "the 0.1 m/s limit is never reached ({at_limit})"
    );

    // A replay that must fail: its stderr.
    let failing = |extra: &[&str]| {
        let run = run_replay(&input, &dir.path().join("fail.mcap"), extra);
        assert!(!run.status.success(), "{extra:?} succeeded");
        String::from_utf8_lossy(&run.stderr).into_owned()
    };
    // -r: the scan topic parameter is renamed; this bag has no such topic, and the error says so.
    let err = failing(&["--ros-args", "-r", "scan:=/base_scan"]);
    assert!(err.contains("`/base_scan` (scan_topic)"), "{err}");
    // A bad -p value is named with its origin.
    let err = failing(&["--ros-args", "-p", "footprint_padding:=-1.0"]);
    assert!(
        err.contains("footprint_padding") && err.contains("-p"),
        "{err}"
    );

    // Nothing after --ros-args: the same bytes as without it (same file name, two directories).
    let mut outputs = Vec::new();
    for (k, extra) in [&[][..], &["--ros-args"][..]].into_iter().enumerate() {
        let run_dir = dir.path().join(format!("same{k}"));
        std::fs::create_dir_all(&run_dir).expect("mkdir");
        let out = run_dir.join("out.mcap");
        replay_ok(&input, &out, extra);
        outputs.push(std::fs::read(&out).expect("read"));
    }
    assert_eq!(
        outputs[0], outputs[1],
        "an empty --ros-args changed the output"
    );
}

/// 2-D pose `(x, y, yaw)`; the oracle's own arithmetic, not ste-gate's.
type P2 = (f64, f64, f64);

fn compose(a: P2, b: P2) -> P2 {
    let (s, c) = a.2.sin_cos();
    (a.0 + c * b.0 - s * b.1, a.1 + s * b.0 + c * b.1, a.2 + b.2)
}

fn quat_yaw(q: &ste_msgs::geometry_msgs::Quaternion) -> f64 {
    (2.0 * (q.w * q.z + q.x * q.y)).atan2(1.0 - 2.0 * (q.y * q.y + q.z * q.z))
}

/// The laser's pose in `base_footprint` from a bag's `/tf_static` (chain of parents).
fn laser_from_tf(tf: &ste_msgs::tf2_msgs::TFMessage) -> P2 {
    let mut pose = (0.0, 0.0, 0.0);
    let mut frame = "laser_frame".to_string();
    while frame != "base_footprint" {
        let t = tf
            .transforms
            .iter()
            .find(|t| t.child_frame_id == frame)
            .unwrap_or_else(|| panic!("no parent of {frame} in /tf_static"));
        let tr = &t.transform;
        pose = compose(
            (tr.translation.x, tr.translation.y, quat_yaw(&tr.rotation)),
            pose,
        );
        frame = t.header.frame_id.clone();
    }
    pose
}

/// How well one `/collision_gate/grid` message agrees with one scan: the fraction of the scan's
/// in-window returns whose cell is occupied, and of the beams' midpoints whose cell is free.
fn grid_agreement(
    g: &ste_msgs::nav_msgs::OccupancyGrid,
    scan: &LaserScan,
    robot: P2,
    laser: P2,
) -> (f64, f64, usize) {
    let res = f64::from(g.info.resolution);
    let (ox, oy) = (g.info.origin.position.x, g.info.origin.position.y);
    let w = g.info.width as i64;
    let h = g.info.height as i64;
    let cell = |x: f64, y: f64| -> Option<usize> {
        let (i, j) = (
            ((x - ox) / res).floor() as i64,
            ((y - oy) / res).floor() as i64,
        );
        (0..w)
            .contains(&i)
            .then_some(())
            .and((0..h).contains(&j).then_some(()))
            .map(|()| (j * w + i) as usize)
    };
    let sensor = compose(robot, laser);
    let at = |a: f64, r: f64| compose(sensor, (r * a.cos(), r * a.sin(), 0.0));
    let mut hit_cells = std::collections::HashSet::new();
    let (mut hits, mut occupied) = (0usize, 0usize);
    let returns = || {
        scan.ranges.iter().enumerate().filter_map(|(k, &r)| {
            let r = f64::from(r);
            let ok =
                r.is_finite() && r >= f64::from(scan.range_min) && r < f64::from(scan.range_max);
            ok.then(|| {
                (
                    f64::from(scan.angle_min) + k as f64 * f64::from(scan.angle_increment),
                    r,
                )
            })
        })
    };
    for (a, r) in returns() {
        let p = at(a, r);
        if let Some(c) = cell(p.0, p.1) {
            hits += 1;
            occupied += usize::from(g.data[c] == 100);
            hit_cells.insert(c);
        }
    }
    let (mut mids, mut free) = (0usize, 0usize);
    for (a, r) in returns() {
        let p = at(a, 0.5 * r);
        if let Some(c) = cell(p.0, p.1)
            && r > 0.4
            && !hit_cells.contains(&c)
        {
            mids += 1;
            free += usize::from(g.data[c] == 0);
        }
    }
    (
        occupied as f64 / hits.max(1) as f64,
        free as f64 / mids.max(1) as f64,
        hits,
    )
}

/// Checks every grid of a replay output against the scans, odometry and laser pose it came from;
/// returns the number of grids and the occupied cells of each.
fn check_grids(out: &Path, laser: P2) -> Vec<Vec<usize>> {
    use ste_msgs::nav_msgs::{OccupancyGrid, Odometry};
    let bag = Bag::open(out).expect("open output");
    let mut odom: Option<P2> = None;
    // (log time, scan, robot pose when it came) of the two latest scans
    let mut scans: Vec<(u64, LaserScan, P2)> = Vec::new();
    let mut grids = Vec::new();
    let mut total_hits = 0;
    for m in bag
        .messages(&Filter::topics(["/scan", "/odom", "/collision_gate/grid"]))
        .expect("messages")
    {
        let m = m.expect("message");
        match &*m.topic {
            "/odom" => {
                let o: Odometry = bag.decode_typed(&m).expect("odom");
                let p = &o.pose.pose;
                odom = Some((p.position.x, p.position.y, quat_yaw(&p.orientation)));
            }
            "/scan" => {
                let s: LaserScan = bag.decode_typed(&m).expect("scan");
                scans.push((m.log_time_ns, s, odom.unwrap_or((0.0, 0.0, 0.0))));
                if scans.len() > 2 {
                    scans.remove(0);
                }
            }
            _ => {
                let g: OccupancyGrid = bag.decode_typed(&m).expect("grid");
                assert_eq!(g.header.frame_id, "odom");
                assert_eq!((g.info.width, g.info.height), (120, 120), "6 m at 5 cm");
                assert!((f64::from(g.info.resolution) - 0.05).abs() < 1e-6);
                assert_eq!(g.data.len(), 120 * 120);
                assert!(g.data.iter().all(|&v| matches!(v, -1 | 0 | 100)));
                let Some(last) = scans.last() else { continue };
                // The window is centred on the robot (within a cell).
                let (ox, oy) = (g.info.origin.position.x, g.info.origin.position.y);
                assert!(
                    (ox + 3.0 - last.2.0).abs() <= 0.05 + 1e-9
                        && (oy + 3.0 - last.2.1).abs() <= 0.05 + 1e-9,
                    "grid origin ({ox}, {oy}) not around the robot {:?}",
                    last.2
                );
                // A scan logged at the grid's own instant may come after it: the better of the
                // two latest scans is the one the grid was built from.
                let best = scans
                    .iter()
                    .map(|(_, s, robot)| grid_agreement(&g, s, *robot, laser))
                    .max_by(|a, b| (a.0 + a.1).total_cmp(&(b.0 + b.1)))
                    .expect("a scan");
                total_hits += best.2;
                assert!(
                    best.0 >= 0.99 && best.1 >= 0.98,
                    "grid at {} disagrees with its scan: occupied {:.3} of returns, free {:.3} of midpoints",
                    m.log_time_ns,
                    best.0,
                    best.1
                );
                assert!(g.data.contains(&-1), "no unknown cell: nothing is unseen?");
                grids.push(
                    g.data
                        .iter()
                        .enumerate()
                        .filter(|(_, v)| **v == 100)
                        .map(|(k, _)| k)
                        .collect(),
                );
            }
        }
    }
    assert!(total_hits > 3000, "too few returns checked: {total_hits}");
    grids
}

/// Copies `src` with its `/tf_static` laser transform turned by `yaw` (a laser mounted facing
/// another way).
fn with_laser_turned(src: &Path, dst: &Path, yaw: f64) {
    use ste_msgs::tf2_msgs::TFMessage;
    let bag = Bag::open(src).expect("open");
    let mut w = BagWriter::create(dst, WriterOptions::default()).expect("create");
    for t in &bag.info().topics {
        w.add_topic(&TopicSpec {
            name: t.name.clone(),
            type_name: t.type_name.clone(),
            schema: t
                .definition
                .as_ref()
                .map(|d| d.text.clone())
                .unwrap_or_default(),
            type_hash: t.type_description_hash.clone().unwrap_or_default(),
            qos: t.offered_qos_profiles.clone(),
        })
        .expect("topic");
    }
    for m in bag.messages(&Filter::all()).expect("messages") {
        let m = m.expect("message");
        if &*m.topic == "/tf_static" {
            let mut tf: TFMessage = bag.decode_typed(&m).expect("tf");
            for t in &mut tf.transforms {
                if t.child_frame_id == "laser_frame" {
                    let q = &mut t.transform.rotation;
                    (q.x, q.y, q.z, q.w) = (0.0, 0.0, (yaw / 2.0).sin(), (yaw / 2.0).cos());
                }
            }
            w.write("/tf_static", m.log_time_ns, &tf).expect("tf");
        } else {
            w.write_raw(&m.topic, m.log_time_ns, m.publish_time_ns, &m.data)
                .expect("copy");
        }
    }
    w.finish().expect("finish");
}

/// `/collision_gate/grid` in the replay output: an OccupancyGrid in `odom` every
/// `grid_publish_period`, 6 m × 6 m at 5 cm around the robot, whose occupied and free cells are
/// where the latest scan's returns and beams put them (placed with odometry and the laser pose).
/// The laser pose comes from `/tf_static` when the bag has it: a laser turned by 90° there gives
/// a grid that agrees with the turned pose, unless `use_tf_static:=false`.
#[test]
fn replay_grid_is_built_from_scans_odometry_and_tf_static() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let input = root.join("bags/office/office.mcap");
    let dir = tempfile::tempdir().expect("tempdir");
    let tf: ste_msgs::tf2_msgs::TFMessage = {
        let bag = Bag::open(&input).expect("open");
        let m = bag
            .messages(&Filter::topics(["/tf_static"]))
            .expect("messages")
            .next()
            .expect("a /tf_static message")
            .expect("message");
        bag.decode_typed(&m).expect("tf")
    };
    let mounted = laser_from_tf(&tf);
    assert!((mounted.0 - 0.285).abs() < 1e-9 && mounted.2.abs() < 1e-9);

    let out = dir.path().join("out.mcap");
    replay_ok(&input, &out, &[]);
    let grid_qos = Bag::open(&out)
        .expect("open")
        .info()
        .topics
        .iter()
        .find(|t| t.name == "/collision_gate/grid")
        .map(|t| t.offered_qos_profiles.clone())
        .expect("grid topic");
    assert!(
        grid_qos.iter().all(|q| q.durability == "transient_local"),
        "the grid is recorded with the live node's latched QoS: {grid_qos:?}"
    );
    let straight = check_grids(&out, mounted);
    // 30 s of bag, one grid a second (the first tick's grid comes before any scan).
    assert!(
        (29..=31).contains(&straight.len()),
        "{} grids",
        straight.len()
    );

    let turned_in = dir.path().join("turned.mcap");
    let turn = std::f64::consts::FRAC_PI_2;
    with_laser_turned(&input, &turned_in, turn);
    let out = dir.path().join("out_turned.mcap");
    replay_ok(&turned_in, &out, &[]);
    let turned = check_grids(&out, (mounted.0, mounted.1, turn));
    let differ = straight.iter().zip(&turned).filter(|(a, b)| a != b).count();
    assert!(
        differ * 2 > straight.len(),
        "the /tf_static laser yaw changed no grid"
    );

    let out = dir.path().join("out_param.mcap");
    replay_ok(
        &turned_in,
        &out,
        &["--ros-args", "-p", "use_tf_static:=false"],
    );
    let from_params = check_grids(&out, mounted);
    assert_eq!(
        from_params, straight,
        "use_tf_static:=false still read /tf_static"
    );
}

/// `autostart:=false` is applied in replay as live: with no lifecycle manager the gate stays
/// unconfigured, so every command of the office bag (which drives at up to 0.26 m/s) comes out
/// zero, each state saying `inactive`; with the default every command is decided as usual.
#[test]
fn replay_applies_autostart_false_as_an_unconfigured_gate() {
    use ste_msgs::ste_vln_msgs::GateState;
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let input = root.join("bags/office/office.mcap");
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("unconfigured.mcap");
    replay_ok(&input, &out, &["--ros-args", "-p", "autostart:=false"]);
    let bag = Bag::open(&out).expect("open");
    let mut n = 0;
    for m in bag
        .messages(&Filter::topics(["/cmd_vel"]))
        .expect("messages")
    {
        let tw: Twist = bag.decode_typed(&m.expect("message")).expect("twist");
        assert_eq!(
            (tw.linear.x, tw.angular.z),
            (0.0, 0.0),
            "passed while inactive"
        );
        n += 1;
    }
    assert!(n > 100, "{n} outputs");
    let reasons: Vec<String> = bag
        .messages(&Filter::topics(["/collision_gate/state"]))
        .expect("messages")
        .map(|m| {
            let s: GateState = bag.decode_typed(&m.expect("message")).expect("state");
            s.reason
        })
        .collect();
    // every decision says inactive; the last is the replay's shutdown (which comes first)
    let (last, rest) = reasons.split_last().expect("states");
    assert!(last.starts_with("shutdown"), "last reason `{last}`");
    for r in rest {
        assert!(r.starts_with("inactive"), "reason `{r}`");
    }
    let active = dir.path().join("active.mcap");
    replay_ok(&input, &active, &[]);
    let bag = Bag::open(&active).expect("open");
    let moving = bag
        .messages(&Filter::topics(["/cmd_vel"]))
        .expect("messages")
        .filter(|m| {
            let tw: Twist = bag
                .decode_typed(m.as_ref().expect("message"))
                .expect("twist");
            tw.linear.x > 0.0
        })
        .count();
    assert!(
        moving > 10,
        "the default gate passes the bag's commands ({moving})"
    );
}
