//! The parameters of the classic parser.

use crate::Result;

/// Parameters of the classic parser; every length is a multiple of the road width.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClassicParams {
    /// Spurs shorter than this times the road width are pruned.
    pub spur_factor: f32,
    /// Junctions joined by a branch shorter than this times the road width are merged,
    /// unless the centre lines of their roads meet at two distinct points (then they stay
    /// two; junctions whose roads meet at one point are merged up to `junction_reach`).
    pub merge_factor: f32,
    /// Douglas-Peucker tolerance for bends, times the road width.
    pub bend_factor: f32,
    /// Ends closer to the border than this times the road width (+ 1 px) are border exits.
    pub exit_margin: f32,
    /// Loops shorter than this times the road width are removed.
    pub loop_factor: f32,
    /// Components shorter than this times the road width are dropped.
    pub min_component: f32,
    /// Dead ends (not border exits) are moved back along their road by this times the road
    /// width. 0 by default: thinning already stops about `w / 2` short of a round cap's
    /// tip, i.e. at the centre line's end; use 0.5 for skeletons that keep the tip.
    pub end_retract: f32,
    /// Junctions move to where their roads' centre lines meet, by at most this times the
    /// road width (0 = off): thinning splits two roads that merge at a shallow angle `a`
    /// where they stop overlapping, about `w / (2 sin(a / 2))` from there. The same lines
    /// decide whether two junctions joined by a branch shorter than this are one (0: the
    /// `merge_factor` rule alone).
    pub junction_reach: f32,
}

impl Default for ClassicParams {
    fn default() -> Self {
        ClassicParams {
            spur_factor: 2.0,
            merge_factor: 1.5,
            bend_factor: 1.5,
            exit_margin: 0.75,
            loop_factor: 4.0,
            min_component: 2.0,
            end_retract: 0.0,
            junction_reach: 6.0,
        }
    }
}

impl ClassicParams {
    /// Check that every factor is finite and non-negative.
    pub fn validate(&self) -> Result<()> {
        let all = crate::named_fields!(self; spur_factor, merge_factor, bend_factor, exit_margin, loop_factor, min_component, end_retract, junction_reach);
        crate::error::check_non_negative(all)?;
        Ok(())
    }
}
