//! `bag info`: what `ros2 bag info` shows, as text or as one JSON object.

use std::io::Write;

use anyhow::Result;
use serde_json::json;
use ste_rosbag::info::{BagInfo, QosProfile};

use crate::cli::InfoArgs;
use crate::source;
use crate::text::{format_duration, format_size, format_time};

/// Runs `bag info`.
pub fn run(args: &InfoArgs, out: &mut dyn Write) -> Result<()> {
    let bag = source::open(&args.bag)?;
    let info = bag.info();
    if args.json {
        writeln!(out, "{}", info_json(info))?;
    } else {
        write_text(info, out)?;
    }
    Ok(())
}

fn file_size(p: &std::path::Path) -> u64 {
    std::fs::metadata(p).map(|m| m.len()).unwrap_or(0)
}

/// The `--json` object.
pub fn info_json(info: &BagInfo) -> serde_json::Value {
    let files: Vec<_> = info
        .files
        .iter()
        .map(|f| json!({"path": f.display().to_string(), "size": file_size(f)}))
        .collect();
    let topics: Vec<_> = info
        .topics
        .iter()
        .map(|t| {
            json!({
                "name": t.name,
                "type": t.type_name,
                "count": t.message_count,
                "serialization_format": t.serialization_format,
                "offered_qos_profiles": t.offered_qos_profiles,
                "type_description_hash": t.type_description_hash,
                "definition": t.definition.as_ref().map(|d| if d.from_bag { "bag" } else { "ste-msgs" }),
            })
        })
        .collect();
    json!({
        "path": info.path.display().to_string(),
        "storage": info.storage.as_str(),
        "files": files,
        "bag_size": info.files.iter().map(|f| file_size(f)).sum::<u64>(),
        "duration_ns": info.duration_ns,
        "start_ns": info.start_ns,
        "end_ns": info.end_ns,
        "message_count": info.message_count,
        "ros_distro": info.ros_distro,
        "compression": info.compression.as_ref().map(|(f, m)| json!({"format": f, "mode": m})),
        "topics": topics,
    })
}

fn qos_summary(q: &QosProfile) -> String {
    let history = if q.history == "keep_last" {
        format!("keep_last {}", q.depth)
    } else {
        q.history.clone()
    };
    format!("{}, {}, {history}", q.reliability, q.durability)
}

fn write_text(info: &BagInfo, out: &mut dyn Write) -> Result<()> {
    const W: usize = 19;
    let files: Vec<String> = info.files.iter().map(|f| f.display().to_string()).collect();
    let mut first = true;
    for f in &files {
        writeln!(out, "{:W$}{f}", if first { "Files:" } else { "" })?;
        first = false;
    }
    if files.is_empty() {
        writeln!(out, "{:W$}{}", "Files:", info.path.display())?;
    }
    writeln!(
        out,
        "{:W$}{}",
        "Bag size:",
        format_size(info.files.iter().map(|f| file_size(f)).sum())
    )?;
    writeln!(out, "{:W$}{}", "Storage id:", info.storage)?;
    if let Some(d) = &info.ros_distro {
        writeln!(out, "{:W$}{d}", "ROS distro:")?;
    }
    if let Some((format, mode)) = &info.compression {
        writeln!(out, "{:W$}{format} ({mode})", "Compression:")?;
    }
    writeln!(
        out,
        "{:W$}{}",
        "Duration:",
        format_duration(info.duration_ns)
    )?;
    if info.message_count > 0 {
        writeln!(out, "{:W$}{}", "Start:", format_time(info.start_ns))?;
        writeln!(out, "{:W$}{}", "End:", format_time(info.end_ns))?;
    }
    writeln!(out, "{:W$}{}", "Messages:", info.message_count)?;
    let mut first = true;
    for t in &info.topics {
        writeln!(
            out,
            "{:W$}Topic: {} | Type: {} | Count: {} | Serialization Format: {}",
            if first { "Topic information:" } else { "" },
            t.name,
            t.type_name,
            t.message_count,
            t.serialization_format
        )?;
        first = false;
        for q in &t.offered_qos_profiles {
            writeln!(out, "{:W$}  Offered QoS: {}", "", qos_summary(q))?;
        }
    }
    if info.topics.is_empty() {
        writeln!(out, "{:W$}(none)", "Topic information:")?;
    }
    Ok(())
}
