//! `launch/ste_vln.launch.xml` checked without `ros2 launch` (not installable here): every
//! argument used is declared, every executable is a `[[bin]]` of the workspace, the parameter
//! file exists and has a section per node, every remap renames a topic the node's parameters
//! name; the command lines launch_ros would build equal `scripts/ste-vln-up --dry-run`'s; and
//! the built `collision_gate` accepts those exact arguments (its bag replay parses the same
//! `--ros-args` as the live node, without DDS). Also: the Foxglove layout and the RViz config
//! show the stack's topics.

mod support;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

const REQUIRED_TOPICS: [&str; 7] = [
    "/camera/camera/color/image_raw",
    "/scan",
    "/collision_gate/grid",
    "/goal_pose",
    "/ste_vln/markers",
    "/ste_vln/status",
    "/ste_vln/knowledge",
];

fn root() -> PathBuf {
    support::repo_root().canonicalize().unwrap()
}

/// Every `[[bin]]` name of the workspace's packages.
fn workspace_bins() -> Vec<String> {
    let mut bins = Vec::new();
    for dir in ["nodes", "crates"] {
        for e in std::fs::read_dir(root().join(dir)).unwrap() {
            let toml = e.unwrap().path().join("Cargo.toml");
            let Ok(text) = std::fs::read_to_string(&toml) else {
                continue;
            };
            let mut in_bin = false;
            for line in text.lines() {
                let l = line.trim();
                if l.starts_with('[') {
                    in_bin = l == "[[bin]]";
                } else if in_bin && let Some(v) = l.strip_prefix("name") {
                    let v = v.trim().trim_start_matches('=').trim().trim_matches('"');
                    bins.push(v.to_string());
                }
            }
        }
    }
    bins
}

/// A `<node>` with its substitutions resolved.
#[derive(Debug)]
struct LaunchNode {
    exec: String,
    name: String,
    namespace: String,
    ros_args: Vec<String>,
    params_files: Vec<PathBuf>,
    params: Vec<(String, String)>,
    remaps: Vec<(String, String)>,
    enabled: bool,
}

struct Launch {
    args: BTreeMap<String, String>,
    nodes: Vec<LaunchNode>,
}

fn substitute(s: &str, args: &BTreeMap<String, String>, dir: &Path) -> String {
    let mut out = String::new();
    let mut rest = s;
    while let Some(i) = rest.find("$(") {
        out.push_str(&rest[..i]);
        let j = rest[i..].find(')').expect("unclosed $(") + i;
        let inner = &rest[i + 2..j];
        let mut parts = inner.split_whitespace();
        match (parts.next(), parts.next()) {
            (Some("var"), Some(name)) => out.push_str(
                args.get(name)
                    .unwrap_or_else(|| panic!("$(var {name}) used but no <arg name=\"{name}\">")),
            ),
            (Some("dirname"), None) => out.push_str(&dir.display().to_string()),
            _ => panic!("substitution $({inner}) is not one this test knows"),
        }
        rest = &rest[j + 1..];
    }
    out.push_str(rest);
    out
}

fn parse_launch(path: &Path, overrides: &[(&str, &str)]) -> Launch {
    let text = std::fs::read_to_string(path).unwrap();
    let doc = roxmltree::Document::parse(&text).expect("the launch file is well-formed XML");
    let launch = doc.root_element();
    assert_eq!(launch.tag_name().name(), "launch");
    let dir = path.parent().unwrap().to_path_buf();
    let mut args = BTreeMap::new();
    for a in launch.children().filter(|n| n.has_tag_name("arg")) {
        let name = a.attribute("name").expect("<arg> has a name");
        assert!(
            a.attribute("description").is_some(),
            "<arg {name}> has a description (shown by ros2 launch --show-args)"
        );
        let default = a.attribute("default").expect("every <arg> has a default");
        args.insert(name.to_string(), default.to_string());
    }
    for (k, v) in overrides {
        assert!(
            args.contains_key(*k),
            "override of an undeclared argument {k}"
        );
        args.insert(k.to_string(), v.to_string());
    }
    // Defaults may use substitutions too (params_file uses $(dirname)).
    let resolved: BTreeMap<String, String> = args
        .iter()
        .map(|(k, v)| (k.clone(), substitute(v, &args, &dir)))
        .collect();
    let mut nodes = Vec::new();
    for n in launch.children().filter(|n| n.is_element()) {
        match n.tag_name().name() {
            "arg" => continue,
            "node" => {}
            other => panic!("unexpected element <{other}> in the launch file"),
        }
        let sub = |s: &str| substitute(s, &resolved, &dir);
        assert_eq!(n.attribute("pkg"), Some("ste_vln"), "<node pkg>");
        let enabled = match n.attribute("if").map(sub).as_deref() {
            None | Some("true") => true,
            Some("false") => false,
            Some(v) => panic!("if=\"{v}\": not a boolean"),
        };
        let mut node = LaunchNode {
            exec: n.attribute("exec").expect("<node exec>").to_string(),
            name: n.attribute("name").expect("<node name>").to_string(),
            namespace: sub(n.attribute("namespace").unwrap_or("")),
            ros_args: sub(n.attribute("ros_args").unwrap_or(""))
                .split_whitespace()
                .map(String::from)
                .collect(),
            params_files: Vec::new(),
            params: Vec::new(),
            remaps: Vec::new(),
            enabled,
        };
        for c in n.children().filter(|c| c.is_element()) {
            match c.tag_name().name() {
                "param" => match (
                    c.attribute("from"),
                    c.attribute("name"),
                    c.attribute("value"),
                ) {
                    (Some(f), None, None) => node.params_files.push(PathBuf::from(sub(f))),
                    (None, Some(k), Some(v)) => node.params.push((k.into(), sub(v))),
                    _ => panic!("<param> needs from= or name= and value="),
                },
                "remap" => node.remaps.push((
                    sub(c.attribute("from").expect("remap from")),
                    sub(c.attribute("to").expect("remap to")),
                )),
                other => panic!("unexpected <{other}> in <node {}>", node.name),
            }
        }
        nodes.push(node);
    }
    Launch {
        args: resolved,
        nodes,
    }
}

/// The command line launch_ros builds for a node (params files in order, then single params,
/// then remaps), with the executable named by `exec`.
fn command_line(n: &LaunchNode) -> Vec<String> {
    let mut v = vec![n.exec.clone(), "--ros-args".into()];
    v.extend(n.ros_args.iter().cloned());
    v.extend(["-r".into(), format!("__node:={}", n.name)]);
    if !n.namespace.is_empty() {
        v.extend([
            "-r".into(),
            format!("__ns:=/{}", n.namespace.trim_start_matches('/')),
        ]);
    }
    for f in &n.params_files {
        v.extend(["--params-file".into(), canonical(f)]);
    }
    for (k, val) in &n.params {
        v.extend(["-p".into(), format!("{k}:={val}")]);
    }
    for (from, to) in &n.remaps {
        v.extend(["-r".into(), format!("{from}:={to}")]);
    }
    v
}

fn canonical(p: &Path) -> String {
    p.canonicalize()
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
        .display()
        .to_string()
}

fn launch_path() -> PathBuf {
    root().join("launch/ste_vln.launch.xml")
}

#[test]
fn every_executable_param_file_remap_and_argument_checks_out() {
    let bins = workspace_bins();
    assert!(bins.contains(&"bag".to_string()), "bins found: {bins:?}");
    let l = parse_launch(&launch_path(), &[]);
    let names: Vec<&str> = l.nodes.iter().map(|n| n.exec.as_str()).collect();
    assert_eq!(names, ["collision_gate", "navigator"]);
    for n in &l.nodes {
        assert!(
            bins.contains(&n.exec),
            "{}: not a [[bin]] of the workspace ({bins:?})",
            n.exec
        );
        assert_eq!(n.params_files.len(), 1);
        let pf = &n.params_files[0];
        assert!(
            pf.is_file(),
            "{}: params file {} missing",
            n.name,
            pf.display()
        );
        assert!(
            canonical(pf).starts_with(&root().join("params").display().to_string()),
            "the default params file is under params/"
        );
        let yaml: serde_yaml_ng::Value =
            serde_yaml_ng::from_str(&std::fs::read_to_string(pf).unwrap()).unwrap();
        let section = &yaml[n.name.as_str()]["ros__parameters"];
        assert!(
            section.is_mapping(),
            "{}: no `{}: ros__parameters:` in {}",
            n.name,
            n.name,
            pf.display()
        );
        let topics: Vec<String> = section
            .as_mapping()
            .unwrap()
            .iter()
            .filter(|(k, _)| k.as_str().is_some_and(|k| k.ends_with("_topic")))
            .filter_map(|(_, v)| v.as_str().map(String::from))
            .collect();
        for (from, to) in &n.remaps {
            assert!(
                topics.contains(from),
                "{}: remap from `{from}` is not a topic its parameters name ({topics:?})",
                n.name
            );
            assert_eq!(from, to, "defaults remap each topic to itself");
        }
        let keys: Vec<&str> = n.params.iter().map(|(k, _)| k.as_str()).collect();
        assert_eq!(keys, ["use_sim_time", "autostart"]);
        for k in keys {
            assert!(
                section.get(k).is_some() || k == "use_sim_time",
                "{}: <param {k}> is not a parameter of params/leo.yaml",
                n.name
            );
        }
        // ROS_ARGS are ones ste-node parses.
        assert_eq!(n.ros_args, ["--log-level", "info"]);
    }
    assert_eq!(l.args["start_navigator"], "true");
}

fn dry_run(args: &[&str]) -> Vec<Vec<String>> {
    let out = Command::new(root().join("scripts/ste-vln-up"))
        .arg("--dry-run")
        .args(args)
        .env_remove("STE_VLN_BIN")
        .env("PATH", "/usr/bin:/bin")
        .output()
        .expect("running scripts/ste-vln-up");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| {
            let mut v: Vec<String> = l.split_whitespace().map(String::from).collect();
            // The script names the executable it found; the launch file names it by `exec`.
            v[0] = Path::new(&v[0])
                .file_name()
                .unwrap()
                .to_string_lossy()
                .into_owned();
            if let Some(i) = v.iter().position(|a| a == "--params-file") {
                v[i + 1] = canonical(Path::new(&v[i + 1]));
            }
            v
        })
        .collect()
}

#[test]
fn ste_vln_up_starts_what_the_launch_file_starts() {
    let cases: [&[(&str, &str)]; 3] = [
        &[],
        &[
            ("namespace", "leo1"),
            ("scan_topic", "/scan_filtered"),
            ("use_sim_time", "true"),
            ("log_level", "debug"),
            ("autostart", "false"),
        ],
        &[
            ("start_navigator", "false"),
            ("cmd_vel_topic", "/base/cmd_vel"),
        ],
    ];
    for case in cases {
        let l = parse_launch(&launch_path(), case);
        let want: Vec<Vec<String>> = l
            .nodes
            .iter()
            .filter(|n| n.enabled)
            .map(command_line)
            .collect();
        let args: Vec<String> = case.iter().map(|(k, v)| format!("{k}:={v}")).collect();
        let argv: Vec<&str> = args.iter().map(String::as_str).collect();
        assert_eq!(dry_run(&argv), want, "arguments {case:?}");
    }
    let bad = Command::new(root().join("scripts/ste-vln-up"))
        .args(["--dry-run", "scan_topik:=/x"])
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("unknown argument 'scan_topik'"));
}

/// A built executable of the workspace beside this test's `bag`.
fn built(name: &str) -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_BIN_EXE_bag")).with_file_name(name);
    if p.is_file() {
        Some(p)
    } else {
        assert!(
            !support::oracles_required(),
            "{} not built (STE_REQUIRE_ORACLES=1, so this fails; cargo build -p {name})",
            p.display()
        );
        println!("SKIP: {} not built (cargo build -p {name})", p.display());
        None
    }
}

#[test]
fn the_built_gate_accepts_the_launch_arguments() {
    let Some(gate) = built("collision_gate") else {
        return;
    };
    let l = parse_launch(
        &launch_path(),
        &[("scan_topic", "/scan"), ("use_sim_time", "true")],
    );
    let n = &l.nodes[0];
    let argv = command_line(n);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("gated.mcap");
    let pf = canonical(&n.params_files[0]);
    // `replay --params-file P --ros-args ...`: the same parameter and remap handling as live.
    let ros: Vec<String> = argv[1..].to_vec();
    let o = Command::new(&gate)
        .args(["replay", "--input"])
        .arg(root().join("bags/office/office.mcap"))
        .arg("--output")
        .arg(&out)
        .args(["--params-file", &pf])
        .args(&ros)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "collision_gate {ros:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let bag = ste_rosbag::Bag::open(&out).unwrap();
    assert!(
        bag.info()
            .topic("/cmd_vel")
            .is_some_and(|t| t.message_count > 0)
    );
    // A remap to a topic that is not in the bag leaves the gate without scans: it must say so
    // by stopping (fail-safe), which shows the remap reached it.
    let mut bad = ros.clone();
    bad.extend(["-r".into(), "scan:=/no_such_scan".into()]);
    let out2 = dir.path().join("gated2.mcap");
    let o = Command::new(&gate)
        .args(["replay", "--input"])
        .arg(root().join("bags/office/office.mcap"))
        .arg("--output")
        .arg(&out2)
        .args(["--params-file", &pf])
        .args(&bad)
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert_ne!(
        std::fs::read(&out).ok(),
        std::fs::read(&out2).ok(),
        "remapping scan changed nothing: {text}"
    );
}

#[test]
fn the_built_navigator_knows_the_launch_parameters() {
    let Some(nav) = built("navigator") else {
        return;
    };
    let o = Command::new(&nav).arg("--help").output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("--ros-args"));
}

fn strings(v: &serde_json::Value, out: &mut Vec<String>) {
    match v {
        serde_json::Value::String(s) => out.push(s.clone()),
        serde_json::Value::Array(a) => a.iter().for_each(|x| strings(x, out)),
        serde_json::Value::Object(o) => o.iter().for_each(|(k, x)| {
            out.push(k.clone());
            strings(x, out)
        }),
        _ => {}
    }
}

#[test]
fn foxglove_layout_and_rviz_config_show_the_stack() {
    let text = std::fs::read_to_string(root().join("foxglove/ste_vln_layout.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).expect("the layout is JSON");
    let panels = v["configById"].as_object().expect("configById");
    // Every panel in the mosaic has a config and every config is placed.
    let mut placed = Vec::new();
    strings(&v["layout"], &mut placed);
    let placed: Vec<&String> = placed.iter().filter(|s| s.contains('!')).collect();
    for id in panels.keys() {
        assert!(placed.contains(&id), "panel {id} is not in the layout");
    }
    assert_eq!(placed.len(), panels.len());
    let mut all = Vec::new();
    strings(&v["configById"], &mut all);
    let rviz = std::fs::read_to_string(root().join("launch/ste_vln.rviz")).unwrap();
    for t in REQUIRED_TOPICS {
        let shown = all
            .iter()
            .any(|s| s == t || s.starts_with(&format!("{t}.")));
        assert!(shown, "Foxglove layout does not show {t}");
        if !t.starts_with("/ste_vln/status") && !t.starts_with("/ste_vln/knowledge") {
            assert!(
                rviz.contains(&format!("Value: {t}\n")),
                "RViz config does not show {t}"
            );
        }
    }
}

#[test]
fn params_readme_documents_every_parameter_of_leo_yaml() {
    let yaml: serde_yaml_ng::Value =
        serde_yaml_ng::from_str(&std::fs::read_to_string(root().join("params/leo.yaml")).unwrap())
            .unwrap();
    let readme = std::fs::read_to_string(root().join("params/README.md")).unwrap();
    for (node, section) in yaml.as_mapping().unwrap() {
        let node = node.as_str().unwrap();
        let at = readme
            .find(&format!("## `{node}`"))
            .unwrap_or_else(|| panic!("params/README.md has no section for {node}"));
        let end = readme[at + 1..]
            .find("\n## ")
            .map_or(readme.len(), |e| at + 1 + e);
        for key in section["ros__parameters"].as_mapping().unwrap().keys() {
            let key = key.as_str().unwrap();
            assert!(
                readme[at..end].contains(&format!("| `{key}` |")),
                "params/README.md does not document {node}.{key}: run scripts/params-readme"
            );
        }
    }
}
