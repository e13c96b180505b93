//! Recording: every emitted message into a rosbag2 MCAP file (ste-rosbag's writer, the QoS the
//! Leo's drivers offer), and a top-down PNG of the world with the shortest and the driven path.

use std::path::Path;

use ste_msgs::geometry_msgs::Twist;
use ste_msgs::nav_msgs::Odometry;
use ste_msgs::sensor_msgs::{CameraInfo, Image, LaserScan};
use ste_msgs::tf2_msgs::TFMessage;
use ste_rosbag::{BagWriter, QosProfile, TopicSpec, WriterOptions};

use crate::grid::Grid;
use crate::sensors::EPOCH_NS;
use crate::sim::{Msg, Sink, topics};
use crate::world::{Kind, P2, World};

fn qos(reliable: bool, transient_local: bool, depth: u64) -> QosProfile {
    let mut q = if reliable {
        QosProfile::default()
    } else {
        QosProfile::best_effort()
    };
    if transient_local {
        q.durability = "transient_local".into();
    }
    q.history = "keep_last".into();
    q.depth = depth;
    q
}

/// The recorded topics with the QoS their publishers offer.
pub fn topic_specs() -> Vec<TopicSpec> {
    vec![
        TopicSpec::of::<TFMessage>(topics::TF_STATIC).with_qos(vec![qos(true, true, 1)]),
        TopicSpec::of::<LaserScan>(topics::SCAN).with_qos(vec![qos(false, false, 5)]),
        TopicSpec::of::<Odometry>(topics::ODOM).with_qos(vec![qos(true, false, 10)]),
        TopicSpec::of::<TFMessage>(topics::TF).with_qos(vec![qos(true, false, 100)]),
        TopicSpec::of::<Image>(topics::COLOR).with_qos(vec![qos(false, false, 5)]),
        TopicSpec::of::<CameraInfo>(topics::COLOR_INFO).with_qos(vec![qos(false, false, 5)]),
        TopicSpec::of::<Image>(topics::DEPTH).with_qos(vec![qos(false, false, 5)]),
        TopicSpec::of::<CameraInfo>(topics::DEPTH_INFO).with_qos(vec![qos(false, false, 5)]),
        TopicSpec::of::<Twist>(topics::CMD_VEL_NAV).with_qos(vec![qos(true, false, 10)]),
        TopicSpec::of::<Twist>(topics::CMD_VEL).with_qos(vec![qos(true, false, 10)]),
    ]
}

/// A [`Sink`] writing an MCAP bag; the first write error is kept and returned by
/// [`BagSink::finish`].
pub struct BagSink {
    writer: Option<BagWriter>,
    error: Option<ste_rosbag::Error>,
    /// Messages written.
    pub count: u64,
}

impl BagSink {
    /// Create `path` (`.mcap`) with every simulator topic.
    pub fn create(path: &Path) -> Result<BagSink, Box<ste_rosbag::Error>> {
        let mut w = BagWriter::create(path, WriterOptions::default())?;
        for t in topic_specs() {
            w.add_topic(&t)?;
        }
        Ok(BagSink {
            writer: Some(w),
            error: None,
            count: 0,
        })
    }

    /// Finish the file.
    pub fn finish(mut self) -> Result<u64, Box<ste_rosbag::Error>> {
        if let Some(e) = self.error.take() {
            return Err(Box::new(e));
        }
        if let Some(w) = self.writer.take() {
            w.finish()?;
        }
        Ok(self.count)
    }
}

impl Sink for BagSink {
    fn emit(&mut self, topic: &str, t_ns: i64, msg: Msg<'_>) {
        if self.error.is_some() {
            return;
        }
        let Some(w) = self.writer.as_mut() else {
            return;
        };
        let log = (EPOCH_NS + t_ns).max(0) as u64;
        let r = match msg {
            Msg::Scan(m) => w.write(topic, log, m),
            Msg::Odom(m) => w.write(topic, log, m),
            Msg::Tf(m) => w.write(topic, log, m),
            Msg::Image(m) => w.write(topic, log, m),
            Msg::CameraInfo(m) => w.write(topic, log, m),
            Msg::Twist(m) => w.write(topic, log, m),
        };
        match r {
            Ok(()) => self.count += 1,
            Err(e) => self.error = Some(e),
        }
    }
}

/// Pixels per metre of the top-down picture.
pub const PX_PER_M: f64 = 40.0;

/// A top-down RGB picture of the world (free space light, obstacles dark, objects in their
/// colour), the shortest path (blue) and the driven path (red), start (green) and stop (black).
/// Returns (width, height, rgb).
pub fn top_down(world: &World, grid: &Grid, shortest: &[P2], driven: &[P2]) -> (u32, u32, Vec<u8>) {
    let (x0, y0) = (world.min[0] - 0.25, world.min[1] - 0.25);
    let w = ((world.max[0] - x0 + 0.25) * PX_PER_M).ceil() as usize;
    let h = ((world.max[1] - y0 + 0.25) * PX_PER_M).ceil() as usize;
    let mut img = vec![255u8; w * h * 3];
    let to_px = |p: P2| -> (i64, i64) {
        (
            ((p[0] - x0) * PX_PER_M) as i64,
            (h as f64 - 1.0 - (p[1] - y0) * PX_PER_M) as i64,
        )
    };
    for py in 0..h {
        for px in 0..w {
            let p = [
                x0 + (px as f64 + 0.5) / PX_PER_M,
                y0 + (h as f64 - 1.0 - py as f64 + 0.5) / PX_PER_M,
            ];
            let mut c = [250u8, 250, 250];
            if let Some(cell) = grid.cell(p) {
                if grid.room[cell] != u16::MAX {
                    let f = world.rooms[grid.room[cell] as usize].floor;
                    c = f.map(|v| (200.0 + 55.0 * v) as u8);
                }
                if !grid.free(cell) && grid.clearance[cell] > 0.0 {
                    c = c.map(|v| (f32::from(v) * 0.85) as u8);
                }
            }
            for o in &world.obstacles {
                if o.rect.contains(p, 0.0) {
                    c = match o.kind {
                        Kind::Wall => [40, 40, 40],
                        Kind::Furniture(_) => [120, 100, 80],
                        Kind::Object(_) => o.look.color.map(|v| (v * 220.0) as u8),
                    };
                }
            }
            img[(py * w + px) * 3..(py * w + px) * 3 + 3].copy_from_slice(&c);
        }
    }
    let mut dot = |p: P2, r: i64, c: [u8; 3]| {
        let (cx, cy) = to_px(p);
        for dy in -r..=r {
            for dx in -r..=r {
                let (x, y) = (cx + dx, cy + dy);
                if x >= 0
                    && y >= 0
                    && (x as usize) < w
                    && (y as usize) < h
                    && dx * dx + dy * dy <= r * r
                {
                    let i = (y as usize * w + x as usize) * 3;
                    img[i..i + 3].copy_from_slice(&c);
                }
            }
        }
    };
    let mut line = |path: &[P2], c: [u8; 3]| {
        for seg in path.windows(2) {
            let n = (((seg[1][0] - seg[0][0]).hypot(seg[1][1] - seg[0][1])) * PX_PER_M * 2.0)
                .ceil()
                .max(1.0) as usize;
            for k in 0..=n {
                let a = k as f64 / n as f64;
                dot(
                    [
                        seg[0][0] + a * (seg[1][0] - seg[0][0]),
                        seg[0][1] + a * (seg[1][1] - seg[0][1]),
                    ],
                    1,
                    c,
                );
            }
        }
    };
    line(shortest, [30, 90, 230]);
    line(driven, [220, 30, 30]);
    let mut dot = |p: P2, r: i64, c: [u8; 3]| {
        let (cx, cy) = to_px(p);
        for dy in -r..=r {
            for dx in -r..=r {
                let (x, y) = (cx + dx, cy + dy);
                if x >= 0
                    && y >= 0
                    && (x as usize) < w
                    && (y as usize) < h
                    && dx * dx + dy * dy <= r * r
                {
                    let i = (y as usize * w + x as usize) * 3;
                    img[i..i + 3].copy_from_slice(&c);
                }
            }
        }
    };
    if let Some(&s) = driven.first() {
        dot(s, 5, [20, 170, 40]);
    }
    if let Some(&e) = driven.last() {
        dot(e, 5, [0, 0, 0]);
    }
    (w as u32, h as u32, img)
}
