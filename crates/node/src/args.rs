//! The ROS 2 command line: `--ros-args -r from:=to -p name:=value --params-file FILE --log-level L`.
//!
//! Arguments before `--ros-args` (and after a closing `--`) belong to the program; ROS arguments
//! go until `--` or the end. Parsing never panics: every malformed argument is an [`ArgsError`].

use std::path::PathBuf;

/// Errors in the ROS 2 command line.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum ArgsError {
    /// A flag that needs a value was last.
    #[error("--ros-args: `{flag}` needs a value")]
    MissingValue {
        /// The flag.
        flag: String,
    },
    /// A `-r` or `-p` value without `:=`.
    #[error("--ros-args: `{flag} {value}`: expected `name:=value`")]
    NoAssign {
        /// The flag.
        flag: String,
        /// The offending value.
        value: String,
    },
    /// A flag this parser does not know.
    #[error("--ros-args: unknown argument `{0}`")]
    Unknown(String),
    /// A log level other than debug, info, warn, error, fatal.
    #[error(
        "--log-level `{0}`: expected debug, info, warn, error or fatal (optionally `name:=level`)"
    )]
    LogLevel(String),
}

/// One `-r from:=to` rule, optionally restricted to a node (`node:from:=to`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Remap {
    /// Node this rule applies to, if it had a `node:` prefix.
    pub node: Option<String>,
    /// Name matched (`__node`, `__ns`, or a topic/service name).
    pub from: String,
    /// Replacement.
    pub to: String,
}

/// The parsed ROS 2 arguments.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RosArgs {
    /// Program arguments (without argv\[0\] and without the ROS arguments).
    pub program: Vec<String>,
    /// `-r` rules in command line order.
    pub remaps: Vec<Remap>,
    /// `-p name:=value` in command line order; the value is YAML text.
    pub params: Vec<(String, String)>,
    /// `--params-file` paths in command line order.
    pub params_files: Vec<PathBuf>,
    /// `--log-level` (the last one without a logger name wins).
    pub log_level: Option<LogLevel>,
}

/// Log levels of `--log-level`, as ROS 2 names them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum LogLevel {
    /// debug
    Debug,
    /// info
    Info,
    /// warn
    Warn,
    /// error
    Error,
    /// fatal
    Fatal,
}

impl LogLevel {
    fn parse(s: &str) -> Option<Self> {
        Some(match s.to_ascii_lowercase().as_str() {
            "debug" => Self::Debug,
            "info" => Self::Info,
            "warn" | "warning" => Self::Warn,
            "error" => Self::Error,
            "fatal" => Self::Fatal,
            _ => return None,
        })
    }
    /// The `tracing` filter directive for this level (`fatal` maps to `error`).
    pub fn as_filter(self) -> &'static str {
        match self {
            Self::Debug => "debug",
            Self::Info => "info",
            Self::Warn => "warn",
            Self::Error | Self::Fatal => "error",
        }
    }
}

fn split_assign(flag: &str, v: &str) -> Result<(String, String), ArgsError> {
    v.split_once(":=")
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .ok_or_else(|| ArgsError::NoAssign {
            flag: flag.into(),
            value: v.into(),
        })
}

impl RosArgs {
    /// Parse `std::env::args()` (argv\[0\] skipped).
    pub fn from_env() -> Result<Self, ArgsError> {
        Self::parse(std::env::args().skip(1))
    }

    /// Parse arguments (without argv\[0\]).
    pub fn parse<I, S>(args: I) -> Result<Self, ArgsError>
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        let mut out = RosArgs::default();
        let mut it = args.into_iter().map(Into::into);
        let mut in_ros = false;
        while let Some(a) = it.next() {
            if !in_ros {
                if a == "--ros-args" {
                    in_ros = true;
                } else {
                    out.program.push(a);
                }
                continue;
            }
            let mut value = |flag: &str| {
                it.next().ok_or_else(|| ArgsError::MissingValue {
                    flag: flag.to_string(),
                })
            };
            match a.as_str() {
                "--" => in_ros = false,
                "--ros-args" => {}
                "-r" | "--remap" => {
                    let v = value(&a)?;
                    let (lhs, to) = split_assign(&a, &v)?;
                    // `node:from` restricts the rule; `__node`/`__ns`/names never contain ':'.
                    let (node, from) = match lhs.split_once(':') {
                        Some((n, f)) => (Some(n.to_string()), f.to_string()),
                        None => (None, lhs),
                    };
                    out.remaps.push(Remap { node, from, to });
                }
                "-p" | "--param" => {
                    let v = value(&a)?;
                    out.params.push(split_assign(&a, &v)?);
                }
                "--params-file" => out.params_files.push(PathBuf::from(value(&a)?)),
                "--log-level" => {
                    let v = value(&a)?;
                    // `name:=level` sets a named logger; we apply it to ours as well.
                    let lvl = v.split_once(":=").map_or(v.as_str(), |(_, l)| l);
                    out.log_level =
                        Some(LogLevel::parse(lvl).ok_or_else(|| ArgsError::LogLevel(v.clone()))?);
                }
                "--enable-rosout-logs"
                | "--disable-rosout-logs"
                | "--enable-stdout-logs"
                | "--disable-stdout-logs"
                | "--enable-external-lib-logs"
                | "--disable-external-lib-logs" => {}
                _ => return Err(ArgsError::Unknown(a)),
            }
        }
        Ok(out)
    }

    /// The node name after `__node:=` remapping (rules for other nodes are ignored).
    pub fn node_name(&self, default: &str) -> String {
        self.special("__node", default)
            .unwrap_or_else(|| default.to_string())
    }

    /// The namespace after `__ns:=` remapping, always absolute (`/` when none).
    pub fn namespace(&self, node_default: &str, default: &str) -> String {
        let ns = self
            .special("__ns", node_default)
            .unwrap_or_else(|| default.to_string());
        if ns.starts_with('/') {
            ns
        } else {
            format!("/{ns}")
        }
    }

    fn special(&self, key: &str, node: &str) -> Option<String> {
        self.remaps
            .iter()
            .rev()
            .find(|r| r.from == key && r.node.as_deref().is_none_or(|n| n == node))
            .map(|r| r.to.clone())
    }

    /// Apply topic/service remapping to `name` as seen by node `node` in namespace `ns`.
    /// Both sides of a rule are compared after expansion to absolute names.
    pub fn remap_topic(&self, node: &str, ns: &str, name: &str) -> String {
        let abs = expand(ns, node, name);
        for r in &self.remaps {
            if r.from.starts_with("__") || r.node.as_deref().is_some_and(|n| n != node) {
                continue;
            }
            if expand(ns, node, &r.from) == abs {
                return expand(ns, node, &r.to);
            }
        }
        abs
    }
}

/// Expand a ROS name to an absolute one: `~` is the node's private namespace, relative names go
/// under the namespace.
pub fn expand(ns: &str, node: &str, name: &str) -> String {
    let ns = ns.trim_end_matches('/');
    if let Some(rest) = name.strip_prefix('~') {
        let rest = rest.trim_start_matches('/');
        if rest.is_empty() {
            format!("{ns}/{node}")
        } else {
            format!("{ns}/{node}/{rest}")
        }
    } else if name.starts_with('/') {
        name.to_string()
    } else {
        format!("{ns}/{name}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_everything() {
        let a = RosArgs::parse([
            "replay",
            "--ros-args",
            "-r",
            "__node:=gate2",
            "-r",
            "__ns:=robot1",
            "-r",
            "scan:=/front/scan",
            "-r",
            "other:cmd_vel:=x",
            "-p",
            "max_speed:=0.5",
            "--params-file",
            "p.yaml",
            "--log-level",
            "debug",
            "--",
            "tail",
        ])
        .expect("valid");
        assert_eq!(a.program, ["replay", "tail"]);
        assert_eq!(a.node_name("gate"), "gate2");
        assert_eq!(a.namespace("gate", "/"), "/robot1");
        assert_eq!(a.remap_topic("gate2", "/robot1", "scan"), "/front/scan");
        assert_eq!(
            a.remap_topic("gate2", "/robot1", "cmd_vel"),
            "/robot1/cmd_vel"
        );
        assert_eq!(a.remap_topic("other", "/", "cmd_vel"), "/x");
        assert_eq!(a.params, [("max_speed".into(), "0.5".into())]);
        assert_eq!(a.params_files, [PathBuf::from("p.yaml")]);
        assert_eq!(a.log_level, Some(LogLevel::Debug));
    }

    #[test]
    fn errors_name_the_argument() {
        assert_eq!(
            RosArgs::parse(["--ros-args", "-r"]),
            Err(ArgsError::MissingValue { flag: "-r".into() })
        );
        assert!(matches!(
            RosArgs::parse(["--ros-args", "-p", "x=1"]),
            Err(ArgsError::NoAssign { .. })
        ));
        assert_eq!(
            RosArgs::parse(["--ros-args", "--bogus"]),
            Err(ArgsError::Unknown("--bogus".into()))
        );
        assert!(matches!(
            RosArgs::parse(["--ros-args", "--log-level", "loud"]),
            Err(ArgsError::LogLevel(_))
        ));
    }

    #[test]
    fn expands_names() {
        assert_eq!(expand("/", "n", "scan"), "/scan");
        assert_eq!(expand("/a", "n", "~/x"), "/a/n/x");
        assert_eq!(expand("/a/", "n", "/abs"), "/abs");
    }
}
