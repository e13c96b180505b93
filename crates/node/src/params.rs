//! Typed parameter declarations, ROS 2 parameter files and `-p` overrides.
//!
//! A node declares every parameter ([`ParamDecl`]: name, type by its default, description,
//! optional range). [`ParamStore::load`] applies `--params-file` files (ROS 2 shape:
//! `node_name: ros__parameters: ...`, with `/**` and `/ns/node` keys, nested maps flattened to
//! dotted names) and then `-p` overrides. An unknown, ill-typed or out-of-range entry is a
//! [`ParamError`] naming the file, the line, the key and what was expected.
//!
//! Names under `qos_overrides.` are accepted undeclared (see [`crate::qos`]).

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use serde_yaml_ng::Value;

use crate::args::RosArgs;

/// A parameter value (the ROS 2 parameter types).
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    /// bool
    Bool(bool),
    /// int64
    Integer(i64),
    /// float64
    Double(f64),
    /// string
    String(String),
    /// byte\[\]
    ByteArray(Vec<u8>),
    /// bool\[\]
    BoolArray(Vec<bool>),
    /// int64\[\]
    IntegerArray(Vec<i64>),
    /// float64\[\]
    DoubleArray(Vec<f64>),
    /// string\[\]
    StringArray(Vec<String>),
}

impl ParamValue {
    /// The ROS 2 type name of this value (`double`, `string[]`, ...).
    pub fn type_name(&self) -> &'static str {
        match self {
            Self::Bool(_) => "bool",
            Self::Integer(_) => "integer",
            Self::Double(_) => "double",
            Self::String(_) => "string",
            Self::ByteArray(_) => "byte[]",
            Self::BoolArray(_) => "bool[]",
            Self::IntegerArray(_) => "integer[]",
            Self::DoubleArray(_) => "double[]",
            Self::StringArray(_) => "string[]",
        }
    }

    /// Convert a YAML value into a value of the same type as `like`, if it fits.
    /// Integers are accepted for doubles (YAML `1` for a `1.0` default).
    pub fn from_yaml_like(v: &Value, like: &ParamValue) -> Option<ParamValue> {
        let f = |v: &Value| v.as_f64().filter(|_| v.is_number());
        let seq = |v: &Value| v.as_sequence().cloned();
        Some(match like {
            Self::Bool(_) => Self::Bool(v.as_bool()?),
            Self::Integer(_) => Self::Integer(v.as_i64()?),
            Self::Double(_) => Self::Double(f(v)?),
            Self::String(_) => Self::String(v.as_str()?.to_string()),
            Self::ByteArray(_) => Self::ByteArray(
                seq(v)?
                    .iter()
                    .map(|x| x.as_u64().and_then(|x| u8::try_from(x).ok()))
                    .collect::<Option<_>>()?,
            ),
            Self::BoolArray(_) => {
                Self::BoolArray(seq(v)?.iter().map(Value::as_bool).collect::<Option<_>>()?)
            }
            Self::IntegerArray(_) => {
                Self::IntegerArray(seq(v)?.iter().map(Value::as_i64).collect::<Option<_>>()?)
            }
            Self::DoubleArray(_) => {
                Self::DoubleArray(seq(v)?.iter().map(f).collect::<Option<_>>()?)
            }
            Self::StringArray(_) => Self::StringArray(
                seq(v)?
                    .iter()
                    .map(|x| x.as_str().map(str::to_string))
                    .collect::<Option<_>>()?,
            ),
        })
    }

    /// A value of the natural type of a YAML value (for undeclared `qos_overrides.*`).
    pub fn from_yaml(v: &Value) -> Option<ParamValue> {
        Some(match v {
            Value::Bool(b) => Self::Bool(*b),
            Value::Number(n) if n.is_i64() => Self::Integer(n.as_i64()?),
            Value::Number(n) => Self::Double(n.as_f64()?),
            Value::String(s) => Self::String(s.clone()),
            Value::Sequence(xs) if xs.iter().all(Value::is_bool) && !xs.is_empty() => {
                Self::BoolArray(xs.iter().filter_map(Value::as_bool).collect())
            }
            Value::Sequence(xs) if xs.iter().all(Value::is_i64) && !xs.is_empty() => {
                Self::IntegerArray(xs.iter().filter_map(Value::as_i64).collect())
            }
            Value::Sequence(xs) if xs.iter().all(Value::is_number) && !xs.is_empty() => {
                Self::DoubleArray(xs.iter().filter_map(Value::as_f64).collect())
            }
            Value::Sequence(xs) if xs.iter().all(Value::is_string) => Self::StringArray(
                xs.iter()
                    .filter_map(|x| x.as_str().map(str::to_string))
                    .collect(),
            ),
            _ => return None,
        })
    }

    /// Same variant (type) as `other`.
    pub fn same_type(&self, other: &ParamValue) -> bool {
        std::mem::discriminant(self) == std::mem::discriminant(other)
    }
}

impl fmt::Display for ParamValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Bool(v) => write!(f, "{v}"),
            Self::Integer(v) => write!(f, "{v}"),
            Self::Double(v) => write!(f, "{v}"),
            Self::String(v) => write!(f, "{v:?}"),
            Self::ByteArray(v) => write!(f, "{v:?}"),
            Self::BoolArray(v) => write!(f, "{v:?}"),
            Self::IntegerArray(v) => write!(f, "{v:?}"),
            Self::DoubleArray(v) => write!(f, "{v:?}"),
            Self::StringArray(v) => write!(f, "{v:?}"),
        }
    }
}

/// An inclusive numeric range (ROS 2 `IntegerRange` / `FloatingPointRange`, step 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Range {
    /// For integer parameters.
    Integer(i64, i64),
    /// For double parameters (and every element of a double array).
    Double(f64, f64),
}

impl fmt::Display for Range {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Integer(a, b) => write!(f, "[{a}, {b}]"),
            Self::Double(a, b) => write!(f, "[{a}, {b}]"),
        }
    }
}

/// One declared parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamDecl {
    /// Dotted name (`stop_zone.min_points`).
    pub name: String,
    /// Default value; its variant is the parameter's type.
    pub default: ParamValue,
    /// Description served by `describe_parameters`.
    pub description: String,
    /// Allowed range, if any.
    pub range: Option<Range>,
    /// Read-only after start-up (a set through the services is rejected).
    pub read_only: bool,
}

impl ParamDecl {
    /// A parameter of the default's type.
    pub fn new(name: &str, default: ParamValue, description: &str) -> Self {
        Self {
            name: name.into(),
            default,
            description: description.into(),
            range: None,
            read_only: false,
        }
    }
    /// With an inclusive range.
    pub fn range(mut self, r: Range) -> Self {
        self.range = Some(r);
        self
    }
    /// Read-only after start-up.
    pub fn read_only(mut self) -> Self {
        self.read_only = true;
        self
    }

    /// Check a value against type and range; `Err` is the human reason.
    pub fn check(&self, v: &ParamValue) -> Result<(), String> {
        if !v.same_type(&self.default) {
            return Err(format!(
                "expected {}, got {} ({v})",
                self.default.type_name(),
                v.type_name()
            ));
        }
        let bad = match (self.range, v) {
            (Some(Range::Integer(a, b)), ParamValue::Integer(x)) => !(a..=b).contains(x),
            (Some(Range::Double(a, b)), ParamValue::Double(x)) => !(a..=b).contains(x),
            (Some(Range::Double(a, b)), ParamValue::DoubleArray(xs)) => {
                xs.iter().any(|x| !(a..=b).contains(x))
            }
            (Some(Range::Integer(a, b)), ParamValue::IntegerArray(xs)) => {
                xs.iter().any(|x| !(a..=b).contains(x))
            }
            _ => false,
        };
        if bad {
            let r = self.range.map(|r| r.to_string()).unwrap_or_default();
            return Err(format!("expected a value in {r}, got {v}"));
        }
        Ok(())
    }
}

/// Where a value came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Origin {
    /// `--params-file FILE`, line (1-based).
    File(PathBuf, usize),
    /// `-p name:=value`.
    CommandLine,
}

impl fmt::Display for Origin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::File(p, l) => write!(f, "{}:{l}", p.display()),
            Self::CommandLine => write!(f, "command line -p"),
        }
    }
}

/// Errors loading parameters at start-up.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ParamError {
    /// The file could not be read.
    #[error("{path}: cannot read parameter file")]
    Read {
        /// File.
        path: PathBuf,
        /// Cause.
        #[source]
        source: std::io::Error,
    },
    /// Not YAML.
    #[error("{path}:{line}: not valid YAML: {msg}")]
    Yaml {
        /// File.
        path: PathBuf,
        /// Line (1-based, 0 if unknown).
        line: usize,
        /// Parser message.
        msg: String,
    },
    /// Not the `node: ros__parameters:` shape.
    #[error("{path}:{line}: `{key}`: {msg}")]
    Shape {
        /// File.
        path: PathBuf,
        /// Line.
        line: usize,
        /// Key.
        key: String,
        /// What was expected.
        msg: String,
    },
    /// A parameter the node does not declare.
    #[error("{origin}: unknown parameter `{key}` for node {node} (declared: {known})")]
    Unknown {
        /// File and line, or the command line.
        origin: Origin,
        /// Node.
        node: String,
        /// Parameter name.
        key: String,
        /// Declared names.
        known: String,
    },
    /// Wrong type or out of range.
    #[error("{origin}: parameter `{key}`: {msg}")]
    Invalid {
        /// File and line, or the command line.
        origin: Origin,
        /// Parameter name.
        key: String,
        /// What was expected and what was found.
        msg: String,
    },
    /// A parameter declared twice.
    #[error("parameter `{0}` declared twice")]
    Duplicate(String),
}

/// Declared parameters with their current values.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamStore {
    decls: BTreeMap<String, ParamDecl>,
    values: BTreeMap<String, ParamValue>,
    origins: BTreeMap<String, Origin>,
    read_only_why: BTreeMap<String, String>,
    open: bool,
}

/// Prefix of the undeclared QoS override parameters.
pub const QOS_PREFIX: &str = "qos_overrides.";

impl ParamStore {
    /// A store holding the defaults. `use_sim_time` (bool, false) is always declared.
    pub fn new(decls: impl IntoIterator<Item = ParamDecl>) -> Result<Self, ParamError> {
        let mut s = Self {
            decls: BTreeMap::new(),
            values: BTreeMap::new(),
            origins: BTreeMap::new(),
            read_only_why: BTreeMap::new(),
            open: false,
        };
        let sim = ParamDecl::new(
            "use_sim_time",
            ParamValue::Bool(false),
            "Use the /clock topic as the time source",
        );
        for d in decls.into_iter().chain(std::iter::once(sim)) {
            if s.decls.contains_key(&d.name) {
                if d.name == "use_sim_time" {
                    continue;
                }
                return Err(ParamError::Duplicate(d.name));
            }
            s.values.insert(d.name.clone(), d.default.clone());
            s.decls.insert(d.name.clone(), d);
        }
        Ok(s)
    }

    /// Defaults, then every `--params-file` entry for this node, then `-p` overrides.
    /// `fqn` is the node's fully qualified name (`/ns/node`).
    pub fn load(
        decls: impl IntoIterator<Item = ParamDecl>,
        args: &RosArgs,
        fqn: &str,
    ) -> Result<Self, ParamError> {
        let mut s = Self::new(decls)?;
        for path in &args.params_files {
            let text = std::fs::read_to_string(path).map_err(|source| ParamError::Read {
                path: path.clone(),
                source,
            })?;
            s.apply_file_text(path, &text, fqn)?;
        }
        for (k, v) in &args.params {
            let y: Value = serde_yaml_ng::from_str(v).unwrap_or_else(|_| Value::String(v.clone()));
            s.apply(k, &y, Origin::CommandLine, fqn)?;
        }
        Ok(s)
    }

    /// Like [`ParamStore::load`], but every key found for this node is accepted and declared
    /// with the type of its value (description "from parameter file"). For nodes whose typed
    /// parameter struct does its own checking (deserialize [`ParamStore::to_yaml`], then map the
    /// failing key back to its file and line with [`ParamStore::error_at`]).
    pub fn load_open(
        decls: impl IntoIterator<Item = ParamDecl>,
        args: &RosArgs,
        fqn: &str,
    ) -> Result<Self, ParamError> {
        let mut s = Self::new(decls)?;
        s.open = true;
        for path in &args.params_files {
            let text = std::fs::read_to_string(path).map_err(|source| ParamError::Read {
                path: path.clone(),
                source,
            })?;
            s.apply_file_text(path, &text, fqn)?;
        }
        for (k, v) in &args.params {
            let y: Value = serde_yaml_ng::from_str(v).unwrap_or_else(|_| Value::String(v.clone()));
            s.apply(k, &y, Origin::CommandLine, fqn)?;
        }
        Ok(s)
    }

    /// Where `key` (or the first parameter under `key.`) got its value, if from a file or `-p`.
    pub fn origin(&self, key: &str) -> Option<&Origin> {
        self.origins.get(key).or_else(|| {
            let prefix = format!("{key}.");
            self.origins
                .iter()
                .find(|(k, _)| k.starts_with(&prefix))
                .map(|(_, o)| o)
        })
    }

    /// A start-up error for `key` found by a typed check, located at its file and line.
    pub fn error_at(&self, key: &str, msg: impl Into<String>) -> ParamError {
        ParamError::Invalid {
            origin: self.origin(key).cloned().unwrap_or(Origin::CommandLine),
            key: key.into(),
            msg: msg.into(),
        }
    }

    /// Apply the text of one ROS 2 parameter file (`path` is for messages).
    pub fn apply_file_text(
        &mut self,
        path: &Path,
        text: &str,
        fqn: &str,
    ) -> Result<(), ParamError> {
        let doc: Value = serde_yaml_ng::from_str(text).map_err(|e| ParamError::Yaml {
            path: path.into(),
            line: e.location().map_or(0, |l| l.line()),
            msg: e.to_string(),
        })?;
        let lines = LineIndex::new(text);
        let shape = |key: &str, line: usize, msg: &str| ParamError::Shape {
            path: path.into(),
            line,
            key: key.into(),
            msg: msg.into(),
        };
        let top = match &doc {
            Value::Mapping(m) => m,
            Value::Null => return Ok(()),
            _ => return Err(shape("", 1, "expected a map of node names")),
        };
        for (k, v) in top {
            let node_key = k.as_str().unwrap_or_default();
            let nline = lines.find(&[node_key]).unwrap_or(0);
            if !node_matches(node_key, fqn) {
                continue;
            }
            let params = v
                .as_mapping()
                .and_then(|m| m.get("ros__parameters"))
                .ok_or_else(|| {
                    shape(
                        node_key,
                        nline,
                        "expected `ros__parameters:` under the node name",
                    )
                })?;
            let Value::Mapping(pm) = params else {
                if params.is_null() {
                    continue;
                }
                return Err(shape(node_key, nline, "`ros__parameters` must be a map"));
            };
            let mut flat = Vec::new();
            flatten("", pm, &mut flat);
            for (name, val) in flat {
                let mut keypath = vec![node_key, "ros__parameters"];
                keypath.extend(name.split('.'));
                let line = lines.find(&keypath).unwrap_or(nline);
                self.apply(&name, &val, Origin::File(path.into(), line), fqn)?;
            }
        }
        Ok(())
    }

    fn apply(&mut self, key: &str, v: &Value, origin: Origin, fqn: &str) -> Result<(), ParamError> {
        if self.open
            && !self.decls.contains_key(key)
            && let Some(pv) = ParamValue::from_yaml(v)
        {
            let d = ParamDecl::new(key, pv.clone(), "from parameter file");
            self.decls.insert(key.to_string(), d);
            self.values.insert(key.to_string(), pv);
            self.origins.insert(key.to_string(), origin);
            return Ok(());
        }
        let Some(decl) = self.decls.get(key) else {
            if key.starts_with(QOS_PREFIX)
                && let Some(pv) = ParamValue::from_yaml(v)
            {
                self.values.insert(key.to_string(), pv);
                return Ok(());
            }
            return Err(ParamError::Unknown {
                origin,
                node: fqn.into(),
                key: key.into(),
                known: self.decls.keys().cloned().collect::<Vec<_>>().join(", "),
            });
        };
        let invalid = |msg: String| ParamError::Invalid {
            origin: origin.clone(),
            key: key.into(),
            msg,
        };
        let pv = ParamValue::from_yaml_like(v, &decl.default).ok_or_else(|| {
            invalid(format!(
                "expected {}, got `{}`",
                decl.default.type_name(),
                serde_yaml_ng::to_string(v).unwrap_or_default().trim()
            ))
        })?;
        decl.check(&pv).map_err(invalid)?;
        self.values.insert(key.to_string(), pv);
        self.origins.insert(key.to_string(), origin);
        Ok(())
    }

    /// Set at run time (parameter services): checks declaration, read-only, type and range.
    /// `Err` is the reason sent back to the caller.
    pub fn set(&mut self, key: &str, v: ParamValue) -> Result<(), String> {
        let Some(decl) = self.decls.get(key) else {
            return Err(format!("parameter `{key}` is not declared"));
        };
        if decl.read_only {
            return Err(match self.read_only_why.get(key) {
                Some(why) => format!("parameter `{key}` is read-only: {why}"),
                None => format!("parameter `{key}` is read-only"),
            });
        }
        decl.check(&v)
            .map_err(|m| format!("parameter `{key}`: {m}"))?;
        self.values.insert(key.to_string(), v);
        Ok(())
    }

    /// Make `key` read-only after start-up, `why` being the reason a set is refused with
    /// (e.g. "the subscriptions are made at start-up"). Unknown keys are ignored.
    pub fn set_read_only(&mut self, key: &str, why: &str) {
        if let Some(d) = self.decls.get_mut(key) {
            d.read_only = true;
            self.read_only_why.insert(key.to_string(), why.to_string());
        }
    }

    /// Declare `decl` unless a parameter of that name exists already (e.g. one a file set in an
    /// open store), so that every parameter of a node is listed and described.
    pub fn declare_default(&mut self, decl: ParamDecl) {
        if !self.decls.contains_key(&decl.name) {
            self.values.insert(decl.name.clone(), decl.default.clone());
            self.decls.insert(decl.name.clone(), decl);
        }
    }

    /// Current value.
    pub fn get(&self, key: &str) -> Option<&ParamValue> {
        self.values.get(key)
    }
    /// Declaration.
    pub fn decl(&self, key: &str) -> Option<&ParamDecl> {
        self.decls.get(key)
    }
    /// All names with values (declared and `qos_overrides.*`).
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.values.keys().map(String::as_str)
    }
    /// A double (None if absent or another type).
    pub fn f64(&self, key: &str) -> Option<f64> {
        match self.get(key)? {
            ParamValue::Double(v) => Some(*v),
            _ => None,
        }
    }
    /// An integer.
    pub fn i64(&self, key: &str) -> Option<i64> {
        match self.get(key)? {
            ParamValue::Integer(v) => Some(*v),
            _ => None,
        }
    }
    /// A bool.
    pub fn bool(&self, key: &str) -> Option<bool> {
        match self.get(key)? {
            ParamValue::Bool(v) => Some(*v),
            _ => None,
        }
    }
    /// A string.
    pub fn str(&self, key: &str) -> Option<&str> {
        match self.get(key)? {
            ParamValue::String(v) => Some(v),
            _ => None,
        }
    }

    /// All values as a YAML map of nested keys (dotted names expanded), for a typed
    /// `serde::Deserialize` params struct.
    pub fn to_yaml(&self) -> Value {
        let mut root = serde_yaml_ng::Mapping::new();
        for (k, v) in &self.values {
            let mut parts: Vec<&str> = k.split('.').collect();
            let Some(last) = parts.pop() else { continue };
            let mut m = &mut root;
            for p in parts {
                let e = m
                    .entry(Value::String(p.into()))
                    .or_insert_with(|| Value::Mapping(Default::default()));
                if !e.is_mapping() {
                    *e = Value::Mapping(Default::default());
                }
                m = e.as_mapping_mut().expect("just made a mapping");
            }
            m.insert(Value::String(last.into()), to_yaml_value(v));
        }
        Value::Mapping(root)
    }
}

fn to_yaml_value(v: &ParamValue) -> Value {
    let seq = |it: Vec<Value>| Value::Sequence(it);
    match v {
        ParamValue::Bool(b) => Value::Bool(*b),
        ParamValue::Integer(i) => Value::from(*i),
        ParamValue::Double(d) => Value::from(*d),
        ParamValue::String(s) => Value::String(s.clone()),
        ParamValue::ByteArray(b) => seq(b.iter().map(|x| Value::from(*x)).collect()),
        ParamValue::BoolArray(b) => seq(b.iter().map(|x| Value::Bool(*x)).collect()),
        ParamValue::IntegerArray(b) => seq(b.iter().map(|x| Value::from(*x)).collect()),
        ParamValue::DoubleArray(b) => seq(b.iter().map(|x| Value::from(*x)).collect()),
        ParamValue::StringArray(b) => seq(b.iter().map(|x| Value::String(x.clone())).collect()),
    }
}

/// Does a top-level key of a parameter file address node `fqn` (`/ns/name`)?
/// Accepts `/**`, `name`, `/ns/name`, `ns/name`, `/**/name`, and `/ns/*`.
pub fn node_matches(key: &str, fqn: &str) -> bool {
    let fqn = fqn.trim_start_matches('/');
    let key = key.trim_start_matches('/');
    let base = fqn.rsplit('/').next().unwrap_or(fqn);
    if key == "**" || key == fqn || key == base {
        return true;
    }
    if let Some(rest) = key.strip_prefix("**/") {
        return rest == base || fqn.ends_with(&format!("/{rest}"));
    }
    if let Some(ns) = key.strip_suffix("/*") {
        return fqn
            .strip_prefix(ns)
            .is_some_and(|r| r.matches('/').count() == 1);
    }
    false
}

fn flatten(prefix: &str, m: &serde_yaml_ng::Mapping, out: &mut Vec<(String, Value)>) {
    for (k, v) in m {
        let k = match k {
            Value::String(s) => s.clone(),
            other => serde_yaml_ng::to_string(other)
                .unwrap_or_default()
                .trim()
                .to_string(),
        };
        let name = if prefix.is_empty() {
            k
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            Value::Mapping(sub) => flatten(&name, sub, out),
            _ => out.push((name, v.clone())),
        }
    }
}

/// Finds the line of a nested block-style key path in YAML text.
struct LineIndex<'a> {
    lines: Vec<(usize, usize, &'a str)>, // (line number, indent, key)
}

impl<'a> LineIndex<'a> {
    fn new(text: &'a str) -> Self {
        let mut lines = Vec::new();
        for (i, l) in text.lines().enumerate() {
            let t = l.trim_start();
            if t.starts_with('#') || t.is_empty() {
                continue;
            }
            let indent = l.len() - t.len();
            let t = t.trim_start_matches("- ");
            if let Some((k, _)) = t.split_once(':') {
                let k = k.trim().trim_matches(|c| c == '"' || c == '\'');
                lines.push((i + 1, indent, k));
            }
        }
        Self { lines }
    }

    /// Line of the last key of `path`, each key nested (more indented) under the previous.
    fn find(&self, path: &[&str]) -> Option<usize> {
        let mut depth = 0;
        let mut parent_indent: Option<usize> = None;
        for &(line, indent, key) in &self.lines {
            if let Some(pi) = parent_indent
                && indent <= pi
            {
                // left the block of the matched parent: the path is not inside it
                return None;
            }
            if key == path[depth] && parent_indent.is_none_or(|pi| indent > pi) {
                if depth + 1 == path.len() {
                    return Some(line);
                }
                depth += 1;
                parent_indent = Some(indent);
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decls() -> Vec<ParamDecl> {
        vec![
            ParamDecl::new("max_speed", ParamValue::Double(0.26), "m/s. Speed limit")
                .range(Range::Double(0.0, 1.5)),
            ParamDecl::new("min_points", ParamValue::Integer(3), "points")
                .range(Range::Integer(1, 100)),
            ParamDecl::new("scan_topic", ParamValue::String("scan".into()), "topic"),
            ParamDecl::new("zone.enabled", ParamValue::Bool(true), "flag"),
        ]
    }

    const FILE: &str = "# comment\n/**:\n  ros__parameters:\n    use_sim_time: true\ngate:\n  ros__parameters:\n    max_speed: 1\n    zone:\n      enabled: false\n    qos_overrides./scan.subscription.depth: 7\nother:\n  ros__parameters:\n    nonsense: 3\n";

    #[test]
    fn file_then_cli() {
        let mut s = ParamStore::new(decls()).expect("decls");
        s.apply_file_text(Path::new("p.yaml"), FILE, "/gate")
            .expect("valid");
        assert_eq!(s.f64("max_speed"), Some(1.0));
        assert_eq!(s.bool("zone.enabled"), Some(false));
        assert_eq!(s.bool("use_sim_time"), Some(true));
        assert_eq!(
            s.get("qos_overrides./scan.subscription.depth"),
            Some(&ParamValue::Integer(7))
        );
        let args = RosArgs::parse(["--ros-args", "-p", "min_points:=9"]).expect("args");
        let s2 = ParamStore::load(decls(), &args, "/gate").expect("load");
        assert_eq!(s2.i64("min_points"), Some(9));
    }

    #[test]
    fn typo_names_file_line_key() {
        let text = "gate:\n  ros__parameters:\n    max_speed: 0.2\n    min_pionts: 3\n";
        let mut s = ParamStore::new(decls()).expect("decls");
        let e = s
            .apply_file_text(Path::new("/x/p.yaml"), text, "/gate")
            .unwrap_err();
        let m = e.to_string();
        assert!(
            m.starts_with("/x/p.yaml:4: unknown parameter `min_pionts`"),
            "{m}"
        );
    }

    #[test]
    fn ill_typed_and_out_of_range() {
        let text = "/**:\n  ros__parameters:\n    scan_topic: 5\n";
        let mut s = ParamStore::new(decls()).expect("decls");
        let m = s
            .apply_file_text(Path::new("a.yaml"), text, "/gate")
            .unwrap_err()
            .to_string();
        assert!(
            m.contains("a.yaml:3: parameter `scan_topic`: expected string"),
            "{m}"
        );
        let text =
            "gate:\n  ros__parameters:\n    zone:\n      enabled: true\n    max_speed: 9.0\n";
        let m = s
            .apply_file_text(Path::new("a.yaml"), text, "/gate")
            .unwrap_err()
            .to_string();
        assert!(
            m.contains("a.yaml:5: parameter `max_speed`: expected a value in [0, 1.5], got 9"),
            "{m}"
        );
        let args = RosArgs::parse(["--ros-args", "-p", "min_points:=0"]).expect("args");
        let m = ParamStore::load(decls(), &args, "/gate")
            .unwrap_err()
            .to_string();
        assert!(m.contains("command line -p: parameter `min_points`"), "{m}");
    }

    #[test]
    fn runtime_set_reasons() {
        let mut s = ParamStore::new(decls()).expect("decls");
        assert!(s.set("max_speed", ParamValue::Double(0.5)).is_ok());
        assert!(
            s.set("max_speed", ParamValue::Double(5.0))
                .unwrap_err()
                .contains("[0, 1.5]")
        );
        assert!(
            s.set("max_speed", ParamValue::String("x".into()))
                .unwrap_err()
                .contains("expected double")
        );
        assert!(
            s.set("nope", ParamValue::Bool(true))
                .unwrap_err()
                .contains("not declared")
        );
    }

    #[test]
    fn node_keys() {
        assert!(node_matches("/**", "/a/b"));
        assert!(node_matches("b", "/a/b"));
        assert!(node_matches("/a/b", "/a/b"));
        assert!(node_matches("/**/b", "/a/b"));
        assert!(node_matches("/a/*", "/a/b"));
        assert!(!node_matches("/c/b", "/a/b"));
        assert!(!node_matches("c", "/a/b"));
    }

    #[test]
    fn yaml_roundtrip_nested() {
        let s = ParamStore::new(decls()).expect("decls");
        let y = s.to_yaml();
        assert_eq!(y["zone"]["enabled"], Value::Bool(true));
        assert_eq!(y["max_speed"], Value::from(0.26));
    }

    #[test]
    fn open_mode_types_and_origins() {
        let text = "gate:\n  ros__parameters:\n    polygons: [stop_zone]\n    stop_zone:\n      min_points: 4\n      points: [0.1, 0.2, 1]\n";
        let dir = tempfile::tempdir().expect("tmp");
        let f = dir.path().join("g.yaml");
        std::fs::write(&f, text).expect("write");
        let args = RosArgs::parse(["--ros-args", "--params-file", f.to_str().expect("utf8")])
            .expect("args");
        let s = ParamStore::load_open(vec![], &args, "/gate").expect("open");
        assert_eq!(
            s.get("polygons"),
            Some(&ParamValue::StringArray(vec!["stop_zone".into()]))
        );
        assert_eq!(
            s.get("stop_zone.points"),
            Some(&ParamValue::DoubleArray(vec![0.1, 0.2, 1.0]))
        );
        assert_eq!(
            s.origin("stop_zone.min_points"),
            Some(&Origin::File(f.clone(), 5))
        );
        assert_eq!(s.origin("stop_zone"), Some(&Origin::File(f.clone(), 5)));
        let e = s
            .error_at("stop_zone.min_points", "must be >= 1")
            .to_string();
        assert!(
            e.ends_with("g.yaml:5: parameter `stop_zone.min_points`: must be >= 1"),
            "{e}"
        );
        assert_eq!(s.to_yaml()["stop_zone"]["min_points"], Value::from(4));
    }

    proptest::proptest! {
        #[test]
        fn arbitrary_files_never_panic(text in "\\PC{0,200}") {
            let mut s = ParamStore::new(decls()).expect("decls");
            let _ = s.apply_file_text(Path::new("f.yaml"), &text, "/gate");
        }
    }
}
