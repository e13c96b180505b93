//! `bag convert` and `bag filter`: copy (some of) a bag's messages into a new rosbag2 MCAP file,
//! payloads and timestamps byte for byte.
//!
//! The output is written to a temporary file beside it and renamed into place only when complete,
//! so a failed copy never leaves a half-written bag under the requested name.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde_json::json;

use crate::cli::{ConvertArgs, FilterArgs};
use crate::progress;
use crate::source::{self, RawMessage, Selection};

/// What a copy wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct CopySummary {
    /// Input bag.
    pub input: PathBuf,
    /// Output MCAP.
    pub output: PathBuf,
    /// Messages written per topic (every selected topic, also those with none).
    pub topics: BTreeMap<String, (String, u64)>,
    /// Messages written.
    pub message_count: u64,
    /// First and last log time written (ns), when any message was.
    pub time_range: Option<(u64, u64)>,
    /// Size of the output file, bytes.
    pub output_size: u64,
}

impl CopySummary {
    fn to_json(&self, command: &str) -> serde_json::Value {
        let topics: Vec<_> = self
            .topics
            .iter()
            .map(|(name, (ty, count))| json!({"name": name, "type": ty, "count": count}))
            .collect();
        json!({
            "command": command,
            "input": self.input.display().to_string(),
            "output": self.output.display().to_string(),
            "storage": "mcap",
            "message_count": self.message_count,
            "start_ns": self.time_range.map(|r| r.0),
            "end_ns": self.time_range.map(|r| r.1),
            "duration_ns": self.time_range.map(|r| r.1 - r.0),
            "output_size": self.output_size,
            "topics": topics,
        })
    }

    fn write_text(&self, verb: &str, out: &mut dyn Write) -> Result<()> {
        writeln!(
            out,
            "{verb} {} messages on {} topics from {} to {} ({} bytes)",
            self.message_count,
            self.topics.len(),
            self.input.display(),
            self.output.display(),
            self.output_size
        )?;
        for (name, (ty, count)) in &self.topics {
            writeln!(out, "  {name} ({ty}): {count}")?;
        }
        Ok(())
    }
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

/// Copies the selected messages of `input` into the MCAP `output`.
pub fn copy(input: &Path, output: &Path, selection: &Selection) -> Result<CopySummary> {
    let bag = source::open(input)?;
    let info = bag.info();
    for f in info
        .files
        .iter()
        .map(PathBuf::as_path)
        .chain(std::iter::once(input))
    {
        if same_file(f, output) {
            bail!(
                "{}: the output is the input bag's file {}",
                output.display(),
                f.display()
            );
        }
    }
    let topics: Vec<_> = match &selection.topics {
        None => info.topics.iter().collect(),
        Some(names) => {
            let mut v = Vec::new();
            for n in names {
                match info.topic(n) {
                    Some(t) => v.push(t),
                    None => {
                        let all: Vec<&str> = info.topics.iter().map(|t| t.name.as_str()).collect();
                        bail!(
                            "{}: no topic {n:?} in the bag (topics: {})",
                            input.display(),
                            all.join(", ")
                        );
                    }
                }
            }
            v
        }
    };
    let total: u64 = topics.iter().map(|t| t.message_count).sum();

    let as_file = output.extension().is_some_and(|e| e == "mcap");
    // A single file is written beside its final name and renamed when complete; a rosbag2
    // directory (any other name) is written in place by the writer (which refuses non-empty ones).
    let target = if as_file {
        let dir = output
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let stem = output
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        dir.join(format!(".{stem}.partial-{}.mcap", std::process::id()))
    } else {
        output.to_path_buf()
    };
    let result = (|| -> Result<CopySummary> {
        let mut sink = source::McapSink::create(&target, info.ros_distro.as_deref())?;
        let mut counts: BTreeMap<String, (String, u64)> = BTreeMap::new();
        for t in &topics {
            sink.add_topic(&source::topic_spec(t))?;
            counts.insert(t.name.clone(), (t.type_name.clone(), 0));
        }
        let bar = progress::bar(total, "copying");
        let mut range: Option<(u64, u64)> = None;
        let mut n = 0u64;
        for msg in bag.messages(&selection.to_filter())? {
            let msg = RawMessage::from(msg?);
            let Some(c) = counts.get_mut(msg.topic.as_str()) else {
                continue;
            };
            c.1 += 1;
            sink.write(&msg)?;
            range = Some(match range {
                None => (msg.log_time, msg.log_time),
                Some((a, b)) => (a.min(msg.log_time), b.max(msg.log_time)),
            });
            n += 1;
            if n.is_multiple_of(256) {
                bar.set_position(n);
            }
        }
        bar.finish_and_clear();
        let written = sink.finish()?;
        Ok(CopySummary {
            input: input.to_path_buf(),
            output: output.to_path_buf(),
            topics: counts,
            message_count: n,
            time_range: range,
            output_size: std::fs::metadata(&written.mcap_path)
                .map(|m| m.len())
                .unwrap_or(0),
        })
    })();
    match result {
        Ok(summary) if as_file => {
            std::fs::rename(&target, output).with_context(|| {
                format!(
                    "{}: cannot move the finished bag into place",
                    output.display()
                )
            })?;
            Ok(summary)
        }
        Ok(summary) => Ok(summary),
        Err(e) => {
            if as_file {
                let _ = std::fs::remove_file(&target);
            }
            Err(e)
        }
    }
}

/// Runs `bag convert`.
pub fn run_convert(args: &ConvertArgs, out: &mut dyn Write) -> Result<()> {
    let summary = copy(&args.input, &args.output, &Selection::default())?;
    if args.json {
        writeln!(out, "{}", summary.to_json("convert"))?;
    } else {
        summary.write_text("converted", out)?;
    }
    Ok(())
}

/// Runs `bag filter`.
pub fn run_filter(args: &FilterArgs, out: &mut dyn Write) -> Result<()> {
    let mut selection = Selection {
        topics: (!args.topics.is_empty()).then(|| args.topics.clone()),
        start_ns: args.start,
        end_ns: args.end,
    };
    if args.start_offset.is_some() || args.end_offset.is_some() {
        let start = source::open(&args.input)?.info().start_ns;
        let offset = |s: f64, flag: &str| -> Result<u64> {
            if !(s.is_finite() && s >= 0.0) {
                bail!("--{flag} must be a finite number of seconds >= 0 (got {s})");
            }
            Ok(start.saturating_add((s * 1e9).round() as u64))
        };
        if let Some(s) = args.start_offset {
            selection.start_ns = Some(offset(s, "start-offset")?);
        }
        if let Some(s) = args.end_offset {
            selection.end_ns = Some(offset(s, "end-offset")?);
        }
    }
    if let (Some(a), Some(b)) = (selection.start_ns, selection.end_ns)
        && a > b
    {
        bail!("the time range is empty: start {a} ns is after end {b} ns");
    }
    let summary = copy(&args.input, &args.output, &selection)?;
    if args.json {
        let mut v = summary.to_json("filter");
        v["selection"] = json!({
            "topics": selection.topics,
            "start_ns": selection.start_ns,
            "end_ns": selection.end_ns,
        });
        writeln!(out, "{v}")?;
    } else {
        summary.write_text("kept", out)?;
    }
    Ok(())
}
