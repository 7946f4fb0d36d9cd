//! The classical planner's targets: on each Fuji task space, 4 UAVs reach coverage 0.85 within
//! 1000 s (the paper's best learner takes 1236 s; the bound of one DP per UAV per cycle is
//! 850 s), without leaving R^3.

use std::path::Path;
use std::sync::Arc;
use terrasweep_core::planner::{PlannerKind, fly};
use terrasweep_core::scenario::Scenario;
use terrasweep_core::sim::Env;
use terrasweep_core::sim::Mission;

#[test]
fn lawnmower_covers_every_fuji_tile_within_1000_s() {
    for tile in 0..10 {
        for seed in [0, 1] {
            let mut s = Scenario::default();
            s.terrain.source = format!("fuji:{tile}");
            s.fleet.seed = seed;
            let mut env = Env::new(Arc::new(Mission::new(s, Path::new(".")).unwrap()));
            let mut pilot = PlannerKind::Lawnmower.pilot(seed);
            fly(&mut env, pilot.as_mut(), |_| {});
            let m = env.metrics();
            let t = m.completion_time_s.unwrap_or(f64::INFINITY);
            assert!(
                m.coverage >= 0.85 && t <= 1000.0,
                "tile {tile} seed {seed}: {:.4} at {t} s",
                m.coverage
            );
            assert!(t >= 850.0, "tile {tile}: {t} s beats the analytic bound");
            assert_eq!(m.flyouts, 0, "tile {tile} seed {seed}");
        }
    }
}

#[test]
fn more_uavs_finish_sooner() {
    let mut times = Vec::new();
    for uavs in [4, 10, 15] {
        let mut s = Scenario::default();
        s.fleet.uavs = uavs;
        let mut env = Env::new(Arc::new(Mission::new(s, Path::new(".")).unwrap()));
        fly(&mut env, PlannerKind::Lawnmower.pilot(0).as_mut(), |_| {});
        times.push(env.metrics().completion_time_s.unwrap());
    }
    assert!(times.windows(2).all(|w| w[1] < w[0]), "{times:?}");
    // The analytic bound for 10 UAVs is 340 s.
    assert!(times[1] >= 340.0 && times[1] <= 450.0, "{times:?}");
}

#[test]
fn the_route_planner_covers_every_fuji_tile_and_is_faster_than_the_lawnmower_overall() {
    // Issue 34: on each task space the route planner's flight reaches 0.85 without leaving
    // R^3, never below the bound of its episode, and over the ten it takes less time in all
    // than the lawnmower on the same starts.
    let (mut route_s, mut lawnmower_s) = (0.0, 0.0);
    for tile in 0..10 {
        let mut s = Scenario::default();
        s.terrain.source = format!("fuji:{tile}");
        let mission = Arc::new(Mission::new(s, Path::new(".")).unwrap());
        for (kind, total) in [
            (PlannerKind::Route, &mut route_s),
            (PlannerKind::Lawnmower, &mut lawnmower_s),
        ] {
            let mut env = Env::with_seed(mission.clone(), 1_000_000 + tile);
            let bound = terrasweep_core::sim::bound::completion_bound(&env);
            fly(&mut env, kind.pilot(0).as_mut(), |_| {});
            let m = env.metrics();
            let t = m.completion_time_s.unwrap_or(f64::INFINITY);
            assert!(t >= bound.bound_s.unwrap(), "{kind} tile {tile}: {t} s");
            assert!(t <= 1000.0, "{kind} tile {tile}: {t} s");
            assert_eq!(m.flyouts, 0, "{kind} tile {tile}");
            *total += t;
        }
    }
    assert!(
        route_s < lawnmower_s,
        "route {route_s} s, lawnmower {lawnmower_s} s"
    );
}
