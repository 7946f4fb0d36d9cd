//! Elite imitation (SPEC 9, paper Sec 5.3, Eq. 38-39, Algorithm 2): at each episode
//! lambda >= delta, one evaluation episode without exploration noise scores every agent by
//! RE_i = b1 mu_i + b2 sigma_i^2 over its step rewards; the best is the elite, and every other
//! actor moves towards it, theta_i <- (1 - vartheta) theta_i + vartheta theta_elite. Then
//! vartheta is multiplied by its factor (halved) and delta by its own (doubled).

use crate::learn::nn::EnsembleMlp;
use serde::{Deserialize, Serialize};

/// A preset's `[elite]` table: the schedule's initial values and factors (Table 2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EliteConfig {
    pub vartheta0: f64,
    pub delta0: f64,
    pub b1: f64,
    pub b2: f64,
    /// vartheta is multiplied by this after each imitation (0.5: halved).
    pub vartheta_factor: f64,
    /// delta is multiplied by this after each imitation (2: doubled).
    pub delta_factor: f64,
}

/// The schedule as it stands; every value can be changed while training.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EliteSchedule {
    pub vartheta: f64,
    pub delta: f64,
    pub b1: f64,
    pub b2: f64,
    pub vartheta_factor: f64,
    pub delta_factor: f64,
    pub imitations: u64,
}

/// One imitation, for the metrics.
#[derive(Debug, Clone, PartialEq)]
pub struct Imitation {
    pub elite: usize,
    pub scores: Vec<f64>,
    /// The vartheta it used.
    pub vartheta: f64,
}

impl EliteSchedule {
    pub fn new(c: &EliteConfig) -> EliteSchedule {
        EliteSchedule {
            vartheta: c.vartheta0,
            delta: c.delta0,
            b1: c.b1,
            b2: c.b2,
            vartheta_factor: c.vartheta_factor,
            delta_factor: c.delta_factor,
            imitations: 0,
        }
    }

    /// Whether episode `lambda` (counted from 1) imitates.
    pub fn due(&self, lambda: u64) -> bool {
        lambda as f64 >= self.delta
    }

    /// RE_i (Eq. 38) from each agent's step rewards.
    pub fn scores(&self, rewards: &[Vec<f64>]) -> Vec<f64> {
        rewards
            .iter()
            .map(|r| {
                let n = r.len().max(1) as f64;
                let mu = r.iter().sum::<f64>() / n;
                let var = r.iter().map(|x| (x - mu).powi(2)).sum::<f64>() / n;
                self.b1 * mu + self.b2 * var
            })
            .collect()
    }

    /// Picks the elite by RE (the lowest index among equals), blends every other actor towards
    /// it (Eq. 39) and advances the schedule.
    pub fn imitate(&mut self, actors: &EnsembleMlp, rewards: &[Vec<f64>]) -> Imitation {
        let scores = self.scores(rewards);
        let elite = scores
            .iter()
            .enumerate()
            .fold(0, |best, (i, &s)| if s > scores[best] { i } else { best });
        let others: Vec<usize> = (0..actors.members()).filter(|&i| i != elite).collect();
        actors.blend_members(elite, &others, self.vartheta);
        let used = self.vartheta;
        self.vartheta *= self.vartheta_factor;
        self.delta *= self.delta_factor;
        self.imitations += 1;
        Imitation {
            elite,
            scores,
            vartheta: used,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::nn::{self, Activation};
    use tch::Device;

    fn config() -> EliteConfig {
        EliteConfig {
            vartheta0: 1.0,
            delta0: 10.0,
            b1: 1.0,
            b2: -0.1,
            vartheta_factor: 0.5,
            delta_factor: 2.0,
        }
    }

    #[test]
    fn re_weighs_mean_and_variance() {
        let s = EliteSchedule::new(&config());
        // mu 2, var 1 -> 2 - 0.1; mu 1, var 0 -> 1.
        let re = s.scores(&[vec![1.0, 3.0], vec![1.0, 1.0]]);
        assert!((re[0] - 1.9).abs() < 1e-12 && (re[1] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn the_schedule_halves_vartheta_and_doubles_delta_and_the_first_imitation_copies() {
        let actors = EnsembleMlp::new(
            3,
            &[2, 4, 3],
            Activation::Tanh,
            &mut nn::rng(0, 0),
            Device::Cpu,
        );
        let mut s = EliteSchedule::new(&config());
        assert!(!s.due(9) && s.due(10));
        // Agent 1 earns most.
        let rewards = vec![vec![0.0; 4], vec![1.0; 4], vec![0.5; 4]];
        let elite = actors.member_values(1);
        let before_2 = actors.member_values(2);
        let i = s.imitate(&actors, &rewards);
        assert_eq!((i.elite, i.vartheta), (1, 1.0));
        assert_eq!(
            actors.member_values(0),
            elite,
            "vartheta = 1 gives the elite's weights"
        );
        assert_eq!(actors.member_values(2), elite);
        assert_eq!((s.vartheta, s.delta, s.imitations), (0.5, 20.0, 1));
        assert!(!s.due(19) && s.due(20));
        assert_ne!(before_2, elite);

        // The next imitation, at 0.5, lands on the midpoint.
        let actors = EnsembleMlp::new(
            2,
            &[2, 3],
            Activation::Tanh,
            &mut nn::rng(1, 0),
            Device::Cpu,
        );
        let (a, b) = (actors.member_values(0), actors.member_values(1));
        s.imitate(&actors, &[vec![1.0], vec![0.0]]);
        let mid: Vec<f32> = a.iter().zip(&b).map(|(x, y)| 0.5 * x + 0.5 * y).collect();
        assert!(
            actors
                .member_values(1)
                .iter()
                .zip(&mid)
                .all(|(x, y)| (x - y).abs() < 1e-6)
        );
        assert_eq!((s.vartheta, s.delta), (0.25, 40.0));
    }
}
