//! Reward (SPEC 7, Eq. 33): per UAV per step, a weighted sum of raw terms. The terms are kept
//! apart from the weights (the scenario's `[reward]` section) so a weight changed mid-mission
//! applies from the next step and the episode's terms can be re-weighted at any time.

use crate::scenario::{HeightPenalty, RewardSection};
use serde::Serialize;

/// One UAV's raw reward terms for one step (or summed over steps), unweighted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct RewardTerms {
    /// m_V: increase of the summed visitation map this UAV's detection caused, in DP units.
    pub coverage_gain: f64,
    /// 1 when the UAV detected a DP that was already successfully sensed.
    pub redundant: f64,
    /// |h_d| (deviation) or |h_d(k) - h_d(k-1)| (variation), metres.
    pub height_m: f64,
    /// 1 when the move was clamped back into R^3.
    pub flyout: f64,
    /// [d_UAV < d_safety] max(0, d_UAV(k-1) - d_UAV(k)), metres.
    pub near_m: f64,
    /// 1 when d_UAV < d_collision.
    pub collision: f64,
    /// E(i,k), joules.
    pub energy_j: f64,
}

impl RewardTerms {
    pub fn accumulate(&mut self, t: &RewardTerms) {
        self.coverage_gain += t.coverage_gain;
        self.redundant += t.redundant;
        self.height_m += t.height_m;
        self.flyout += t.flyout;
        self.near_m += t.near_m;
        self.collision += t.collision;
        self.energy_j += t.energy_j;
    }
}

/// Each UAV's reward bookkeeping: this step's raw terms and its reward, and their sums over
/// the episode. The step fills in the terms; `close_step` weighs them.
#[derive(Debug, Clone)]
pub struct RewardLedger {
    pub terms: Vec<RewardTerms>,
    pub rewards: Vec<f64>,
    pub sums: Vec<f64>,
    pub term_sums: Vec<RewardTerms>,
}

impl RewardLedger {
    pub fn new(uavs: usize) -> RewardLedger {
        RewardLedger {
            terms: vec![RewardTerms::default(); uavs],
            rewards: vec![0.0; uavs],
            sums: vec![0.0; uavs],
            term_sums: vec![RewardTerms::default(); uavs],
        }
    }

    /// A new episode: nothing earned yet.
    pub fn reset(&mut self) {
        self.rewards.fill(0.0);
        self.terms.fill(RewardTerms::default());
        self.sums.fill(0.0);
        self.term_sums.fill(RewardTerms::default());
    }

    /// A new step: no terms yet.
    pub fn begin_step(&mut self) {
        self.terms.fill(RewardTerms::default());
    }

    /// Weighs the step's terms with `reward`: a UAV that flew in the step (`flew(i, terms)`)
    /// earns its reward, one that did not earns 0; the sums take both.
    pub fn close_step(
        &mut self,
        reward: &RewardSection,
        flew: impl Fn(usize, &RewardTerms) -> bool,
    ) {
        for i in 0..self.terms.len() {
            self.rewards[i] = if flew(i, &self.terms[i]) {
                reward.reward(&self.terms[i])
            } else {
                0.0
            };
            self.sums[i] += self.rewards[i];
            self.term_sums[i].accumulate(&self.terms[i]);
        }
    }
}

impl RewardTerms {
    /// The proximity terms of a UAV whose nearest other UAV is `nearest_m` away, `before_m` a
    /// step ago (infinite: none): [d < d_safety] max(0, d(k-1) - d(k)), and [d < d_collision].
    /// Returns whether it came near and whether it collided, for the episode's counters.
    pub fn set_proximity(
        &mut self,
        nearest_m: f64,
        before_m: f64,
        reward: &RewardSection,
    ) -> (bool, bool) {
        let near = nearest_m < reward.safety_distance_m;
        if near && before_m.is_finite() {
            self.near_m = (before_m - nearest_m).max(0.0);
        }
        let collided = nearest_m < reward.collision_distance_m;
        if collided {
            self.collision = 1.0;
        }
        (near, collided)
    }
}

impl HeightPenalty {
    /// The height term of a UAV `deviation_m` off mid-band, `previous_m` the step before.
    pub fn term_m(self, deviation_m: f64, previous_m: f64) -> f64 {
        match self {
            HeightPenalty::Deviation => deviation_m.abs(),
            HeightPenalty::Variation => (deviation_m - previous_m).abs(),
        }
    }
}

impl RewardSection {
    /// r = a1 m_V - PR [redundant] - PH |h_d| - PO [fly-out] - PN [near] dd - PC [collision]
    /// - a2 E.
    pub fn reward(&self, t: &RewardTerms) -> f64 {
        self.a1 * t.coverage_gain
            - self.pr * t.redundant
            - self.ph * t.height_m
            - self.po * t.flyout
            - self.pn * t.near_m
            - self.pc * t.collision
            - self.a2 * t.energy_j
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn only(f: impl FnOnce(&mut RewardTerms)) -> RewardTerms {
        let mut t = RewardTerms::default();
        f(&mut t);
        t
    }

    #[test]
    fn each_term_alone_carries_its_weight() {
        let w = RewardSection::default();
        assert_eq!(w.reward(&RewardTerms::default()), 0.0);
        assert_eq!(w.reward(&only(|t| t.coverage_gain = 0.5)), 10.0);
        assert_eq!(w.reward(&only(|t| t.redundant = 1.0)), -5.0);
        assert_eq!(w.reward(&only(|t| t.height_m = 25.0)), -0.5);
        assert_eq!(w.reward(&only(|t| t.flyout = 1.0)), -50.0);
        assert_eq!(w.reward(&only(|t| t.near_m = 8.0)), -0.08);
        assert_eq!(w.reward(&only(|t| t.collision = 1.0)), -50.0);
        assert!((w.reward(&only(|t| t.energy_j = 63.0)) + 0.063).abs() < 1e-12);
    }

    #[test]
    fn terms_accumulate() {
        let mut sum = RewardTerms::default();
        let step = only(|t| {
            t.energy_j = 2.0;
            t.flyout = 1.0
        });
        sum.accumulate(&step);
        sum.accumulate(&step);
        assert_eq!((sum.energy_j, sum.flyout), (4.0, 2.0));
    }
}
