//! A fast reader for the block-style YAML that rosbag2 writes (`metadata.yaml`, the `rosbag2`
//! MCAP metadata record, channel `offered_qos_profiles`), used before falling back to
//! `serde_yaml_ng`: `serde_yaml_ng` spends tens of microseconds on each of these small documents,
//! which dominated opening a bag.
//!
//! [`parse`] accepts only a strict subset and returns `None` for anything else (then the caller
//! uses `serde_yaml_ng`): block mappings and sequences indented with spaces, `- key: value` items,
//! plain scalars made of `[A-Za-z0-9_./-]` that start with a letter, `/` or `_`, decimal
//! integers without leading zeros, `true`/`false`, `~`/`null`, `""`/`''`, `[]` and `{}`. On that
//! subset the result equals `serde_yaml_ng::from_str` (a test checks every real bag's YAML).

use serde_yaml_ng::{Mapping, Value};

/// Parse `text` if it is in the subset; `None` otherwise.
pub(crate) fn parse(text: &str) -> Option<Value> {
    let mut lines: Vec<(usize, &str)> = Vec::new();
    for raw in text.lines() {
        let content = raw.trim_start_matches(' ');
        if content.trim().is_empty() {
            continue;
        }
        if content.starts_with(['#', '\t', '%'])
            || content.starts_with("---")
            || content.contains('\t')
        {
            return None;
        }
        lines.push((raw.len() - content.len(), content.trim_end()));
    }
    if lines.is_empty() {
        return None;
    }
    let mut i = 0;
    let indent = lines[0].0;
    let v = block(&mut lines, &mut i, indent, 0)?;
    (i == lines.len()).then_some(v)
}

fn is_item(content: &str) -> bool {
    content == "-" || content.starts_with("- ")
}

/// Nesting deeper than this is left to serde_yaml_ng (and its recursion limit).
const MAX_DEPTH: usize = 32;

fn block(lines: &mut [(usize, &str)], i: &mut usize, indent: usize, depth: usize) -> Option<Value> {
    if depth > MAX_DEPTH {
        return None;
    }
    if is_item(lines.get(*i)?.1) {
        seq(lines, i, indent, depth + 1)
    } else {
        map(lines, i, indent, depth + 1)
    }
}

fn seq(lines: &mut [(usize, &str)], i: &mut usize, indent: usize, depth: usize) -> Option<Value> {
    let mut items = Vec::new();
    while let Some(&(ind, content)) = lines.get(*i) {
        if ind != indent || !is_item(content) {
            break;
        }
        let rest = content[1..].trim_start_matches(' ');
        if rest.is_empty() {
            *i += 1;
            match lines.get(*i) {
                Some(&(next, _)) if next > indent => items.push(block(lines, i, next, depth)?),
                _ => items.push(Value::Null),
            }
        } else {
            // The item's content starts a block at its own column.
            let col = indent + (content.len() - rest.len());
            lines[*i] = (col, rest);
            if rest.contains(": ") || rest.ends_with(':') || is_item(rest) {
                items.push(block(lines, i, col, depth)?);
            } else {
                items.push(scalar(rest)?);
                *i += 1;
            }
        }
    }
    Some(Value::Sequence(items))
}

fn map(lines: &mut [(usize, &str)], i: &mut usize, indent: usize, depth: usize) -> Option<Value> {
    let mut m = Mapping::new();
    while let Some(&(ind, content)) = lines.get(*i) {
        if ind < indent {
            break;
        }
        if ind > indent || is_item(content) {
            return None;
        }
        let (key, rest) = match content.find(": ") {
            Some(p) => (&content[..p], content[p + 2..].trim_start_matches(' ')),
            None => (content.strip_suffix(':')?, ""),
        };
        let key = match scalar(key)? {
            k @ Value::String(_) => k,
            _ => return None,
        };
        if m.contains_key(&key) {
            return None;
        }
        *i += 1;
        let value = if rest.is_empty() {
            match lines.get(*i) {
                // a plain scalar continued on the next line (`key:` then the value, deeper)
                Some(&(next, c))
                    if next > indent && !is_item(c) && !c.contains(": ") && !c.ends_with(':') =>
                {
                    *i += 1;
                    scalar(c)?
                }
                Some(&(next, c)) if next > indent || (next == indent && is_item(c)) => {
                    block(lines, i, next, depth)?
                }
                _ => Value::Null,
            }
        } else {
            scalar(rest)?
        };
        m.insert(key, value);
    }
    Some(Value::Mapping(m))
}

fn quoted(s: &str) -> Option<String> {
    if s.len() >= 2 && s.starts_with('\'') && s.ends_with('\'') {
        let inner = &s[1..s.len() - 1];
        return (!inner.contains('\'')).then(|| inner.to_string());
    }
    let inner = s.strip_prefix('"')?.strip_suffix('"')?;
    let mut out = String::with_capacity(inner.len());
    let mut chars = inner.chars();
    while let Some(c) = chars.next() {
        match c {
            '"' => return None,
            '\\' => out.push(match chars.next()? {
                'n' => '\n',
                't' => '\t',
                '"' => '"',
                '\\' => '\\',
                '/' => '/',
                _ => return None,
            }),
            c => out.push(c),
        }
    }
    Some(out)
}

fn scalar(s: &str) -> Option<Value> {
    if s.starts_with(['"', '\'']) {
        return quoted(s).map(Value::String);
    }
    Some(match s {
        "[]" => Value::Sequence(Vec::new()),
        "{}" => Value::Mapping(Mapping::new()),
        "~" | "null" | "Null" | "NULL" => Value::Null,
        "true" | "True" | "TRUE" => Value::Bool(true),
        "false" | "False" | "FALSE" => Value::Bool(false),
        _ => {
            let digits = s.strip_prefix('-').unwrap_or(s);
            if !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit()) {
                if digits.len() > 1 && digits.starts_with('0') {
                    return None;
                }
                return if s.starts_with('-') {
                    s.parse::<i64>().ok().map(|v| Value::Number(v.into()))
                } else {
                    s.parse::<u64>().ok().map(|v| Value::Number(v.into()))
                };
            }
            let first = s.bytes().next()?;
            let lower = s.to_ascii_lowercase();
            if !(first.is_ascii_alphabetic() || first == b'/' || first == b'_')
                || !s
                    .bytes()
                    .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'.' | b'/' | b'-'))
                || matches!(
                    lower.as_str(),
                    "inf" | "infinity" | "nan" | "yes" | "no" | "on" | "off" | "y" | "n"
                )
            {
                return None;
            }
            Value::String(s.to_string())
        }
    })
}

/// `parse`, else `serde_yaml_ng`.
pub(crate) fn from_str(text: &str) -> Result<Value, serde_yaml_ng::Error> {
    match parse(text) {
        Some(v) => Ok(v),
        None => serde_yaml_ng::from_str(text),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn same(text: &str) {
        let fast = parse(text).unwrap_or_else(|| panic!("not in the subset:\n{text}"));
        let slow: Value = serde_yaml_ng::from_str(text).unwrap();
        assert_eq!(fast, slow, "{text}");
    }

    #[test]
    fn subset_matches_serde_yaml_ng() {
        same("a: 1\nb:\n  c: x\n  d: -3\ne:\n- 1\n- 2\nf: []\ng: \"\"\nh: ~\ni: true\n");
        same(
            "- history: keep_last\n  depth: 10\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n- history: unknown\n  depth: 0\n",
        );
        same(
            "rosbag2_bagfile_information:\n  version: 5\n  relative_file_paths:\n    - my_bag_0.db3\n  topics_with_message_count:\n    - topic_metadata:\n        name: /scan\n        type: sensor_msgs/msg/LaserScan\n        offered_qos_profiles: []\n      message_count: 3\n  custom_data: {}\n",
        );
        same("x:\n  - - 1\n    - 2\n  -\n    a: b\n");
        same("a:\n  h: \n    RIHS01_64c1\n  b: 1\n");
        same("q: \"- history: 3\\n  depth: 0 \\\"x\\\" \\\\ /\"\nr: 'a b: c'\ns: ''\n");
    }

    #[test]
    fn outside_the_subset_falls_back() {
        for t in [
            "a: \"bad \\x escape\"",
            "a: 'it''s'",
            "a: 1.5",
            "a: 0x10",
            "a: yes",
            "a: two words",
            "a: |\n  block",
            "# c\na: 1",
            "a: 1\n  b: 2",
            "a: 1\na: 2",
            "a: 01",
            "a: .inf",
            "a: {x: 1}",
            "- a\n  b",
            &"- ".repeat(100_000),
        ] {
            assert!(parse(t).is_none(), "{t}");
            let _ = from_str(t);
        }
    }

    /// Every YAML document of the real bags (metadata.yaml, rosbag2 MCAP metadata records,
    /// channel QoS): where the fast reader accepts it, it equals serde_yaml_ng; the Mumble bags'
    /// documents are all in the subset (so the fast path is the one that runs there).
    #[test]
    fn real_bag_yaml_matches_serde_yaml_ng() {
        let shared = std::env::var_os("STE_SHARED_DIR")
            .map(std::path::PathBuf::from)
            .unwrap_or_else(|| {
                std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared")
            });
        let real = shared.join("bags/real");
        if !real.is_dir() {
            assert!(
                std::env::var("STE_REQUIRE_ORACLES").as_deref() != Ok("1"),
                "shared dir absent"
            );
            println!("SKIP: shared dir absent");
            return;
        }
        let mut docs: Vec<(std::path::PathBuf, String)> = Vec::new();
        let mut stack = vec![real];
        while let Some(d) = stack.pop() {
            for e in std::fs::read_dir(&d).unwrap() {
                let p = e.unwrap().path();
                if p.is_dir() {
                    stack.push(p);
                } else if p.file_name().is_some_and(|n| n == "metadata.yaml") {
                    docs.push((p.clone(), std::fs::read_to_string(&p).unwrap()));
                } else if p.extension().is_some_and(|e| e == "mcap")
                    && let Ok(src) = crate::mcap_read::Source::map(&p)
                    && let Ok(f) = crate::mcap_read::McapFile::open(&p, src)
                {
                    for (_, md) in &f.metadata {
                        docs.extend(md.values().map(|v| (p.clone(), v.clone())));
                    }
                    for ch in f.channels.values() {
                        docs.extend(ch.metadata.values().map(|v| (p.clone(), v.clone())));
                    }
                }
            }
        }
        let (mut fast, mut mumble_slow) = (0, 0);
        for (p, text) in &docs {
            let Ok(slow) = serde_yaml_ng::from_str::<Value>(text) else {
                continue;
            };
            match parse(text) {
                Some(v) => {
                    assert_eq!(v, slow, "{}: {text}", p.display());
                    fast += 1;
                }
                None if p.to_string_lossy().contains("mumble") && text.contains(':') => {
                    mumble_slow += 1;
                    println!("{}: not in the subset:\n{text}", p.display());
                }
                None => {}
            }
        }
        println!("{} documents, {fast} in the fast subset", docs.len());
        assert!(fast > 10, "{fast}");
        assert_eq!(mumble_slow, 0);
    }
}
