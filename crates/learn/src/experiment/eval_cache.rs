//! `eval-held-out.json` in a run's folder: its policy's held-out evaluation, kept for the
//! episodes it was trained, the episodes flown, their first seed and the held-out task spaces'
//! fingerprints, and flown again when any of them changes; `eval-held-out-no-safety-stop.json`
//! the same flown without the autopilot's safety stop; `eval-held-out-N-uavs.json` the policy
//! flown by a fleet of N, not the one it was trained with (Table 5). Their writer and reader
//! together.

use anyhow::Context;
use serde::{Deserialize, Serialize};
use std::path::Path;
use terrasweep_core::planner::evaluation::EvalSummary;

pub const EVAL_CACHE: &str = "eval-held-out.json";
pub const EVAL_CACHE_NO_SAFETY_STOP: &str = "eval-held-out-no-safety-stop.json";

/// What a cached evaluation must be of to be used.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalKey {
    pub episodes_trained: u64,
    pub episodes: u64,
    pub seed: u64,
    pub terrain_key: String,
    /// Flown with the autopilot's safety stop (as an operator flies it) or without (what the
    /// policy learned); each has its own file.
    pub safety_stop: bool,
    /// The fleet flown, when it is not the one the policy was trained with.
    pub other_fleet: Option<usize>,
}

impl EvalKey {
    fn file_name(&self) -> String {
        match (self.other_fleet, self.safety_stop) {
            (None, true) => EVAL_CACHE.into(),
            (None, false) => EVAL_CACHE_NO_SAFETY_STOP.into(),
            (Some(n), true) => format!("eval-held-out-{n}-uavs.json"),
            (Some(n), false) => format!("eval-held-out-{n}-uavs-no-safety-stop.json"),
        }
    }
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
    /// The cache in `dir`, if there is one of what `wanted` says. The flown episodes are what
    /// is kept; every figure is summed up again from them by today's code (T_end = `end_s`),
    /// so a figure added since, or a summary that was computed otherwise, cannot linger.
    pub fn read(dir: &Path, wanted: &EvalKey, end_s: f64) -> Option<EvalCache> {
        let text = terrasweep_core::io::read_text(&dir.join(wanted.file_name())).ok()?;
        let cache = serde_json::from_str::<EvalCache>(&text).ok()?;
        let complete = cache
            .tiles
            .iter()
            .all(|t| t.runs.len() as u64 == cache.episodes);
        (complete
            && cache.episodes_trained == wanted.episodes_trained
            && cache.episodes == wanted.episodes
            && cache.seed == wanted.seed
            && cache.terrain_key.as_deref() == Some(wanted.terrain_key.as_str()))
        .then_some(())?;
        let tiles: Vec<EvalSummary> = cache
            .tiles
            .into_iter()
            .map(|t| EvalSummary::of(t.terrain, t.runs, end_s))
            .collect();
        let mut overall = EvalSummary::over_tiles(&tiles, end_s);
        overall.runs.clear();
        Some(EvalCache {
            tiles,
            overall,
            ..cache
        })
    }

    /// Writes the evaluation of what `key` says into `dir` (atomically) and returns it.
    pub fn write(
        dir: &Path,
        key: EvalKey,
        tiles: Vec<EvalSummary>,
        overall: EvalSummary,
    ) -> anyhow::Result<EvalCache> {
        let path = dir.join(key.file_name());
        let cache = EvalCache {
            episodes_trained: key.episodes_trained,
            episodes: key.episodes,
            seed: key.seed,
            terrain_key: Some(key.terrain_key),
            tiles,
            overall,
        };
        terrasweep_core::io::write_atomically(
            &path,
            serde_json::to_string_pretty(&cache)?.as_bytes(),
        )
        .with_context(|| format!("cannot write {}", path.display()))?;
        Ok(cache)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use terrasweep_core::planner::evaluation::EvalEpisode;
    use terrasweep_core::sim::{CommMetrics, EpisodeMetrics};

    fn summary() -> EvalSummary {
        let metrics = EpisodeMetrics {
            coverage: 0.86,
            completion_time_s: Some(900.0),
            steps: 900,
            reward_per_agent: 10.0,
            energy_j: vec![60_000.0],
            energy_terms_j: Default::default(),
            detections: 90,
            redundant: 1,
            flyouts: 0,
            near_events: 0,
            collisions: 0,
            sensed_plots: 85,
            surveyed_plots: 400,
            nofly_violations_s: 0.0,
            sorties: vec![1],
            comm: CommMetrics {
                broadcasts_sent: 0,
                broadcasts_received: 0,
                records_delivered: 90,
                records_relayed: 0,
                records_lost: 0,
            },
            record_latency_mean_s: Some(0.0),
        };
        EvalSummary::of(
            "fuji:8".into(),
            vec![EvalEpisode {
                seed: 7,
                bound_s: None,
                gap_to_bound: None,
                metrics,
            }],
            2000.0,
        )
    }

    fn key() -> EvalKey {
        EvalKey {
            episodes_trained: 100,
            episodes: 1,
            seed: 7,
            terrain_key: "fuji:8=00ff".into(),
            safety_stop: true,
            other_fleet: None,
        }
    }

    #[test]
    fn a_cache_is_used_only_for_what_it_was_made_of() {
        // The cache is read back only for the same episodes trained, episodes flown, first seed
        // and held-out terrain fingerprints, with every episode of every task space; a cache
        // without its terrain key is flown again; a figure is always summed up anew from the
        // episodes, so one missing from an older cache (or a stale one) is recomputed; flown
        // without the safety stop or by another fleet is another cache.
        let dir =
            std::env::temp_dir().join(format!("terrasweep-eval-cache-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let written = EvalCache::write(&dir, key(), vec![summary()], summary()).unwrap();
        let read = EvalCache::read(&dir, &key(), 2000.0).expect("the same key reads the cache");
        assert_eq!(
            read.overall.completion_time_s,
            written.overall.completion_time_s
        );
        assert_eq!(read.tiles[0].runs.len(), 1);
        for changed in [
            EvalKey {
                episodes_trained: 101,
                ..key()
            },
            EvalKey {
                episodes: 2,
                ..key()
            },
            EvalKey { seed: 8, ..key() },
            EvalKey {
                terrain_key: "fuji:8=00fe".into(),
                ..key()
            },
            EvalKey {
                safety_stop: false,
                ..key()
            },
            EvalKey {
                other_fleet: Some(6),
                ..key()
            },
        ] {
            assert!(
                EvalCache::read(&dir, &changed, 2000.0).is_none(),
                "{changed:?}"
            );
        }
        let text = std::fs::read_to_string(dir.join(EVAL_CACHE)).unwrap();
        let mut json: serde_json::Value = serde_json::from_str(&text).unwrap();
        json.as_object_mut().unwrap().remove("terrain_key");
        std::fs::write(dir.join(EVAL_CACHE), json.to_string()).unwrap();
        assert!(
            EvalCache::read(&dir, &key(), 2000.0).is_none(),
            "no terrain key"
        );
        let mut json: serde_json::Value = serde_json::from_str(&text).unwrap();
        for pointer in ["/overall", "/tiles/0"] {
            let summary = json.pointer_mut(pointer).unwrap();
            summary.as_object_mut().unwrap().remove("energy_per_uav_j");
            summary["completion_time_s"] = serde_json::json!(1.0);
        }
        std::fs::write(dir.join(EVAL_CACHE), json.to_string()).unwrap();
        let read = EvalCache::read(&dir, &key(), 2000.0).expect("an older cache is read");
        assert_eq!(read.overall.energy_per_uav_j, 60_000.0);
        assert_eq!(read.overall.completion_time_s, 900.0);
        assert_eq!(read.tiles[0].completion_time_s, 900.0);
        // An episode missing: flown again.
        json["tiles"][0]["runs"] = serde_json::json!([]);
        std::fs::write(dir.join(EVAL_CACHE), json.to_string()).unwrap();
        assert!(
            EvalCache::read(&dir, &key(), 2000.0).is_none(),
            "an episode missing"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
