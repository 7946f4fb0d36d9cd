//! A mission: a validated scenario with its terrain loaded, its detector, and its DQPN when
//! the scenario flies one. What simulators are built from; built once and shared by every
//! environment that flies it.

use crate::area::{self, AreaError, SourcedPolygon, SurveyArea};
use crate::geometry::{Point2, Point3, Vector2};
use crate::scenario::{Scenario, ScenarioError};
use crate::sim::detection::Detector;
use crate::sim::dqpn::{DqpnDetector, DqpnError, DqpnModel};
use crate::sim::plots::PlotGrid;
use crate::terrain::horizon::Horizon;
use crate::terrain::{TaskTerrain, TerrainError};
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

/// Distance from the band's edges kept by a height chosen for detection, metres.
pub const BAND_MARGIN_M: f64 = 1.0;
/// Evenly spaced heights above ground tried for each DP, between the band's edges (mid-band
/// too).
const HEIGHT_CHOICES: usize = 11;
/// Points tried along each side of a DP for its sightings (offsets of -0.4, -0.2, 0, 0.2 and
/// 0.4 of its side from the centre), each at the flyable band's floor and ceiling. Measured on
/// Fuji 8 (issue 34): the best of these sum to 397.95 of its 400 DPs, 9 x 9 points at 11
/// heights to 398.45, the centre at its best height to 389.42.
const SIGHTING_STEPS: usize = 5;

#[derive(Debug, thiserror::Error)]
pub enum MissionError {
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error(transparent)]
    Terrain(#[from] TerrainError),
    #[error(transparent)]
    Dqpn(#[from] DqpnError),
    #[error(transparent)]
    Area(#[from] AreaError),
    #[error("the terrain is {terrain_m} m across but terrain.size_m is {scenario_m}")]
    TerrainSize { terrain_m: f64, scenario_m: f64 },
}

/// A validated scenario with its terrain loaded: what simulators are built from.
#[derive(Debug, Clone)]
pub struct Mission {
    pub scenario: Scenario,
    pub terrain: Arc<TaskTerrain>,
    /// The exact detection model of `scenario.detection`.
    pub detector: Detector,
    /// The DQPN and this terrain's DP summaries, when `detection.use_dqpn` is on.
    pub dqpn: Option<Arc<DqpnDetector>>,
    /// The survey area and the no-fly zones (the whole task space and none without them).
    pub area: Arc<SurveyArea>,
    /// Per DP (row-major), whether it is surveyed: inside the area, outside the keep-outs.
    surveyed: Vec<bool>,
    surveyed_count: usize,
    /// The visitation map every episode starts from: 0 over the surveyed DPs, 1 (looked at)
    /// over the others.
    initial_visitation: Vec<f32>,
    /// Each UAV's takeoff pad in local metres (none: the UAVs start in the air).
    pub pads_m: Vec<crate::geometry::Point2>,
    /// The folder the scenario's relative paths resolve against (its DEM, area, zones): a
    /// mission remade from this one's scenario (the app's area dialogs) finds them again.
    pub base_dir: PathBuf,
    /// [`Mission::detection_heights_m`] and [`Mission::best_qualities`], computed on first
    /// use.
    best_detections: OnceLock<BestDetections>,
    /// [`Mission::passable_plots`] and [`Mission::plot_ground_m`], computed on first use.
    plot_facts: OnceLock<PlotFacts>,
    /// [`Mission::sightings`] per DP (row-major), each computed on first use.
    sightings: Vec<OnceLock<Vec<Sighting>>>,
    /// [`Mission::base_horizon`], made on first use.
    base_horizon: OnceLock<Arc<Horizon>>,
}

/// A point to detect a DP from: its offset from the DP's centre, the height above the ground
/// there, and the quality the exact model sees from it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sighting {
    pub offset_m: Vector2,
    pub height_m: f64,
    pub quality: f64,
}

/// Per DP (row-major): whether its centre lies outside every keep-out, and the ground height
/// there.
#[derive(Debug, Clone)]
struct PlotFacts {
    passable: Vec<bool>,
    ground_m: Vec<f64>,
}

/// Per DP (row-major): the height above its centre's ground that sees it best, and the
/// quality seen from there.
#[derive(Debug, Clone)]
struct BestDetections {
    heights_m: Vec<f64>,
    qualities: Vec<f64>,
}

/// The UAVs' pads from the scenario's takeoff sites (`sim::sortie::pads`), each inside the
/// task space and outside the no-fly zones' keep-outs.
fn takeoff_pads(
    scenario: &Scenario,
    terrain: &TaskTerrain,
    area: &SurveyArea,
) -> Result<Vec<crate::geometry::Point2>, MissionError> {
    let f = &scenario.fleet;
    if f.takeoff.is_empty() {
        return Ok(Vec::new());
    }
    let invalid = |m: String| MissionError::Scenario(ScenarioError::Invalid(m));
    let georef = terrain
        .georef_for("takeoff sites")
        .map_err(|e| invalid(format!("fleet.takeoff: {e}")))?;
    let sites: Vec<crate::geometry::Point2> = f
        .takeoff
        .iter()
        .map(|&ll| georef.local_from_lonlat(ll.into()))
        .collect();
    let spacing_m = scenario.reward.safety_distance_m.max(1.0);
    let pads = crate::sim::sortie::pads(&sites, f.uavs, spacing_m);
    let size = scenario.terrain.size_m;
    for (i, pad) in pads.iter().enumerate() {
        let inside = (0.0..=size).contains(&pad.x) && (0.0..=size).contains(&pad.y);
        if !inside {
            return Err(invalid(format!(
                "fleet.takeoff: UAV {i}'s pad ({:.0}, {:.0}) m lies outside the {size} m task \
                 space (give the mission an [area] that holds it, or move it)",
                pad.x, pad.y
            )));
        }
        if area.airspace.in_keep_out(*pad) {
            return Err(invalid(format!(
                "fleet.takeoff: UAV {i}'s pad lies in a no-fly zone or within its margin"
            )));
        }
    }
    Ok(pads)
}

/// The area's and the zones' files a scenario names, resolved against its folder.
fn area_files(scenario: &Scenario, base_dir: &Path) -> (Option<PathBuf>, Vec<PathBuf>) {
    let a = &scenario.area;
    let area = (!a.file.trim().is_empty()).then(|| base_dir.join(&a.file));
    (area, a.no_fly.iter().map(|f| base_dir.join(f)).collect())
}

impl Mission {
    /// Loads the scenario's terrain (and DQPN model, area and zones); relative paths resolve
    /// against `base_dir`. With an area, the task space is the square about it
    /// (`area::locate`): `terrain.size_m` becomes its side, wherever the terrain's DEM has it.
    pub fn new(mut scenario: Scenario, base_dir: &Path) -> Result<Mission, MissionError> {
        scenario.validate()?;
        let spec = scenario.terrain_spec()?;
        let (area_file, zone_files) = area_files(&scenario, base_dir);
        let (area, zones) = area::read(area_file.as_deref(), &zone_files)?;
        let terrain = match area.first() {
            None => TaskTerrain::load(&spec, scenario.terrain.size_m, base_dir)?,
            Some(first) => {
                let sites: Vec<crate::geometry::Point2> = scenario
                    .fleet
                    .takeoff
                    .iter()
                    .map(|&ll| crate::geometry::Point2::from(ll))
                    .collect();
                let (centre, side) = area::locate(
                    &area,
                    &sites,
                    scenario.detection.plot_size_m,
                    scenario.area.no_fly_margin_m,
                )?;
                scenario.terrain.size_m = side;
                scenario.validate()?;
                TaskTerrain::load_centred(&spec, centre, side, base_dir).map_err(|e| {
                    AreaError::Invalid {
                        path: first.file.clone(),
                        message: format!(
                            "the area's {:.1} km task space (lon {:.5}, lat {:.5}) cannot be cut \
                             from the terrain: {e}",
                            side / 1000.0,
                            centre.x,
                            centre.y
                        ),
                    }
                })?
            }
        };
        Self::build(scenario, Arc::new(terrain), base_dir, area, zones)
    }

    /// The same mission over another, already loaded terrain (its area and zones placed on
    /// it).
    pub fn with_terrain(
        scenario: Scenario,
        terrain: Arc<TaskTerrain>,
        base_dir: &Path,
    ) -> Result<Mission, MissionError> {
        let (area_file, zone_files) = area_files(&scenario, base_dir);
        let (area, zones) = area::read(area_file.as_deref(), &zone_files)?;
        Self::build(scenario, terrain, base_dir, area, zones)
    }

    fn build(
        scenario: Scenario,
        terrain: Arc<TaskTerrain>,
        base_dir: &Path,
        area: Vec<SourcedPolygon>,
        zones: Vec<SourcedPolygon>,
    ) -> Result<Mission, MissionError> {
        scenario.validate()?;
        if (terrain.size_m - scenario.terrain.size_m).abs() > 1e-9 {
            return Err(MissionError::TerrainSize {
                terrain_m: terrain.size_m,
                scenario_m: scenario.terrain.size_m,
            });
        }
        let (size_m, plot_m) = (scenario.terrain.size_m, scenario.detection.plot_size_m);
        let survey_area = match area.first().or(zones.first()) {
            None => SurveyArea::whole(),
            Some(p) => {
                let georef = terrain
                    .georef_for("polygons in longitude and latitude")
                    .map_err(|e| AreaError::Invalid {
                        path: p.file.clone(),
                        message: e.to_string(),
                    })?;
                SurveyArea::new(
                    area,
                    zones,
                    georef,
                    size_m,
                    plot_m,
                    scenario.area.no_fly_margin_m,
                )?
            }
        };
        let plots = PlotGrid::new(size_m, plot_m);
        let surveyed: Vec<bool> = plots
            .plots()
            .map(|p| survey_area.surveys(plots.centre_m(p)))
            .collect();
        let surveyed_count = surveyed.iter().filter(|&&s| s).count();
        let plot_count = surveyed.len();
        let initial_visitation = surveyed
            .iter()
            .map(|&s| if s { 0.0 } else { 1.0 })
            .collect();
        if surveyed_count == 0 {
            let file = survey_area
                .area
                .first()
                .or(survey_area.no_fly.first())
                .map(|p| p.file.display().to_string())
                .unwrap_or_default();
            return Err(MissionError::Area(AreaError::Invalid {
                path: file.into(),
                message:
                    "no DP centre lies inside the area and outside the no-fly zones' margins: \
                          there is nothing to survey"
                        .into(),
            }));
        }
        let pads_m = takeoff_pads(&scenario, &terrain, &survey_area)?;
        let detector = Detector::new(&scenario.detection);
        let dqpn = if scenario.detection.use_dqpn {
            let model = DqpnModel::load(&base_dir.join(&scenario.detection.dqpn_model))?;
            Some(Arc::new(DqpnDetector::new(
                Arc::new(model),
                &detector,
                &terrain,
            )))
        } else {
            None
        };
        Ok(Mission {
            scenario,
            terrain,
            detector,
            dqpn,
            area: Arc::new(survey_area),
            surveyed,
            surveyed_count,
            initial_visitation,
            pads_m,
            base_dir: base_dir.to_path_buf(),
            best_detections: OnceLock::new(),
            plot_facts: OnceLock::new(),
            sightings: (0..plot_count).map(|_| OnceLock::new()).collect(),
            base_horizon: OnceLock::new(),
        })
    }

    /// Per DP (row-major), whether it is surveyed: inside the area and outside every no-fly
    /// zone's keep-out. Only these count for coverage.
    pub fn surveyed_plots(&self) -> &[bool] {
        &self.surveyed
    }

    /// How many DPs are surveyed.
    pub fn surveyed_count(&self) -> usize {
        self.surveyed_count
    }

    /// The visitation map (and every belief) at the start of an episode: the DPs not
    /// surveyed look already looked at.
    pub fn initial_visitation(&self) -> &[f32] {
        &self.initial_visitation
    }

    /// For every DP (row-major), the height above the ground at its centre, among evenly spaced
    /// heights in the band, from which the exact model sees it best from over its centre; ties
    /// go to the one nearest mid-band. The lawnmower flies these, and so does a policy whose
    /// `[control] vertical` is `best`. Computed once per mission (4,800 exact evaluations for
    /// 400 DPs).
    pub fn detection_heights_m(&self) -> &[f64] {
        &self.best_detections().heights_m
    }

    /// For every DP (row-major), the quality the exact model sees it with from over its
    /// centre at [`Mission::detection_heights_m`]'s height (a point off the centre may see
    /// more: [`Mission::sightings`]).
    pub fn best_qualities(&self) -> &[f64] {
        &self.best_detections().qualities
    }

    /// The base station's view over the collider's terrain, from `eye_m` (its antenna), made
    /// once per mission (every environment of it shares the table).
    pub fn base_horizon(&self, eye_m: Point3) -> Arc<Horizon> {
        self.base_horizon
            .get_or_init(|| {
                let size = self.scenario.terrain.size_m;
                let posts = self
                    .terrain
                    .heightfield
                    .window(Point2::origin(), Point2::new(size, size));
                Arc::new(Horizon::new(&posts, eye_m))
            })
            .clone()
    }

    /// The points over DP `plot` that see it better than its centre at its best height does,
    /// best first, outside the keep-outs, then the centre itself (offset 0, at
    /// [`Mission::detection_heights_m`]'s height): always at least that one. Computed on first
    /// use per DP (the centre's quality 1 needs no search; otherwise 50 exact evaluations).
    pub fn sightings(&self, plot: [usize; 2]) -> &[Sighting] {
        let plots = PlotGrid::new(
            self.scenario.terrain.size_m,
            self.scenario.detection.plot_size_m,
        );
        let j = plots.index(plot);
        self.sightings[j].get_or_init(|| {
            let centre = Sighting {
                offset_m: Vector2::zeros(),
                height_m: self.detection_heights_m()[j],
                quality: self.best_qualities()[j],
            };
            if centre.quality >= 1.0 {
                return vec![centre];
            }
            let flyable = self.scenario.flight.band().shrunk(BAND_MARGIN_M);
            let side_m = plots.plot_size_m();
            let c = plots.centre_m(plot);
            let mut found = Vec::new();
            for a in 0..SIGHTING_STEPS {
                for b in 0..SIGHTING_STEPS {
                    let at = |k: usize| side_m * ((k as f64 + 0.5) / SIGHTING_STEPS as f64 - 0.5);
                    let offset_m = Vector2::new(at(a), at(b));
                    let p = c + offset_m;
                    if self.area.airspace.in_keep_out(p) {
                        continue;
                    }
                    let ground = self.terrain.elevation_m(p.x, p.y);
                    for height_m in [flyable.min_m, flyable.max_m] {
                        let quality = self.detector.quality(
                            &self.terrain,
                            plot,
                            Point3::new(p.x, p.y, ground + height_m),
                        );
                        if quality > centre.quality {
                            found.push(Sighting {
                                offset_m,
                                height_m,
                                quality,
                            });
                        }
                    }
                }
            }
            found.sort_by(|x, y| y.quality.total_cmp(&x.quality));
            found.push(centre);
            found
        })
    }

    /// For every DP (row-major), whether its centre lies outside every no-fly zone's
    /// keep-out: a UAV may fly over it.
    pub fn passable_plots(&self) -> &[bool] {
        &self.plot_facts().passable
    }

    /// For every DP (row-major), the ground height at its centre.
    pub fn plot_ground_m(&self) -> &[f64] {
        &self.plot_facts().ground_m
    }

    fn plot_facts(&self) -> &PlotFacts {
        self.plot_facts.get_or_init(|| {
            let s = &self.scenario;
            let plots = PlotGrid::new(s.terrain.size_m, s.detection.plot_size_m);
            let centres: Vec<_> = plots.plots().map(|p| plots.centre_m(p)).collect();
            PlotFacts {
                passable: centres
                    .iter()
                    .map(|&c| !self.area.airspace.in_keep_out(c))
                    .collect(),
                ground_m: centres
                    .iter()
                    .map(|c| self.terrain.elevation_m(c.x, c.y))
                    .collect(),
            }
        })
    }

    fn best_detections(&self) -> &BestDetections {
        self.best_detections.get_or_init(|| {
            let s = &self.scenario;
            let band = s.flight.band();
            let flyable = band.shrunk(BAND_MARGIN_M);
            let (lo, hi, mid) = (flyable.min_m, flyable.max_m, band.mid_m());
            let mut choices: Vec<f64> = (0..HEIGHT_CHOICES)
                .map(|k| lo + (hi - lo) * k as f64 / (HEIGHT_CHOICES - 1) as f64)
                .collect();
            choices.push(mid);
            choices.sort_by(|a, b| (a - mid).abs().total_cmp(&(b - mid).abs()));
            let plots = PlotGrid::new(s.terrain.size_m, s.detection.plot_size_m);
            let terrain = &self.terrain;
            let (heights_m, qualities) = plots
                .plots()
                .map(|plot| {
                    let centre = plots.centre_m(plot);
                    let ground = terrain.elevation_m(centre.x, centre.y);
                    let mut best = (f64::NEG_INFINITY, mid);
                    for &h in &choices {
                        let uav_m = Point3::new(centre.x, centre.y, ground + h);
                        let q = self.detector.quality(terrain, plot, uav_m);
                        if q > best.0 {
                            best = (q, h);
                        }
                    }
                    (best.1, best.0)
                })
                .unzip();
            BestDetections {
                heights_m,
                qualities,
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dps_sightings_see_what_the_detector_sees_from_them_best_first_down_to_its_centre() {
        // The rule: every sighting's quality is the exact model's from its point, they come
        // best first, each before the last sees more than the centre, the last is the centre
        // at its best height, and none lies in a keep-out.
        let mut s = Scenario::default();
        s.terrain.source = "fuji:8".into();
        let m = Mission::new(s, Path::new(".")).unwrap();
        let plots = PlotGrid::new(m.scenario.terrain.size_m, m.scenario.detection.plot_size_m);
        let (mut centre_sum, mut best_sum, mut searched) = (0.0, 0.0, 0);
        for plot in plots.plots().step_by(7) {
            let j = plots.index(plot);
            let ws = m.sightings(plot);
            let centre = ws[ws.len() - 1];
            assert_eq!(centre.offset_m, Vector2::zeros());
            assert_eq!(centre.height_m, m.detection_heights_m()[j]);
            assert_eq!(centre.quality, m.best_qualities()[j]);
            for pair in ws.windows(2) {
                assert!(pair[0].quality >= pair[1].quality, "{plot:?}: {ws:?}");
            }
            for w in &ws[..ws.len() - 1] {
                assert!(w.quality > centre.quality, "{plot:?}: {w:?}");
                let p = plots.centre_m(plot) + w.offset_m;
                assert_eq!(plots.plot_at(p.x, p.y), plot);
                assert!(!m.area.airspace.in_keep_out(p));
                let z = m.terrain.elevation_m(p.x, p.y) + w.height_m;
                let q = m
                    .detector
                    .quality(&m.terrain, plot, Point3::new(p.x, p.y, z));
                assert_eq!(q, w.quality, "{plot:?}: {w:?}");
            }
            searched += usize::from(centre.quality < 1.0);
            centre_sum += centre.quality;
            best_sum += ws[0].quality;
        }
        assert!(searched > 10, "{searched} DPs searched");
        assert!(
            best_sum > centre_sum + 1.0,
            "{best_sum} against {centre_sum}"
        );
    }
}
