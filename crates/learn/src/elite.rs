//! Elite imitation (SPEC 9, paper Sec 5.3, Eq. 38-39, Algorithm 2): at each episode
//! lambda >= delta, one evaluation episode without exploration noise scores every agent by
//! RE_i = b1 mu_i + b2 sigma_i^2 over its step rewards; the best is the elite, and every other
//! actor moves towards it, theta_i <- (1 - vartheta) theta_i + vartheta theta_elite. Then
//! vartheta is multiplied by its factor (halved) and delta by its own (doubled).

use crate::nn::EnsembleMlp;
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
    /// The initial values, when set while training (otherwise derived from the current ones;
    /// checkpoints written before these existed have neither).
    #[serde(default)]
    pub vartheta0: Option<f64>,
    #[serde(default)]
    pub delta0: Option<f64>,
}

/// A value of the schedule that can be changed while training (the app's sliders).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum EliteParameter {
    Vartheta,
    Vartheta0,
    Delta,
    Delta0,
    VarthetaFactor,
    DeltaFactor,
    B1,
    B2,
}

impl EliteParameter {
    pub const ALL: [EliteParameter; 8] = [
        EliteParameter::Vartheta,
        EliteParameter::Vartheta0,
        EliteParameter::Delta,
        EliteParameter::Delta0,
        EliteParameter::VarthetaFactor,
        EliteParameter::DeltaFactor,
        EliteParameter::B1,
        EliteParameter::B2,
    ];

    /// Its name in `events.csv` and on the sliders.
    pub fn name(self) -> &'static str {
        match self {
            EliteParameter::Vartheta => "ei_vartheta",
            EliteParameter::Vartheta0 => "ei_vartheta0",
            EliteParameter::Delta => "ei_delta",
            EliteParameter::Delta0 => "ei_delta0",
            EliteParameter::VarthetaFactor => "ei_vartheta_factor",
            EliteParameter::DeltaFactor => "ei_delta_factor",
            EliteParameter::B1 => "ei_b1",
            EliteParameter::B2 => "ei_b2",
        }
    }

    /// The values it may take: vartheta blends (0 to 1) and shrinks, delta is an episode
    /// number and grows.
    pub fn range(self) -> std::ops::RangeInclusive<f64> {
        match self {
            EliteParameter::Vartheta | EliteParameter::Vartheta0 => 0.0..=1.0,
            EliteParameter::Delta | EliteParameter::Delta0 => 1.0..=100_000.0,
            EliteParameter::VarthetaFactor => 0.01..=1.0,
            EliteParameter::DeltaFactor => 1.0..=10.0,
            EliteParameter::B1 | EliteParameter::B2 => -10.0..=10.0,
        }
    }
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
            vartheta0: Some(c.vartheta0),
            delta0: Some(c.delta0),
        }
    }

    /// vartheta before the first imitation.
    pub fn initial_vartheta(&self) -> f64 {
        self.vartheta0
            .unwrap_or_else(|| self.vartheta / self.vartheta_factor.powi(self.steps()))
    }

    /// delta before the first imitation.
    pub fn initial_delta(&self) -> f64 {
        self.delta0
            .unwrap_or_else(|| self.delta / self.delta_factor.powi(self.steps()))
    }

    fn steps(&self) -> i32 {
        self.imitations.min(i32::MAX as u64) as i32
    }

    pub fn get(&self, p: EliteParameter) -> f64 {
        match p {
            EliteParameter::Vartheta => self.vartheta,
            EliteParameter::Vartheta0 => self.initial_vartheta(),
            EliteParameter::Delta => self.delta,
            EliteParameter::Delta0 => self.initial_delta(),
            EliteParameter::VarthetaFactor => self.vartheta_factor,
            EliteParameter::DeltaFactor => self.delta_factor,
            EliteParameter::B1 => self.b1,
            EliteParameter::B2 => self.b2,
        }
    }

    /// Sets one value. A new initial value also re-derives the current one, as the schedule
    /// would stand had it started there: initial x factor^imitations.
    pub fn set(&mut self, p: EliteParameter, value: f64) -> Result<(), String> {
        let range = p.range();
        if !range.contains(&value) {
            return Err(format!(
                "{} = {value} is outside {} to {}",
                p.name(),
                range.start(),
                range.end()
            ));
        }
        match p {
            EliteParameter::Vartheta => self.vartheta = value,
            EliteParameter::Vartheta0 => {
                self.vartheta0 = Some(value);
                self.vartheta = value * self.vartheta_factor.powi(self.steps());
            }
            EliteParameter::Delta => self.delta = value,
            EliteParameter::Delta0 => {
                self.delta0 = Some(value);
                self.delta = value * self.delta_factor.powi(self.steps());
            }
            EliteParameter::VarthetaFactor => {
                self.vartheta0 = Some(self.initial_vartheta());
                self.vartheta_factor = value;
            }
            EliteParameter::DeltaFactor => {
                self.delta0 = Some(self.initial_delta());
                self.delta_factor = value;
            }
            EliteParameter::B1 => self.b1 = value,
            EliteParameter::B2 => self.b2 = value,
        }
        Ok(())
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
    use crate::nn::{self, Activation};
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

    #[test]
    fn a_new_initial_value_moves_the_current_one_as_if_the_schedule_had_started_there() {
        let mut s = EliteSchedule::new(&config());
        s.imitations = 2;
        s.vartheta = 0.25;
        s.delta = 40.0;
        s.set(EliteParameter::Vartheta0, 0.8).unwrap();
        s.set(EliteParameter::Delta0, 5.0).unwrap();
        assert_eq!((s.vartheta, s.delta), (0.2, 20.0));
        assert_eq!(s.get(EliteParameter::Vartheta0), 0.8);
        // A factor changes what comes, not what was.
        s.set(EliteParameter::DeltaFactor, 3.0).unwrap();
        assert_eq!((s.delta, s.initial_delta()), (20.0, 5.0));
        assert!(s.set(EliteParameter::Vartheta, 1.5).is_err());
        assert!(s.set(EliteParameter::Delta, 0.0).is_err());
        // A schedule from before the initial values were kept derives them.
        let old = EliteSchedule {
            vartheta0: None,
            delta0: None,
            ..EliteSchedule::new(&config())
        };
        let mut old = old;
        old.imitations = 1;
        old.vartheta = 0.5;
        old.delta = 20.0;
        assert_eq!((old.initial_vartheta(), old.initial_delta()), (1.0, 10.0));
    }
}
