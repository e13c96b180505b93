//! A parser for ROS 2 `.msg` texts: fields, constants and dependencies.
//!
//! Entry points: [`parse_msg`] (one `.msg` text into a [`MsgSpec`]) and [`msg_dependencies`]
//! (the dependency set rosbag2 uses when it concatenates a `ros2msg` schema).
//!
//! The grammar is the one of `rosidl_adapter`: one field or constant per line, `#` starts a
//! comment (except inside a string constant's value), a field may carry a default value after its
//! name, array suffixes are `[]`, `[N]` and `[<=N]`, strings may be bounded (`string<=N`).

use std::collections::BTreeSet;

/// Primitive (non-nested, non-string) ROS 2 field types.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Primitive {
    /// `bool`
    Bool,
    /// `byte` (IDL `octet`)
    Byte,
    /// `char`
    Char,
    /// `float32`
    Float32,
    /// `float64`
    Float64,
    /// `int8`
    Int8,
    /// `uint8`
    Uint8,
    /// `int16`
    Int16,
    /// `uint16`
    Uint16,
    /// `int32`
    Int32,
    /// `uint32`
    Uint32,
    /// `int64`
    Int64,
    /// `uint64`
    Uint64,
}

impl Primitive {
    /// Parses a primitive type name (`"float64"`), `None` for anything else.
    pub fn from_name(name: &str) -> Option<Self> {
        Some(match name {
            "bool" => Self::Bool,
            "byte" => Self::Byte,
            "char" => Self::Char,
            "float32" => Self::Float32,
            "float64" => Self::Float64,
            "int8" => Self::Int8,
            "uint8" => Self::Uint8,
            "int16" => Self::Int16,
            "uint16" => Self::Uint16,
            "int32" => Self::Int32,
            "uint32" => Self::Uint32,
            "int64" => Self::Int64,
            "uint64" => Self::Uint64,
            _ => return None,
        })
    }

    /// The `.msg` spelling of this type.
    pub fn name(self) -> &'static str {
        match self {
            Self::Bool => "bool",
            Self::Byte => "byte",
            Self::Char => "char",
            Self::Float32 => "float32",
            Self::Float64 => "float64",
            Self::Int8 => "int8",
            Self::Uint8 => "uint8",
            Self::Int16 => "int16",
            Self::Uint16 => "uint16",
            Self::Int32 => "int32",
            Self::Uint32 => "uint32",
            Self::Int64 => "int64",
            Self::Uint64 => "uint64",
        }
    }

    /// Size in bytes on the CDR wire (also its CDR alignment).
    pub fn size(self) -> usize {
        match self {
            Self::Bool | Self::Byte | Self::Char | Self::Int8 | Self::Uint8 => 1,
            Self::Int16 | Self::Uint16 => 2,
            Self::Float32 | Self::Int32 | Self::Uint32 => 4,
            Self::Float64 | Self::Int64 | Self::Uint64 => 8,
        }
    }
}

/// The element type of a field.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum BaseType {
    /// A fixed-size primitive.
    Primitive(Primitive),
    /// `string` or `string<=N` (bound in bytes).
    String {
        /// Upper bound in bytes, `None` when unbounded.
        bound: Option<u64>,
    },
    /// `wstring` or `wstring<=N`.
    WString {
        /// Upper bound in characters, `None` when unbounded.
        bound: Option<u64>,
    },
    /// Another message, by its full name `pkg/msg/Type`.
    Nested(String),
}

/// Whether a field is a scalar, a fixed array or a sequence.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ArrayKind {
    /// A single value.
    Scalar,
    /// `T[N]`: exactly N values, no length on the wire.
    Fixed(u64),
    /// `T[<=N]`: a sequence of at most N values.
    Bounded(u64),
    /// `T[]`: a sequence of any length.
    Unbounded,
}

/// The full type of a field.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct FieldType {
    /// Element type.
    pub base: BaseType,
    /// Scalar, array or sequence.
    pub array: ArrayKind,
}

/// One field of a message.
#[derive(Debug, Clone, PartialEq)]
pub struct MsgField {
    /// Field name as written.
    pub name: String,
    /// Its type.
    pub ty: FieldType,
    /// Default value text as written after the name (`"1"` in `float64 w 1`), if any.
    pub default: Option<String>,
}

/// One constant (`uint8 OK=0`) of a message.
#[derive(Debug, Clone, PartialEq)]
pub struct MsgConstant {
    /// Constant name.
    pub name: String,
    /// Its type (never an array or nested).
    pub ty: FieldType,
    /// Value text as written after `=`, trimmed.
    pub value: String,
}

/// A parsed `.msg` definition.
#[derive(Debug, Clone, PartialEq)]
pub struct MsgSpec {
    /// Full name, `pkg/msg/Type`.
    pub ros_type: String,
    /// Fields in declaration order (wire order).
    pub fields: Vec<MsgField>,
    /// Constants in declaration order.
    pub constants: Vec<MsgConstant>,
}

/// A `.msg` text that does not parse.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{ros_type} line {line}: {cause}: {text:?}")]
pub struct SpecError {
    /// The type whose definition failed.
    pub ros_type: String,
    /// 1-based line number within that definition.
    pub line: usize,
    /// The offending line.
    pub text: String,
    /// What is wrong with it.
    pub cause: String,
}

/// Splits `pkg/Type` or `pkg/msg/Type` into `(pkg, Type)`; `None` for other shapes.
pub fn split_type_name(name: &str) -> Option<(&str, &str)> {
    let parts: Vec<&str> = name.split('/').collect();
    let ok = |s: &str| {
        !s.is_empty()
            && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
            && s.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
    };
    match parts.as_slice() {
        [pkg, ty] if ok(pkg) && ok(ty) => Some((pkg, ty)),
        [pkg, "msg", ty] if ok(pkg) && ok(ty) => Some((pkg, ty)),
        _ => None,
    }
}

/// Normalizes a message type name to `pkg/msg/Type` (accepts `pkg/Type`).
pub fn normalize_type_name(name: &str) -> Option<String> {
    split_type_name(name).map(|(p, t)| format!("{p}/msg/{t}"))
}

fn parse_bound(s: &str) -> Option<u64> {
    s.trim().parse::<u64>().ok()
}

/// Parses a type token such as `float64[36]`, `string<=10`, `Point[]` or `std_msgs/Header`.
fn parse_type_token(token: &str, package: &str) -> Result<FieldType, String> {
    let (base_str, array) = match token.find('[') {
        Some(i) => {
            let rest = &token[i + 1..];
            let inner = rest
                .strip_suffix(']')
                .ok_or_else(|| format!("unterminated array suffix in {token:?}"))?;
            let array = if inner.is_empty() {
                ArrayKind::Unbounded
            } else if let Some(b) = inner.strip_prefix("<=") {
                ArrayKind::Bounded(
                    parse_bound(b).ok_or_else(|| format!("bad sequence bound {inner:?}"))?,
                )
            } else {
                ArrayKind::Fixed(
                    parse_bound(inner).ok_or_else(|| format!("bad array size {inner:?}"))?,
                )
            };
            (&token[..i], array)
        }
        None => (token, ArrayKind::Scalar),
    };
    let base = if let Some(p) = Primitive::from_name(base_str) {
        BaseType::Primitive(p)
    } else if base_str == "string" {
        BaseType::String { bound: None }
    } else if base_str == "wstring" {
        BaseType::WString { bound: None }
    } else if let Some(b) = base_str.strip_prefix("string<=") {
        BaseType::String {
            bound: Some(parse_bound(b).ok_or_else(|| format!("bad string bound {b:?}"))?),
        }
    } else if let Some(b) = base_str.strip_prefix("wstring<=") {
        BaseType::WString {
            bound: Some(parse_bound(b).ok_or_else(|| format!("bad wstring bound {b:?}"))?),
        }
    } else if !base_str.contains('/') {
        let full = format!("{package}/{base_str}");
        BaseType::Nested(
            normalize_type_name(&full).ok_or_else(|| format!("bad type name {base_str:?}"))?,
        )
    } else {
        BaseType::Nested(
            normalize_type_name(base_str).ok_or_else(|| format!("bad type name {base_str:?}"))?,
        )
    };
    Ok(FieldType { base, array })
}

fn is_identifier(s: &str) -> bool {
    s.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
        && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// Parses one `.msg` text. `ros_type` is the type's own name (`pkg/msg/Type` or `pkg/Type`);
/// its package resolves relative field types (`Point` in geometry_msgs is `geometry_msgs/msg/Point`).
pub fn parse_msg(ros_type: &str, text: &str) -> Result<MsgSpec, SpecError> {
    let err = |line: usize, raw: &str, cause: String| SpecError {
        ros_type: ros_type.to_string(),
        line,
        text: raw.to_string(),
        cause,
    };
    let (package, _) = split_type_name(ros_type).ok_or_else(|| {
        err(
            0,
            ros_type,
            "not a message type name (want pkg/msg/Type)".into(),
        )
    })?;
    let mut spec = MsgSpec {
        ros_type: format!(
            "{package}/msg/{}",
            split_type_name(ros_type).map_or("", |t| t.1)
        ),
        fields: Vec::new(),
        constants: Vec::new(),
    };
    for (idx, raw) in text.lines().enumerate() {
        let lineno = idx + 1;
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let Some((type_token, rest)) = line.split_once(char::is_whitespace) else {
            return Err(err(lineno, raw, "a field needs a type and a name".into()));
        };
        let rest = rest.trim_start();
        // Constant: NAME=value (string constants keep '#' in their value).
        let name_end = rest
            .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
            .unwrap_or(rest.len());
        let after_name = rest[name_end..].trim_start();
        if let Some(value) = after_name.strip_prefix('=') {
            let name = &rest[..name_end];
            let ty = parse_type_token(type_token, package).map_err(|c| err(lineno, raw, c))?;
            if !is_identifier(name) {
                return Err(err(lineno, raw, format!("bad constant name {name:?}")));
            }
            if ty.array != ArrayKind::Scalar || matches!(ty.base, BaseType::Nested(_)) {
                return Err(err(
                    lineno,
                    raw,
                    "constants must be of a primitive or string type".into(),
                ));
            }
            let value = if matches!(ty.base, BaseType::String { .. } | BaseType::WString { .. }) {
                value.trim()
            } else {
                value.split('#').next().unwrap_or("").trim()
            };
            spec.constants.push(MsgConstant {
                name: name.to_string(),
                ty,
                value: value.to_string(),
            });
            continue;
        }
        let body = rest.split('#').next().unwrap_or("").trim();
        let (name, default) = match body.split_once(char::is_whitespace) {
            Some((n, d)) => (n, Some(d.trim().to_string())),
            None => (body, None),
        };
        if !is_identifier(name) {
            return Err(err(lineno, raw, format!("bad field name {name:?}")));
        }
        let ty = parse_type_token(type_token, package).map_err(|c| err(lineno, raw, c))?;
        spec.fields.push(MsgField {
            name: name.to_string(),
            ty,
            default,
        });
    }
    Ok(spec)
}

const RAW_PRIMITIVES: [&str; 14] = [
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string",
];

/// The dependency set rosbag2 computes for a `.msg` text when it writes a `ros2msg` schema
/// (`parse_msg_dependencies` in rosbag2_cpp): every field type token at the start of a line that is
/// not a primitive, relative names prefixed with `package/`, as written (`pkg/Type`), sorted.
pub fn msg_dependencies(text: &str, package: &str) -> BTreeSet<String> {
    let mut deps = BTreeSet::new();
    for line in text.lines() {
        let line = line.trim_start();
        let end = line
            .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_' || c == '/'))
            .unwrap_or(line.len());
        if end == 0 {
            continue;
        }
        let token = &line[..end];
        let mut rest = &line[end..];
        if let Some(r) = rest.strip_prefix('[') {
            match r.find(']') {
                Some(i) => rest = &r[i + 1..],
                None => continue,
            }
        }
        // The regex requires at least one whitespace after the type (a newline counts).
        if !(rest.is_empty() || rest.starts_with(char::is_whitespace)) {
            continue;
        }
        if RAW_PRIMITIVES.contains(&token) {
            continue;
        }
        if token.contains('/') {
            deps.insert(token.to_string());
        } else {
            deps.insert(format!("{package}/{token}"));
        }
    }
    deps
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_fields_constants_defaults_and_arrays() {
        let text = "# c\nbyte OK=0 # ok\nstring S=a # not a comment\nfloat64 w 1\nfloat64[36] covariance\nPoint[] points\nstd_msgs/Header header\nstring<=5 s\nint8[<=3] b\n";
        let spec = parse_msg("geometry_msgs/msg/X", text).unwrap();
        assert_eq!(spec.constants.len(), 2);
        assert_eq!(spec.constants[0].value, "0");
        assert_eq!(spec.constants[1].value, "a # not a comment");
        let f = &spec.fields;
        assert_eq!(f[0].default.as_deref(), Some("1"));
        assert_eq!(f[1].ty.array, ArrayKind::Fixed(36));
        assert_eq!(
            f[2].ty.base,
            BaseType::Nested("geometry_msgs/msg/Point".into())
        );
        assert_eq!(f[2].ty.array, ArrayKind::Unbounded);
        assert_eq!(f[3].ty.base, BaseType::Nested("std_msgs/msg/Header".into()));
        assert_eq!(f[4].ty.base, BaseType::String { bound: Some(5) });
        assert_eq!(f[5].ty.array, ArrayKind::Bounded(3));
    }

    #[test]
    fn bad_lines_are_errors_with_line_numbers() {
        let e = parse_msg("a/msg/B", "int32 x\nfloat64[ y\n").unwrap_err();
        assert_eq!(e.line, 2);
        assert!(parse_msg("a/msg/B", "int32\n").is_err());
        assert!(parse_msg("a/msg/B", "int32 9x\n").is_err());
        assert!(parse_msg("nonsense", "").is_err());
    }

    #[test]
    fn dependencies_are_sorted_and_qualified() {
        let deps = msg_dependencies(
            "std_msgs/Header header\n# Foo bar\nMapMetaData info\nint8[] data\n",
            "nav_msgs",
        );
        let v: Vec<_> = deps.into_iter().collect();
        assert_eq!(v, ["nav_msgs/MapMetaData", "std_msgs/Header"]);
    }
}
