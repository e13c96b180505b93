//! Live and replay are one gate: the office bag (`bags/office/office.mcap`) played over DDS by
//! `bag play --clock` into the live `collision_gate --ros-args --params-file params/leo.yaml -p
//! use_sim_time:=true`, in one private network namespace, with an independent recorder of
//! `/collision_gate/state` (Cyclone DDS, typed from `GateState.msg`:
//! `tests/oracles/node_gate_live_vs_replay.py`), decides every `/cmd_vel_nav` command with the
//! same action and reason as `collision_gate replay` of the same bag.
//!
//! Matching: the state answering a command is the first state at its stamp whose `cmd_vel_in`
//! age (in `source_names`/`source_ages`) is 0 (the command arrived at the state's own `now`; a
//! tick or scan handled later at the same `now` also reports age 0, earlier ones report the
//! command's age). The k-th such state, live and in replay, answers the bag's k-th command: its
//! `cmd_vel_in` must be that command's velocity; replay's stamp is the log time, live's the sim
//! clock when the gate handled it (printed: how far from the log time).
//!
//! Why it holds although DDS keeps no order across topics: under `use_sim_time` the live driver
//! times each input by the `/clock` sample its publisher sent before it (the DDS source
//! timestamps of both; `ste_node::time::ClockHistory`) and handles inputs and ticks in that order
//! after a 20 ms window (`ste_node::driver::SIM_REORDER_WINDOW_NS`). Before that, 14–34 of 451
//! commands differed: a reliable `/cmd_vel_nav` sample could reach the gate after the best-effort
//! `/odom` published 1 ms after it, and the player's depth-1 `/clock` writer lost samples written
//! back to back. In the runs here every command was then handled live at exactly its log time.
//!
//! Needs the `bag` binary next to `collision_gate` (`cargo build -p bag`; `cargo test
//! --workspace` builds it) or at `STE_BAG_BIN`, the oracle venv (`STE_PYTHON`, default
//! `.venv/bin/python`, with `cyclonedds`) and `unshare -n`; without them the test prints SKIP,
//! and fails under `STE_REQUIRE_ORACLES=1`.

use std::path::{Path, PathBuf};
use std::process::Command;

use ste_msgs::geometry_msgs::Twist;
use ste_msgs::ste_vln_msgs::GateState;
use ste_rosbag::{Bag, Filter};

/// Bag rate of the live run (1: the bag's 30 s take 30 s).
const RATE: &str = "1";
/// Periodic `/clock` rate of the player, Hz (it also publishes each message's log time on
/// `/clock` just before the message: `--clock-topics-all`).
const CLOCK_HZ: &str = "100";

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn skip(why: &str) {
    assert!(
        std::env::var("STE_REQUIRE_ORACLES").map_or(true, |v| v != "1"),
        "{why} (STE_REQUIRE_ORACLES=1, so this fails)"
    );
    println!("SKIP: {why}");
}

fn gate() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_collision_gate"))
}

/// The `bag` tool: `STE_BAG_BIN`, else beside this package's binaries (the same target dir).
fn bag_binary() -> Option<PathBuf> {
    let p = std::env::var_os("STE_BAG_BIN")
        .map(PathBuf::from)
        .unwrap_or_else(|| gate().with_file_name("bag"));
    if p.is_file() {
        Some(p)
    } else {
        skip(&format!(
            "no bag binary at {} (cargo build -p bag, or set STE_BAG_BIN)",
            p.display()
        ));
        None
    }
}

/// A decision as the test compares it.
#[derive(Debug, Clone, PartialEq)]
struct Decision {
    /// `header.stamp`, ns.
    stamp: i64,
    /// `GateState.action`.
    action: u8,
    /// Reason code: the reason up to its first `:`, `clear` when empty.
    reason: String,
    /// `cmd_vel_in` (linear.x, angular.z).
    cmd: (f64, f64),
}

fn reason_code(r: &str) -> String {
    if r.is_empty() {
        "clear".into()
    } else {
        r.split(':').next().unwrap_or_default().to_string()
    }
}

fn cmd_age(s: &GateState) -> f64 {
    s.source_names
        .iter()
        .zip(&s.source_ages)
        .find(|(n, _)| *n == "cmd_vel_in")
        .map_or(f64::INFINITY, |(_, a)| *a)
}

/// The bag's `/cmd_vel_nav` commands: (log time, linear.x, angular.z).
fn bag_commands(bag: &Path) -> Vec<(i64, f64, f64)> {
    let b = Bag::open(bag).expect("open the office bag");
    b.messages(&Filter::topics(["/cmd_vel_nav"]))
        .expect("messages")
        .map(|m| {
            let m = m.expect("message");
            let t: Twist = b.decode_typed(&m).expect("twist");
            (m.log_time_ns as i64, t.linear.x, t.angular.z)
        })
        .collect()
}

/// `collision_gate replay` of `bag`: the states answering a command.
fn replay_decisions(bag: &Path, out: &Path) -> Vec<Decision> {
    let run = Command::new(gate())
        .args(["replay", "--input"])
        .arg(bag)
        .arg("--output")
        .arg(out)
        .arg("--params-file")
        .arg(root().join("params/leo.yaml"))
        .args(["--ros-args", "-p", "navigator_intent_service:=''"])
        .output()
        .expect("run collision_gate replay");
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let b = Bag::open(out).expect("open the replay output");
    let states: Vec<(Decision, f64)> = b
        .messages(&Filter::topics(["/collision_gate/state"]))
        .expect("messages")
        .map(|m| {
            let s: GateState = b.decode_typed(&m.expect("message")).expect("state");
            (
                Decision {
                    stamp: i64::from(s.header.stamp.sec) * 1_000_000_000
                        + i64::from(s.header.stamp.nanosec),
                    action: s.action,
                    reason: reason_code(&s.reason),
                    cmd: (s.cmd_vel_in.linear.x, s.cmd_vel_in.angular.z),
                },
                cmd_age(&s),
            )
        })
        .collect();
    answers(&states)
}

/// The states answering a command: the first one at each stamp with `cmd_vel_in` age 0.
fn answers(states: &[(Decision, f64)]) -> Vec<Decision> {
    let mut seen = std::collections::BTreeSet::new();
    states
        .iter()
        .filter(|(d, age)| *age == 0.0 && seen.insert(d.stamp))
        .map(|(d, _)| d.clone())
        .collect()
}

/// The live run: every state line the recorder printed, and its `PLAY` summary.
fn live_states(bag_bin: &Path, bag: &Path) -> Option<(Vec<(Decision, f64)>, String)> {
    let netns = Command::new("unshare")
        .args(["-n", "true"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !netns {
        skip("cannot create a network namespace (unshare -n)");
        return None;
    }
    let py = std::env::var_os("STE_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join(".venv/bin/python"));
    let has_cyclone = Command::new(&py)
        .args(["-c", "import cyclonedds"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !has_cyclone {
        skip("cyclonedds not importable from the oracle venv");
        return None;
    }
    let o = Command::new("unshare")
        .args([
            "-n",
            "sh",
            "-c",
            "ip link set lo up; ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo; exec \"$@\"",
            "sh",
        ])
        .arg(&py)
        .arg(root().join("tests/oracles/node_gate_live_vs_replay.py"))
        .arg(gate())
        .arg(root().join("params/leo.yaml"))
        .arg(bag_bin)
        .arg(bag)
        .args([RATE, CLOCK_HZ])
        .env_remove("ROS_DOMAIN_ID")
        .output()
        .expect("run unshare");
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "{out}\n--- stderr ---\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let mut states = Vec::new();
    let mut play = String::new();
    for line in out.lines() {
        if let Some(rest) = line.strip_prefix("PLAY ") {
            play = rest.to_string();
        }
        let Some(rest) = line.strip_prefix("STATE ") else {
            continue;
        };
        let f: Vec<&str> = rest.split_whitespace().collect();
        assert_eq!(f.len(), 6, "state line `{line}`");
        let num = |s: &str| {
            s.parse::<f64>()
                .unwrap_or_else(|_| panic!("`{s}` in `{line}`"))
        };
        states.push((
            Decision {
                stamp: f[0].parse().expect("stamp"),
                action: f[1].parse().expect("action"),
                reason: f[2].to_string(),
                cmd: (num(f[3]), num(f[4])),
            },
            num(f[5]),
        ));
    }
    Some((states, play))
}

#[test]
fn live_gate_on_the_played_office_bag_decides_every_command_as_replay() {
    let Some(bag_bin) = bag_binary() else {
        return;
    };
    let bag = root().join("bags/office/office.mcap");
    let commands = bag_commands(&bag);
    let dir = tempfile::tempdir().expect("tempdir");
    let replay = replay_decisions(&bag, &dir.path().join("office_gated.mcap"));
    assert_eq!(
        replay.len(),
        commands.len(),
        "replay: one state per command"
    );
    let Some((states, play)) = live_states(&bag_bin, &bag) else {
        return;
    };
    println!("bag play: {play}");
    let live = answers(&states);
    assert_eq!(
        live.len(),
        commands.len(),
        "live: {} states answer a command (first with cmd_vel_in age 0 at its stamp) of {} states; the bag has {} commands",
        live.len(),
        states.len(),
        commands.len()
    );
    let mut mismatches = Vec::new();
    let (mut max_lag, mut exact) = (0i64, 0usize);
    for (k, ((t, v, w), (r, l))) in commands.iter().zip(replay.iter().zip(&live)).enumerate() {
        assert_eq!(r.cmd, (*v, *w), "replay state {k} answers another command");
        assert_eq!(l.cmd, (*v, *w), "live state {k} answers another command");
        assert_eq!(r.stamp, *t, "replay decides at the log time");
        // live: the sim clock when the command was handled, from just before its log time
        let lag = t - l.stamp;
        max_lag = max_lag.max(lag.abs());
        exact += usize::from(lag == 0);
        if (r.action, &r.reason) != (l.action, &l.reason) {
            mismatches.push(format!(
                "command {k} at {:.4} s ({v}, {w}): replay {} `{}`, live {} `{}` (live clock {:.4} s)",
                (t - commands[0].0) as f64 * 1e-9,
                r.action,
                r.reason,
                l.action,
                l.reason,
                (l.stamp - commands[0].0) as f64 * 1e-9,
            ));
        }
    }
    let mut tally = std::collections::BTreeMap::<(u8, &str), usize>::new();
    for d in &replay {
        *tally.entry((d.action, d.reason.as_str())).or_default() += 1;
    }
    println!(
        "{} commands; replay decisions (action, reason): {tally:?}; live: {exact} handled at their log time, the others at most {:.3} ms from it",
        commands.len(),
        max_lag as f64 * 1e-6
    );
    assert!(
        mismatches.is_empty(),
        "{} of {} commands decided differently:\n{}",
        mismatches.len(),
        commands.len(),
        mismatches.join("\n")
    );
}
