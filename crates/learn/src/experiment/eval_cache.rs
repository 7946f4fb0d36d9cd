//! `eval-held-out.json` in a run's folder: its policy's held-out evaluation, kept for the
//! episodes it was trained, the episodes flown, their first seed and the held-out task spaces'
//! fingerprints, and flown again when any of them changes. Its writer and reader together.

use anyhow::Context;
use serde::{Deserialize, Serialize};
use std::path::Path;
use terrasweep_core::planner::evaluation::EvalSummary;

pub const EVAL_CACHE: &str = "eval-held-out.json";

/// What a cached evaluation must be of to be used.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalKey {
    pub episodes_trained: u64,
    pub episodes: u64,
    pub seed: u64,
    pub terrain_key: String,
}

/// Cached held-out evaluation of a policy.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EvalCache {
    pub episodes_trained: u64,
    pub episodes: u64,
    pub seed: u64,
    /// The held-out task spaces flown (the collector's `held_out_terrain_key`); none in caches
    /// written before it was kept, which are flown again.
    #[serde(default)]
    pub terrain_key: Option<String>,
    pub tiles: Vec<EvalSummary>,
    pub overall: EvalSummary,
}

impl EvalCache {
    /// The cache in `dir`, if there is one of what `wanted` says.
    pub fn read(dir: &Path, wanted: &EvalKey) -> Option<EvalCache> {
        let text = terrasweep_core::io::read_text(&dir.join(EVAL_CACHE)).ok()?;
        let cache = serde_json::from_str::<EvalCache>(&text).ok()?;
        (cache.episodes_trained == wanted.episodes_trained
            && cache.episodes == wanted.episodes
            && cache.seed == wanted.seed
            && cache.terrain_key.as_deref() == Some(wanted.terrain_key.as_str()))
        .then_some(cache)
    }

    /// Writes the evaluation of what `key` says into `dir` (atomically) and returns it.
    pub fn write(
        dir: &Path,
        key: EvalKey,
        tiles: Vec<EvalSummary>,
        overall: EvalSummary,
    ) -> anyhow::Result<EvalCache> {
        let cache = EvalCache {
            episodes_trained: key.episodes_trained,
            episodes: key.episodes,
            seed: key.seed,
            terrain_key: Some(key.terrain_key),
            tiles,
            overall,
        };
        let path = dir.join(EVAL_CACHE);
        terrasweep_core::io::write_atomically(
            &path,
            serde_json::to_string_pretty(&cache)?.as_bytes(),
        )
        .with_context(|| format!("cannot write {}", path.display()))?;
        Ok(cache)
    }
}
