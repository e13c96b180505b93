//! `kg build --from-bag TOUR.mcap --rooms ROOMS.yaml --out office.kg`: a recorded tour (colour
//! images + TF/odometry, MCAP or sqlite3) -> frames with camera poses and view-encoder features ->
//! `ste_kg::tour::build_tour_kg` (segmentation, texts, MiniLM embeddings) -> a `.kg` file.
//!
//! Camera pose of a frame: TF `rooms.frame_id <- image.header.frame_id` at the image stamp (an
//! `*optical_frame` looks along +z, any other frame along +x); without TF, the nearest `/odom`
//! pose (the base's heading, assumed in the rooms frame). Field of view from the image topic's
//! sibling `camera_info` (`--hfov-deg` overrides; 60° when neither).

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use nalgebra::Vector3;
use ste_infer::{RgbView, ViewEncoder, ViewModel};
use ste_kg::tour::{Pose2, RoomsFile, TourFrame, TourParams, build_tour_kg};
use ste_msgs::nav_msgs::Odometry;
use ste_msgs::sensor_msgs::{CameraInfo, CompressedImage, Image};
use ste_msgs::tf2_msgs::TFMessage;
use ste_rosbag::{Bag, Filter};
use ste_tf::{Stamp, TfBuffer};

const IMAGE: &str = "sensor_msgs/msg/Image";
const COMPRESSED: &str = "sensor_msgs/msg/CompressedImage";

/// Options of [`build_from_bag`].
pub(crate) struct FromBag {
    pub bag: PathBuf,
    pub rooms: PathBuf,
    pub out: PathBuf,
    pub encoder: ViewModel,
    pub view_model_dir: Option<PathBuf>,
    pub text_encoder_dir: Option<PathBuf>,
    pub camera_topic: Option<String>,
    pub sample_hz: f64,
    pub hfov_deg: Option<f64>,
    pub params: TourParams,
    pub f32: bool,
    pub batch: usize,
}

/// Picks the colour camera topic: the one named, else the Image/CompressedImage topic without
/// `depth` in its name, preferring `color`, then the most messages.
fn camera_topic(bag: &Bag, want: &Option<String>) -> Result<(String, bool)> {
    let topics = &bag.info().topics;
    let list = || {
        topics
            .iter()
            .map(|t| format!("{} ({})", t.name, t.type_name))
            .collect::<Vec<_>>()
            .join(", ")
    };
    if let Some(w) = want {
        let Some(t) = topics.iter().find(|t| &t.name == w) else {
            bail!("--camera-topic {w}: not in the bag (topics: {})", list());
        };
        if t.type_name != IMAGE && t.type_name != COMPRESSED {
            bail!(
                "--camera-topic {w}: type {} is neither {IMAGE} nor {COMPRESSED}",
                t.type_name
            );
        }
        return Ok((w.clone(), t.type_name == COMPRESSED));
    }
    let best = topics
        .iter()
        .filter(|t| {
            (t.type_name == IMAGE || t.type_name == COMPRESSED)
                && !t.name.contains("depth")
                && t.message_count > 0
        })
        .max_by_key(|t| (t.name.contains("color"), t.message_count));
    match best {
        Some(t) => Ok((t.name.clone(), t.type_name == COMPRESSED)),
        None => bail!(
            "no colour image topic in the bag (give --camera-topic; topics: {})",
            list()
        ),
    }
}

/// The image topic's `camera_info` sibling (`.../image_raw[/compressed]` -> `.../camera_info`).
fn info_topic(image_topic: &str) -> String {
    let t = image_topic
        .strip_suffix("/compressed")
        .unwrap_or(image_topic);
    match t.rfind('/') {
        Some(i) => format!("{}/camera_info", &t[..i]),
        None => "camera_info".to_owned(),
    }
}

fn stamp_ns(h: &ste_msgs::std_msgs::Header, log_ns: u64) -> i64 {
    let s = Stamp::from(&h.stamp).nanos();
    if s > 0 { s } else { log_ns as i64 }
}

struct Poses {
    tf: TfBuffer,
    odom: Vec<(i64, Pose2)>,
    warned: bool,
}

impl Poses {
    fn read(bag: &Bag) -> Result<Poses> {
        let info = bag.info();
        let mut tf = TfBuffer::new(info.duration_ns as f64 * 1e-9 + 60.0);
        let mut odom = Vec::new();
        let tf_topics: Vec<&str> = info
            .topics
            .iter()
            .filter(|t| t.type_name == "tf2_msgs/msg/TFMessage")
            .map(|t| t.name.as_str())
            .collect();
        let odom_topic = info
            .topics
            .iter()
            .filter(|t| t.type_name == "nav_msgs/msg/Odometry")
            .max_by_key(|t| (t.name == "/odom", t.message_count))
            .map(|t| t.name.clone());
        let mut wanted: Vec<String> = tf_topics.iter().map(|s| s.to_string()).collect();
        wanted.extend(odom_topic.clone());
        if wanted.is_empty() {
            return Ok(Poses {
                tf,
                odom,
                warned: false,
            });
        }
        let mut bad = 0usize;
        for m in bag.messages(&Filter::topics(wanted))? {
            let m = m?;
            if Some(&*m.topic) == odom_topic.as_deref() {
                let o: Odometry = bag.decode_typed(&m)?;
                let p = &o.pose.pose;
                let q = &p.orientation;
                let yaw =
                    (2.0 * (q.w * q.z + q.x * q.y)).atan2(1.0 - 2.0 * (q.y * q.y + q.z * q.z));
                odom.push((
                    stamp_ns(&o.header, m.log_time_ns),
                    Pose2 {
                        x: p.position.x,
                        y: p.position.y,
                        yaw,
                    },
                ));
            } else {
                let t: TFMessage = bag.decode_typed(&m)?;
                bad += tf.insert_message(&t, m.topic.contains("static")).len();
            }
        }
        if bad > 0 {
            tracing::warn!(rejected = bad, "some TF transforms were rejected");
        }
        odom.sort_by_key(|o| o.0);
        Ok(Poses {
            tf,
            odom,
            warned: false,
        })
    }

    /// The camera's pose in `frame` at `t_ns`.
    fn camera(&mut self, frame: &str, camera_frame: &str, t_ns: i64) -> Option<Pose2> {
        if self.tf.has_frame(frame) && self.tf.has_frame(camera_frame) {
            match self.tf.lookup(frame, camera_frame, Stamp::from_nanos(t_ns)) {
                Ok(iso) => {
                    let axis = if camera_frame.ends_with("optical_frame") {
                        Vector3::z()
                    } else {
                        Vector3::x()
                    };
                    let f = iso.rotation * axis;
                    let t = iso.translation.vector;
                    return Some(Pose2 {
                        x: t.x,
                        y: t.y,
                        yaw: f.y.atan2(f.x),
                    });
                }
                Err(e) => {
                    tracing::debug!(%e, "TF lookup failed; trying /odom");
                }
            }
        }
        if self.odom.is_empty() {
            return None;
        }
        if !self.warned {
            self.warned = true;
            tracing::warn!(
                frame,
                camera_frame,
                "no TF from the rooms frame to the camera: using /odom poses (base heading) as if in the rooms frame"
            );
        }
        let i = self.odom.partition_point(|o| o.0 < t_ns);
        let pick = match (i.checked_sub(1), self.odom.get(i)) {
            (Some(a), Some(b)) => {
                if t_ns - self.odom[a].0 <= b.0 - t_ns {
                    a
                } else {
                    i
                }
            }
            (Some(a), None) => a,
            (None, _) => i,
        };
        Some(self.odom[pick].1)
    }
}

pub(crate) fn build_from_bag(a: &FromBag) -> Result<()> {
    let rooms = RoomsFile::read(&a.rooms)?;
    let bag = Bag::open(&a.bag).with_context(|| format!("opening {}", a.bag.display()))?;
    let (topic, compressed) = camera_topic(&bag, &a.camera_topic)?;
    let start_ns = bag.info().start_ns as i64;
    let view_dir = a
        .view_model_dir
        .clone()
        .unwrap_or_else(|| a.encoder.default_dir());
    let venc = ViewEncoder::load_with(
        &view_dir,
        &ste_infer::ViewEncoderOptions {
            model: a.encoder,
            ..Default::default()
        },
    )
    .with_context(|| {
        format!(
            "loading view encoder {} from {} (run scripts/fetch_models.sh)",
            a.encoder,
            view_dir.display()
        )
    })?;
    let tenc = crate::encoder(&a.text_encoder_dir)?;
    // field of view
    let mut params = a.params.clone();
    let it = info_topic(&topic);
    let mut hfov = a.hfov_deg.map(f64::to_radians);
    if hfov.is_none()
        && bag
            .info()
            .topic(&it)
            .is_some_and(|t| t.type_name == "sensor_msgs/msg/CameraInfo")
        && let Some(m) = bag.messages(&Filter::topics([it.clone()]))?.next()
    {
        let ci: CameraInfo = bag.decode_typed(&m?)?;
        if ci.k[0] > 0.0 && ci.width > 0 {
            hfov = Some(2.0 * (f64::from(ci.width) / 2.0 / ci.k[0]).atan());
        }
    }
    params.hfov_rad = hfov.unwrap_or_else(|| {
        tracing::warn!(topic = %it, "no camera_info: assuming a 60° field of view");
        60f64.to_radians()
    });
    if params.video_id == "tour" {
        params.video_id = a
            .bag
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "tour".into());
    }
    let mut poses = Poses::read(&bag)?;
    let total = bag.info().topic(&topic).map_or(0, |t| t.message_count);
    eprintln!(
        "kg build --from-bag: {} colour images on {topic}, view encoder {}, hfov {:.0}°",
        total,
        venc.name(),
        params.hfov_rad.to_degrees()
    );
    let pb = crate::progress(total, "frames");
    let period_ns = if a.sample_hz > 0.0 {
        (1e9 / a.sample_hz) as i64
    } else {
        0
    };
    let mut last_kept: Option<i64> = None;
    let mut frames: Vec<TourFrame> = Vec::new();
    let mut batch: Vec<(f64, Option<Pose2>, ste_vision::Rgb8Image)> = Vec::new();
    let (mut dropped, mut no_pose) = (0usize, 0usize);
    let flush = |batch: &mut Vec<(f64, Option<Pose2>, ste_vision::Rgb8Image)>,
                 frames: &mut Vec<TourFrame>|
     -> Result<()> {
        if batch.is_empty() {
            return Ok(());
        }
        let views: Vec<RgbView<'_>> = batch
            .iter()
            .map(|(_, _, im)| RgbView {
                width: im.width as usize,
                height: im.height as usize,
                data: &im.data,
            })
            .collect();
        let feats = venc.encode_batch(&views).context("encoding frames")?;
        for ((t_s, pose, _), f) in batch.drain(..).zip(feats) {
            frames.push(TourFrame {
                t_s,
                pose,
                feature: f,
            });
        }
        Ok(())
    };
    for m in bag.messages(&Filter::topics([topic.clone()]))? {
        let m = m?;
        pb.inc(1);
        let (header, img) = if compressed {
            let c: CompressedImage = bag.decode_typed(&m)?;
            (c.header.clone(), ste_vision::decode_compressed_color(&c))
        } else {
            let c: Image = bag.decode_typed(&m)?;
            (c.header.clone(), ste_vision::decode_color(&c))
        };
        let t_ns = stamp_ns(&header, m.log_time_ns);
        if period_ns > 0 && last_kept.is_some_and(|l| t_ns - l < period_ns * 99 / 100) {
            continue;
        }
        let img = match img {
            Ok(i) => i,
            Err(e) => {
                dropped += 1;
                tracing::warn!(t_ns, %e, "dropping an undecodable frame");
                continue;
            }
        };
        last_kept = Some(t_ns);
        let pose = poses.camera(&rooms.frame_id, &header.frame_id, t_ns);
        if pose.is_none() {
            no_pose += 1;
        }
        batch.push(((t_ns - start_ns) as f64 * 1e-9, pose, img));
        if batch.len() >= a.batch.max(1) {
            flush(&mut batch, &mut frames)?;
        }
    }
    flush(&mut batch, &mut frames)?;
    pb.finish_and_clear();
    if frames.is_empty() {
        bail!("{}: no decodable frame on {topic}", a.bag.display());
    }
    if no_pose > 0 && rooms.needs_poses() {
        tracing::warn!(
            no_pose,
            "frames without a camera pose (no TF to the rooms frame and no /odom)"
        );
    }
    let mut meta = BTreeMap::new();
    meta.insert("synthetic".to_owned(), "false".to_owned());
    meta.insert("video_encoder".to_owned(), venc.name().to_owned());
    meta.insert(
        "text_encoder".to_owned(),
        "sentence-transformers/all-MiniLM-L6-v2 (ste-infer, tract)".to_owned(),
    );
    meta.insert("generator".to_owned(), "kg build --from-bag".to_owned());
    let fname = |p: &PathBuf| {
        p.file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    };
    meta.insert("source_bag".to_owned(), fname(&a.bag));
    meta.insert("rooms_file".to_owned(), fname(&a.rooms));
    meta.insert("camera_topic".to_owned(), topic.clone());
    meta.insert(
        "segmentation".to_owned(),
        format!(
            "ste_kg::tour (rooms from the rooms file; scene_change {} cosine, min {} frames, max {} s; view-prototype entropy T {}; frames sampled at {} Hz)",
            params.scene_change,
            params.min_scene_frames,
            params.max_scene_s,
            params.temperature,
            a.sample_hz
        ),
    );
    let (data, report) = build_tour_kg(
        &frames,
        &rooms,
        &params,
        &mut |t: &str| tenc.encode(t).map_err(|e| format!("{e:#}")),
        meta,
    )?;
    eprintln!(
        "{} frames ({} dropped outside every room, {} undecodable): {} Scene + {} Event nodes; rooms {}; objects named: {}",
        report.frames,
        report.dropped,
        dropped,
        report.scenes,
        report.events,
        report.rooms_visited.join(", "),
        if report.objects_named.is_empty() {
            "none".to_owned()
        } else {
            report.objects_named.join(", ")
        }
    );
    crate::write(&a.out, &data, a.f32, 0)
}

#[cfg(test)]
mod tests {
    #[test]
    fn info_topic_of_image_topics() {
        assert_eq!(
            super::info_topic("/camera/camera/color/image_raw"),
            "/camera/camera/color/camera_info"
        );
        assert_eq!(
            super::info_topic("/camera/color/image_raw/compressed"),
            "/camera/color/camera_info"
        );
    }
}
