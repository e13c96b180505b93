//! Typed decode errors and the drop counter nodes use to report them.

use std::collections::BTreeMap;

/// Why a camera message could not be used. Every variant names the message field at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeError {
    /// `encoding` (Image) or `format` (CompressedImage) is not one this crate decodes.
    #[error("unsupported {field} `{value}` (supported: {supported})")]
    UnknownEncoding {
        /// `encoding` or `format`.
        field: &'static str,
        /// The value found.
        value: String,
        /// What would have been accepted.
        supported: &'static str,
    },
    /// A dimension is zero or too large.
    #[error("bad {field} = {value}: {why}")]
    BadDimension {
        /// `width`, `height`, ...
        field: &'static str,
        /// The value found.
        value: u64,
        /// What is wrong.
        why: &'static str,
    },
    /// `step` is smaller than a row needs.
    #[error("bad step = {step}: a row of {width} px in `{encoding}` needs at least {min} bytes")]
    BadStep {
        /// The message's step.
        step: u32,
        /// The message's width.
        width: u32,
        /// The message's encoding.
        encoding: String,
        /// width × bytes per pixel.
        min: u64,
    },
    /// `data` is shorter than `height × step` (or than the header a format needs).
    #[error("data too short: {len} bytes, {field} needs {needed}")]
    DataTooShort {
        /// What sets the needed length (`height × step`, `compressedDepth header`).
        field: &'static str,
        /// Bytes present.
        len: u64,
        /// Bytes needed.
        needed: u64,
    },
    /// `is_bigendian` is neither 0 nor 1.
    #[error("bad is_bigendian = {0} (0 or 1)")]
    BadEndianness(u8),
    /// The compressed payload (`data`) is not a valid JPEG/PNG, or decodes to something unexpected.
    #[error("corrupt {codec} in data: {detail}")]
    Corrupt {
        /// `jpeg`, `png`, `compressedDepth`.
        codec: &'static str,
        /// The decoder's message.
        detail: String,
    },
    /// A CameraInfo field that makes back-projection impossible.
    #[error("bad camera_info.{field}: {why}")]
    BadCameraInfo {
        /// `k[0]` (fx), `k[4]` (fy), `d`, `distortion_model`, `width`, ...
        field: &'static str,
        /// What is wrong.
        why: String,
    },
    /// The image and the camera model disagree (size, frame).
    #[error("image does not match camera_info: {field} {image} vs {camera_info}")]
    CameraMismatch {
        /// `width` or `height`.
        field: &'static str,
        /// The image's value.
        image: u64,
        /// The CameraInfo's value.
        camera_info: u64,
    },
    /// Moving points into the target frame failed.
    #[error("transform from `{source_frame}` to `{target}` failed: {detail}")]
    Transform {
        /// Target frame (e.g. `base_footprint`).
        target: String,
        /// The camera's optical frame.
        source_frame: String,
        /// The TF error.
        detail: String,
    },
}

/// Reason a frame was dropped, for counting (one per [`DecodeError`] kind).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum DropReason {
    /// [`DecodeError::UnknownEncoding`].
    UnknownEncoding,
    /// [`DecodeError::BadDimension`].
    BadDimension,
    /// [`DecodeError::BadStep`].
    BadStep,
    /// [`DecodeError::DataTooShort`].
    DataTooShort,
    /// [`DecodeError::BadEndianness`].
    BadEndianness,
    /// [`DecodeError::Corrupt`].
    Corrupt,
    /// [`DecodeError::BadCameraInfo`].
    BadCameraInfo,
    /// [`DecodeError::CameraMismatch`].
    CameraMismatch,
    /// [`DecodeError::Transform`].
    Transform,
}

impl DropReason {
    /// A stable snake_case name (diagnostics keys).
    pub fn as_str(self) -> &'static str {
        match self {
            DropReason::UnknownEncoding => "unknown_encoding",
            DropReason::BadDimension => "bad_dimension",
            DropReason::BadStep => "bad_step",
            DropReason::DataTooShort => "data_too_short",
            DropReason::BadEndianness => "bad_endianness",
            DropReason::Corrupt => "corrupt",
            DropReason::BadCameraInfo => "bad_camera_info",
            DropReason::CameraMismatch => "camera_mismatch",
            DropReason::Transform => "transform",
        }
    }
}

impl DecodeError {
    /// The counting reason of this error.
    pub fn reason(&self) -> DropReason {
        match self {
            DecodeError::UnknownEncoding { .. } => DropReason::UnknownEncoding,
            DecodeError::BadDimension { .. } => DropReason::BadDimension,
            DecodeError::BadStep { .. } => DropReason::BadStep,
            DecodeError::DataTooShort { .. } => DropReason::DataTooShort,
            DecodeError::BadEndianness(_) => DropReason::BadEndianness,
            DecodeError::Corrupt { .. } => DropReason::Corrupt,
            DecodeError::BadCameraInfo { .. } => DropReason::BadCameraInfo,
            DecodeError::CameraMismatch { .. } => DropReason::CameraMismatch,
            DecodeError::Transform { .. } => DropReason::Transform,
        }
    }
}

/// Frames dropped, by reason; plus frames accepted. Nodes report it in `/diagnostics`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct DropCounter {
    accepted: u64,
    dropped: BTreeMap<DropReason, u64>,
    last_error: Option<String>,
}

impl DropCounter {
    /// Counts one decoded frame.
    pub fn accept(&mut self) {
        self.accepted += 1;
    }
    /// Counts one dropped frame.
    pub fn drop_frame(&mut self, e: &DecodeError) {
        *self.dropped.entry(e.reason()).or_default() += 1;
        self.last_error = Some(e.to_string());
    }
    /// Counts the outcome of a decode and passes the value on (`None` when dropped).
    pub fn count<T>(&mut self, r: Result<T, DecodeError>) -> Option<T> {
        match r {
            Ok(v) => {
                self.accept();
                Some(v)
            }
            Err(e) => {
                self.drop_frame(&e);
                None
            }
        }
    }
    /// Frames accepted.
    pub fn accepted(&self) -> u64 {
        self.accepted
    }
    /// Frames dropped for `reason`.
    pub fn dropped(&self, reason: DropReason) -> u64 {
        self.dropped.get(&reason).copied().unwrap_or(0)
    }
    /// Frames dropped in all.
    pub fn dropped_total(&self) -> u64 {
        self.dropped.values().sum()
    }
    /// `(reason, count)` for every reason seen, in a stable order.
    pub fn iter(&self) -> impl Iterator<Item = (DropReason, u64)> + '_ {
        self.dropped.iter().map(|(r, n)| (*r, *n))
    }
    /// The message of the most recent drop.
    pub fn last_error(&self) -> Option<&str> {
        self.last_error.as_deref()
    }
}
