//! The same seed gives the same mission, bit for bit, however it is run.

use std::path::Path;
use std::sync::Arc;
use terrasweep_core::planner::{PlannerKind, fly};
use terrasweep_core::scenario::Scenario;
use terrasweep_core::sim::Env;
use terrasweep_core::sim::Mission;
use terrasweep_core::sim::batch::EnvBatch;

fn mission(source: &str, bandwidth_hz: f64) -> Arc<Mission> {
    let mut s = Scenario::default();
    s.terrain.source = source.into();
    s.comm.bandwidth_hz = bandwidth_hz;
    Arc::new(Mission::new(s, Path::new(".")).unwrap())
}

/// Every UAV's position and battery, the map and the rewards after each step.
fn fingerprint(env: &Env) -> Vec<u64> {
    let mut f: Vec<u64> = env
        .uavs()
        .iter()
        .flat_map(|u| {
            u.position_m
                .iter()
                .chain([&u.battery_j])
                .map(|v| v.to_bits())
                .collect::<Vec<_>>()
        })
        .collect();
    f.extend(env.visitation_map().iter().map(|v| v.to_bits() as u64));
    f.extend(env.rewards().iter().map(|r| r.to_bits()));
    f.extend(env.observations().iter().map(|o| o.to_bits() as u64));
    f
}

fn run(m: &Arc<Mission>, planner: PlannerKind, seed: u64) -> Vec<Vec<u64>> {
    let mut env = Env::with_seed(m.clone(), seed);
    let mut pilot = planner.pilot(seed);
    let mut trace = vec![fingerprint(&env)];
    fly(&mut env, pilot.as_mut(), |e| trace.push(fingerprint(e)));
    trace
}

#[test]
fn the_same_seed_gives_the_same_mission_every_time() {
    // The wideband link exercises retries, relays and diverging beliefs.
    let m = mission("fuji:6", 20e6);
    for planner in [PlannerKind::Lawnmower, PlannerKind::Random] {
        let first = run(&m, planner, 42);
        for _ in 0..2 {
            assert!(run(&m, planner, 42) == first, "{planner} diverged");
        }
        assert!(
            run(&m, planner, 43) != first,
            "{planner}: seeds make no difference"
        );
    }
}

#[test]
fn a_batch_steps_each_environment_as_if_alone() {
    let m = mission("procedural:5", 10e3);
    let uavs = m.scenario.fleet.uavs;
    let mut batch = EnvBatch::new(m.clone(), 3, 100);
    let mut alone: Vec<Env> = (0..3).map(|e| Env::with_seed(m.clone(), 100 + e)).collect();
    for k in 0..300 {
        let actions: Vec<[f64; 3]> = (0..3 * uavs)
            .map(|i| {
                let t = (k * 7 + i * 13) as f64;
                [(t * 0.01).sin(), (t * 0.013).cos(), (t * 0.007).sin()]
            })
            .collect();
        batch.step(&actions).unwrap();
        for (e, env) in alone.iter_mut().enumerate() {
            env.step(&actions[e * uavs..(e + 1) * uavs]).unwrap();
            assert!(
                fingerprint(env) == fingerprint(&batch.envs()[e]),
                "env {e} at step {k}"
            );
        }
    }
}
