//! [`InferViewEncoder`]: the navigator's [`ViewEncoder`] component over ste-infer's view encoder
//! (EfficientNet-Lite0 or DINOv2-small, `view_encoder`), one unit-norm feature per colour view, the
//! same feature a KG built with that encoder carries as its video features.

use std::path::PathBuf;

use ste_infer::{ViewEncoderOptions, ViewModel};

use crate::components::{RgbImage, ViewEncoder};

/// The view encoder could not be loaded (the node refuses to start).
#[derive(Debug, thiserror::Error)]
#[error(
    "view_encoder {model}: view_encoder_dir {path}: {reason} (run scripts/fetch_models.sh, or set view_encoder: none)"
)]
pub struct ViewEncoderError {
    /// The model.
    pub model: ViewModel,
    /// Where it was looked for.
    pub path: PathBuf,
    /// Why it did not load.
    pub reason: String,
}

/// ste-infer's view encoder as a navigator component.
#[derive(Debug)]
pub struct InferViewEncoder {
    enc: ste_infer::ViewEncoder,
}

impl InferViewEncoder {
    /// Where `model` is loaded from: `dir`, or (empty) ste-infer's default
    /// (`$STE_VIEW_MODEL_DIR/<name>`, else `<repo>/.cache/models/<name>`).
    pub fn model_dir(model: ViewModel, dir: &str) -> PathBuf {
        if dir.is_empty() {
            model.default_dir()
        } else {
            PathBuf::from(dir)
        }
    }

    /// Loads `model` (tract, SHA-256 checked) from [`InferViewEncoder::model_dir`].
    pub fn load(model: ViewModel, dir: &str) -> Result<InferViewEncoder, ViewEncoderError> {
        let path = Self::model_dir(model, dir);
        let opts = ViewEncoderOptions {
            model,
            ..Default::default()
        };
        let enc =
            ste_infer::ViewEncoder::load_with(&path, &opts).map_err(|e| ViewEncoderError {
                model,
                path: path.clone(),
                reason: e.to_string(),
            })?;
        Ok(InferViewEncoder { enc })
    }

    /// The loaded encoder.
    pub fn inner(&self) -> &ste_infer::ViewEncoder {
        &self.enc
    }
}

impl ViewEncoder for InferViewEncoder {
    fn name(&self) -> String {
        self.enc.name().to_string()
    }
    fn dim(&self) -> usize {
        self.enc.dim()
    }
    fn encode(&mut self, image: &RgbImage) -> Result<Vec<f32>, String> {
        self.enc
            .encode(image.width as usize, image.height as usize, &image.data)
            .map_err(|e| e.to_string())
    }
}
