//! Cleaning of predicted road masks before parsing: hysteresis thresholding of probability
//! maps ([`hysteresis`]) and, in later steps, removal of specks, hole filling, boundary
//! smoothing and gap bridging, every size a multiple of the estimated road width.

pub mod hysteresis;

pub use hysteresis::{check_thresholds, hysteresis_batch_into, hysteresis_into, Prob};

use crate::Result;

/// Parameters of the cleaning stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CleanParams {
    /// Hysteresis: pixels with probability `>= high` are road (strong).
    pub high: f32,
    /// Hysteresis: pixels with probability in `[low, high)` are road when 8-connected to a
    /// strong pixel through such pixels.
    pub low: f32,
}

impl Default for CleanParams {
    fn default() -> Self {
        CleanParams { high: 0.5, low: 0.3 }
    }
}

impl CleanParams {
    /// Check every field; the error names the first bad one.
    pub fn validate(&self) -> Result<()> {
        check_thresholds(self.high, self.low)
    }

    /// `(name, value)` of every field, in declaration order (the binding exposes them).
    pub fn fields(&self) -> Vec<(&'static str, f32)> {
        vec![("high", self.high), ("low", self.low)]
    }
}
