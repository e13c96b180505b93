//! Loading `GateParams` from a ROS 2 params file: the block `collision_gate:` (or `/**:`), key
//! `ros__parameters`, deserialised with unknown keys rejected, then validated. The live node's own
//! keys ([`crate::live::NODE_PARAM_KEYS`]) are accepted and ignored here.

use std::path::Path;

use ste_gate::GateParams;

/// Errors loading a params file; each names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ParamsFileError {
    /// Cannot read the file.
    #[error("{path}: cannot read params file")]
    Read {
        /// File.
        path: String,
        /// Cause.
        #[source]
        source: std::io::Error,
    },
    /// Not YAML, or the wrong shape.
    #[error("{path}: {message}")]
    Shape {
        /// File.
        path: String,
        /// What is wrong (serde_yaml's message includes line and column).
        message: String,
    },
    /// A value failed validation.
    #[error("{path}: {cause}")]
    Invalid {
        /// File.
        path: String,
        /// The parameter error (in the message, not also as the source: printed once).
        cause: ste_gate::ParamError,
    },
}

/// Node name whose block is read.
pub const NODE_NAME: &str = "collision_gate";

/// Parses params-file text (`path` only labels errors). A file without a `collision_gate` or `/**`
/// block gives the defaults.
pub fn parse_params(text: &str, path: &str) -> Result<GateParams, ParamsFileError> {
    let shape = |message: String| ParamsFileError::Shape {
        path: path.to_string(),
        message,
    };
    let doc: serde_yaml::Value = serde_yaml::from_str(text).map_err(|e| shape(e.to_string()))?;
    let block = [NODE_NAME, "/collision_gate", "/**"]
        .iter()
        .find_map(|k| doc.get(*k))
        .cloned();
    let Some(block) = block else {
        return Ok(GateParams::default());
    };
    let Some(ros) = block.get("ros__parameters").cloned() else {
        return Err(shape(format!(
            "`{NODE_NAME}` block has no `ros__parameters` map"
        )));
    };
    let mut ros = ros;
    if let Some(m) = ros.as_mapping_mut() {
        // the live node's own keys (iceoryx2 intent service, ...) are not the core's
        for k in crate::live::NODE_PARAM_KEYS {
            m.remove(*k);
        }
    }
    let params: GateParams = serde_yaml::from_value(ros).map_err(|e| shape(e.to_string()))?;
    params
        .validate()
        .map_err(|cause| ParamsFileError::Invalid {
            path: path.to_string(),
            cause,
        })?;
    Ok(params)
}

/// Reads and parses a params file.
pub fn load_params(path: &Path) -> Result<GateParams, ParamsFileError> {
    let p = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| ParamsFileError::Read {
        path: p.clone(),
        source,
    })?;
    parse_params(&text, &p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn leo_yaml_loads_and_matches_defaults_where_it_should() {
        let text = include_str!("../../../params/leo.yaml");
        let p = parse_params(text, "params/leo.yaml").expect("leo.yaml valid");
        assert_eq!(p.footprint, GateParams::default().footprint);
        assert_eq!(p.max_velocity, [0.26, 0.0, 0.4]);
        assert_eq!(p.laser_translation, [0.285, -0.002, 0.195]);
    }

    #[test]
    fn impossible_footprint_is_named_with_file() {
        let text =
            "collision_gate:\n  ros__parameters:\n    footprint: [0.1, 0.1, 0.2, 0.2, 0.3, 0.3]\n";
        let e = parse_params(text, "bad.yaml").expect_err("collinear");
        assert!(
            e.to_string()
                .starts_with("bad.yaml: collision_gate.footprint"),
            "{e}"
        );
        let e = parse_params(
            "collision_gate:\n  ros__parameters:\n    bogus: 1\n",
            "b.yaml",
        )
        .expect_err("unknown");
        assert!(e.to_string().contains("bogus"), "{e}");
    }

    #[test]
    fn live_node_keys_are_not_core_keys() {
        let text = "collision_gate:\n  ros__parameters:\n    navigator_intent_service: \"x/y\"\n    navigator_poll_period: 0.02\n";
        assert_eq!(
            parse_params(text, "n.yaml").expect("node keys"),
            GateParams::default()
        );
    }
}
