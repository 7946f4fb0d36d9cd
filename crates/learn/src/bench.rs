//! `terrasweep bench policy`: the cost of one decision step for all UAVs (observations, FEN,
//! actors: M6/M7, Tables 4 and 8) and of the learner's updates, on freshly initialised
//! networks of the preset's sizes (the cost does not depend on the weights).

use crate::config::Algorithm;
use crate::fen::Fen;
use crate::learner::Learner;
use crate::nn;
use crate::policy::{Policy, PolicyMeta};
use crate::preset::Preset;
use crate::replay::{Layout, Replay, Transition};
use rand::RngExt;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;
use tch::Device;
use terrasweep_core::scenario::Scenario;
use terrasweep_core::sim::Env;
use terrasweep_core::sim::Mission;

pub struct PolicyCost {
    pub inference_ms: f64,
    pub updates_per_s: f64,
}

/// The median of five timed runs of `f`, each `calls` calls, in seconds per call.
fn median_per_call(calls: usize, mut f: impl FnMut()) -> f64 {
    f();
    let mut times: Vec<f64> = (0..5)
        .map(|_| {
            let start = Instant::now();
            for _ in 0..calls {
                f();
            }
            start.elapsed().as_secs_f64() / calls as f64
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[2]
}

pub fn policy(
    algorithm: Algorithm,
    preset: &Preset,
    scenario: Scenario,
    device: Device,
) -> anyhow::Result<PolicyCost> {
    let mission = Arc::new(Mission::new(scenario, Path::new("."))?);
    let mut env = Env::new(mission.clone());
    // A state from mid-mission: the UAVs spread out and have sensed terrain.
    let actions: Vec<[f64; 3]> = (0..env.uav_count())
        .map(|i| [if i % 2 == 0 { 1.0 } else { -1.0 }, 0.5, 0.0])
        .collect();
    for _ in 0..100 {
        env.step(&actions)?;
    }
    let s = mission.scenario.clone();
    let fen = algorithm
        .uses_fen()
        .then(|| Fen::new(s.observation.terrain_points, &preset.fen, 0, device));
    let layout = Layout {
        agents: env.uav_count(),
        obs_len: env.observation_len(),
        feat_len: fen.as_ref().map_or(0, Fen::features),
    };
    let mut learner = Learner::new(algorithm, preset, layout, 0, device);
    let meta = PolicyMeta::new(algorithm, preset, &s, layout, fen.is_some(), 0, Vec::new());
    let policy = Policy::from_parts(meta, learner.policy_network(), fen, device);
    let mut decisions = vec![[0.0; 3]; env.uav_count()];
    let inference_s = median_per_call(500, || policy.decide(&env, &mut decisions));

    let update_s = if learner.is_off_policy() {
        off_policy_update_s(&mut learner, layout, preset.learner.batch, device)
    } else {
        on_policy_update_s(&mut learner, &env, layout)
    };
    Ok(PolicyCost {
        inference_ms: inference_s * 1e3,
        updates_per_s: 1.0 / update_s,
    })
}

/// Seconds per update of an off-policy learner, on a replay of random transitions.
fn off_policy_update_s(learner: &mut Learner, layout: Layout, batch: usize, device: Device) -> f64 {
    let mut replay = Replay::new(layout, 4096);
    let mut rng = nn::rng(0, 40);
    let n = layout.agents;
    let mut random =
        |k: usize| -> Vec<f32> { (0..k).map(|_| rng.random_range(-1.0..1.0)).collect() };
    for _ in 0..4096 {
        let (obs, feat, act) = (
            random(n * layout.obs_len),
            random(n * layout.feat_len),
            random(n * 3),
        );
        let (rew, next_obs, next_feat) = (
            random(n),
            random(n * layout.obs_len),
            random(n * layout.feat_len),
        );
        replay.push(&Transition {
            obs: &obs,
            feat: &feat,
            actions: &act,
            rewards: &rew,
            next_obs: &next_obs,
            next_feat: &next_feat,
            active: &vec![1.0; n],
            terminal: false,
            discount: 0.9,
        });
    }
    let mut sample_rng = nn::rng(0, 41);
    median_per_call(20, || {
        let b = replay.sample(&mut sample_rng, batch, device);
        learner.update(&b);
    })
}

/// Seconds per minibatch update of an on-policy learner: rounds of 200 random decisions (a
/// quick-preset episode), the round's update timed and divided by its minibatch updates.
fn on_policy_update_s(learner: &mut Learner, env: &Env, layout: Layout) -> f64 {
    let mut rng = nn::rng(0, 40);
    let n = layout.agents;
    let mut per_update = Vec::new();
    for _ in 0..3 {
        for _ in 0..200 {
            let obs: Vec<f32> = (0..n * layout.obs_len)
                .map(|_| rng.random_range(-1.0..1.0))
                .collect();
            let mut out = vec![[0.0; 3]; n];
            learner.explore(&obs, &[], 0.0, &mut rng, &mut out);
            learner.observe(&crate::rollout::DecisionRecord {
                decided: vec![true],
                obs: obs.clone(),
                active: vec![1.0; n],
                decisions: out.iter().flatten().map(|&c| c as f32).collect(),
                rewards: (0..n).map(|_| rng.random_range(-1.0..1.0)).collect(),
                next_obs: obs,
                outcomes: vec![env.outcome()],
                discounts: vec![0.9],
                ..Default::default()
            });
        }
        let before = learner.updates();
        let start = Instant::now();
        learner.finish_round(&mut rng, 0.0);
        let updates = (learner.updates() - before).max(1);
        per_update.push(start.elapsed().as_secs_f64() / updates as f64);
    }
    per_update.sort_by(f64::total_cmp);
    per_update[1]
}
