//! Human-readable output: decoded messages as YAML (the layout of `ros2 topic echo`), times, sizes.
//!
//! Entry points: [`write_message_yaml`], [`format_time`], [`format_duration`], [`format_size`].

use std::io::{self, Write};

use ste_rosbag::value::{MessageValue, Value};

/// How `bag echo` prints a message as text.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct YamlOptions {
    /// Arrays and strings longer than this are cut, with a `'...'` line (`ros2 topic echo`'s
    /// `--truncate-length`, default 128); `None` prints everything.
    pub truncate_length: Option<usize>,
    /// Replace arrays by `'<array type: T, length: N>'`-like summaries (`--no-arr`).
    pub no_arr: bool,
}

impl Default for YamlOptions {
    fn default() -> Self {
        YamlOptions {
            truncate_length: Some(128),
            no_arr: false,
        }
    }
}

/// A float the way Python (and so `ros2 topic echo`) prints it: shortest round-trip digits of the
/// f64 value, always with a `.` or an exponent; YAML's `.inf`, `-.inf`, `.nan`.
pub fn format_float(v: f64) -> String {
    if v.is_nan() {
        ".nan".into()
    } else if v.is_infinite() {
        if v > 0.0 {
            ".inf".into()
        } else {
            "-.inf".into()
        }
    } else {
        format!("{v:?}")
    }
}

/// Quote a string for YAML when it would not read back as the same plain string.
pub fn yaml_string(s: &str) -> String {
    let plain = !s.is_empty()
        && s.chars().all(|c| {
            c.is_ascii_alphanumeric() || "_/.-+ ".contains(c) || (!c.is_ascii() && !c.is_control())
        })
        && !s.starts_with([' ', '-', '.', '+'])
        && !s.ends_with(' ')
        && !matches!(
            s.to_ascii_lowercase().as_str(),
            "true" | "false" | "yes" | "no" | "on" | "off" | "null" | "~" | "y" | "n"
        )
        && s.parse::<f64>().is_err();
    if plain {
        s.to_string()
    } else if s.chars().any(|c| c.is_control()) {
        // A JSON string is a valid YAML double-quoted scalar.
        serde_json::Value::String(s.to_string()).to_string()
    } else {
        format!("'{}'", s.replace('\'', "''"))
    }
}

fn scalar(v: &Value) -> Option<String> {
    Some(match v {
        Value::Bool(b) => b.to_string(),
        Value::I8(x) => x.to_string(),
        Value::U8(x) => x.to_string(),
        Value::I16(x) => x.to_string(),
        Value::U16(x) => x.to_string(),
        Value::I32(x) => x.to_string(),
        Value::U32(x) => x.to_string(),
        Value::I64(x) => x.to_string(),
        Value::U64(x) => x.to_string(),
        Value::F32(x) => format_float(f64::from(*x)),
        Value::F64(x) => format_float(*x),
        Value::String(s) => yaml_string(s),
        _ => return None,
    })
}

fn truncated_str(s: &str, opts: &YamlOptions) -> Value {
    match opts.truncate_length {
        Some(n) if s.chars().count() > n => {
            Value::String(format!("{}...", s.chars().take(n).collect::<String>()))
        }
        _ => Value::String(s.to_string()),
    }
}

/// Writes one message as YAML at `indent` spaces (fields in definition order), no `---`.
pub fn write_message_yaml(
    out: &mut dyn Write,
    msg: &MessageValue,
    indent: usize,
    opts: &YamlOptions,
) -> io::Result<()> {
    if msg.fields.is_empty() {
        return writeln!(out, "{:indent$}{{}}", "");
    }
    for (name, value) in msg.iter() {
        write_field(out, name, value, indent, opts)?;
    }
    Ok(())
}

fn write_field(
    out: &mut dyn Write,
    name: &str,
    value: &Value,
    indent: usize,
    opts: &YamlOptions,
) -> io::Result<()> {
    let pad = " ".repeat(indent);
    match value {
        Value::Message(m) => {
            if m.fields.is_empty() {
                writeln!(out, "{pad}{name}: {{}}")
            } else {
                writeln!(out, "{pad}{name}:")?;
                write_message_yaml(out, m, indent + 2, opts)
            }
        }
        Value::Array(items) => write_list(out, &pad, name, items, indent, opts),
        typed if typed.len().is_some() => {
            let items = typed.to_values().unwrap_or_default();
            write_list(out, &pad, name, &items, indent, opts)
        }
        Value::String(s) => writeln!(
            out,
            "{pad}{name}: {}",
            scalar(&truncated_str(s, opts)).unwrap_or_default()
        ),
        other => writeln!(out, "{pad}{name}: {}", scalar(other).unwrap_or_default()),
    }
}

fn write_list(
    out: &mut dyn Write,
    pad: &str,
    name: &str,
    items: &[Value],
    indent: usize,
    opts: &YamlOptions,
) -> io::Result<()> {
    if items.is_empty() {
        return writeln!(out, "{pad}{name}: []");
    }
    if opts.no_arr {
        return writeln!(out, "{pad}{name}: '<array of length {}>'", items.len());
    }
    writeln!(out, "{pad}{name}:")?;
    let shown = opts
        .truncate_length
        .map_or(items.len(), |n| n.min(items.len()));
    for item in &items[..shown] {
        match item {
            Value::Message(m) if !m.fields.is_empty() => {
                // First field on the dash line, the others aligned under it.
                let mut buf = Vec::new();
                write_message_yaml(&mut buf, m, indent + 2, opts)?;
                let text = String::from_utf8_lossy(&buf);
                let mut lines = text.lines();
                if let Some(first) = lines.next() {
                    writeln!(out, "{pad}- {}", first.trim_start())?;
                }
                for line in lines {
                    writeln!(out, "{line}")?;
                }
            }
            nested if nested.len().is_some() => {
                // Nested arrays do not occur in ROS messages; print inline as JSON.
                writeln!(out, "{pad}- {}", item.to_json())?;
            }
            Value::String(s) => writeln!(
                out,
                "{pad}- {}",
                scalar(&truncated_str(s, opts)).unwrap_or_default()
            )?,
            other => writeln!(
                out,
                "{pad}- {}",
                scalar(other).unwrap_or_else(|| "{}".into())
            )?,
        }
    }
    if shown < items.len() {
        writeln!(out, "{pad}- '...'")?;
    }
    Ok(())
}

/// Writes a decoded value as JSON, fields in definition order. Numbers are exact: `float32`
/// values are printed as the shortest text of their (exact) `f64` value, as Python and `rosbags`
/// show them; non-finite floats become the strings `"NaN"`, `"Infinity"`, `"-Infinity"` (the
/// convention of `ste_rosbag::value`); byte arrays are arrays of integers.
pub fn write_json(out: &mut String, v: &Value) {
    use std::fmt::Write as _;
    fn ints<T: std::fmt::Display>(out: &mut String, v: &[T]) {
        out.push('[');
        for (i, x) in v.iter().enumerate() {
            if i > 0 {
                out.push(',');
            }
            let _ = write!(out, "{x}");
        }
        out.push(']');
    }
    fn float(out: &mut String, x: f64) {
        if x.is_nan() {
            out.push_str("\"NaN\"");
        } else if x.is_infinite() {
            out.push_str(if x > 0.0 {
                "\"Infinity\""
            } else {
                "\"-Infinity\""
            });
        } else {
            let _ = write!(out, "{x:?}");
        }
    }
    match v {
        Value::Bool(b) => out.push_str(if *b { "true" } else { "false" }),
        Value::I8(x) => {
            let _ = write!(out, "{x}");
        }
        Value::U8(x) => {
            let _ = write!(out, "{x}");
        }
        Value::I16(x) => {
            let _ = write!(out, "{x}");
        }
        Value::U16(x) => {
            let _ = write!(out, "{x}");
        }
        Value::I32(x) => {
            let _ = write!(out, "{x}");
        }
        Value::U32(x) => {
            let _ = write!(out, "{x}");
        }
        Value::I64(x) => {
            let _ = write!(out, "{x}");
        }
        Value::U64(x) => {
            let _ = write!(out, "{x}");
        }
        Value::F32(x) => float(out, f64::from(*x)),
        Value::F64(x) => float(out, *x),
        Value::String(s) => out.push_str(&serde_json::Value::String(s.clone()).to_string()),
        Value::Bytes(v) => ints(out, v),
        Value::Bools(v) => {
            out.push('[');
            for (i, x) in v.iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                out.push_str(if *x { "true" } else { "false" });
            }
            out.push(']');
        }
        Value::I8s(v) => ints(out, v),
        Value::I16s(v) => ints(out, v),
        Value::U16s(v) => ints(out, v),
        Value::I32s(v) => ints(out, v),
        Value::U32s(v) => ints(out, v),
        Value::I64s(v) => ints(out, v),
        Value::U64s(v) => ints(out, v),
        Value::F32s(v) => {
            out.push('[');
            for (i, x) in v.iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                float(out, f64::from(*x));
            }
            out.push(']');
        }
        Value::F64s(v) => {
            out.push('[');
            for (i, x) in v.iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                float(out, *x);
            }
            out.push(']');
        }
        Value::Array(items) => {
            out.push('[');
            for (i, x) in items.iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                write_json(out, x);
            }
            out.push(']');
        }
        Value::Message(m) => write_json_message(out, m),
    }
}

/// Writes a decoded message as a JSON object, fields in definition order (see [`write_json`]).
pub fn write_json_message(out: &mut String, m: &MessageValue) {
    out.push('{');
    for (i, (name, value)) in m.iter().enumerate() {
        if i > 0 {
            out.push(',');
        }
        out.push_str(&serde_json::Value::String(name.to_string()).to_string());
        out.push(':');
        write_json(out, value);
    }
    out.push('}');
}

/// Civil date (year, month 1–12, day 1–31) of a day count since 1970-01-01 (H. Hinnant's algorithm).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (if m <= 2 { y + 1 } else { y }, m, d)
}

/// A time in ns since the Unix epoch as `ros2 bag info` shows it, in UTC:
/// `Mar  8 2025 00:50:31.941532501 UTC (1741395031.941532501)`.
pub fn format_time(ns: u64) -> String {
    const MONTHS: [&str; 12] = [
        "Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec",
    ];
    let secs = ns / 1_000_000_000;
    let frac = ns % 1_000_000_000;
    let (y, m, d) = civil_from_days((secs / 86_400) as i64);
    let sod = secs % 86_400;
    format!(
        "{} {d:>2} {y} {:02}:{:02}:{:02}.{frac:09} UTC ({secs}.{frac:09})",
        MONTHS[(m - 1) as usize],
        sod / 3600,
        (sod / 60) % 60,
        sod % 60
    )
}

/// A duration in ns as `ros2 bag info` shows it: `19.627177515s`.
pub fn format_duration(ns: u64) -> String {
    format!("{}.{:09}s", ns / 1_000_000_000, ns % 1_000_000_000)
}

/// A byte count with binary units: `2.6 MiB`.
pub fn format_size(bytes: u64) -> String {
    const UNITS: [&str; 5] = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut v = bytes as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{bytes} B")
    } else {
        format!("{v:.1} {}", UNITS[u])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_match_ros2_bag_info_layout() {
        // 1741395031.941532501 = 2025-03-08T00:50:31.941532501Z (checked with `date -u -d @1741395031`).
        assert_eq!(
            format_time(1_741_395_031_941_532_501),
            "Mar  8 2025 00:50:31.941532501 UTC (1741395031.941532501)"
        );
        assert_eq!(
            format_time(0),
            "Jan  1 1970 00:00:00.000000000 UTC (0.000000000)"
        );
        assert_eq!(
            format_time(1_767_225_600_000_000_000),
            "Jan  1 2026 00:00:00.000000000 UTC (1767225600.000000000)"
        );
        // Leap day.
        assert_eq!(&format_time(951_782_400_000_000_000)[..11], "Feb 29 2000");
        assert_eq!(format_duration(19_627_177_515), "19.627177515s");
        assert_eq!(format_size(2_768_646), "2.6 MiB");
        assert_eq!(format_size(10), "10 B");
    }

    #[test]
    fn json_is_exact_and_ordered() {
        let mut out = String::new();
        write_json(
            &mut out,
            &Value::Array(vec![
                Value::F32(0.1),
                Value::F32(f32::INFINITY),
                Value::F64(f64::NAN),
                Value::F64(-1e-7),
                Value::U64(u64::MAX),
                Value::Bytes(vec![0, 255]),
                Value::String("\"é\n".into()),
            ]),
        );
        assert_eq!(
            out,
            r#"[0.10000000149011612,"Infinity","NaN",-1e-7,18446744073709551615,[0,255],"\"é\n"]"#
        );
        let back: serde_json::Value = serde_json::from_str(&out).expect("valid JSON");
        assert_eq!(back[0].as_f64(), Some(f64::from(0.1f32)));
    }

    #[test]
    fn floats_and_strings() {
        assert_eq!(format_float(1.0), "1.0");
        assert_eq!(format_float(f64::from(0.1f32)), "0.10000000149011612");
        assert_eq!(format_float(f64::INFINITY), ".inf");
        assert_eq!(format_float(f64::NAN), ".nan");
        assert_eq!(yaml_string("laser_frame"), "laser_frame");
        assert_eq!(yaml_string(""), "''");
        assert_eq!(yaml_string("true"), "'true'");
        assert_eq!(yaml_string("1.5"), "'1.5'");
        assert_eq!(yaml_string("it's: x"), "'it''s: x'");
        assert_eq!(yaml_string("a\nb"), "\"a\\nb\"");
    }
}
