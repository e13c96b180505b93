//! The core's own LaserScan type and its validation. The transport converts `sensor_msgs/LaserScan`
//! into [`Scan`] field by field; [`Scan::validate`] rejects what would make the geometry meaningless.
//!
//! Range semantics (used by [`crate::grid`]): NaN, ±inf and 0 are "no return"; a finite range above
//! `range_max` is "no return"; a positive range below `range_min` is a hit too close to measure, which
//! the grid marks as blocked unless `block_below_range_min` is off (Nav2 drops such points).

use crate::time::Time;

/// A LaserScan as the core sees it (angles in rad in the laser frame, ranges in m).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Scan {
    /// Sensor time of the first beam.
    pub stamp: Time,
    /// TF frame of the laser.
    pub frame_id: String,
    /// Angle of the first beam, rad.
    pub angle_min: f32,
    /// Angle of the last beam, rad.
    pub angle_max: f32,
    /// Angle between beams, rad (> 0).
    pub angle_increment: f32,
    /// Minimum measurable range, m.
    pub range_min: f32,
    /// Maximum measurable range, m.
    pub range_max: f32,
    /// One range per beam, m.
    pub ranges: Vec<f32>,
    /// Length of the intensities array (0 = none; else it must equal `ranges.len()`).
    pub intensities_len: usize,
}

/// What is wrong with a scan.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ScanError {
    /// No beams at all.
    #[error("scan has zero beams")]
    ZeroBeams,
    /// An angle field is NaN or infinite.
    #[error("scan field {field} is not finite ({value})")]
    NonFiniteAngle {
        /// Field name.
        field: &'static str,
        /// Its value.
        value: f32,
    },
    /// `angle_increment <= 0`.
    #[error("scan angle_increment must be > 0 (got {0})")]
    NonPositiveIncrement(f32),
    /// The number of ranges disagrees with the angles.
    #[error(
        "scan has {len} ranges but angle_min {angle_min}, angle_max {angle_max}, angle_increment {angle_increment} imply {expected}"
    )]
    BeamCountMismatch {
        /// ranges.len().
        len: usize,
        /// Beams implied by the angles.
        expected: f64,
        /// angle_min.
        angle_min: f32,
        /// angle_max.
        angle_max: f32,
        /// angle_increment.
        angle_increment: f32,
    },
    /// Intensities present with another length than ranges.
    #[error("scan has {ranges} ranges but {intensities} intensities")]
    IntensitiesMismatch {
        /// ranges.len().
        ranges: usize,
        /// intensities.len().
        intensities: usize,
    },
    /// Range limits are NaN, negative or inverted.
    #[error("scan range limits invalid: range_min {range_min}, range_max {range_max}")]
    RangeLimits {
        /// range_min.
        range_min: f32,
        /// range_max.
        range_max: f32,
    },
}

/// The fields of a scan that must not change while the gate runs (frame and beam angles; the range
/// limits may change from scan to scan, as Nav2's own tests do, and are applied per scan).
#[derive(Debug, Clone, PartialEq)]
pub struct ScanGeometry {
    /// Frame.
    pub frame_id: String,
    /// Beams.
    pub beams: usize,
    /// angle_min.
    pub angle_min: f32,
    /// angle_max.
    pub angle_max: f32,
    /// angle_increment.
    pub angle_increment: f32,
}

impl Scan {
    /// Checks the invariants the grid relies on.
    pub fn validate(&self) -> Result<(), ScanError> {
        if self.ranges.is_empty() {
            return Err(ScanError::ZeroBeams);
        }
        for (field, value) in [
            ("angle_min", self.angle_min),
            ("angle_max", self.angle_max),
            ("angle_increment", self.angle_increment),
        ] {
            if !value.is_finite() {
                return Err(ScanError::NonFiniteAngle { field, value });
            }
        }
        if self.angle_increment <= 0.0 {
            return Err(ScanError::NonPositiveIncrement(self.angle_increment));
        }
        let expected =
            f64::from(self.angle_max - self.angle_min) / f64::from(self.angle_increment) + 1.0;
        // Drivers differ on whether angle_max is the last beam or one past it: allow 1.5 beams.
        if (expected - self.ranges.len() as f64).abs() > 1.5 {
            return Err(ScanError::BeamCountMismatch {
                len: self.ranges.len(),
                expected,
                angle_min: self.angle_min,
                angle_max: self.angle_max,
                angle_increment: self.angle_increment,
            });
        }
        if self.intensities_len != 0 && self.intensities_len != self.ranges.len() {
            return Err(ScanError::IntensitiesMismatch {
                ranges: self.ranges.len(),
                intensities: self.intensities_len,
            });
        }
        if !(self.range_min >= 0.0 && self.range_max > self.range_min && self.range_max.is_finite())
        {
            return Err(ScanError::RangeLimits {
                range_min: self.range_min,
                range_max: self.range_max,
            });
        }
        Ok(())
    }

    /// The geometry fields, for change detection.
    pub fn geometry(&self) -> ScanGeometry {
        ScanGeometry {
            frame_id: self.frame_id.clone(),
            beams: self.ranges.len(),
            angle_min: self.angle_min,
            angle_max: self.angle_max,
            angle_increment: self.angle_increment,
        }
    }

    /// Angle of beam `i`, rad (f64 arithmetic).
    pub fn beam_angle(&self, i: usize) -> f64 {
        f64::from(self.angle_min) + i as f64 * f64::from(self.angle_increment)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ok_scan() -> Scan {
        Scan {
            frame_id: "laser_frame".into(),
            angle_min: -1.0,
            angle_max: 1.0,
            angle_increment: 0.01,
            range_min: 0.1,
            range_max: 10.0,
            ranges: vec![1.0; 201],
            ..Default::default()
        }
    }

    #[test]
    fn bad_scans_are_named() {
        assert!(ok_scan().validate().is_ok());
        let mut s = ok_scan();
        s.ranges.clear();
        assert_eq!(s.validate(), Err(ScanError::ZeroBeams));
        let mut s = ok_scan();
        s.angle_increment = -0.01;
        assert_eq!(s.validate(), Err(ScanError::NonPositiveIncrement(-0.01)));
        let mut s = ok_scan();
        s.angle_min = f32::NAN;
        assert!(matches!(
            s.validate(),
            Err(ScanError::NonFiniteAngle {
                field: "angle_min",
                ..
            })
        ));
        let mut s = ok_scan();
        s.ranges.truncate(100);
        assert!(matches!(
            s.validate(),
            Err(ScanError::BeamCountMismatch { len: 100, .. })
        ));
        let mut s = ok_scan();
        s.intensities_len = 3;
        assert!(matches!(
            s.validate(),
            Err(ScanError::IntensitiesMismatch { .. })
        ));
        let mut s = ok_scan();
        s.range_max = f32::NAN;
        assert!(matches!(s.validate(), Err(ScanError::RangeLimits { .. })));
    }
}
