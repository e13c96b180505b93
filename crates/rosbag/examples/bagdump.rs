//! Print a bag's info and (with `--json`) every message as one JSON line: a debugging aid.

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let Some(path) = args.get(1) else {
        eprintln!("usage: bagdump PATH [--json]");
        std::process::exit(2);
    };
    let bag = ste_rosbag::Bag::open(path)?;
    let info = bag.info();
    eprintln!(
        "storage {} files {} start {} end {} duration {} messages {}",
        info.storage,
        info.files.len(),
        info.start_ns,
        info.end_ns,
        info.duration_ns,
        info.message_count
    );
    for t in &info.topics {
        eprintln!(
            "  {} {} {} x{} qos={} def={}",
            t.name,
            t.type_name,
            t.serialization_format,
            t.message_count,
            t.offered_qos_profiles.len(),
            t.definition
                .as_ref()
                .map_or("none", |d| if d.from_bag { "bag" } else { "ste-msgs" })
        );
    }
    if args.iter().any(|a| a == "--json") {
        for m in bag.messages(&ste_rosbag::Filter::all())? {
            let m = m?;
            let v = bag.decode(&m)?;
            println!(
                "{{\"topic\":{:?},\"log_time_ns\":{},\"msg\":{}}}",
                &*m.topic,
                m.log_time_ns,
                serde_json::to_string(&v)?
            );
        }
    }
    Ok(())
}
