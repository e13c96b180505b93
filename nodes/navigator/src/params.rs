//! The navigator's parameters: the `navigator:` block of `params/leo.yaml`, with Nav2-style
//! names. [`decls`] is the one table (type, default, range, description); [`from_store`] reads
//! a loaded [`ParamStore`] into [`NavigatorParams`] and [`NavigatorParams::validate`] checks
//! what a range cannot (enumerations, orderings), each error naming the parameter.

use ste_infer::ViewModel;
use ste_node::params::{ParamError, ParamStore};
use ste_node::{ParamDecl, ParamValue, Range, RosArgs};

/// Node name (`__node:=` renames it).
pub const NODE_NAME: &str = "navigator";

/// Where waypoints go.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GoalOutput {
    /// Our local controller drives; velocity intents to the collision gate.
    Intent,
    /// Each waypoint is a Nav2 `NavigateToPose` goal; Nav2 drives.
    Nav2,
}

/// How the panorama is captured.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PanoramaMode {
    /// Rotate in place through `panorama_views` views.
    Rotate,
    /// One forward view; candidates from the scan's forward fan.
    Forward,
}

/// Typed parameters (see [`decls`] for meanings and defaults).
#[derive(Debug, Clone, PartialEq)]
#[allow(missing_docs)] // each field is described once, in `decls`
pub struct NavigatorParams {
    pub base_frame_id: String,
    pub odom_frame_id: String,
    pub map_frame_id: String,
    pub instruction_topic: String,
    pub color_topic: String,
    pub depth_topic: String,
    pub camera_info_topic: String,
    pub use_compressed_images: bool,
    pub scan_topic: String,
    pub odom_topic: String,
    pub goal_pose_topic: String,
    pub status_topic: String,
    pub knowledge_topic: String,
    pub markers_topic: String,
    pub diagnostics_topic: String,
    pub cmd_vel_topic: String,
    pub publish_cmd_vel: bool,
    /// Configured and active at start; false: a managed node waiting unconfigured.
    pub autostart: bool,
    pub action_name: String,
    pub goal_output: GoalOutput,
    pub nav2_action_name: String,
    pub navigator_intent_service: String,
    pub kg_file: String,
    pub text_encoder_dir: String,
    pub policy_dir: String,
    /// `None`: `view_encoder: none` (no view features, fine retrieval off).
    pub view_encoder: Option<ViewModel>,
    pub view_encoder_dir: String,
    pub baseline_stop_threshold: f64,
    pub baseline_stop_any_view: bool,
    /// Baseline candidate score: goal match + this * next-event match.
    pub baseline_next_weight: f64,
    pub panorama_timeout: f64,
    pub goal_approach_standoff: f64,
    pub goal_approach_max_distance: f64,
    pub coarse_top_k: u32,
    pub coarse_max_depth: u32,
    pub coarse_max_nodes: u32,
    pub fine_top_n: u32,
    /// How many of the best coarse seeds in the goal room stand for the goal (its video features).
    pub goal_seeds: u32,
    pub augment_events: u32,
    pub augment_scenes: u32,
    pub panorama_mode: PanoramaMode,
    pub panorama_views: u32,
    pub panorama_view_spacing: f64,
    pub panorama_capture_tolerance: f64,
    pub forward_candidates: u32,
    pub forward_candidate_spread: f64,
    pub camera_half_fov: f64,
    pub max_vel_x: f64,
    pub max_vel_theta: f64,
    pub min_vel_theta: f64,
    pub acc_lim_x: f64,
    pub acc_lim_theta: f64,
    pub heading_gain: f64,
    pub rotate_in_place_angle: f64,
    pub xy_goal_tolerance: f64,
    pub waypoint_timeout: f64,
    pub min_waypoint_distance: f64,
    pub max_waypoint_distance: f64,
    pub obstacle_clearance: f64,
    pub robot_half_width: f64,
    pub robot_front: f64,
    pub laser_x: f64,
    pub laser_y: f64,
    pub laser_yaw: f64,
    pub max_steps: u32,
    pub time_budget: f64,
    pub control_period: f64,
    pub status_period: f64,
    pub camera_timeout: f64,
    pub odom_timeout: f64,
    pub tf_timeout: f64,
    pub tf_jump_threshold: f64,
}

fn s(name: &str, v: &str, d: &str) -> ParamDecl {
    ParamDecl::new(name, ParamValue::String(v.into()), d).read_only()
}
fn b(name: &str, v: bool, d: &str) -> ParamDecl {
    ParamDecl::new(name, ParamValue::Bool(v), d).read_only()
}
fn f(name: &str, v: f64, lo: f64, hi: f64, d: &str) -> ParamDecl {
    ParamDecl::new(name, ParamValue::Double(v), d)
        .range(Range::Double(lo, hi))
        .read_only()
}
fn i(name: &str, v: i64, lo: i64, hi: i64, d: &str) -> ParamDecl {
    ParamDecl::new(name, ParamValue::Integer(v), d)
        .range(Range::Integer(lo, hi))
        .read_only()
}

/// Every parameter: name, type, default (the Leo's values), range, description.
pub fn decls() -> Vec<ParamDecl> {
    vec![
        s("base_frame_id", "base_footprint", "robot base frame"),
        s(
            "odom_frame_id",
            "odom",
            "odometry frame; waypoints are kept in it",
        ),
        s(
            "map_frame_id",
            "map",
            "global frame; /goal_pose is in it once map -> odom is known",
        ),
        s(
            "instruction_topic",
            "instruction",
            "std_msgs/String instructions (reliable)",
        ),
        s(
            "color_topic",
            "camera/camera/color/image_raw",
            "D435 colour image",
        ),
        s(
            "depth_topic",
            "camera/camera/aligned_depth_to_color/image_raw",
            "D435 depth image (aligned or image_rect_raw)",
        ),
        s(
            "camera_info_topic",
            "camera/camera/color/camera_info",
            "D435 colour camera_info",
        ),
        b(
            "use_compressed_images",
            false,
            "subscribe `<color_topic>/compressed` and `<depth_topic>/compressedDepth` instead",
        ),
        s("scan_topic", "scan", "sensor_msgs/LaserScan (best effort)"),
        s("odom_topic", "odom", "nav_msgs/Odometry"),
        s(
            "goal_pose_topic",
            "goal_pose",
            "geometry_msgs/PoseStamped: the waypoint of each decision",
        ),
        s(
            "status_topic",
            "ste_vln/status",
            "ste_vln_msgs/NavigatorStatus",
        ),
        s(
            "knowledge_topic",
            "ste_vln/knowledge",
            "ste_vln_msgs/RetrievedKnowledge",
        ),
        s(
            "markers_topic",
            "ste_vln/markers",
            "visualization_msgs/MarkerArray: candidates, waypoint, goal",
        ),
        s(
            "diagnostics_topic",
            "diagnostics",
            "diagnostic_msgs/DiagnosticArray",
        ),
        s(
            "cmd_vel_topic",
            "cmd_vel_nav",
            "geometry_msgs/Twist copy of the intent (with publish_cmd_vel)",
        ),
        b(
            "publish_cmd_vel",
            false,
            "also publish the velocity intent on cmd_vel_topic, for Nav2's collision_monitor",
        ),
        b(
            "autostart",
            true,
            "true: configured and active at start; false: a managed node that starts unconfigured and takes no instruction until a lifecycle manager (or `ros2 lifecycle set`) activates it",
        ),
        s(
            "action_name",
            "navigate_instruction",
            "ste_vln_msgs/action/NavigateInstruction server",
        ),
        s(
            "goal_output",
            "intent",
            "`intent`: drive with the local controller through the gate; `nav2`: send NavigateToPose goals",
        ),
        s(
            "nav2_action_name",
            "navigate_to_pose",
            "Nav2 NavigateToPose action (goal_output: nav2)",
        ),
        s(
            "navigator_intent_service",
            "ste_vln/navigator/intent",
            "iceoryx2 service of the intent to collision_gate; empty disables",
        ),
        s(
            "kg_file",
            "data/demo_kg/demo.kg",
            "YE-KG file (required: the node refuses to start without it)",
        ),
        s(
            "text_encoder_dir",
            "",
            "MiniLM model directory; empty: ste-infer's cache (scripts/fetch_models.sh)",
        ),
        s(
            "policy_dir",
            "",
            "exported policy: a directory with one `<stem>.manifest.json` + its ONNX (or the manifest itself); empty: the knowledge-guided baseline",
        ),
        s(
            "view_encoder",
            "efficientnet-lite0",
            "view encoder of the panorama: `efficientnet-lite0`, `dinov2-small` (must equal the KG's video_encoder) or `none` (no view features, fine retrieval off)",
        ),
        s(
            "view_encoder_dir",
            "",
            "directory with the view encoder's model.onnx; empty: $STE_VIEW_MODEL_DIR/<name>, else the model cache of scripts/fetch_models.sh",
        ),
        f(
            "baseline_stop_threshold",
            0.8,
            -1.0,
            1.0,
            "knowledge-guided baseline: STOP once the forward view's cosine to a goal seed's video feature reaches this",
        ),
        b(
            "baseline_stop_any_view",
            true,
            "knowledge-guided baseline: STOP when any panorama view (not only the forward one) matches the goal; the robot then turns to that view and approaches",
        ),
        f(
            "baseline_next_weight",
            0.25,
            0.0,
            10.0,
            "knowledge-guided baseline: a candidate scores its view's cosine to the goal events plus this times its cosine to the predicted next events",
        ),
        f(
            "panorama_timeout",
            45.0,
            1.0,
            600.0,
            "s: decide with the views captured so far when the panorama cannot be completed (e.g. the gate blocks turning next to a wall)",
        ),
        f(
            "goal_approach_standoff",
            0.15,
            0.0,
            3.0,
            "m: after STOP, drive toward the goal view until this gap is left between the footprint's front and the nearest return ahead; 0: stop where STOP was chosen",
        ),
        f(
            "goal_approach_max_distance",
            3.0,
            0.0,
            10.0,
            "m: longest final approach after STOP",
        ),
        i("coarse_top_k", 5, 1, 100, "coarse retrieval seeds (K)"),
        i(
            "coarse_max_depth",
            8,
            0,
            64,
            "causal expansion depth from each seed",
        ),
        i("coarse_max_nodes", 64, 1, 10_000, "subgraph size bound"),
        i("fine_top_n", 3, 1, 64, "fine retrieval events per step (n)"),
        i(
            "goal_seeds",
            2,
            1,
            64,
            "the best coarse seeds in the goal room that stand for the goal (STOP and the final approach compare views with their video features)",
        ),
        i(
            "augment_events",
            2,
            0,
            16,
            "event texts in the augmented instruction",
        ),
        i(
            "augment_scenes",
            1,
            0,
            16,
            "scene texts in the augmented instruction",
        ),
        s(
            "panorama_mode",
            "rotate",
            "`rotate`: turn in place through panorama_views views; `forward`: one forward view",
        ),
        i("panorama_views", 12, 1, 36, "views per panorama (rotate)"),
        f(
            "panorama_view_spacing",
            std::f64::consts::PI / 6.0,
            0.05,
            std::f64::consts::PI,
            "rad between views (rotate)",
        ),
        f(
            "panorama_capture_tolerance",
            0.13,
            0.0,
            0.5,
            "rad: a view is taken once within this of its heading",
        ),
        i(
            "forward_candidates",
            7,
            1,
            31,
            "candidate headings in forward mode",
        ),
        f(
            "forward_candidate_spread",
            3.0,
            0.0,
            3.6,
            "rad: fan of forward candidate headings (the G6 sees ±1.85 rad)",
        ),
        f(
            "camera_half_fov",
            0.76,
            0.1,
            1.6,
            "rad: half the colour camera's horizontal field of view (D435: 87°)",
        ),
        f("max_vel_x", 0.26, 0.0, 1.5, "m/s (Leo: 0.26)"),
        f("max_vel_theta", 0.4, 0.0, 0.6, "rad/s (Leo: 0.4–0.6)"),
        f(
            "min_vel_theta",
            0.1,
            0.0,
            0.6,
            "rad/s: slowest panorama rotation",
        ),
        f("acc_lim_x", 0.2, 0.01, 2.0, "m/s² (Leo: 0.2)"),
        f("acc_lim_theta", 0.2, 0.01, 2.0, "rad/s² (Leo: 0.2)"),
        f(
            "heading_gain",
            1.5,
            0.0,
            10.0,
            "rad/s per rad of heading error",
        ),
        f(
            "rotate_in_place_angle",
            0.6,
            0.05,
            3.2,
            "rad: turn in place first when the waypoint is further off",
        ),
        f("xy_goal_tolerance", 0.15, 0.01, 2.0, "m: waypoint reached"),
        f(
            "waypoint_timeout",
            30.0,
            1.0,
            600.0,
            "s: next panorama if the waypoint is not reached",
        ),
        f(
            "min_waypoint_distance",
            0.3,
            0.0,
            5.0,
            "m: shorter free headings are no candidate",
        ),
        f("max_waypoint_distance", 3.0, 0.1, 10.0, "m"),
        f(
            "obstacle_clearance",
            0.1,
            0.0,
            2.0,
            "m kept from obstacles ahead and aside",
        ),
        f("robot_half_width", 0.27, 0.0, 2.0, "m (Leo: 0.540 / 2)"),
        f(
            "robot_front",
            0.352,
            0.0,
            2.0,
            "m from base_footprint to the front (Leo: 0.704 / 2)",
        ),
        f(
            "laser_x",
            0.285,
            -2.0,
            2.0,
            "m: laser_frame x in base_footprint",
        ),
        f("laser_y", -0.002, -2.0, 2.0, "m: laser_frame y"),
        f("laser_yaw", 0.0, -3.2, 3.2, "rad: laser_frame yaw"),
        i(
            "max_steps",
            40,
            0,
            100_000,
            "decision steps per instruction; 0: no limit",
        ),
        f(
            "time_budget",
            300.0,
            0.0,
            86_400.0,
            "s per instruction; 0: no limit",
        ),
        f(
            "control_period",
            0.05,
            0.01,
            0.1,
            "s: intent/heartbeat period (≥ 10 Hz for the gate's navigator_timeout)",
        ),
        f(
            "status_period",
            1.0,
            0.0,
            60.0,
            "s between periodic statuses; 0: on changes only",
        ),
        f("camera_timeout", 1.0, 0.05, 60.0, "s: stale camera pauses"),
        f("odom_timeout", 0.5, 0.05, 60.0, "s: stale odometry pauses"),
        f(
            "tf_timeout",
            1.0,
            0.05,
            60.0,
            "s: stale dynamic map -> odom pauses",
        ),
        f(
            "tf_jump_threshold",
            0.5,
            0.0,
            100.0,
            "m or rad: a larger map -> odom change is reported as a jump",
        ),
    ]
}

/// A parameter problem found after loading.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("parameter `{key}`: {msg}")]
pub struct Invalid {
    /// Parameter name.
    pub key: String,
    /// What is wrong.
    pub msg: String,
}

fn inv(key: &str, msg: impl Into<String>) -> Invalid {
    Invalid {
        key: key.into(),
        msg: msg.into(),
    }
}

impl Default for NavigatorParams {
    fn default() -> Self {
        // the declared defaults are valid (tested)
        match ParamStore::new(decls())
            .map_err(|e| e.to_string())
            .and_then(|s| read(&s).map_err(|e| e.to_string()))
        {
            Ok(p) => p,
            Err(e) => unreachable!("declared defaults: {e}"),
        }
    }
}

impl NavigatorParams {
    /// Checks enumerations and orderings (ranges are checked at load).
    pub fn validate(&self) -> Result<(), Invalid> {
        if self.min_vel_theta > self.max_vel_theta {
            return Err(inv(
                "min_vel_theta",
                format!(
                    "{} > max_vel_theta {}",
                    self.min_vel_theta, self.max_vel_theta
                ),
            ));
        }
        if self.min_waypoint_distance > self.max_waypoint_distance {
            return Err(inv(
                "min_waypoint_distance",
                format!(
                    "{} > max_waypoint_distance {}",
                    self.min_waypoint_distance, self.max_waypoint_distance
                ),
            ));
        }
        if self.kg_file.is_empty() {
            return Err(inv("kg_file", "empty: the navigator needs a YE-KG file"));
        }
        for (k, v) in [
            ("instruction_topic", &self.instruction_topic),
            ("scan_topic", &self.scan_topic),
            ("odom_topic", &self.odom_topic),
            ("color_topic", &self.color_topic),
            ("goal_pose_topic", &self.goal_pose_topic),
            ("status_topic", &self.status_topic),
            ("action_name", &self.action_name),
            ("odom_frame_id", &self.odom_frame_id),
            ("base_frame_id", &self.base_frame_id),
        ] {
            if v.trim().is_empty() {
                return Err(inv(k, "must not be empty"));
            }
        }
        Ok(())
    }
}

fn read(st: &ParamStore) -> Result<NavigatorParams, Invalid> {
    let s = |k: &str| {
        st.str(k)
            .map(str::to_string)
            .ok_or_else(|| inv(k, "missing string"))
    };
    let f = |k: &str| st.f64(k).ok_or_else(|| inv(k, "missing double"));
    let bo = |k: &str| st.bool(k).ok_or_else(|| inv(k, "missing bool"));
    let u = |k: &str| {
        st.i64(k)
            .and_then(|v| u32::try_from(v).ok())
            .ok_or_else(|| inv(k, "missing or negative integer"))
    };
    let goal_output = match s("goal_output")?.as_str() {
        "intent" => GoalOutput::Intent,
        "nav2" => GoalOutput::Nav2,
        o => {
            return Err(inv(
                "goal_output",
                format!("`{o}`: expected `intent` or `nav2`"),
            ));
        }
    };
    let panorama_mode = match s("panorama_mode")?.as_str() {
        "rotate" => PanoramaMode::Rotate,
        "forward" => PanoramaMode::Forward,
        o => {
            return Err(inv(
                "panorama_mode",
                format!("`{o}`: expected `rotate` or `forward`"),
            ));
        }
    };
    let view_encoder = match s("view_encoder")?.as_str() {
        "none" => None,
        o => Some(o.parse::<ViewModel>().map_err(|e| {
            inv(
                "view_encoder",
                format!("{e}; or `none` for no view features"),
            )
        })?),
    };
    Ok(NavigatorParams {
        base_frame_id: s("base_frame_id")?,
        odom_frame_id: s("odom_frame_id")?,
        map_frame_id: s("map_frame_id")?,
        instruction_topic: s("instruction_topic")?,
        color_topic: s("color_topic")?,
        depth_topic: s("depth_topic")?,
        camera_info_topic: s("camera_info_topic")?,
        use_compressed_images: bo("use_compressed_images")?,
        scan_topic: s("scan_topic")?,
        odom_topic: s("odom_topic")?,
        goal_pose_topic: s("goal_pose_topic")?,
        status_topic: s("status_topic")?,
        knowledge_topic: s("knowledge_topic")?,
        markers_topic: s("markers_topic")?,
        diagnostics_topic: s("diagnostics_topic")?,
        cmd_vel_topic: s("cmd_vel_topic")?,
        publish_cmd_vel: bo("publish_cmd_vel")?,
        autostart: bo("autostart")?,
        action_name: s("action_name")?,
        goal_output,
        nav2_action_name: s("nav2_action_name")?,
        navigator_intent_service: s("navigator_intent_service")?,
        kg_file: s("kg_file")?,
        text_encoder_dir: s("text_encoder_dir")?,
        policy_dir: s("policy_dir")?,
        view_encoder,
        view_encoder_dir: s("view_encoder_dir")?,
        baseline_stop_threshold: f("baseline_stop_threshold")?,
        baseline_stop_any_view: bo("baseline_stop_any_view")?,
        baseline_next_weight: f("baseline_next_weight")?,
        panorama_timeout: f("panorama_timeout")?,
        goal_approach_standoff: f("goal_approach_standoff")?,
        goal_approach_max_distance: f("goal_approach_max_distance")?,
        coarse_top_k: u("coarse_top_k")?,
        coarse_max_depth: u("coarse_max_depth")?,
        coarse_max_nodes: u("coarse_max_nodes")?,
        fine_top_n: u("fine_top_n")?,
        goal_seeds: u("goal_seeds")?,
        augment_events: u("augment_events")?,
        augment_scenes: u("augment_scenes")?,
        panorama_mode,
        panorama_views: u("panorama_views")?,
        panorama_view_spacing: f("panorama_view_spacing")?,
        panorama_capture_tolerance: f("panorama_capture_tolerance")?,
        forward_candidates: u("forward_candidates")?,
        forward_candidate_spread: f("forward_candidate_spread")?,
        camera_half_fov: f("camera_half_fov")?,
        max_vel_x: f("max_vel_x")?,
        max_vel_theta: f("max_vel_theta")?,
        min_vel_theta: f("min_vel_theta")?,
        acc_lim_x: f("acc_lim_x")?,
        acc_lim_theta: f("acc_lim_theta")?,
        heading_gain: f("heading_gain")?,
        rotate_in_place_angle: f("rotate_in_place_angle")?,
        xy_goal_tolerance: f("xy_goal_tolerance")?,
        waypoint_timeout: f("waypoint_timeout")?,
        min_waypoint_distance: f("min_waypoint_distance")?,
        max_waypoint_distance: f("max_waypoint_distance")?,
        obstacle_clearance: f("obstacle_clearance")?,
        robot_half_width: f("robot_half_width")?,
        robot_front: f("robot_front")?,
        laser_x: f("laser_x")?,
        laser_y: f("laser_y")?,
        laser_yaw: f("laser_yaw")?,
        max_steps: u("max_steps")?,
        time_budget: f("time_budget")?,
        control_period: f("control_period")?,
        status_period: f("status_period")?,
        camera_timeout: f("camera_timeout")?,
        odom_timeout: f("odom_timeout")?,
        tf_timeout: f("tf_timeout")?,
        tf_jump_threshold: f("tf_jump_threshold")?,
    })
}

/// Typed, validated parameters from a loaded store; errors name the parameter and, when it
/// came from a file, its file and line.
pub fn from_store(st: &ParamStore) -> Result<NavigatorParams, ParamError> {
    let p = read(st).map_err(|e| st.error_at(&e.key, e.msg))?;
    p.validate().map_err(|e| st.error_at(&e.key, e.msg))?;
    Ok(p)
}

/// Parameters as the live node reads them (`--params-file`, `-p`; node name `__node`).
pub fn from_ros_args(args: &RosArgs) -> Result<NavigatorParams, ParamError> {
    let node = args.node_name(NODE_NAME);
    let ns = args.namespace(NODE_NAME, "/");
    let fqn = ste_node::args::expand(&ns, &node, "~");
    let st = ParamStore::load(decls(), args, &fqn)?;
    from_store(&st)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(v: &[&str]) -> RosArgs {
        match RosArgs::parse(v.iter().copied()) {
            Ok(a) => a,
            Err(e) => panic!("{e}"),
        }
    }

    #[test]
    fn defaults_are_the_leo_limits() {
        let p = NavigatorParams::default();
        assert_eq!(p.max_vel_x, 0.26);
        assert_eq!(p.max_vel_theta, 0.4);
        assert_eq!(p.acc_lim_x, 0.2);
        assert_eq!(p.acc_lim_theta, 0.2);
        assert_eq!(p.panorama_views, 12);
        assert!((p.panorama_view_spacing.to_degrees() - 30.0).abs() < 1e-9);
        assert!(1.0 / p.control_period >= 10.0);
        p.validate().unwrap();
    }

    #[test]
    fn leo_yaml_block_loads() {
        let yaml = concat!(env!("CARGO_MANIFEST_DIR"), "/../../params/leo.yaml");
        let p = from_ros_args(&args(&["--ros-args", "--params-file", yaml])).unwrap();
        assert_eq!(p.goal_output, GoalOutput::Intent);
        assert_eq!(p.kg_file, "data/demo_kg/demo.kg");
        assert_eq!(p.view_encoder, Some(ViewModel::EfficientNetLite0));
        let p = from_ros_args(&args(&[
            "--ros-args",
            "--params-file",
            yaml,
            "-p",
            "view_encoder:=dinov2-small",
        ]))
        .unwrap();
        assert_eq!(p.view_encoder, Some(ViewModel::Dinov2Small));
        let p = from_ros_args(&args(&["--ros-args", "-p", "view_encoder:=none"])).unwrap();
        assert_eq!(p.view_encoder, None);
    }

    #[test]
    fn errors_name_the_parameter() {
        let cases = [
            ("goal_output:=drive", "goal_output"),
            ("panorama_mode:=spin", "panorama_mode"),
            ("view_encoder:=resnet", "view_encoder"),
            ("baseline_stop_threshold:=1.5", "baseline_stop_threshold"),
            ("max_vel_theta:=0.9", "max_vel_theta"),
            ("panorama_views:=0", "panorama_views"),
            ("kg_file:=''", "kg_file"),
            ("min_vel_theta:=0.5", "min_vel_theta"),
            ("max_vel_x:=fast", "max_vel_x"),
            ("no_such_param:=1", "no_such_param"),
        ];
        for (p, key) in cases {
            let e = from_ros_args(&args(&["--ros-args", "-p", p]))
                .unwrap_err()
                .to_string();
            assert!(e.contains(key), "{p}: {e}");
        }
    }
}
