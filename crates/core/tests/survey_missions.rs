//! Survey missions (issue 19): areas, no-fly zones and UAV losses, the rules every pilot and every product keeps.

// Helpers outside #[test] functions may unwrap too: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use geo::{Contains, Distance, Euclidean};
use std::path::PathBuf;
use std::sync::Arc;
use terrasweep_core::export::{ExportFormat, MissionOutline, render};
use terrasweep_core::geometry::Point2;
use terrasweep_core::planner::{PlannerKind, fly};
use terrasweep_core::scenario::{HorizontalControl, Scenario, VerticalControl};
use terrasweep_core::sim::control::Controller;
use terrasweep_core::sim::{Env, Mission};
use terrasweep_core::trajectory::Trajectory;

/// A pentagon over Fuji's south-western slopes (about 2.7 km across) and a hut's zone in it.
const AREA: &str = r#"{"type": "Feature", "properties": {}, "geometry": {"type": "Polygon",
  "coordinates": [[[138.640, 35.330], [138.668, 35.332], [138.670, 35.352], [138.652, 35.357],
                   [138.638, 35.345], [138.640, 35.330]]]}}"#;
const ZONE: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<kml xmlns="http://www.opengis.net/kml/2.2"><Document><Placemark><Polygon><outerBoundaryIs>
<LinearRing><coordinates>138.652,35.340 138.657,35.340 138.657,35.344 138.652,35.344 138.652,35.340</coordinates></LinearRing>
</outerBoundaryIs></Polygon></Placemark></Document></kml>"#;

fn files(test: &str) -> (PathBuf, PathBuf) {
    let dir = std::env::temp_dir().join(format!("ts-areas-{test}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (area, zone) = (dir.join("area.geojson"), dir.join("zone.kml"));
    std::fs::write(&area, AREA).unwrap();
    std::fs::write(&zone, ZONE).unwrap();
    (area, zone)
}

fn mission(test: &str, edit: impl FnOnce(&mut Scenario)) -> Arc<Mission> {
    let (area, zone) = files(test);
    let mut s = Scenario::default();
    s.terrain.source = "fuji:0".into();
    s.area.file = area.display().to_string();
    s.area.no_fly = vec![zone.display().to_string()];
    edit(&mut s);
    Arc::new(Mission::new(s, std::path::Path::new(".")).unwrap())
}

/// The zone as a polygon in the mission's local metres, and the distance of a point to it.
fn zone_distance_m(m: &Mission) -> impl Fn(Point2) -> f64 {
    let rings = m.area.zone_rings_m();
    let ring: Vec<(f64, f64)> = rings[0].iter().map(|p| (p.x, p.y)).collect();
    let zone = geo::Polygon::new(geo::LineString::from(ring), vec![]);
    move |p: Point2| {
        let q = geo::Point::new(p.x, p.y);
        if zone.contains(&q) {
            0.0
        } else {
            Euclidean.distance(&zone, &q)
        }
    }
}

#[test]
fn every_planner_keeps_out_of_every_no_fly_zone_by_its_margin() {
    // Rule: no track point of the lawnmower, the random pilot or a waypoint policy lies in a
    // no-fly zone or within its margin of one, and nofly_violations_s says so.
    let m = mission("keep-out", |_| {});
    let distance_m = zone_distance_m(&m);
    let margin_m = m.scenario.area.no_fly_margin_m;
    for kind in [PlannerKind::Lawnmower, PlannerKind::Random] {
        let mut env = Env::with_seed(m.clone(), 3);
        let mut closest = f64::INFINITY;
        fly(&mut env, kind.pilot(3).as_mut(), |env| {
            for u in env.uavs() {
                closest = closest.min(distance_m(u.position_m.xy()));
            }
        });
        assert!(
            closest >= margin_m - 1e-6,
            "{kind:?}: {closest} m from the zone"
        );
        assert_eq!(env.metrics().nofly_violations_s, 0.0, "{kind:?}");
        if kind == PlannerKind::Lawnmower {
            assert!(
                env.metrics().completion_time_s.is_some(),
                "the lawnmower finishes"
            );
        }
    }
    // A policy's waypoints aimed at the zone (every UAV asks for the DP to the east, then
    // north, over and over) are flown round it or refused.
    let mut s = m.scenario.clone();
    s.control.horizontal = HorizontalControl::Waypoint;
    s.control.vertical = VerticalControl::Best;
    s.control.decision_steps = 10;
    let policy = Arc::new(Mission::new(s, std::path::Path::new(".")).unwrap());
    let mut env = Env::with_seed(policy.clone(), 5);
    let mut controller = Controller::new(policy.scenario.control);
    let mut actions = vec![[0.0; 3]; env.uav_count()];
    let mut closest = f64::INFINITY;
    while !env.is_done() {
        if controller.decides_now(&env) {
            let d = if (env.step_index() / 200).is_multiple_of(2) {
                [1.0, 0.0, 0.0]
            } else {
                [0.0, 1.0, 0.0]
            };
            controller.decide(&env, &vec![d; env.uav_count()]);
        }
        controller.actions(&env, &mut actions);
        env.step(&actions).unwrap();
        for u in env.uavs() {
            closest = closest.min(distance_m(u.position_m.xy()));
        }
    }
    assert!(
        closest >= margin_m - 1e-6,
        "the policy came {closest} m from the zone"
    );
}

#[test]
fn flying_into_a_zone_is_counted_as_a_violation() {
    // Rule: nofly_violations_s counts every second a UAV spends inside a zone (the metric can
    // fail: a pilot without the fence flies straight through).
    let m = mission("violation", |s| {
        s.fleet.uavs = 1;
        s.time.end_s = 600.0;
    });
    let rings = m.area.zone_rings_m();
    let centre = rings[0].iter().fold(Point2::origin(), |a, p| {
        a + p.coords / rings[0].len() as f64
    });
    let mut s = m.scenario.clone();
    // Start 300 m west of the zone's centre and fly east at 10 m/s: about 45 s inside.
    s.fleet.starts = vec![vec![centre.x - 300.0, centre.y]];
    let m = Arc::new(Mission::new(s, std::path::Path::new(".")).unwrap());
    let mut env = Env::new(m);
    for _ in 0..60 {
        env.step(&[[1.0, 0.0, 0.0]]).unwrap();
    }
    let inside = env.metrics().nofly_violations_s;
    assert!((30.0..=60.0).contains(&inside), "{inside} s inside");
}

#[test]
fn only_dps_inside_the_area_and_outside_the_zones_count() {
    // Rule: coverage is the mean over the surveyed DPs only; nothing is detected over a DP
    // outside the area or in a zone's keep-out; sensed_plots counts surveyed DPs only.
    let m = mission("count", |_| {});
    let surveyed = m.surveyed_plots().to_vec();
    let count = m.surveyed_count();
    assert!(
        count > 300 && count < surveyed.len(),
        "{count} of {}",
        surveyed.len()
    );
    let mut env = Env::with_seed(m.clone(), 7);
    let plots = env.plot_grid();
    let mut detected_outside = 0;
    fly(&mut env, PlannerKind::Lawnmower.pilot(7).as_mut(), |env| {
        detected_outside += env
            .detections()
            .iter()
            .filter(|d| !surveyed[plots.index(d.plot)])
            .count();
    });
    assert_eq!(detected_outside, 0);
    let visitation = env.visitation_map();
    let sum: f64 = visitation
        .iter()
        .zip(&surveyed)
        .filter(|(_, s)| **s)
        .map(|(v, _)| *v as f64)
        .sum();
    assert!((env.coverage() - sum / count as f64).abs() < 1e-9);
    let metrics = env.metrics();
    assert_eq!(metrics.surveyed_plots, count);
    assert!(metrics.sensed_plots <= count);
    assert!(metrics.coverage >= 0.85);
}

#[test]
fn an_exported_plan_carries_the_area_and_zones_as_its_geofence() {
    // Rule: every UAV's .plan has the area as an inclusion polygon and each zone as an
    // exclusion polygon; the KML draws them.
    let m = mission("export", |s| s.fleet.uavs = 2);
    let mut env = Env::with_seed(m.clone(), 1);
    let mut trajectory = Trajectory::starting_at(&env);
    fly(&mut env, PlannerKind::Lawnmower.pilot(1).as_mut(), |env| {
        trajectory.record(env)
    });
    let outline = MissionOutline {
        area: m.area.area_lonlat(),
        no_fly: m.area.no_fly_lonlat(),
    };
    let plans = render(
        &trajectory,
        ExportFormat::Qgc,
        std::path::Path::new("m.plan"),
        &outline,
    )
    .unwrap();
    assert_eq!(plans.len(), 2);
    for plan in &plans {
        let v: serde_json::Value = serde_json::from_str(&plan.contents).unwrap();
        let fences = v.pointer("/geoFence/polygons").unwrap().as_array().unwrap();
        let inclusions = fences.iter().filter(|f| f["inclusion"] == true).count();
        assert_eq!(
            (inclusions, fences.len() - inclusions),
            (1, 1),
            "{}",
            plan.path.display()
        );
        assert_eq!(
            fences[0]["polygon"][0],
            serde_json::json!([35.330, 138.640])
        );
    }
    let kml = render(
        &trajectory,
        ExportFormat::Kml,
        std::path::Path::new("m.kml"),
        &outline,
    )
    .unwrap();
    let polygons = terrasweep_core::formats::kml::read_polygons(&kml[0].contents).unwrap();
    assert_eq!(polygons.len(), 2, "the area and the zone");
}

#[test]
fn a_lost_uav_stops_and_the_survivors_finish_what_it_had_left() {
    // Rule: a UAV lost at at_s moves, senses and sends no more from then on; the lawnmower's
    // survivors replan and still reach the coverage threshold, later than the whole fleet.
    let mut s = Scenario::default();
    s.terrain.source = "fuji:3".into();
    let whole = Arc::new(Mission::new(s.clone(), std::path::Path::new(".")).unwrap());
    s.fleet.failures = vec![terrasweep_core::scenario::Failure {
        uav: 1,
        at_s: 300.0,
    }];
    let lossy = Arc::new(Mission::new(s, std::path::Path::new(".")).unwrap());
    let completion = |m: &Arc<Mission>| {
        let mut env = Env::with_seed(m.clone(), 11);
        let mut stopped_at = None;
        let mut detections_after = 0;
        fly(&mut env, PlannerKind::Lawnmower.pilot(11).as_mut(), |env| {
            let u = &env.uavs()[1];
            if u.failed_at_s.is_some() {
                let at = *stopped_at.get_or_insert(u.position_m);
                assert_eq!(u.position_m, at, "the lost UAV moved at {} s", env.time_s());
                detections_after += env.detections().iter().filter(|d| d.uav == 1).count();
            }
        });
        assert_eq!(detections_after, 0);
        (env.metrics().completion_time_s, env.uavs()[1].failed_at_s)
    };
    let (t_whole, none) = completion(&whole);
    let (t_lossy, failed) = completion(&lossy);
    assert_eq!((none, failed), (None, Some(300.0)));
    let (t_whole, t_lossy) = (t_whole.unwrap(), t_lossy.expect("the survivors finish"));
    // Three UAVs share the last UAV's remaining quarter: about 4/3 of the time after 300 s.
    assert!(
        t_lossy > t_whole && t_lossy < 300.0 + (t_whole - 300.0) * 4.0 / 3.0 * 1.15,
        "{t_whole} -> {t_lossy}"
    );
}

#[test]
fn uavs_take_off_from_their_pads_swap_batteries_and_land_there_to_finish() {
    // Rule: with a takeoff site every UAV starts on its pad, never runs its battery flat,
    // returns to swap it (more than one sortie when one battery cannot do its share), and the
    // mission completes only once every UAV has landed on its pad after coverage reached M_th.
    let m = mission("sorties", |s| {
        s.fleet.takeoff = vec![[138.641, 35.331]];
        s.fleet.swap_s = 120.0;
        s.energy.battery_j = 60_000.0;
        s.time.end_s = 6000.0;
    });
    assert_eq!(m.pads_m.len(), 4);
    let mut env = Env::with_seed(m.clone(), 2);
    for (u, pad) in env.uavs().iter().zip(&m.pads_m) {
        assert_eq!(u.position_m.xy(), *pad);
        assert_eq!(u.height_agl_m, 0.0);
    }
    let reserve_j = m.scenario.fleet.battery_reserve * m.scenario.energy.battery_j;
    let mut lowest_j = f64::INFINITY;
    let mut landed_before_done = 0;
    let mut trajectory = Trajectory::starting_at(&env);
    fly(&mut env, PlannerKind::Lawnmower.pilot(2).as_mut(), |env| {
        trajectory.record(env);
        for u in env.uavs() {
            lowest_j = lowest_j.min(u.battery_j);
        }
        if env.coverage() < m.scenario.detection.coverage_threshold {
            landed_before_done += env
                .uavs()
                .iter()
                .filter(|u| u.phase == terrasweep_core::sim::Phase::Landed)
                .count();
        }
    });
    let metrics = env.metrics();
    let done_s = metrics.completion_time_s.expect("the mission completes");
    assert!(
        metrics.sorties.iter().all(|&n| n >= 2),
        "{:?}",
        metrics.sorties
    );
    assert!(
        lowest_j >= 0.5 * reserve_j,
        "a battery fell to {lowest_j} J"
    );
    assert_eq!(landed_before_done, 0);
    for (u, pad) in env.uavs().iter().zip(&m.pads_m) {
        assert!(u.active);
        assert_eq!(u.phase, terrasweep_core::sim::Phase::Landed);
        assert!((u.position_m.xy() - pad).norm() < 1e-6 && u.height_agl_m.abs() < 1e-6);
    }
    assert_eq!(metrics.collisions, 0);
    assert_eq!(metrics.nofly_violations_s, 0.0);
    assert!(done_s > 1000.0, "{done_s}");
    // Exported, each sortie is a plan of its own: a takeoff first, a return to launch last,
    // the pad as its rally point, the area and the zone as its geofence.
    let outline = MissionOutline {
        area: m.area.area_lonlat(),
        no_fly: m.area.no_fly_lonlat(),
    };
    let plans = render(
        &trajectory,
        ExportFormat::Qgc,
        std::path::Path::new("m.plan"),
        &outline,
    )
    .unwrap();
    assert_eq!(plans.len() as u32, metrics.sorties.iter().sum::<u32>());
    for plan in &plans {
        let v: serde_json::Value = serde_json::from_str(&plan.contents).unwrap();
        let items = v.pointer("/mission/items").unwrap().as_array().unwrap();
        let name = plan.path.display();
        assert_eq!(items[0]["command"], 22, "{name}: MAV_CMD_NAV_TAKEOFF first");
        assert_eq!(
            items[items.len() - 1]["command"],
            20,
            "{name}: MAV_CMD_NAV_RETURN_TO_LAUNCH last"
        );
        assert_eq!(
            v.pointer("/rallyPoints/points")
                .unwrap()
                .as_array()
                .unwrap()
                .len(),
            1
        );
        assert_eq!(
            v.pointer("/geoFence/polygons")
                .unwrap()
                .as_array()
                .unwrap()
                .len(),
            2
        );
    }
    assert!(
        plans
            .iter()
            .any(|p| p.path.ends_with("m-uav1-sortie2.plan"))
    );
}
