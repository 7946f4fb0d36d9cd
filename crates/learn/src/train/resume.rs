//! A training's checkpoint: everything an exact resume needs (the learner and its optimisers,
//! the replay buffer, every RNG's position, the episode and decision counts, the
//! elite-imitation schedule and the reward weights in force), written atomically and read
//! back in one place.

use super::Trainer;
use crate::checkpoint;
use crate::policy::Policy;
use std::collections::HashMap;
use std::path::Path;
use tch::Tensor;
use terrasweep_core::scenario::RewardSection;

pub const CHECKPOINT: &str = "checkpoint.safetensors";
const CHECKPOINT_FORMAT: &str = "terrasweep-checkpoint";

impl Trainer {
    fn checkpoint_meta(&self) -> serde_json::Value {
        let l = self.learner.layout();
        serde_json::json!({
            "format": CHECKPOINT_FORMAT,
            "version": 1,
            "algorithm": self.options.algorithm,
            "preset": self.options.preset.name,
            "agents": l.agents,
            "obs_len": l.obs_len,
            "feat_len": l.feat_len,
            "seed": self.options.seed,
            "episode": self.episode,
            "decisions": self.decisions,
            "env_steps": self.env_steps,
            "wall_s": self.wall_s(),
            "elite": self.elite,
            "teacher": self.teacher,
            "reward": self.reward_section(),
        })
    }

    /// Writes the checkpoint and the policy, each atomically, and remembers the episode
    /// ([`Trainer::last_checkpoint`]).
    pub fn checkpoint(&mut self) -> anyhow::Result<()> {
        let mut tensors = self.learner.named();
        if let Some(replay) = &self.replay {
            tensors.extend(replay.named());
        }
        let words = |v: u128| Tensor::from_slice(&checkpoint::u128_words(v));
        tensors.push(("rng.explore".into(), words(self.explore_rng.get_word_pos())));
        tensors.push(("rng.sample".into(), words(self.sample_rng.get_word_pos())));
        for (name, r) in [("rollout", &self.rollout), ("evaluation", &self.evaluation)] {
            let p = r.batch().position();
            tensors.push((
                format!("{name}.episodes"),
                Tensor::from_slice(&[p.episodes_started as i64]),
            ));
            tensors.push((format!("{name}.sampler"), words(p.sampler_word_pos)));
        }
        checkpoint::save(
            &self.options.out.join(CHECKPOINT),
            &tensors,
            &self.checkpoint_meta(),
        )?;
        self.save_policy()?;
        self.last_checkpoint = Some(self.episode);
        Ok(())
    }

    pub(super) fn restore(&mut self, path: &Path) -> anyhow::Result<()> {
        let (tensors, meta) = checkpoint::load(path)?;
        let fail = |m: String| anyhow::anyhow!("{}: {m}", path.display());
        let get = |key: &str| meta.get(key).cloned().unwrap_or(serde_json::Value::Null);
        if get("format") != CHECKPOINT_FORMAT {
            return Err(fail("not a terrasweep training checkpoint".into()));
        }
        let expected = self.checkpoint_meta();
        for key in ["algorithm", "agents", "obs_len", "feat_len"] {
            if get(key) != expected[key] {
                return Err(fail(format!(
                    "it was made by a run with {key} = {}, this run has {} (another algorithm, \
                     fleet or observation)",
                    get(key),
                    expected[key]
                )));
            }
        }
        self.learner.load(&tensors).map_err(fail)?;
        let t = |k: &str| {
            tensors
                .get(k)
                .ok_or_else(|| fail(format!("it has no tensor {k}")))
        };
        if let Some(replay) = self.replay.as_mut() {
            replay
                .load(t("replay.data")?, t("replay.position")?)
                .map_err(fail)?;
        }
        let word = |k: &str| checkpoint::word_pos(&tensors, k).map_err(fail);
        self.explore_rng.set_word_pos(word("rng.explore")?);
        self.sample_rng.set_word_pos(word("rng.sample")?);
        for (name, r) in [
            ("rollout", &mut self.rollout),
            ("evaluation", &mut self.evaluation),
        ] {
            let episodes = checkpoint::int(&tensors, &format!("{name}.episodes")).map_err(fail)?;
            let sampler =
                checkpoint::word_pos(&tensors, &format!("{name}.sampler")).map_err(fail)?;
            r.batch_mut()
                .restore(terrasweep_core::sim::batch::BatchPosition {
                    episodes_started: episodes as u64,
                    sampler_word_pos: sampler,
                });
        }
        let number = |k: &str| {
            get(k)
                .as_f64()
                .ok_or_else(|| fail(format!("meta.json has no {k}")))
        };
        self.episode = number("episode")? as u64;
        self.decisions = number("decisions")? as u64;
        self.env_steps = number("env_steps")? as u64;
        self.wall_before_s = number("wall_s")?;
        if self.elite.is_some() {
            self.elite = Some(
                serde_json::from_value(get("elite"))
                    .map_err(|e| fail(format!("its elite-imitation schedule: {e}")))?,
            );
        }
        // The teacher's table as it stood (changed while it ran, perhaps).
        if self.teacher.is_some() && !get("teacher").is_null() {
            self.teacher = Some(
                serde_json::from_value(get("teacher"))
                    .map_err(|e| fail(format!("its teacher: {e}")))?,
            );
        }
        // The weights in force when it was saved (changed while it ran, perhaps); checkpoints
        // from before they were kept go on with the preset's.
        if !get("reward").is_null() {
            let reward: RewardSection = serde_json::from_value(get("reward"))
                .map_err(|e| fail(format!("its reward: {e}")))?;
            self.set_reward_section(reward);
        }
        // The checkpoint is written before the policy, so a run killed between the two holds
        // a policy older than its checkpoint; a finished run would keep it. Written again from
        // the restored networks, it is the one a run straight through ends with.
        let policy_episodes = Policy::read_meta(&self.options.out).map(|m| m.episodes_trained);
        if policy_episodes != Some(self.episode) {
            self.save_policy()?;
        }
        Ok(())
    }

    /// The tensors of a checkpoint as a map (for tests that compare runs).
    pub fn load_checkpoint(path: &Path) -> anyhow::Result<HashMap<String, Tensor>> {
        Ok(checkpoint::load(path)?.0)
    }
}
