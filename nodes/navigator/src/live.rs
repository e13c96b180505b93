//! Live mode: `navigator --ros-args --params-file params/leo.yaml [-p kg_file:=...]` on DDS via
//! `ste-node`.
//!
//! The same [`Navigator`] core as replay, fed by subscriptions (instruction reliable; camera,
//! scan and odometry best effort; `/tf` and `/tf_static`) and a `control_period` timer; `now` is
//! the node's clock (`/clock` under `use_sim_time`). Each tick's intent goes to the collision
//! gate over iceoryx2 (`navigator_intent_service`), and to `cmd_vel_topic` when
//! `publish_cmd_vel`. On SIGINT/SIGTERM a zero intent is sent before the process exits.

use std::time::Duration;

use anyhow::Context;
use ste_msgs::diagnostic_msgs::DiagnosticArray;
use ste_msgs::geometry_msgs::{PoseStamped, Twist};
use ste_msgs::nav_msgs::Odometry;
use ste_msgs::sensor_msgs::{CompressedImage, Image, LaserScan};
use ste_msgs::std_msgs::String as StringMsg;
use ste_msgs::ste_vln_msgs::{NavigatorStatus, RetrievedKnowledge};
use ste_msgs::tf2_msgs::TFMessage;
use ste_msgs::visualization_msgs::MarkerArray;
use ste_node::intent::NavigatorIntent;
use ste_node::lifecycle::Primary;
use ste_node::shm::ShmSender;
use ste_node::{Core, Driver, QosPreset, RosArgs, RosNode, Shutdown};

use navigator::action::{self, ActionConfig, ToActions};
use navigator::convert;
use navigator::core::{Input, Intent, Navigator, Outputs};
use navigator::params::{self, GoalOutput, NODE_NAME};
use navigator::setup;

struct LiveCore(Navigator);

impl Core for LiveCore {
    type Input = Input;
    type Output = (i64, Outputs);
    fn handle(&mut self, now: ste_node::Time, input: Input) -> (i64, Outputs) {
        (now.nanos(), self.0.handle(now.nanos(), input))
    }
}

/// Run the navigator live until SIGINT/SIGTERM.
pub fn run(args: RosArgs) -> anyhow::Result<()> {
    let shutdown = Shutdown::install().context("installing SIGINT/SIGTERM handlers")?;
    let mut node = RosNode::new(NODE_NAME, "/", params::decls(), args)
        .context("starting the navigator node")?;
    let p = params::from_store(&node.params()).context("navigator parameters")?;
    node.set_validator(|s| params::from_store(s).map(|_| ()).map_err(|e| e.to_string()));
    let mut nav = setup::navigator(&p).context("navigator start-up")?;
    let (policy, baseline) = nav.policy_name();
    if baseline {
        tracing::warn!(
            "no trained policy installed: running the knowledge-guided baseline `{policy}`"
        );
    } else {
        tracing::info!(%policy, "policy loaded");
    }
    // the stopwatch of the per-step cost breakdown (diagnostics, BENCHMARKS.md); not the core's clock
    #[allow(clippy::disallowed_methods)]
    let clock_sw = std::time::Instant::now();
    nav.set_stopwatch(Box::new(move || clock_sw.elapsed().as_secs_f64()));

    let mut driver: Driver<Input> = Driver::new();
    let instr = node.subscription::<StringMsg>(&p.instruction_topic, QosPreset::Commands)?;
    driver.subscribe(instr, |m| Some(Input::Instruction(m.data)));
    let odom = node.subscription::<Odometry>(&p.odom_topic, QosPreset::SensorData)?;
    driver.subscribe(odom, |m| Some(convert::odometry(&m)));
    let scan = node.subscription::<LaserScan>(&p.scan_topic, QosPreset::SensorData)?;
    driver.subscribe(scan, |m| Some(convert::scan(&m)));
    if p.use_compressed_images {
        let c = node.subscription::<CompressedImage>(
            &format!("{}/compressed", p.color_topic),
            QosPreset::SensorData,
        )?;
        driver.subscribe(c, |m| Some(convert::compressed(&m)));
        let d = node.subscription::<CompressedImage>(
            &format!("{}/compressedDepth", p.depth_topic),
            QosPreset::SensorData,
        )?;
        driver.subscribe(d, |m| convert::compressed_depth(&m));
    } else {
        let c = node.subscription::<Image>(&p.color_topic, QosPreset::SensorData)?;
        driver.subscribe(c, |m| Some(convert::colour_image(&m)));
        let d = node.subscription::<Image>(&p.depth_topic, QosPreset::SensorData)?;
        driver.subscribe(d, |m| convert::depth_image(&m));
    }
    for (topic, qos, is_static) in [
        ("/tf", QosPreset::Commands, false),
        ("/tf_static", QosPreset::Latched, true),
    ] {
        let sub = node.subscription::<TFMessage>(topic, qos)?;
        let (map, odom) = (p.map_frame_id.clone(), p.odom_frame_id.clone());
        let tx = driver.sender();
        // one TF message may hold several transforms: each becomes an input
        driver.subscribe(sub, move |m| {
            let mut v = convert::map_to_odom(&m, &map, &odom, is_static);
            let last = v.pop();
            for i in v {
                let _ = tx.try_send(i);
            }
            last
        });
    }
    driver.timer(Duration::from_secs_f64(p.control_period), || Input::Tick);

    let goal_pub = node.publisher::<PoseStamped>(&p.goal_pose_topic, QosPreset::Commands)?;
    let status_pub = node.publisher::<NavigatorStatus>(&p.status_topic, QosPreset::Commands)?;
    let knowledge_pub =
        node.publisher::<RetrievedKnowledge>(&p.knowledge_topic, QosPreset::Latched)?;
    let markers_pub = node.publisher::<MarkerArray>(&p.markers_topic, QosPreset::Commands)?;
    let diag_pub = node.publisher::<DiagnosticArray>(&p.diagnostics_topic, QosPreset::Commands)?;
    let cmd_pub = p
        .publish_cmd_vel
        .then(|| node.publisher::<Twist>(&p.cmd_vel_topic, QosPreset::Commands))
        .transpose()?;
    let intent_tx = (!p.navigator_intent_service.is_empty())
        .then(|| ShmSender::<NavigatorIntent>::new(&p.navigator_intent_service))
        .transpose()
        .with_context(|| {
            format!(
                "opening the iceoryx2 service `{}`",
                p.navigator_intent_service
            )
        })?;
    let (act_tx, act_rx) = async_channel::unbounded::<ToActions>();
    let _actions = action::spawn(
        ActionConfig {
            node_name: node.name().to_string(),
            namespace: node.namespace().to_string(),
            action_name: p.action_name.clone(),
            nav2_action_name: (p.goal_output == GoalOutput::Nav2)
                .then(|| p.nav2_action_name.clone()),
        },
        driver.sender(),
        act_rx,
    )?;
    // a managed node: its lifecycle state reaches the core as an input
    let _lifecycle =
        ste_node::lifecycle::serve_into(&mut node, p.autostart, driver.sender(), |s| {
            Some(Input::Lifecycle {
                active: s == Primary::Active,
                label: s.label(),
            })
        })
        .context("lifecycle services")?;
    node.start()?;
    tracing::info!(node = %node.fully_qualified_name(), "navigator ready; waiting for an instruction");

    let mut seq = 0u64;
    let mut send_intent = |now: i64, i: Intent| {
        seq += 1;
        if let Some(tx) = &intent_tx {
            let s = match i {
                Intent::Velocity { linear, angular } => {
                    NavigatorIntent::velocity(now, seq, linear, angular)
                }
                Intent::Heartbeat => NavigatorIntent::heartbeat(now, seq),
            };
            if let Err(e) = tx.send(s) {
                tracing::error!(error = %e, "cannot send the intent to collision_gate");
            }
        }
        if let Some(c) = &cmd_pub {
            let _ = c.publish(convert::intent_twist(i));
        }
    };
    let mut core = LiveCore(nav);
    let clock = node.clock();
    driver.run(
        &mut core,
        clock,
        |(now, o): (i64, Outputs)| {
            if let Some(i) = o.intent {
                send_intent(now, i);
            }
            if let Some(g) = o.goal_pose {
                let _ = goal_pub.publish(g);
            }
            for s in o.status {
                let _ = status_pub.publish(s);
            }
            if let Some(k) = o.knowledge {
                let _ = knowledge_pub.publish(k);
            }
            if let Some(m) = o.markers {
                let _ = markers_pub.publish(m);
            }
            for d in o.diagnostics {
                let _ = diag_pub.publish(d);
            }
            for e in o.action {
                let _ = act_tx.try_send(ToActions::Event(e));
            }
            for r in o.nav2 {
                let _ = act_tx.try_send(ToActions::Nav2(r));
            }
        },
        &shutdown,
        |c, now| Some((now, c.0.handle(now, Input::Instruction("stop".into())))),
    );
    // let the zero intent and the last status reach their readers before the node goes away
    std::thread::sleep(Duration::from_millis(300));
    tracing::info!("navigator stopped after a zero intent");
    Ok(())
}
