//! Parser for `ros2msg` schema text (rosbag2's MCAP schema layout and plain `.msg` files).
//!
//! A schema is the top-level `.msg` text, then for each dependency a line of `=` characters and
//! a line `MSG: pkg/Type` followed by that type's `.msg` text. The `.msg` grammar handled here:
//! `#` comments, constants (`int32 FOO=3`, `string S="a # b"`), default values
//! (`float64 x 1.5`), bounded strings (`string<=N`, `wstring<=N`), fixed arrays `T[N]`,
//! sequences `T[]` and bounded sequences `T[<=N]`, type names with or without `/msg/`,
//! relative type names resolved in the enclosing package, `Header` as `std_msgs/msg/Header`
//! and the ROS 1 primitives `time` / `duration` as `builtin_interfaces/msg/{Time,Duration}`.
//! Primitives: the `.msg` ones (`char` is an unsigned 8-bit integer, as in ROS 2) plus the
//! IDL `wchar`; `wstring` and `wchar` follow the schema's [`WideChars`] layout.

use std::collections::HashMap;
use std::sync::Arc;

use crate::error::{Error, Place, Result};

/// A primitive ROS 2 type.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Primitive {
    /// `bool` (1 byte on the wire).
    Bool,
    /// `byte` (an octet; decoded as unsigned).
    Byte,
    /// `char` (ROS 2: an unsigned 8-bit integer).
    Char,
    /// `int8`.
    I8,
    /// `uint8`.
    U8,
    /// `int16`.
    I16,
    /// `uint16`.
    U16,
    /// `int32`.
    I32,
    /// `uint32`.
    U32,
    /// `int64`.
    I64,
    /// `uint64`.
    U64,
    /// `float32`.
    F32,
    /// `float64`.
    F64,
    /// `wchar` (IDL; one UTF-16 code unit, on the wire as wide as the schema's [`WideChars`]).
    WChar,
}

/// How wide characters (`wstring`, `wchar`) are laid out in CDR: a `wstring` is a `uint32`
/// count of UTF-16 code units (no terminator) followed by the units.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WideChars {
    /// Each unit in 4 bytes (`wchar_t` on Linux): what rmw_fastrtps (Fast-CDR, the default RMW
    /// of every ROS 2 distribution) writes; checked against `rclpy.serialization` with
    /// rmw_fastrtps_cpp (Jazzy) and `test_msgs/msg/WStrings`.
    #[default]
    U32Units,
    /// Each unit in 2 bytes (`char16_t`): the XTypes layout, as rmw_cyclonedds writes it.
    U16Units,
}

impl Primitive {
    /// Parse a primitive type name as written in `.msg` files.
    pub fn from_name(s: &str) -> Option<Self> {
        Some(match s {
            "bool" => Primitive::Bool,
            "byte" => Primitive::Byte,
            "char" => Primitive::Char,
            "int8" => Primitive::I8,
            "uint8" => Primitive::U8,
            "int16" => Primitive::I16,
            "uint16" => Primitive::U16,
            "int32" => Primitive::I32,
            "uint32" => Primitive::U32,
            "int64" => Primitive::I64,
            "uint64" => Primitive::U64,
            "float32" => Primitive::F32,
            "float64" => Primitive::F64,
            "wchar" => Primitive::WChar,
            _ => return None,
        })
    }
    /// The `.msg` name of the type.
    pub fn name(self) -> &'static str {
        match self {
            Primitive::Bool => "bool",
            Primitive::Byte => "byte",
            Primitive::Char => "char",
            Primitive::I8 => "int8",
            Primitive::U8 => "uint8",
            Primitive::I16 => "int16",
            Primitive::U16 => "uint16",
            Primitive::I32 => "int32",
            Primitive::U32 => "uint32",
            Primitive::I64 => "int64",
            Primitive::U64 => "uint64",
            Primitive::F32 => "float32",
            Primitive::F64 => "float64",
            Primitive::WChar => "wchar",
        }
    }
    /// Size (and CDR alignment) in bytes (`wchar`: 2, its smallest layout; see [`WideChars`]).
    pub fn size(self) -> usize {
        match self {
            Primitive::Bool | Primitive::Byte | Primitive::Char | Primitive::I8 | Primitive::U8 => {
                1
            }
            Primitive::I16 | Primitive::U16 => 2,
            Primitive::I32 | Primitive::U32 | Primitive::F32 => 4,
            Primitive::I64 | Primitive::U64 | Primitive::F64 => 8,
            // the smaller of the two layouts (minimal sizes); the decoder uses the real width
            Primitive::WChar => 2,
        }
    }
}

/// The element type of a field.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ElemType {
    /// A primitive.
    Primitive(Primitive),
    /// `string` or `string<=N`.
    String {
        /// The bound, if any.
        bound: Option<usize>,
    },
    /// `wstring` or `wstring<=N`.
    WString {
        /// The bound, if any.
        bound: Option<usize>,
    },
    /// A nested message: index into [`Schema::types`].
    Message(usize),
}

/// Array-ness of a field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ArrayKind {
    /// A single value.
    Single,
    /// `T[N]`: exactly N values, no length on the wire.
    Fixed(usize),
    /// `T[]`: a sequence with a `uint32` length.
    Unbounded,
    /// `T[<=N]`: a sequence of at most N values with a `uint32` length.
    Bounded(usize),
}

/// One field of a message type.
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    /// The field name as in the `.msg` text.
    pub name: String,
    /// Element type.
    pub elem: ElemType,
    /// Array-ness.
    pub array: ArrayKind,
    /// The default value text, if one was given.
    pub default: Option<String>,
}

/// A constant declared in a message type (not on the wire).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Constant {
    /// The declared type text (`int32`, `string`, ...).
    pub type_name: String,
    /// Name.
    pub name: String,
    /// Value text.
    pub value: String,
}

/// One message type of a schema.
#[derive(Debug, Clone, PartialEq)]
pub struct MessageType {
    /// Full name, `pkg/msg/Type`.
    pub name: String,
    /// Fields in wire order.
    pub fields: Vec<Field>,
    /// Constants.
    pub constants: Vec<Constant>,
}

/// A parsed and resolved schema: the root type and every type it depends on.
#[derive(Debug, Clone)]
pub struct Schema {
    types: Vec<Arc<MessageType>>,
    min_sizes: Vec<usize>,
    root: usize,
    wide: WideChars,
}

/// Normalize a type name to `pkg/msg/Type` (`pkg/Type` gains `/msg/`; other 3-part names stay).
pub fn normalize_type_name(name: &str) -> String {
    let name = name.trim();
    let parts: Vec<&str> = name.split('/').collect();
    match parts.as_slice() {
        [pkg, ty] => format!("{pkg}/msg/{ty}"),
        _ => name.to_string(),
    }
}

fn is_ident(s: &str) -> bool {
    let mut c = s.chars();
    matches!(c.next(), Some(ch) if ch.is_ascii_alphabetic())
        && c.all(|ch| ch.is_ascii_alphanumeric() || ch == '_')
}

fn is_type_path(s: &str) -> bool {
    !s.is_empty()
        && s.split('/').count() <= 3
        && s.split('/').all(|p| {
            let mut c = p.chars();
            matches!(c.next(), Some(ch) if ch.is_ascii_alphabetic())
                && c.all(|ch| ch.is_ascii_alphanumeric() || ch == '_')
        })
}

/// A field before type names are resolved.
#[derive(Debug, Clone)]
struct RawField {
    name: String,
    elem: RawElem,
    array: ArrayKind,
    default: Option<String>,
    line: usize,
}

#[derive(Debug, Clone)]
enum RawElem {
    Primitive(Primitive),
    String(Option<usize>),
    WString(Option<usize>),
    /// Resolved full name.
    Message(String),
}

#[derive(Debug, Clone)]
struct RawType {
    name: String,
    fields: Vec<RawField>,
    constants: Vec<Constant>,
}

fn schema_err(type_name: &str, line: usize, cause: impl Into<String>) -> Error {
    Error::Schema {
        place: Place::default(),
        type_name: type_name.to_string(),
        line,
        cause: cause.into(),
    }
}

/// Strip a `#` comment, ignoring `#` inside single or double quotes.
fn strip_comment(line: &str) -> &str {
    let mut quote: Option<char> = None;
    for (i, ch) in line.char_indices() {
        match quote {
            Some(q) if ch == q => quote = None,
            Some(_) => {}
            None if ch == '"' || ch == '\'' => quote = Some(ch),
            None if ch == '#' => return &line[..i],
            None => {}
        }
    }
    line
}

fn parse_usize(s: &str, what: &str, ty: &str, line: usize) -> Result<usize> {
    s.trim()
        .parse::<usize>()
        .map_err(|_| schema_err(ty, line, format!("bad {what} `{s}`")))
}

/// Parse one `.msg` body (no `MSG:` sections) of type `full_name` (`pkg/msg/Type`).
fn parse_msg_body(full_name: &str, text: &str, first_line: usize) -> Result<RawType> {
    let package = full_name.split('/').next().unwrap_or("").to_string();
    let mut fields = Vec::new();
    let mut constants = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line_no = first_line + i;
        let line = strip_comment(raw).trim();
        if line.is_empty() {
            continue;
        }
        // split type token
        let (type_tok, rest) = match line.find(char::is_whitespace) {
            Some(p) => (&line[..p], line[p..].trim_start()),
            None => {
                return Err(schema_err(
                    full_name,
                    line_no,
                    format!("expected `TYPE NAME`, got `{line}`"),
                ));
            }
        };
        // constant?  NAME=VALUE (name then '=' before any whitespace-separated default)
        let name_end = rest
            .find(|c: char| c.is_whitespace() || c == '=')
            .unwrap_or(rest.len());
        let name = &rest[..name_end];
        let after = rest[name_end..].trim_start();
        if !is_ident(name) {
            return Err(schema_err(
                full_name,
                line_no,
                format!("bad field name `{name}`"),
            ));
        }
        let (elem, array) = parse_type(type_tok, &package, full_name, line_no)?;
        if let Some(value) = after.strip_prefix('=') {
            if array != ArrayKind::Single || matches!(elem, RawElem::Message(_)) {
                return Err(schema_err(
                    full_name,
                    line_no,
                    format!("constant `{name}` must have a primitive or string type"),
                ));
            }
            constants.push(Constant {
                type_name: type_tok.to_string(),
                name: name.to_string(),
                value: value.trim().to_string(),
            });
            continue;
        }
        let default = if after.is_empty() {
            None
        } else {
            Some(after.to_string())
        };
        if fields.iter().any(|f: &RawField| f.name == name) {
            return Err(schema_err(
                full_name,
                line_no,
                format!("duplicate field `{name}`"),
            ));
        }
        fields.push(RawField {
            name: name.to_string(),
            elem,
            array,
            default,
            line: line_no,
        });
    }
    Ok(RawType {
        name: full_name.to_string(),
        fields,
        constants,
    })
}

fn parse_type(tok: &str, package: &str, ty: &str, line: usize) -> Result<(RawElem, ArrayKind)> {
    let (base, array) = match tok.find('[') {
        Some(p) => {
            let inner = tok[p + 1..]
                .strip_suffix(']')
                .ok_or_else(|| schema_err(ty, line, format!("unclosed `[` in `{tok}`")))?;
            let array = if inner.is_empty() {
                ArrayKind::Unbounded
            } else if let Some(n) = inner.strip_prefix("<=") {
                ArrayKind::Bounded(parse_usize(n, "array bound", ty, line)?)
            } else {
                ArrayKind::Fixed(parse_usize(inner, "array size", ty, line)?)
            };
            (&tok[..p], array)
        }
        None => (tok, ArrayKind::Single),
    };
    if let Some(p) = Primitive::from_name(base) {
        return Ok((RawElem::Primitive(p), array));
    }
    let (sbase, bound) = match base.split_once("<=") {
        Some((b, n)) => (b, Some(parse_usize(n, "string bound", ty, line)?)),
        None => (base, None),
    };
    match sbase {
        "string" => return Ok((RawElem::String(bound), array)),
        "wstring" => return Ok((RawElem::WString(bound), array)),
        _ if bound.is_some() => {
            return Err(schema_err(
                ty,
                line,
                format!("`<=` bound on non-string type `{base}`"),
            ));
        }
        _ => {}
    }
    let full = match base {
        "Header" => "std_msgs/msg/Header".to_string(),
        "time" => "builtin_interfaces/msg/Time".to_string(),
        "duration" => "builtin_interfaces/msg/Duration".to_string(),
        _ if !is_type_path(base) => {
            return Err(schema_err(ty, line, format!("bad type name `{base}`")));
        }
        _ if !base.contains('/') => format!("{package}/msg/{base}"),
        _ => normalize_type_name(base),
    };
    Ok((RawElem::Message(full), array))
}

/// Split schema text into `(type name, body, first line number)` sections.
fn split_sections(root: &str, text: &str) -> Result<Vec<(String, String, usize)>> {
    let mut sections = Vec::new();
    let mut name = normalize_type_name(root);
    let mut body = String::new();
    let mut start = 1;
    let mut expect_msg = false;
    for (i, line) in text.lines().enumerate() {
        let t = line.trim();
        if t.len() >= 3 && t.chars().all(|c| c == '=') {
            sections.push((std::mem::take(&mut name), std::mem::take(&mut body), start));
            expect_msg = true;
            continue;
        }
        if expect_msg {
            if t.is_empty() {
                continue;
            }
            let Some(n) = t.strip_prefix("MSG:") else {
                return Err(schema_err(
                    root,
                    i + 1,
                    format!("expected `MSG: pkg/Type`, got `{t}`"),
                ));
            };
            let n = n.trim();
            if !is_type_path(n) || !n.contains('/') {
                return Err(schema_err(
                    root,
                    i + 1,
                    format!("bad dependency name `{n}`"),
                ));
            }
            name = normalize_type_name(n);
            start = i + 2;
            expect_msg = false;
            continue;
        }
        body.push_str(line);
        body.push('\n');
    }
    if expect_msg {
        return Err(schema_err(
            root,
            text.lines().count(),
            "separator without a `MSG:` line",
        ));
    }
    sections.push((name, body, start));
    Ok(sections)
}

/// rosbag2 stores a service event channel (`pkg/srv/Name_Event`) with the `.srv` text
/// (request `---` response) as its schema. Rebuild the event message rosidl generates:
/// `service_msgs/ServiceEventInfo info`, `Name_Request[<=1] request`, `Name_Response[<=1] response`.
fn service_event_schema(root: &str, text: &str) -> Option<String> {
    let mut parts = root.split('/');
    let (pkg, kind, ty) = (parts.next()?, parts.next()?, parts.next()?);
    let base = ty.strip_suffix("_Event")?;
    if kind != "srv" {
        return None;
    }
    // Only the first section (before any `===` line) holds the .srv text.
    let mut first = String::new();
    let mut rest = String::new();
    let mut in_rest = false;
    for line in text.lines() {
        let t = line.trim();
        if !in_rest && t.len() >= 3 && t.chars().all(|c| c == '=') {
            in_rest = true;
        }
        let target = if in_rest { &mut rest } else { &mut first };
        target.push_str(line);
        target.push('\n');
    }
    let (req, resp) = first
        .split_once("\n---\n")
        .or_else(|| first.strip_prefix("---\n").map(|r| ("", r)))?;
    let sep = "=".repeat(80);
    let mut out = format!(
        "service_msgs/ServiceEventInfo info\n{pkg}/srv/{base}_Request[<=1] request\n{pkg}/srv/{base}_Response[<=1] response\n\
         {sep}\nMSG: {pkg}/srv/{base}_Request\n{req}\n{sep}\nMSG: {pkg}/srv/{base}_Response\n{resp}\n"
    );
    if !rest.contains("MSG: service_msgs/") {
        out.push_str(&format!(
            "{sep}\nMSG: service_msgs/ServiceEventInfo\nuint8 REQUEST_SENT = 0\nuint8 REQUEST_RECEIVED = 1\n\
             uint8 RESPONSE_SENT = 2\nuint8 RESPONSE_RECEIVED = 3\nuint8 event_type\n\
             builtin_interfaces/Time stamp\nchar[16] client_gid\nint64 sequence_number\n"
        ));
        if !rest.contains("MSG: builtin_interfaces/Time") {
            out.push_str(&format!(
                "{sep}\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
            ));
        }
    }
    out.push_str(&rest);
    Some(out)
}

/// Looks up the `ros2msg` text of a type by its full name (`pkg/msg/Type`), for dependencies
/// missing from a schema. The text may itself contain `MSG:` sections.
pub type DefinitionLookup<'a> = dyn Fn(&str) -> Option<String> + 'a;

impl Schema {
    /// Parse `text` as the `ros2msg` schema of `type_name`; dependencies not in the text are an error.
    pub fn parse(type_name: &str, text: &str) -> Result<Schema> {
        Self::parse_with(type_name, text, &|_| None)
    }

    /// Parse `text` as the schema of `type_name`, asking `lookup` for dependencies missing in it.
    pub fn parse_with(
        type_name: &str,
        text: &str,
        lookup: &DefinitionLookup<'_>,
    ) -> Result<Schema> {
        let root_name = normalize_type_name(type_name);
        if !is_type_path(&root_name) || root_name.split('/').count() != 3 {
            return Err(schema_err(
                type_name,
                0,
                format!("bad type name `{type_name}`"),
            ));
        }
        let mut raw: HashMap<String, RawType> = HashMap::new();
        let mut order: Vec<String> = Vec::new();
        let synthesized;
        let text = match service_event_schema(&root_name, text) {
            Some(t) => {
                synthesized = t;
                synthesized.as_str()
            }
            None => text,
        };
        for (i, (name, body, start)) in split_sections(&root_name, text)?.into_iter().enumerate() {
            let name = if i == 0 { root_name.clone() } else { name };
            if raw.contains_key(&name) {
                continue; // repeated dependency sections are harmless
            }
            let t = parse_msg_body(&name, &body, start)?;
            order.push(name.clone());
            raw.insert(name, t);
        }
        // pull in missing dependencies
        let mut looked_up = 0usize;
        loop {
            let missing: Vec<String> = raw
                .values()
                .flat_map(|t| t.fields.iter())
                .filter_map(|f| match &f.elem {
                    RawElem::Message(n) if !raw.contains_key(n) => Some(n.clone()),
                    _ => None,
                })
                .collect();
            let Some(m) = missing.into_iter().next() else {
                break;
            };
            looked_up += 1;
            let text = lookup(&m).filter(|_| looked_up < 10_000).ok_or_else(|| {
                let (owner, line) = raw
                    .values()
                    .flat_map(|t| t.fields.iter().map(move |f| (t, f)))
                    .find(|(_, f)| matches!(&f.elem, RawElem::Message(n) if *n == m))
                    .map(|(t, f)| (t.name.clone(), f.line))
                    .unwrap_or_default();
                schema_err(
                    &owner,
                    line,
                    format!("unknown type `{m}` (no definition in the schema)"),
                )
            })?;
            for (i, (name, body, start)) in split_sections(&m, &text)?.into_iter().enumerate() {
                let name = if i == 0 { m.clone() } else { name };
                if raw.contains_key(&name) {
                    continue;
                }
                let t = parse_msg_body(&name, &body, start)?;
                order.push(name.clone());
                raw.insert(name, t);
            }
        }
        // resolve to indices (root first)
        let index: HashMap<&str, usize> = order
            .iter()
            .enumerate()
            .map(|(i, n)| (n.as_str(), i))
            .collect();
        let mut types = Vec::with_capacity(order.len());
        for name in &order {
            let t = &raw[name];
            let fields = t
                .fields
                .iter()
                .map(|f| Field {
                    name: f.name.clone(),
                    elem: match &f.elem {
                        RawElem::Primitive(p) => ElemType::Primitive(*p),
                        RawElem::String(b) => ElemType::String { bound: *b },
                        RawElem::WString(b) => ElemType::WString { bound: *b },
                        RawElem::Message(n) => ElemType::Message(index[n.as_str()]),
                    },
                    array: f.array,
                    default: f.default.clone(),
                })
                .collect();
            types.push(Arc::new(MessageType {
                name: t.name.clone(),
                fields,
                constants: t.constants.clone(),
            }));
        }
        let mut schema = Schema {
            types,
            min_sizes: Vec::new(),
            root: 0,
            wide: WideChars::default(),
        };
        schema.min_sizes = schema.compute_min_sizes()?;
        Ok(schema)
    }

    /// Minimal wire size of every type; detects recursive types.
    fn compute_min_sizes(&self) -> Result<Vec<usize>> {
        #[derive(Clone, Copy, PartialEq)]
        enum St {
            Todo,
            Busy,
            Done(usize),
        }
        fn visit(s: &Schema, i: usize, st: &mut [St]) -> Result<usize> {
            match st[i] {
                St::Done(n) => return Ok(n),
                St::Busy => {
                    return Err(schema_err(
                        &s.types[i].name,
                        0,
                        "recursive type (contains itself)",
                    ));
                }
                St::Todo => {}
            }
            st[i] = St::Busy;
            let mut total = 0usize;
            for f in &s.types[i].fields {
                let elem = match f.elem {
                    ElemType::Primitive(p) => p.size(),
                    ElemType::String { .. } | ElemType::WString { .. } => 4,
                    ElemType::Message(j) => visit(s, j, st)?,
                };
                total = total.saturating_add(match f.array {
                    ArrayKind::Single => elem,
                    ArrayKind::Fixed(n) => elem.saturating_mul(n),
                    ArrayKind::Unbounded | ArrayKind::Bounded(_) => 4,
                });
            }
            if s.types[i].fields.is_empty() {
                total = 1; // empty structs carry one dummy uint8
            }
            st[i] = St::Done(total);
            Ok(total)
        }
        let mut st = vec![St::Todo; self.types.len()];
        (0..self.types.len())
            .map(|i| visit(self, i, &mut st))
            .collect()
    }

    /// The same schema decoding wide characters with layout `wide` (default
    /// [`WideChars::U32Units`]).
    pub fn with_wide_chars(mut self, wide: WideChars) -> Schema {
        self.wide = wide;
        self
    }
    /// The wide-character layout the decoder uses.
    pub fn wide_chars(&self) -> WideChars {
        self.wide
    }
    /// The root type.
    pub fn root(&self) -> &Arc<MessageType> {
        &self.types[self.root]
    }
    /// Index of the root type in [`Schema::types`].
    pub fn root_index(&self) -> usize {
        self.root
    }
    /// All types, root first; [`ElemType::Message`] indexes into this.
    pub fn types(&self) -> &[Arc<MessageType>] {
        &self.types
    }
    /// A type by full name (`pkg/msg/Type` or `pkg/Type`).
    pub fn get(&self, name: &str) -> Option<&Arc<MessageType>> {
        let n = normalize_type_name(name);
        self.types.iter().find(|t| t.name == n)
    }
    /// Minimal number of wire bytes a value of type `index` occupies (alignment ignored).
    pub fn min_size(&self, index: usize) -> usize {
        self.min_sizes.get(index).copied().unwrap_or(1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_grammar() {
        let text = "# comment\nint32 FOO=3 # c\nstring S=\"a # b\"\nstring<=5 name\nfloat64 x 1.5\n\
                    uint8[4] fixed\nint16[] seq\nfloat32[<=3] bseq\nHeader header\nPoint p\n\
                    ================================================================================\n\
                    MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n\
                    ================================================================================\n\
                    MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n\
                    ================================================================================\n\
                    MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n";
        let s = Schema::parse("geometry_msgs/msg/Thing", text).unwrap();
        let root = s.root();
        assert_eq!(root.name, "geometry_msgs/msg/Thing");
        assert_eq!(root.constants.len(), 2);
        assert_eq!(root.constants[1].value, "\"a # b\"");
        let names: Vec<_> = root.fields.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["name", "x", "fixed", "seq", "bseq", "header", "p"]);
        assert_eq!(root.fields[0].elem, ElemType::String { bound: Some(5) });
        assert_eq!(root.fields[1].default.as_deref(), Some("1.5"));
        assert_eq!(root.fields[2].array, ArrayKind::Fixed(4));
        assert_eq!(root.fields[3].array, ArrayKind::Unbounded);
        assert_eq!(root.fields[4].array, ArrayKind::Bounded(3));
        let ElemType::Message(h) = root.fields[5].elem else {
            panic!()
        };
        assert_eq!(s.types()[h].name, "std_msgs/msg/Header");
        let ElemType::Message(p) = root.fields[6].elem else {
            panic!()
        };
        assert_eq!(s.types()[p].name, "geometry_msgs/msg/Point");
    }

    #[test]
    fn errors_name_line_and_cause() {
        let e = Schema::parse("a/msg/B", "int32 x\nfoo\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 2") && e.contains("expected `TYPE NAME`"),
            "{e}"
        );
        let e = Schema::parse("a/msg/B", "int32[x] y\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("bad array size"), "{e}");
        let e = Schema::parse("a/msg/B", "Missing m\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown type `a/msg/Missing`"), "{e}");
        let e = Schema::parse("a/msg/B", "B inner\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("recursive"), "{e}");
        let e = Schema::parse("a/msg/B", "int32 x\n=====\nnot a msg line\n").unwrap_err();
        assert!(e.to_string().contains("expected `MSG:"), "{e}");
    }

    #[test]
    fn lookup_fills_missing() {
        let s = Schema::parse_with("a/msg/B", "C c\n", &|n| {
            (n == "a/msg/C").then(|| "int8 v\n".to_string())
        })
        .unwrap();
        assert_eq!(s.types().len(), 2);
        assert_eq!(s.min_size(0), 1);
    }
}
