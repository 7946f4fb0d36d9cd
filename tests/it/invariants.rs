//! Property tests of the step's invariants, over random terrains, fleets and actions.

use proptest::prelude::*;
use std::path::Path;
use std::sync::Arc;
use terrasweep_core::scenario::Scenario;
use terrasweep_core::sim::Env;
use terrasweep_core::sim::Mission;

fn terrain_source() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("flat".to_string()),
        (0.0..50.0f64).prop_map(|s| format!("plane:{s:.1}")),
        (0u64..1000, 50.0..900.0f64)
            .prop_map(|(seed, relief)| format!("procedural:{seed}:{relief:.0}")),
        (0usize..10).prop_map(|t| format!("fuji:{t}")),
    ]
}

/// Actions well outside [-1, 1] and NaN too: the simulator must clip them.
fn action() -> impl Strategy<Value = [f64; 3]> {
    let component = prop_oneof![8 => -1.5..1.5f64, 1 => Just(f64::NAN), 1 => Just(1e9)];
    [component.clone(), component.clone(), component]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn steps_keep_uavs_in_r3_batteries_falling_and_coverage_rising(
        source in terrain_source(),
        uavs in 1usize..8,
        seed in any::<u64>(),
        actions in proptest::collection::vec(action(), 8..64),
        steps in 50usize..250,
    ) {
        // Invariant: after every step each active UAV is inside R^3 (the box, and the band
        // above the ground below it); no battery ever rises; coverage never falls and stays in
        // [0, 1]; rewards and observations are finite.
        let mut scenario = Scenario::default();
        scenario.terrain.source = source;
        scenario.fleet.uavs = uavs;
        scenario.fleet.seed = seed;
        let mission = Arc::new(Mission::new(scenario, Path::new(".")).unwrap());
        let mut env = Env::new(mission.clone());
        let f = &mission.scenario.flight;
        let mut batteries: Vec<f64> = env.uavs().iter().map(|u| u.battery_j).collect();
        let mut coverage = env.coverage();
        for k in 0..steps {
            let chosen: Vec<[f64; 3]> = (0..uavs).map(|i| actions[(k * uavs + i) % actions.len()]).collect();
            let done = env.step(&chosen).unwrap().is_done();
            for (i, u) in env.uavs().iter().enumerate() {
                let [x, y, z]: [f64; 3] = u.position_m.into();
                prop_assert!((0.0..=2000.0).contains(&x) && (0.0..=2000.0).contains(&y), "uav {i} at {x}, {y}");
                let h = z - mission.terrain.elevation_m(x, y);
                prop_assert!(h >= f.band_min_m - 1e-6 && h <= f.band_max_m + 1e-6, "uav {i} {h} m up");
                prop_assert!(u.battery_j <= batteries[i] && u.battery_j >= 0.0);
                batteries[i] = u.battery_j;
            }
            prop_assert!(env.coverage() >= coverage && env.coverage() <= 1.0);
            coverage = env.coverage();
            prop_assert!(env.rewards().iter().all(|r| r.is_finite()));
            prop_assert!(env.observations().iter().all(|o| o.is_finite() && o.abs() <= 1.0 + 1e-6));
            if done {
                break;
            }
        }
    }
}
