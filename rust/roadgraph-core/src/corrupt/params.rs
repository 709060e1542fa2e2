//! The corruption's parameters: [`CorruptParams`], their ranges ([`RANGES`]) and checks.

use crate::{Error, Result};

/// The corruption's parameters. Every field has a documented range ([`RANGES`]);
/// [`CorruptParams::validate`] checks them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CorruptParams {
    /// Smoothing of the coarse prediction: standard deviation in px, `[0, 4]` (on top of the
    /// ~0.8 px of the half-resolution round trip).
    pub blur: f32,
    /// Amplitude of the boundary noise field, `[0, 2]` (values in `[-noise, noise]` times the
    /// distance factor, added to the soft mask `s` as `N * 4 s (1 - s)` before thresholding:
    /// at 1 an edge moves anywhere between `s = 0.11` and `s = 0.89` of the blurred band).
    pub noise: f32,
    /// Correlation length of the boundary noise, px: cell size of its fine octave (the coarse
    /// octave has 4x that), `[2, 32]`.
    pub noise_scale: f32,
    /// Growth of the degradation with distance from the ego, `[0, 1]`: the factor goes from
    /// `1 - distance` at the ego to `1 + distance` at the far edge (ignored without `ego`).
    pub distance: f32,
    /// Expected gaps per 100 px of road centre line, `[0, 10]`.
    pub gaps: f32,
    /// Gap length along the road edge, in road widths, `[0.25, 4]` (+- 20 % per gap).
    pub gap_length: f32,
    /// Expected bulges per 100 px of road centre line, `[0, 10]`.
    pub bulges: f32,
    /// Mean bulge radius, in road widths, `[0.25, 4]` (uniform in 0.5x .. 1.5x per bulge).
    pub bulge_size: f32,
    /// Expected false-positive specks per 128 x 128 px of image, `[0, 32]`.
    pub specks: f32,
    /// Mean speck radius, in road widths, `[0.25, 4]` (uniform in 0.5x .. 1.5x per speck).
    pub speck_size: f32,
    /// Depth of the coarse field subtracted from the probability (thin and far roads partly
    /// missing), `[0, 1]`.
    pub missing: f32,
    /// Road width factor of the width stage (run before everything else, at full
    /// resolution): the mean ratio of the output road width to the input's, `[0.25, 4]`
    /// (1: unchanged; 3: roads dilated to 3x their width; 0.5: eroded to half).
    pub width: f32,
    /// Per-image spread of the width factor, `[0, 0.5]`: each image's factor is uniform in
    /// `width * (1 +- width_jitter)`.
    pub width_jitter: f32,
    /// Amplitude of the smooth random field added to the edge offset, in road widths,
    /// `[0, 1]`: blobby, wandering borders when widening; breaks where a thinned road's offset
    /// exceeds its half width.
    pub width_noise: f32,
    /// Correlation length of that field (its cell size), in road widths, `[0.5, 16]`.
    pub width_scale: f32,
    /// Merge roads whose edges are closer than `merge` road widths into one blob (a closing
    /// by a disc of radius `merge / 2` road widths), `[0, 8]`.
    pub merge: f32,
    /// Coarse patch prediction: mean cell size in px of the block grid on which the mask is
    /// re-drawn (each image's cell uniform in `block * (1 +- 1/3)`, random phase), a cell road
    /// where at least half of it is road, `[0, 32]` (below 2: off).
    pub block: f32,
}

/// Number of fields of [`CorruptParams`].
pub const N_PARAMS: usize = 17;

/// `(name, min, max)` of every field of [`CorruptParams`], in declaration order.
pub const RANGES: [(&str, f32, f32); N_PARAMS] = [
    ("blur", 0.0, 4.0),
    ("noise", 0.0, 2.0),
    ("noise_scale", 2.0, 32.0),
    ("distance", 0.0, 1.0),
    ("gaps", 0.0, 10.0),
    ("gap_length", 0.25, 4.0),
    ("bulges", 0.0, 10.0),
    ("bulge_size", 0.25, 4.0),
    ("specks", 0.0, 32.0),
    ("speck_size", 0.25, 4.0),
    ("missing", 0.0, 1.0),
    ("width", 0.25, 4.0),
    ("width_jitter", 0.0, 0.5),
    ("width_noise", 0.0, 1.0),
    ("width_scale", 0.5, 16.0),
    ("merge", 0.0, 8.0),
    ("block", 0.0, 32.0),
];

impl CorruptParams {
    /// No corruption (every strength zero; sizes at their mid values).
    pub const NONE: CorruptParams = CorruptParams {
        blur: 0.0,
        noise: 0.0,
        noise_scale: 8.0,
        distance: 0.0,
        gaps: 0.0,
        gap_length: 1.0,
        bulges: 0.0,
        bulge_size: 1.0,
        specks: 0.0,
        speck_size: 1.0,
        missing: 0.0,
        width: 1.0,
        width_jitter: 0.0,
        width_noise: 0.0,
        width_scale: 2.0,
        merge: 0.0,
        block: 0.0,
    };

    /// The fields in [`RANGES`] order.
    pub fn values(&self) -> [f32; N_PARAMS] {
        [
            self.blur,
            self.noise,
            self.noise_scale,
            self.distance,
            self.gaps,
            self.gap_length,
            self.bulges,
            self.bulge_size,
            self.specks,
            self.speck_size,
            self.missing,
            self.width,
            self.width_jitter,
            self.width_noise,
            self.width_scale,
            self.merge,
            self.block,
        ]
    }

    /// Build from values in [`RANGES`] order (not validated).
    pub fn from_values(v: [f32; N_PARAMS]) -> Self {
        CorruptParams {
            blur: v[0],
            noise: v[1],
            noise_scale: v[2],
            distance: v[3],
            gaps: v[4],
            gap_length: v[5],
            bulges: v[6],
            bulge_size: v[7],
            specks: v[8],
            speck_size: v[9],
            missing: v[10],
            width: v[11],
            width_jitter: v[12],
            width_noise: v[13],
            width_scale: v[14],
            merge: v[15],
            block: v[16],
        }
    }

    /// Every field finite and within its range; the error names the field.
    pub fn validate(&self) -> Result<()> {
        for (&(name, lo, hi), v) in RANGES.iter().zip(self.values()) {
            if !v.is_finite() {
                return Err(Error::arg(name, format!("must be finite, got {v}")));
            }
            if v < lo || v > hi {
                return Err(Error::arg(name, format!("must lie in [{lo}, {hi}], got {v}")));
            }
        }
        Ok(())
    }

    /// True when every strength is zero: the corruption is the identity.
    pub fn is_identity(&self) -> bool {
        self.is_pointwise_identity() && !self.reshapes()
    }

    /// True when the width stage changes the mask (a width factor other than 1, its jitter or
    /// noise, merging or blocks).
    pub fn reshapes(&self) -> bool {
        self.width != 1.0 || self.width_jitter > 0.0 || self.width_noise > 0.0 || self.merge > 0.0 || self.block >= 2.0
    }

    /// True when the strengths of the prediction stage (everything after the width stage)
    /// are all zero.
    pub fn is_pointwise_identity(&self) -> bool {
        self.blur == 0.0
            && self.noise == 0.0
            && self.gaps == 0.0
            && self.bulges == 0.0
            && self.specks == 0.0
            && self.missing == 0.0
    }
}
