//! Prediction-like corruption of road masks: turn a clean layout into what a segmentation
//! network predicts for it (a soft, ragged, gappy road probability map), seeded and batched.
//!
//! # The model
//! Every image is corrupted at half resolution (the *coarse prediction*: the mask seen at
//! `ceil(h/2) x ceil(w/2)` cells, each the road fraction of its 2 x 2 block), composed into a
//! probability field `P` there, and upsampled bilinearly (`align_corners=False`, in fixed
//! point: `P` rounded to 1/512, the output a multiple of 1/8192). The binary output is
//! `P >= 0.5`; the soft output is `P` clamped to `[0, 1]` (so thresholding the soft output at
//! 0.5 gives the binary output exactly). In order:
//!
//! 1. **bulges** ([`CorruptParams::bulges`], [`CorruptParams::bulge_size`]): irregular blobs
//!    (an ellipse and two lobes) centred on a road edge (so they touch the road), and
//!    **specks** ([`CorruptParams::specks`], [`CorruptParams::speck_size`]): such blobs as
//!    false positives at least a road width away from every road;
//! 2. **gaps** ([`CorruptParams::gaps`], [`CorruptParams::gap_length`]): discs centred on a
//!    road's centre line that cut it across, `gap_length` road widths long at its edges;
//! 3. **blur** ([`CorruptParams::blur`]): a Gaussian-like smoothing of the coarse prediction
//!    (repeated `[1, 2, 1]` passes at half resolution), which rounds corners and lowers the
//!    probability of thin roads;
//! 4. **boundary noise** ([`CorruptParams::noise`], [`CorruptParams::noise_scale`]): a smooth
//!    random field `N` (two octaves of bilinearly interpolated random grids, values in
//!    `[-noise, noise]`) added to the soft mask `s` as `N * 4 s (1 - s)`: it acts on the
//!    blurred boundary band only, so road edges become ragged and widths wander, but it never
//!    creates road on the background nor deletes a road's centre;
//! 5. **missing parts** ([`CorruptParams::missing`]): a coarse random field (32 px cells)
//!    subtracted from the probability, so thin roads (whose blurred probability peaks lower)
//!    and far roads partly vanish;
//! 6. **distance from the ego** ([`CorruptParams::distance`], only when `ego` is true): the
//!    noise and missing fields and the densities of gaps, bulges and specks are scaled by
//!    `1 + distance * (2 d - 1)`, `d` the distance from the bottom-centre pixel divided by
//!    `h - 1` (clamped to 1), so degradation grows towards the top of an ego layout; without
//!    `ego` the factor is 1 everywhere (map tiles).
//!
//! Before all this, the **width stage** ([`CorruptParams::width`], `merge`, `block`; see
//! `reshape.rs`) changes the road width of the full-resolution mask the way real networks do:
//! roads dilated with blobby borders, eroded and broken, parallel roads merged, coarse patch
//! predictions. It is off (and the output exactly what it was without it) at its defaults.
//! [`upsample_batch_into`] resizes a probability map (a corrupted 128 px layout) to 2-8x its
//! size with soft, blurred edges: prediction-like maps at 256 and 512 px.
//!
//! Sizes are in units of the image's road width, estimated from the mask itself as
//! `8 A / (pi T)` (`A` road cells, `T` road/background transitions, at half resolution).
//! Densities are per 100 px of road centre line (gaps, bulges; road length = `A / width`) or per
//! 128 x 128 px of image (specks), so they mean the same on ego layouts and large map tiles.
//!
//! Parameters whose strengths (`blur`, `noise`, `gaps`, `bulges`, `specks`, `missing`) are all
//! zero leave the mask unchanged (a 0/1 copy).
//!
//! # Determinism
//! Image `j` of a batch with `seed` and `offset` is corrupted with the generator
//! [`crate::rng::SplitMix64::for_sample`]`(seed ^ SALT, offset + j)`: it depends only on the parameters, the seed,
//! `offset + j` and the image, never on the thread count or on how the batch is split.

mod batch;
mod blur;
mod downsample;
mod field;
mod paint;
mod params;
mod pipeline;
mod reshape;
mod scale;
mod upsample;

pub use batch::{corrupt, corrupt_batch_into, corrupt_batch_soft_into};
pub use params::{CorruptParams, N_PARAMS, RANGES};
pub use scale::{upsample_batch_into, MAX_SCALE};
pub use upsample::Pixel;

#[cfg(test)]
mod tests;
