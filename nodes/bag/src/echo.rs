//! `bag echo`: the messages of one topic, decoded by schema, as YAML text or JSON lines.

use std::io::Write;
use std::ops::ControlFlow;

use anyhow::{Context, Result, bail};

use crate::cli::EchoArgs;
use crate::source::{self, Selection};
use crate::text::{YamlOptions, write_json_message, write_message_yaml};

/// Runs `bag echo`.
pub fn run(args: &EchoArgs, out: &mut dyn Write) -> Result<()> {
    let bag = source::open(&args.bag)?;
    let info = bag.info();
    let Some(topic) = info.topic(&args.topic) else {
        let names: Vec<&str> = info.topics.iter().map(|t| t.name.as_str()).collect();
        bail!(
            "{}: no topic {:?} in the bag (topics: {})",
            args.bag.display(),
            args.topic,
            names.join(", ")
        );
    };
    // Parse the schema first, so a bad or missing definition fails before any output.
    bag.schema(&topic.name)?;
    let type_name = topic.type_name.clone();
    let opts = YamlOptions {
        truncate_length: (args.truncate_length > 0).then_some(args.truncate_length),
        no_arr: args.no_arr,
    };
    let selection = Selection {
        topics: Some(vec![args.topic.clone()]),
        start_ns: args.start,
        end_ns: args.end,
    };
    // Borrowed payloads (no copy per message); the first error stops the walk.
    let mut printed = 0u64;
    let mut failed: Option<anyhow::Error> = None;
    let mut line = String::new();
    bag.for_each_raw(&selection.to_filter(), |msg| {
        if args.limit.is_some_and(|n| printed >= n) {
            return ControlFlow::Break(());
        }
        let r = (|| -> Result<()> {
            let value = bag.decode_raw(&msg).with_context(|| {
                format!(
                    "decoding message {printed} of {} (log time {} ns) as {type_name}",
                    msg.topic, msg.log_time_ns
                )
            })?;
            if args.json {
                line.clear();
                line.push_str("{\"topic\":");
                line.push_str(&serde_json::Value::String(msg.topic.to_string()).to_string());
                line.push_str(&format!(",\"log_time_ns\":{},\"msg\":", msg.log_time_ns));
                write_json_message(&mut line, &value);
                line.push('}');
                writeln!(out, "{line}")?;
            } else {
                write_message_yaml(out, &value, 0, &opts)?;
                writeln!(out, "---")?;
            }
            Ok(())
        })();
        printed += 1;
        match r {
            Ok(()) => ControlFlow::Continue(()),
            Err(e) => {
                failed = Some(e);
                ControlFlow::Break(())
            }
        }
    })?;
    if let Some(e) = failed {
        return Err(e);
    }
    out.flush()?;
    Ok(())
}
