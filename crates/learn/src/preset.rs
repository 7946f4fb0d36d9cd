//! Presets: a TOML file in `presets/` that says what it changes from the paper's Table 2 and
//! why; `--preset quick|paper` names a bundled one, any other value is read as a path. The
//! experiment's configuration, above the learners' (as BenchMARL keeps experiment, algorithm
//! and model configurations apart).

use crate::config::{Algorithm, LearnerConfig};
use crate::dqpn::DqpnConfig;
use crate::elite::EliteConfig;
use crate::fen::FenConfig;
use crate::map_net::MapNetConfig;
use crate::ppo::PpoConfig;
use crate::sac::SacConfig;
use crate::teacher::TeacherConfig;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;
use terrasweep_core::scenario::{Scenario, ScenarioError};
use terrasweep_core::sim::Mission;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Preset {
    pub name: String,
    /// What it trains when no algorithm is asked for (otherwise [`default_algorithm`]'s).
    #[serde(default)]
    pub algorithm: Option<Algorithm>,
    /// Training episodes unless `--episodes` says otherwise.
    pub episodes: u64,
    /// Fuji task spaces trained on (Algorithm 3 samples one per episode) and held out.
    pub train_tiles: Vec<usize>,
    pub held_out_tiles: Vec<usize>,
    /// Episodes an experiment flies each trained policy on each held-out task space (from new
    /// start positions each). Five told the best learners apart by less than their noise.
    #[serde(default = "default_held_out_episodes")]
    pub held_out_episodes: u64,
    /// Each training task space is also flown with its relief multiplied by these factors
    /// (vertical exaggeration: steeper slopes than the training task spaces have, none of the
    /// held-out terrain). 1 alone: the task spaces as they are.
    #[serde(default = "crate::dqpn::unexaggerated")]
    pub train_relief_factors: Vec<f64>,
    /// Environments flown side by side per round of training.
    pub envs: usize,
    /// Episodes between checkpoints.
    pub checkpoint_every: u64,
    /// Changes to the scenario the learners fly, as scenario TOML (merged key by key).
    #[serde(default)]
    pub scenario: toml::Table,
    pub learner: LearnerConfig,
    /// MASAC's entropy tuning (the rest of its learner is `[learner]`'s).
    #[serde(default)]
    pub sac: SacConfig,
    /// MAPPO's rollout updates (learning rates, widths, gamma and reward scale are
    /// `[learner]`'s).
    #[serde(default)]
    pub ppo: PpoConfig,
    pub elite: EliteConfig,
    pub fen: FenConfig,
    pub dqpn: DqpnConfig,
    /// The map learners' shared network (the others ignore it).
    #[serde(default)]
    pub map: MapNetConfig,
    /// A classical pilot the map learner imitates while it learns (none: reinforcement
    /// alone).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub teacher: Option<TeacherConfig>,
}

fn default_held_out_episodes() -> u64 {
    5
}

pub const QUICK: &str = include_str!("../../../presets/quick.toml");
pub const PAPER: &str = include_str!("../../../presets/paper.toml");
pub const SWEEP: &str = include_str!("../../../presets/sweep.toml");
pub const MAP_DQN: &str = include_str!("../../../presets/map-dqn.toml");
pub const MAP_PPO: &str = include_str!("../../../presets/map-ppo.toml");

/// What `best` names (`terrasweep train` without `--preset`): the design with the best
/// measured held-out figures on the validation task spaces (results/experiments/sweep/README.md
/// says which and by how much).
pub const BEST: &str = "sweep";

/// The presets built in, by name: the one list `Preset::named` parses and the help texts are
/// checked against (`crates/full/tests/full.rs`).
pub const BUILT_IN: [(&str, &str); 5] = [
    ("quick", QUICK),
    ("paper", PAPER),
    ("sweep", SWEEP),
    ("map-ppo", MAP_PPO),
    ("map-dqn", MAP_DQN),
];

/// The algorithm `best` trains when none is asked for: the fastest on the validation task
/// spaces under [`BEST`] at the same budget, 5 seeds each (MADDPG 906 s [895, 916] against
/// FA-EIMARL's 933 s [926, 939]; results/experiments/sweep/table3.md). Any other preset
/// trains FA-EIMARL unless told otherwise.
pub const BEST_ALGORITHM: Algorithm = Algorithm::Maddpg;

/// What `preset`, asked for as `name`, trains when no algorithm is asked for: the one its
/// file names, else `best`'s own for `best`, FA-EIMARL for any other.
pub fn default_algorithm(name: &str, preset: &Preset) -> Algorithm {
    match preset.algorithm {
        Some(a) => a,
        None if name == "best" => BEST_ALGORITHM,
        None => Algorithm::FaEimarl,
    }
}

/// What `best` trains when no algorithm is asked for (`train` and `app --train` alike, and
/// the Training panel's first choice).
pub fn best_algorithm() -> Algorithm {
    Preset::named("best")
        .map(|p| default_algorithm("best", &p))
        .unwrap_or(BEST_ALGORITHM)
}

#[derive(Debug, thiserror::Error)]
pub enum PresetError {
    #[error("cannot read the preset {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("preset {name}: {message}")]
    Invalid { name: String, message: String },
    #[error("preset {name}: its [scenario] changes: {source}")]
    Scenario { name: String, source: ScenarioError },
}

impl Preset {
    /// `quick`, `paper`, `sweep`, `map-dqn`, `map-ppo`, `best` (one of those: [`BEST`]), or
    /// the path of a preset file.
    pub fn named(name: &str) -> Result<Preset, PresetError> {
        if name == "best" {
            return Self::named(BEST);
        }
        let built_in = BUILT_IN.iter().find(|(n, _)| *n == name).map(|(_, t)| t);
        let text = match name {
            _ if built_in.is_some() => built_in.map_or_else(String::new, |t| t.to_string()),
            path if path.ends_with(".toml") || Path::new(path).exists() => {
                terrasweep_core::io::read_text(Path::new(path)).map_err(|source| {
                    PresetError::Io {
                        path: path.into(),
                        source,
                    }
                })?
            }
            other => {
                let names: Vec<&str> = BUILT_IN.iter().map(|(n, _)| *n).collect();
                return Err(PresetError::Invalid {
                    name: other.into(),
                    message: format!(
                        "unknown preset: expected {}, best or a preset file",
                        names.join(", ")
                    ),
                });
            }
        };
        Self::parse(name, &text)
    }

    pub fn parse(name: &str, text: &str) -> Result<Preset, PresetError> {
        let invalid = |message: String| PresetError::Invalid {
            name: name.into(),
            message,
        };
        let preset: Preset =
            toml::from_str(text).map_err(|e| invalid(e.to_string().trim_end().to_string()))?;
        preset.validate().map_err(invalid)?;
        preset.apply(&Scenario::default())?;
        Ok(preset)
    }

    /// The preset training on `tiles` instead of its own task spaces (checked as its own are).
    pub fn with_train_tiles(mut self, tiles: Vec<usize>) -> Result<Preset, PresetError> {
        self.train_tiles = tiles;
        self.validate().map_err(|message| PresetError::Invalid {
            name: self.name.clone(),
            message,
        })?;
        Ok(self)
    }

    fn validate(&self) -> Result<(), String> {
        if let Some(t) = &self.teacher {
            t.check()?;
        }
        let l = &self.learner;
        let tiles = terrasweep_core::terrain::fuji::TILE_COUNT;
        let (sac, ppo) = (&self.sac, &self.ppo);
        let checks: [(&str, bool); 19] = [
            ("episodes must be at least 1", self.episodes >= 1),
            (
                "train_tiles must name Fuji task spaces 0-9",
                !self.train_tiles.is_empty() && self.train_tiles.iter().all(|&t| t < tiles),
            ),
            (
                "held_out_tiles must name Fuji task spaces 0-9",
                self.held_out_tiles.iter().all(|&t| t < tiles),
            ),
            (
                "train_tiles and held_out_tiles must not share a task space (a held-out one \
                 is never trained on)",
                !self
                    .train_tiles
                    .iter()
                    .any(|t| self.held_out_tiles.contains(t)),
            ),
            ("envs must be 1 to 64", (1..=64).contains(&self.envs)),
            (
                "train_relief_factors must be 0.1 to 10",
                relief_factors_are_valid(&self.train_relief_factors),
            ),
            (
                "dqpn.relief_factors must be 0.1 to 10",
                relief_factors_are_valid(&self.dqpn.relief_factors),
            ),
            (
                "checkpoint_every must be at least 1",
                self.checkpoint_every >= 1,
            ),
            (
                "learner.gamma must be in (0, 1]",
                l.gamma > 0.0 && l.gamma <= 1.0,
            ),
            (
                "learner.actor_lr and critic_lr must be positive",
                l.actor_lr > 0.0 && l.critic_lr > 0.0,
            ),
            (
                "learner.batch must be at least 1 and at most learner.replay",
                l.batch >= 1 && l.batch <= l.replay,
            ),
            (
                "learner.actor_hidden and critic_hidden need at least one layer of 1 or more",
                !l.actor_hidden.is_empty()
                    && !l.critic_hidden.is_empty()
                    && l.actor_hidden
                        .iter()
                        .chain(&l.critic_hidden)
                        .all(|&w| w >= 1),
            ),
            (
                "learner.policy_delay must be at least 1",
                l.policy_delay >= 1,
            ),
            ("learner.xi must be in (0, 1]", l.xi > 0.0 && l.xi <= 1.0),
            (
                "sac needs alpha_lr > 0 and initial_alpha > 0",
                sac.alpha_lr > 0.0 && sac.initial_alpha > 0.0,
            ),
            (
                "ppo needs epochs and minibatches >= 1, clip in (0, 1), gae_lambda in [0, 1]",
                ppo.epochs >= 1
                    && ppo.minibatches >= 1
                    && ppo.clip > 0.0
                    && ppo.clip < 1.0
                    && (0.0..=1.0).contains(&ppo.gae_lambda),
            ),
            (
                "fen needs positive epochs, batch, features and flights",
                self.fen.epochs >= 1
                    && self.fen.batch >= 1
                    && self.fen.features >= 1
                    && self.fen.flights_per_tile >= 1
                    && self.fen.samples_per_flight >= 1,
            ),
            (
                "dqpn needs positive epochs, batch and samples",
                self.dqpn.epochs >= 1 && self.dqpn.batch >= 1 && self.dqpn.samples_per_tile >= 1,
            ),
            (
                "elite needs delta0 >= 1 and factors above 0",
                self.elite.delta0 >= 1.0
                    && self.elite.vartheta_factor > 0.0
                    && self.elite.delta_factor > 0.0,
            ),
        ];
        for (message, ok) in checks {
            if !ok {
                return Err(message.into());
            }
        }
        Ok(())
    }

    /// `base` with the preset's `[scenario]` changes, validated.
    pub fn apply(&self, base: &Scenario) -> Result<Scenario, PresetError> {
        let fail = |source: ScenarioError| PresetError::Scenario {
            name: self.name.clone(),
            source,
        };
        let mut table = toml::Table::try_from(base).map_err(|e| {
            fail(ScenarioError::Invalid(format!(
                "cannot represent the scenario: {e}"
            )))
        })?;
        merge(&mut table, &self.scenario);
        let text =
            toml::to_string(&table).map_err(|e| fail(ScenarioError::Invalid(e.to_string())))?;
        Scenario::parse(&text).map_err(fail)
    }
}

/// Merges `changes` into `into`, table by table.
fn merge(into: &mut toml::Table, changes: &toml::Table) {
    for (key, value) in changes {
        match (into.get_mut(key), value) {
            (Some(toml::Value::Table(a)), toml::Value::Table(b)) => merge(a, b),
            _ => {
                into.insert(key.clone(), value.clone());
            }
        }
    }
}

/// Vertical exaggerations a preset may train on: at least one, each 0.1 to 10.
fn relief_factors_are_valid(factors: &[f64]) -> bool {
    !factors.is_empty() && factors.iter().all(|f| (0.1..=10.0).contains(f))
}

/// The scenario over each Fuji task space of `tiles`, each also with its relief multiplied by
/// every factor other than 1.
pub fn fuji_missions(
    scenario: &Scenario,
    tiles: &[usize],
    relief_factors: &[f64],
) -> anyhow::Result<(Vec<Arc<Mission>>, Vec<String>)> {
    let mut missions = Vec::new();
    let mut names = Vec::new();
    for &t in tiles {
        let s = scenario.clone().over_terrain(&format!("fuji:{t}"));
        let mission = Mission::new(s.clone(), Path::new("."))?;
        for &factor in relief_factors {
            if factor == 1.0 {
                missions.push(Arc::new(mission.clone()));
                names.push(format!("fuji:{t}"));
            } else {
                let terrain = Arc::new(mission.terrain.exaggerated(factor));
                missions.push(Arc::new(Mission::with_terrain(
                    s.clone(),
                    terrain,
                    Path::new("."),
                )?));
                names.push(format!("fuji:{t}x{factor}"));
            }
        }
    }
    Ok((missions, names))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Algorithm;
    use terrasweep_core::scenario::{ObservationLayout, VerticalControl};

    #[test]
    fn the_bundled_presets_parse_and_change_only_what_they_say() {
        let quick = Preset::named("quick").unwrap();
        let s = quick.apply(&Scenario::default()).unwrap();
        assert_eq!(s.observation.layout, ObservationLayout::Extended);
        assert_eq!(s.control.vertical, VerticalControl::Height);
        let mut paper_reward = Scenario::default().reward;
        paper_reward.height_penalty = terrasweep_core::scenario::HeightPenalty::Variation;
        assert_eq!(
            s.reward, paper_reward,
            "the weights stay the paper's; only the height penalty takes Eq. 21's form"
        );
        assert_eq!(quick.train_relief_factors, vec![1.0, 1.4]);
        let paper = Preset::named("paper").unwrap();
        assert_eq!(
            paper.apply(&Scenario::default()).unwrap(),
            Scenario::default()
        );
        assert_eq!(paper.episodes, 10_000);
        assert_eq!(paper.learner.actor_lr, 1e-5);
        assert_eq!(paper.learner.replay, 1 << 16);
        // The sweep preset is the quick one with the action masked, and nothing else.
        let sweep = Preset::named("sweep").unwrap();
        let mut masked = s.clone();
        masked.control.skip_sensed = true;
        assert_eq!(sweep.apply(&Scenario::default()).unwrap(), masked);
        assert_eq!(
            Preset::parse("x", &SWEEP.replace("name = \"sweep\"", "name = \"quick\""))
                .unwrap()
                .learner,
            quick.learner
        );
        assert_eq!(Preset::named("best").unwrap().name, BEST);
    }

    #[test]
    fn bad_presets_and_algorithms_are_named() {
        let err = Preset::named("fastest").unwrap_err().to_string();
        assert!(err.contains("unknown preset"), "{err}");
        let bad = QUICK.replace("episodes = ", "episodes = 0 #");
        assert!(
            Preset::parse("x", &bad)
                .unwrap_err()
                .to_string()
                .contains("episodes")
        );
        let bad = format!("{QUICK}\n[scenario.fleet]\nuavs = 0\n");
        assert!(Preset::parse("x", &bad).is_err());
        let err = "ddpg".parse::<Algorithm>().unwrap_err();
        assert!(err.contains("fa-eimarl") && err.contains("mappo"), "{err}");
        for a in Algorithm::ALL {
            assert_eq!(a.name().parse::<Algorithm>(), Ok(a));
        }
        assert_eq!("famarl".parse::<Algorithm>(), Ok(Algorithm::Famarl));
    }

    #[test]
    fn dqpn_relief_factors_are_range_checked_like_the_training_ones() {
        for factors in ["[0.0]", "[1.0, 50.0]", "[]"] {
            let bad = QUICK.replace(
                "relief_factors = [1.0, 1.4, 1.8]",
                &format!("relief_factors = {factors}"),
            );
            assert_ne!(bad, QUICK, "the quick preset's DQPN relief factors moved");
            let err = Preset::parse("x", &bad).unwrap_err().to_string();
            assert!(err.contains("dqpn.relief_factors"), "{factors}: {err}");
        }
    }

    #[test]
    fn training_tiles_never_include_a_held_out_one() {
        // A preset, or the training tiles a user picks (`--train-tiles`, the Training panel),
        // may not train on a task space the preset holds out for evaluation.
        let quick = Preset::named("quick").unwrap();
        assert!(
            quick
                .train_tiles
                .iter()
                .all(|t| !quick.held_out_tiles.contains(t))
        );
        let held_out = quick.held_out_tiles[0];
        let err = quick
            .clone()
            .with_train_tiles(vec![0, held_out])
            .unwrap_err()
            .to_string();
        assert!(err.contains("must not share a task space"), "{err}");
        assert!(quick.clone().with_train_tiles(vec![0, 1]).is_ok());
        let bad = QUICK.replace(
            "train_tiles = [0, 1, 2, 3, 4, 5, 6, 7]",
            "train_tiles = [7, 8]",
        );
        assert_ne!(bad, QUICK, "the quick preset's training tiles moved");
        assert!(Preset::parse("x", &bad).is_err());
    }
}
