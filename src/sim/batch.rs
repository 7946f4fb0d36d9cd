//! Many simulators stepped together across threads: one call steps every environment, each on
//! its own, so results equal stepping them one by one.

use crate::scenario::Mission;
use crate::sim::Env;
use rayon::prelude::*;
use std::sync::Arc;

/// A batch of environments over one mission, each with its own seed.
#[derive(Debug, Clone)]
pub struct EnvBatch {
    envs: Vec<Env>,
    /// Seeds for the next episodes: environment e's n-th episode uses `base_seed + e + n * len`.
    base_seed: u64,
    episodes: Vec<u64>,
}

impl EnvBatch {
    pub fn new(mission: Arc<Mission>, count: usize, base_seed: u64) -> EnvBatch {
        let envs = (0..count as u64)
            .map(|e| Env::with_seed(mission.clone(), base_seed + e))
            .collect();
        EnvBatch {
            envs,
            base_seed,
            episodes: vec![0; count],
        }
    }

    pub fn envs(&self) -> &[Env] {
        &self.envs
    }

    pub fn envs_mut(&mut self) -> &mut [Env] {
        &mut self.envs
    }

    pub fn len(&self) -> usize {
        self.envs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// Steps every environment with its UAVs' actions (`actions` holds the first environment's
    /// UAVs, then the second's, ...); an environment whose episode ended starts the next one
    /// with a fresh seed. Returns, per environment, whether its episode ended in this step.
    pub fn step(&mut self, actions: &[[f64; 3]], finished: &mut Vec<bool>) {
        let per_env = self.envs.first().map_or(0, Env::uav_count);
        finished.resize(self.envs.len(), false);
        let count = self.envs.len() as u64;
        let base_seed = self.base_seed;
        self.envs
            .par_iter_mut()
            .zip(self.episodes.par_iter_mut())
            .zip(finished.par_iter_mut())
            .enumerate()
            .for_each(|(e, ((env, episode), finished))| {
                let start = (e * per_env).min(actions.len());
                let end = ((e + 1) * per_env).min(actions.len());
                *finished = env.step(&actions[start..end]);
                if *finished {
                    *episode += 1;
                    env.reset(base_seed + e as u64 + *episode * count);
                }
            });
    }
}
