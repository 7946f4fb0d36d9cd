//! The three test DEMs (issue 18's test set, terrain/TEST_DEMS.md): real, not Fuji, each
//! scenario's task space where it says and with the relief the test set needs.

use std::path::Path;
use terrasweep_core::geometry::{Point2, distance};
use terrasweep_core::scenario::Scenario;
use terrasweep_core::sim::Mission;

#[test]
fn each_test_scenario_flies_a_real_task_space_with_at_least_300_m_of_relief() {
    // The test set's rule: relief >= 300 m over the 2 km task space, centred on the scenario's
    // lon/lat, from three DEMs of three regions (none of them Fuji).
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut centres = Vec::new();
    for name in ["california", "unimak", "anatolia"] {
        let path = root.join(format!("scenarios/test-{name}.toml"));
        let scenario = Scenario::load(&path).unwrap();
        assert!(scenario.terrain.source.starts_with("dem:"), "{name}");
        let centre = Point2::from(scenario.terrain.centre_lonlat.unwrap());
        let mission = Mission::new(scenario, path.parent().unwrap()).unwrap();
        let terrain = &mission.terrain;
        let size = terrain.size_m;
        let (lo, hi) = terrain
            .heightfield
            .range_over(Point2::origin(), Point2::new(size, size));
        assert!(hi - lo >= 300.0, "{name}: relief {} m", hi - lo);
        assert!(hi - lo <= 600.0, "{name}: relief {} m", hi - lo);
        let georef = terrain.georef.as_ref().unwrap();
        let at = georef.lonlat_from_local(Point2::new(size / 2.0, size / 2.0));
        assert!(
            distance(&at, &centre) < 1e-6,
            "{name}: {at:?} against {centre:?}"
        );
        centres.push(centre);
    }
    // Three regions, each far from the others and from Fuji (138.7 E, 35.4 N).
    centres.push(Point2::new(138.73, 35.36));
    for (i, a) in centres.iter().enumerate() {
        for b in &centres[i + 1..] {
            assert!(distance(a, b) > 10.0, "{a:?} {b:?}");
        }
    }
}
