//! Criterion benchmarks of the simulator's hot paths: one exact DP evaluation, one step with 4
//! and with 15 UAVs, a batch of environments stepped across threads; and of the terrain's: a
//! UTM projection there and back, and reading the bundled Fuji DEM; the route planner's plan
//! and replanning.

// A benchmark on the bundled mission: a failed expect is a broken benchmark, not user data.
#![allow(clippy::expect_used)]

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use std::path::Path;
use std::sync::Arc;
use terrasweep_core::geometry::Point3;
use terrasweep_core::scenario::Scenario;
use terrasweep_core::sim::Env;
use terrasweep_core::sim::Mission;
use terrasweep_core::sim::batch::EnvBatch;

fn mission(uavs: usize) -> Arc<Mission> {
    let mut scenario = Scenario::default();
    scenario.fleet.uavs = uavs;
    Arc::new(Mission::new(scenario, Path::new(".")).expect("the paper's mission loads"))
}

fn random_actions(count: usize, seed: u64) -> Vec<[f64; 3]> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..count)
        .map(|_| [0; 3].map(|_| rng.random_range(-1.0..=1.0)))
        .collect()
}

fn dp_evaluation(c: &mut Criterion) {
    let m = mission(4);
    let env = Env::new(m.clone());
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let probes: Vec<([usize; 2], Point3)> = (0..256)
        .map(|_| {
            let (x, y) = (rng.random_range(0.0..2000.0), rng.random_range(0.0..2000.0));
            let plot = env.plot_grid().plot_at(x, y);
            (
                plot,
                Point3::new(
                    x,
                    y,
                    m.terrain.elevation_m(x, y) + rng.random_range(50.0..=100.0),
                ),
            )
        })
        .collect();
    let mut group = c.benchmark_group("detection");
    group.throughput(Throughput::Elements(1));
    let mut k = 0;
    group.bench_function("exact_dp_10000_cells", |b| {
        b.iter(|| {
            k = (k + 1) % probes.len();
            let (plot, uav) = probes[k];
            black_box(env.detector().evaluate(&m.terrain, plot, uav))
        })
    });
    group.finish();
}

fn step(c: &mut Criterion) {
    let mut group = c.benchmark_group("step");
    for uavs in [4, 15] {
        let mut env = Env::new(mission(uavs));
        let actions = random_actions(uavs * 10, 3);
        let mut k = 0;
        group.throughput(Throughput::Elements(uavs as u64));
        group.bench_function(format!("{uavs}_uavs"), |b| {
            b.iter(|| {
                // New actions every detection cycle, a new episode when one ends.
                let cycle = (k / 10) % 10;
                k += 1;
                let outcome = env
                    .step(&actions[cycle * uavs..(cycle + 1) * uavs])
                    .expect("one action per UAV");
                if outcome.is_done() {
                    env.reset(k as u64);
                }
            })
        });
    }
    group.finish();
}

fn batch(c: &mut Criterion) {
    let (envs, uavs) = (64, 4);
    let m = mission(uavs);
    let actions = random_actions(envs * uavs, 5);
    let mut group = c.benchmark_group("batch");
    group.throughput(Throughput::Elements((envs * uavs * 10) as u64));
    group.bench_function("64_envs_4_uavs", |b| {
        b.iter_batched_ref(
            || EnvBatch::new(m.clone(), envs, 0),
            |batch| {
                for _ in 0..10 {
                    batch.step(&actions).expect("one action per UAV");
                    batch.reset_finished();
                }
            },
            BatchSize::LargeInput,
        )
    });
    group.finish();
}

fn terrain(c: &mut Criterion) {
    use terrasweep_core::geometry::Point2;
    use terrasweep_core::terrain::crs::Crs;
    let mut group = c.benchmark_group("terrain");
    let utm = Crs::from_epsg(32654).expect("EPSG:32654 is known");
    let summit = Point2::new(138.7274, 35.3606);
    group.bench_function("utm_forward_and_back", |b| {
        b.iter(|| {
            let xy = utm.xy_from_lonlat(black_box(summit)).expect("projects");
            utm.lonlat_from_xy(xy).expect("projects back")
        })
    });
    let dem = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../terrain/fuji_utm54n_30m.tif");
    group.sample_size(10);
    group.bench_function("read_fuji_dem", |b| {
        b.iter(|| terrasweep_core::terrain::read_dem(&dem).expect("the bundled DEM reads"))
    });
    // A scenario's terrain: the task space and its 2 km surroundings resampled onto the
    // east-north plane (about 200 x 200 posts), its collider and its shift.
    let fuji = terrasweep_core::terrain::fuji::dem().expect("the bundled DEM decodes");
    let centre = terrasweep_core::terrain::fuji::tile(3)
        .expect("tile 3 exists")
        .centre_utm_m();
    group.bench_function("cut_fuji_task_space", |b| {
        b.iter(|| {
            terrasweep_core::terrain::TaskTerrain::from_raster(String::new(), fuji, centre, 2000.0)
                .expect("tile 3 cuts")
        })
    });
    group.finish();
}

/// The route planner (issue 34's planning targets): a whole plan for the paper's square (400
/// DPs, 4 UAVs: every candidate searched and flown), and a replanning after a UAV's loss (the
/// survivors' routes from the state they are in, counted only, and with the candidates flown
/// as the flying pilot plans them).
fn route(c: &mut Criterion) {
    use terrasweep_core::planner::Pilot;
    use terrasweep_core::planner::route::{RoutePlanner, plan_from};
    let mut scenario = Scenario::default();
    scenario.terrain.source = "fuji:8".into();
    let square = Arc::new(Mission::new(scenario.clone(), Path::new(".")).expect("fuji:8 loads"));
    let mut group = c.benchmark_group("route");
    group.sample_size(10);
    group.bench_function("plan_400_dps_4_uavs", |b| {
        let env = Env::with_seed(square.clone(), 1_000_000);
        b.iter(|| {
            let mut pilot = RoutePlanner::default();
            pilot.reset(black_box(&env));
            pilot
        })
    });
    scenario.fleet.failures = vec![terrasweep_core::scenario::Failure {
        uav: 0,
        at_s: 300.0,
    }];
    let lossy = Arc::new(Mission::new(scenario, Path::new(".")).expect("fuji:8 loads"));
    let mut env = Env::with_seed(lossy, 1_000_000);
    let mut pilot = RoutePlanner::default();
    pilot.reset(&env);
    let mut actions = vec![[0.0; 3]; env.uav_count()];
    while env.step_index() < 300 {
        pilot.act(&env, &mut actions);
        env.step(&actions).expect("one action per UAV");
    }
    group.bench_function("replan_after_a_loss", |b| {
        b.iter(|| plan_from(black_box(&env), true).expect("a plan for the survivors"))
    });
    // What the flying pilot does after a loss: the candidates flown from the state it is in.
    group.bench_function("replan_after_a_loss_candidates_flown", |b| {
        b.iter(|| RoutePlanner::plan_judged(black_box(&env)).expect("a plan for the survivors"))
    });
    group.finish();
}

// No plots: plotters, built with the ab_glyph text backend for the experiments' figures (see
// Cargo.toml), has no font for criterion's charts, and drawing one aborted the run after the
// first benchmark. The figures are in the terminal and target/criterion/*/new/estimates.json.
criterion_group! {
    name = benches;
    config = Criterion::default().without_plots();
    targets = dp_evaluation, step, batch, terrain, route
}
criterion_main!(benches);
