//! Views and panoramas: what the robot saw, and at which heading.
//!
//! A [`View`] is a feature vector (from the view encoder) plus the heading of the camera's
//! forward axis in `base_footprint` **at the panorama's start** (0 = straight ahead, positive to
//! the left, ROS REP-103), derived from odometry at capture time, and the capture stamp.
//! [`CaptureMode`] gives the navigator its plan ([`CapturePlan`]: target headings); the capture
//! behaviour itself (turning, respecting the Leo's limits) is the navigator's.

use std::f64::consts::{PI, TAU};

use ste_tf::Stamp;

/// Wraps an angle to (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let w = a.rem_euclid(TAU);
    if w > PI { w - TAU } else { w }
}

/// The D435 colour camera's horizontal field of view (about 87° for depth, 69° colour).
pub const D435_HFOV_RAD: f64 = 87.0 * PI / 180.0;

/// How a panorama is captured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CaptureMode {
    /// Rotate in place and capture `views` views `spacing` rad apart (the paper's panoramic
    /// observation: 12 × 30°).
    RotateInPlace {
        /// Number of views.
        views: u32,
        /// Heading step between views (rad, positive = counter-clockwise).
        spacing: f64,
        /// Camera horizontal field of view (rad).
        fov: f64,
    },
    /// One forward view (no rotation); the camera sees `fov` rad.
    ForwardOnly {
        /// Camera horizontal field of view (rad).
        fov: f64,
    },
}

impl Default for CaptureMode {
    fn default() -> Self {
        CaptureMode::RotateInPlace {
            views: 12,
            spacing: PI / 6.0,
            fov: D435_HFOV_RAD,
        }
    }
}

/// Parameter error of a capture mode.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("bad capture parameter {name} = {value}: {why}")]
pub struct CaptureParamError {
    /// `views`, `spacing`, `fov`.
    pub name: &'static str,
    /// The value.
    pub value: f64,
    /// What is wrong.
    pub why: &'static str,
}

impl CaptureMode {
    /// The paper's default: 12 views 30° apart.
    pub fn rotate_in_place() -> Self {
        Self::default()
    }
    /// Forward only with the D435's ~87°.
    pub fn forward_only() -> Self {
        CaptureMode::ForwardOnly { fov: D435_HFOV_RAD }
    }
    /// From parameter values (`mode` = `rotate_in_place` | `forward_only`).
    pub fn from_params(
        mode: &str,
        views: u32,
        spacing_deg: f64,
        fov_deg: f64,
    ) -> Result<Self, CaptureParamError> {
        let fov = fov_deg.to_radians();
        if !(fov.is_finite() && fov > 0.0 && fov < TAU) {
            return Err(CaptureParamError {
                name: "fov",
                value: fov_deg,
                why: "must be in (0, 360) degrees",
            });
        }
        match mode {
            "forward_only" => Ok(CaptureMode::ForwardOnly { fov }),
            "rotate_in_place" => {
                if views == 0 || views > 360 {
                    return Err(CaptureParamError {
                        name: "views",
                        value: f64::from(views),
                        why: "must be in 1..=360",
                    });
                }
                let spacing = spacing_deg.to_radians();
                if !(spacing.is_finite() && spacing > 0.0)
                    || spacing * f64::from(views) > TAU + 1e-9
                {
                    return Err(CaptureParamError {
                        name: "spacing",
                        value: spacing_deg,
                        why: "must be > 0 and views × spacing at most 360 degrees",
                    });
                }
                Ok(CaptureMode::RotateInPlace {
                    views,
                    spacing,
                    fov,
                })
            }
            _ => Err(CaptureParamError {
                name: "mode",
                value: f64::NAN,
                why: "must be rotate_in_place or forward_only",
            }),
        }
    }
    /// Camera field of view (rad).
    pub fn fov(&self) -> f64 {
        match *self {
            CaptureMode::RotateInPlace { fov, .. } | CaptureMode::ForwardOnly { fov } => fov,
        }
    }
    /// The plan: target headings relative to the start heading (first view at 0).
    pub fn plan(&self) -> CapturePlan {
        match *self {
            CaptureMode::RotateInPlace {
                views,
                spacing,
                fov,
            } => CapturePlan {
                headings: (0..views)
                    .map(|i| wrap_angle(f64::from(i) * spacing))
                    .collect(),
                fov,
                total_turn: f64::from(views.saturating_sub(1)) * spacing,
            },
            CaptureMode::ForwardOnly { fov } => CapturePlan {
                headings: vec![0.0],
                fov,
                total_turn: 0.0,
            },
        }
    }
}

/// What the navigator must do to capture a panorama.
#[derive(Debug, Clone, PartialEq)]
pub struct CapturePlan {
    /// Target headings relative to the start heading (rad, wrapped to (−π, π]), in capture order.
    pub headings: Vec<f64>,
    /// Camera horizontal field of view (rad).
    pub fov: f64,
    /// The total rotation, rad (counter-clockwise), to pass through every heading.
    pub total_turn: f64,
}

impl CapturePlan {
    /// Least time (s) to turn through the plan at `max_angular_velocity` (rad/s) without stops.
    pub fn min_turn_time(&self, max_angular_velocity: f64) -> f64 {
        if max_angular_velocity > 0.0 {
            self.total_turn / max_angular_velocity
        } else {
            f64::INFINITY
        }
    }
}

/// One view: a feature and where the camera looked.
#[derive(Debug, Clone, PartialEq)]
pub struct View {
    /// The view encoder's feature (unit-normalised by the encoder).
    pub feature: Vec<f32>,
    /// Heading of the camera axis in the panorama's start `base_footprint` (rad, (−π, π]).
    pub heading: f64,
    /// Capture stamp.
    pub stamp: Stamp,
}

/// A set of views captured from one place.
#[derive(Debug, Clone, PartialEq)]
pub struct Panorama {
    /// How it was captured.
    pub mode: CaptureMode,
    /// Odometry yaw of `base_footprint` when the capture started (rad).
    pub start_yaw: f64,
    /// Yaw of the camera's forward axis in `base_footprint` (from the TF mount; 0 for the Leo).
    pub camera_yaw: f64,
    /// The views, in capture order.
    pub views: Vec<View>,
}

impl Panorama {
    /// An empty panorama started at odometry yaw `start_yaw`.
    pub fn new(mode: CaptureMode, start_yaw: f64, camera_yaw: f64) -> Self {
        Panorama {
            mode,
            start_yaw,
            camera_yaw,
            views: Vec::new(),
        }
    }
    /// Adds a view captured when odometry said the base's yaw was `odom_yaw`; returns its index.
    pub fn add_view(&mut self, feature: Vec<f32>, odom_yaw: f64, stamp: Stamp) -> usize {
        let heading = wrap_angle(odom_yaw - self.start_yaw + self.camera_yaw);
        self.views.push(View {
            feature,
            heading,
            stamp,
        });
        self.views.len() - 1
    }
    /// The view whose field of view holds `heading` (rad, start frame), nearest centre first.
    pub fn view_seeing(&self, heading: f64) -> Option<usize> {
        let half = self.mode.fov() / 2.0;
        self.views
            .iter()
            .enumerate()
            .map(|(i, v)| (i, wrap_angle(heading - v.heading).abs()))
            .filter(|&(_, d)| d <= half + 1e-12)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| i)
    }
}
