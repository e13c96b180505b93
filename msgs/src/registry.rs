//! Lookups by type name for every message type this crate knows: `.msg` text, rosbag2 `ros2msg`
//! schema, RIHS01 type hash and DDS type name.
//!
//! Entry points: [`definition`], [`schema`], [`type_hash`], [`dds_type`], [`known_types`].
//! Names may be given as `pkg/msg/Type` or in the old form `pkg/Type`.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::sync::OnceLock;

use sha2::{Digest, Sha256};

use crate::RosMessage;
use crate::spec::{
    ArrayKind, BaseType, MsgField, Primitive, msg_dependencies, normalize_type_name, parse_msg,
    split_type_name,
};

macro_rules! table {
    ($($t:ty),* $(,)?) => { &[$((<$t>::ROS_TYPE, <$t>::DEFINITION)),*] };
}

/// `(ros_type, .msg text)` of every known type, in package order.
static TABLE: &[(&str, &str)] = crate::for_each_message_type!(table);

struct Derived {
    schema: String,
    type_hash: String,
}

fn text_of(ros_type: &str) -> Option<&'static str> {
    TABLE.iter().find(|(n, _)| *n == ros_type).map(|(_, t)| *t)
}

fn derived() -> &'static HashMap<&'static str, Derived> {
    static CELL: OnceLock<HashMap<&'static str, Derived>> = OnceLock::new();
    CELL.get_or_init(|| {
        TABLE
            .iter()
            .filter_map(|(name, _)| {
                Some((
                    *name,
                    Derived {
                        schema: build_schema(name)?,
                        type_hash: build_type_hash(name)?,
                    },
                ))
            })
            .collect()
    })
}

/// The full names (`pkg/msg/Type`) of every known type.
pub fn known_types() -> impl Iterator<Item = &'static str> {
    TABLE.iter().map(|(n, _)| *n)
}

/// The `.msg` text of a known type, exactly as in its ROS package (`None` if unknown).
pub fn definition(ros_type: &str) -> Option<&'static str> {
    text_of(&normalize_type_name(ros_type)?)
}

/// The rosbag2 `ros2msg` schema of a known type: its own `.msg` text, then each transitive
/// dependency once, as `\n` + 80 `=` + `\nMSG: pkg/Type\n` + its text, in the depth-first,
/// sorted-dependency order of rosbag2's `LocalMessageDefinitionSource::get_full_text`.
pub fn schema(ros_type: &str) -> Option<String> {
    let name = normalize_type_name(ros_type)?;
    derived().get(name.as_str()).map(|d| d.schema.clone())
}

/// The REP-2011 type hash `RIHS01_<64 hex>` of a known type (what Iron+ `ros2 bag` stores as
/// `topic_type_hash`, and what `rosbags`' `hash_rihs01` computes).
pub fn type_hash(ros_type: &str) -> Option<String> {
    let name = normalize_type_name(ros_type)?;
    derived().get(name.as_str()).map(|d| d.type_hash.clone())
}

/// The DDS type name of a message type: `pkg::msg::dds_::Type_` (for any well-formed name, known
/// or not).
pub fn dds_type(ros_type: &str) -> Option<String> {
    let (pkg, ty) = split_type_name(ros_type)?;
    Some(format!("{pkg}::msg::dds_::{ty}_"))
}

fn build_schema(root: &str) -> Option<String> {
    fn append(name: &str, seen: &mut HashSet<String>, out: &mut String, depth: u32) -> Option<()> {
        if depth == 0 {
            return None;
        }
        let full = normalize_type_name(name)?;
        let text = text_of(&full)?;
        let (pkg, _) = split_type_name(&full)?;
        out.push_str(text);
        for dep in msg_dependencies(text, pkg) {
            if seen.insert(dep.clone()) {
                out.push('\n');
                out.push_str(&"=".repeat(80));
                out.push_str("\nMSG: ");
                out.push_str(&dep);
                out.push('\n');
                append(&dep, seen, out, depth - 1)?;
            }
        }
        Some(())
    }
    let mut out = String::new();
    append(root, &mut HashSet::new(), &mut out, 50)?;
    Some(out)
}

/// `type_id` values of `type_description_interfaces/msg/FieldType`.
fn field_type_id(base: &BaseType) -> u8 {
    match base {
        BaseType::Nested(_) => 1,
        BaseType::Primitive(p) => match p {
            Primitive::Int8 => 2,
            Primitive::Uint8 => 3,
            Primitive::Int16 => 4,
            Primitive::Uint16 => 5,
            Primitive::Int32 => 6,
            Primitive::Uint32 => 7,
            Primitive::Int64 => 8,
            Primitive::Uint64 => 9,
            Primitive::Float32 => 10,
            Primitive::Float64 => 11,
            Primitive::Char => 13,
            Primitive::Bool => 15,
            Primitive::Byte => 16,
        },
        BaseType::String { bound: None } => 17,
        BaseType::WString { bound: None } => 18,
        BaseType::String { bound: Some(_) } => 21,
        BaseType::WString { bound: Some(_) } => 22,
    }
}

fn json_str(s: &str) -> String {
    // ASCII identifiers only in practice; serde_json's escaping equals Python's for ASCII.
    serde_json::to_string(s).unwrap_or_default()
}

fn field_json(f: &MsgField) -> String {
    let (increment, capacity) = match f.ty.array {
        ArrayKind::Scalar => (0, 0),
        ArrayKind::Fixed(n) => (48, n),
        ArrayKind::Bounded(n) => (96, n),
        ArrayKind::Unbounded => (144, 0),
    };
    let string_capacity = match f.ty.base {
        BaseType::String { bound: Some(b) } | BaseType::WString { bound: Some(b) } => b,
        _ => 0,
    };
    let nested = match &f.ty.base {
        BaseType::Nested(n) => n.as_str(),
        _ => "",
    };
    format!(
        "{{\"name\": {}, \"type\": {{\"type_id\": {}, \"capacity\": {capacity}, \"string_capacity\": {string_capacity}, \"nested_type_name\": {}}}}}",
        json_str(&f.name),
        u32::from(field_type_id(&f.ty.base)) + increment,
        json_str(nested)
    )
}

/// RIHS01 per REP-2011: SHA-256 of the JSON of the type description (fields only, no defaults,
/// no constants; an empty struct gets `uint8 structure_needs_at_least_one_member`) and all
/// referenced descriptions sorted by name, in Python `json.dumps` formatting.
fn build_type_hash(root: &str) -> Option<String> {
    let mut structs: BTreeMap<String, String> = BTreeMap::new();
    let mut stack = vec![normalize_type_name(root)?];
    while let Some(name) = stack.pop() {
        if structs.contains_key(&name) {
            continue;
        }
        let spec = parse_msg(&name, text_of(&name)?).ok()?;
        let mut fields = spec.fields;
        if fields.is_empty() {
            fields.push(MsgField {
                name: "structure_needs_at_least_one_member".into(),
                ty: crate::spec::FieldType {
                    base: BaseType::Primitive(Primitive::Uint8),
                    array: ArrayKind::Scalar,
                },
                default: None,
            });
        }
        for f in &fields {
            if let BaseType::Nested(n) = &f.ty.base {
                stack.push(n.clone());
            }
        }
        let fields_json: Vec<String> = fields.iter().map(field_json).collect();
        structs.insert(
            name.clone(),
            format!(
                "{{\"type_name\": {}, \"fields\": [{}]}}",
                json_str(&name),
                fields_json.join(", ")
            ),
        );
    }
    let root = normalize_type_name(root)?;
    let own = structs.get(&root)?.clone();
    let refs: Vec<&str> = structs
        .iter()
        .filter(|(k, _)| **k != root)
        .map(|(_, v)| v.as_str())
        .collect();
    let json = format!(
        "{{\"type_description\": {own}, \"referenced_type_descriptions\": [{}]}}",
        refs.join(", ")
    );
    let digest = Sha256::digest(json.as_bytes());
    let hex: String = digest.iter().map(|b| format!("{b:02x}")).collect();
    Some(format!("RIHS01_{hex}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_type_has_schema_and_hash() {
        for name in known_types() {
            assert!(schema(name).is_some(), "{name} schema");
            assert!(type_hash(name).is_some(), "{name} hash");
            assert!(
                parse_msg(name, definition(name).unwrap()).is_ok(),
                "{name} parses"
            );
        }
        assert_eq!(derived().len(), TABLE.len());
    }

    #[test]
    fn old_names_and_unknown_names() {
        assert_eq!(
            definition("sensor_msgs/LaserScan"),
            definition("sensor_msgs/msg/LaserScan")
        );
        assert!(definition("sensor_msgs/msg/LaserScan").is_some());
        assert!(definition("nav2_msgs/msg/Costmap").is_none());
        assert!(schema("garbage").is_none());
        assert_eq!(
            dds_type("sensor_msgs/LaserScan").unwrap(),
            "sensor_msgs::msg::dds_::LaserScan_"
        );
    }

    /// Values recorded by rosbag2 (Rolling) in Nav2's cm_moving_obstacle bag (channel metadata
    /// `topic_type_hash`), i.e. computed by rosidl itself.
    #[test]
    fn type_hashes_match_rosidl_values_recorded_in_a_real_bag() {
        assert_eq!(
            type_hash("geometry_msgs/msg/Twist").unwrap(),
            "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"
        );
        assert_eq!(
            type_hash("rosgraph_msgs/msg/Clock").unwrap(),
            "RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564"
        );
    }

    /// The schema text rosbag2 (Rolling) wrote into the same bag for /cmd_vel_smoothed.
    #[test]
    fn twist_schema_matches_rosbag2_byte_for_byte() {
        let expected = "# This expresses velocity in free space broken into its linear and angular parts.\n\nVector3  linear\nVector3  angular\n\n================================================================================\nMSG: geometry_msgs/Vector3\n# This represents a vector in free space.\n\n# This is semantically different than a point.\n# A vector is always anchored at the origin.\n# When a transform is applied to a vector, only the rotational component is applied.\n\nfloat64 x\nfloat64 y\nfloat64 z\n";
        assert_eq!(schema("geometry_msgs/msg/Twist").unwrap(), expected);
    }
}
