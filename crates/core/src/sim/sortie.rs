//! Takeoff sites and battery sorties (beyond the paper; `[fleet] takeoff`, `swap_s`,
//! `battery_reserve`).
//!
//! With takeoff sites each UAV starts on the ground at its pad, climbs vertically to mid-band
//! and surveys. Whenever its battery falls to what it needs to get home and land, plus one
//! more step at full speed, plus the reserve, it flies home (round the no-fly zones, at a
//! height of its own in the band), lands, has its battery swapped in `swap_s`, climbs again
//! and flies on: the pilot takes it back to where it left off. Once coverage reaches M_th every UAV flies home, and
//! the mission is complete when the last one has landed: completion time counts from the
//! takeoff and the return is part of it. While a UAV climbs, returns, lands or waits for its
//! battery, the autopilot flies it and its pilot's actions are not used; it detects only while
//! surveying.
//!
//! Pads: a site given once serves every UAV, their pads in a row eastwards from it, the
//! safety distance apart, so UAVs coming home together keep their distance.

use crate::area::Airspace;
use crate::geometry::{Point2, Point3, Vector3};
use crate::scenario::FlightBand;
use crate::sim::energy::EnergyModel;

/// What a UAV is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Phase {
    /// Climbing from its pad to mid-band.
    Climbing,
    /// Flying the pilot's actions (the only phase without takeoff sites).
    Surveying,
    /// Flying home at mid-band.
    Returning,
    /// Coming down onto its pad.
    Landing,
    /// On its pad while its battery is swapped, until this step.
    Swapping { until_step: u64 },
    /// Home with the mission done.
    Landed,
}

impl Phase {
    /// Whether the pilot flies it (and it detects).
    pub fn surveys(self) -> bool {
        self == Phase::Surveying
    }

    /// Whether it stands on its pad.
    pub fn grounded(self) -> bool {
        matches!(self, Phase::Swapping { .. } | Phase::Landed)
    }

    pub fn label(self) -> &'static str {
        match self {
            Phase::Climbing => "climbing",
            Phase::Surveying => "surveying",
            Phase::Returning => "returning",
            Phase::Landing => "landing",
            Phase::Swapping { .. } => "battery swap",
            Phase::Landed => "landed",
        }
    }
}

/// Each UAV's pad, one per UAV, from the sites the scenario gives (local metres).
pub fn pads(sites_m: &[Point2], uavs: usize, spacing_m: f64) -> Vec<Point2> {
    match sites_m {
        [] => Vec::new(),
        [one] => (0..uavs)
            .map(|i| one + crate::geometry::Vector2::new(i as f64 * spacing_m, 0.0))
            .collect(),
        many => many.to_vec(),
    }
}

/// The time the battery swaps add to a share of `flying_j` joules of flight, as the planners
/// count it before take-off (the lawnmower's and the mapping survey's fleet splits): each
/// battery holds its usable energy less the way out and home (`away_j` each way; the
/// lawnmower, SPEC 12's reference, counts 0), and every swap beyond the first battery costs
/// the way from the share to the pad and back (`away_s` each way), the landing and the climb
/// from mid-band, and the swap itself.
pub fn swaps_overhead_s(
    scenario: &crate::scenario::Scenario,
    flying_j: f64,
    away_s: f64,
    away_j: f64,
) -> f64 {
    let usable_j = scenario.energy.battery_j * (1.0 - scenario.fleet.battery_reserve);
    // A battery that cannot fly the way there and back: one sortie per tenth of a battery.
    let per_sortie_j = (usable_j - 2.0 * away_j).max(0.1 * usable_j);
    let swaps = (flying_j / per_sortie_j).floor();
    let f = &scenario.flight;
    let up_down_s = 2.0 * f.band().mid_m() / f.max_speed_vertical_mps;
    swaps * (2.0 * away_s + up_down_s + scenario.fleet.swap_s)
}

/// The flight band, the horizontal and vertical speed limits and the step, for the autopilot.
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    pub band: FlightBand,
    pub horizontal_mps: f64,
    pub vertical_mps: f64,
    pub step_s: f64,
}

/// A UAV's way home: its pad, round the no-fly zones' keep-outs.
#[derive(Debug, Clone, Copy)]
pub struct Home<'a> {
    pub pad: Point2,
    pub airspace: &'a Airspace,
}

impl Home<'_> {
    /// Energy to fly from `p` (`height_agl_m` above the ground) home round the keep-outs at
    /// full horizontal speed and land at full vertical speed, joules: each leg at full speed on
    /// its larger component, the other in proportion (as the autopilot flies it), then the
    /// descent, and a tenth more for the climbs the terrain asks of the way (the reserve is for
    /// the rest).
    pub fn energy_j(
        &self,
        energy: &EnergyModel,
        limits: Limits,
        p: Point3,
        height_agl_m: f64,
    ) -> f64 {
        let way_j = self.airspace.along_path(p.xy(), self.pad, |a, b| {
            let d = b - a;
            let time_s = d.abs().max() / limits.horizontal_mps;
            if time_s <= 0.0 {
                return 0.0;
            }
            let v = Vector3::new(d.x / time_s, d.y / time_s, 0.0);
            energy.step_energy_j(v, Vector3::zeros(), 1.0) * time_s
        });
        let descent = Vector3::new(0.0, 0.0, -limits.vertical_mps);
        let descent_j = energy.step_energy_j(descent, Vector3::zeros(), 1.0)
            * height_agl_m.max(0.0)
            / limits.vertical_mps;
        1.1 * (way_j + descent_j)
    }

    /// The one more step at full speed a return keeps in hand, joules.
    pub fn step_kept_j(energy: &EnergyModel, limits: Limits) -> f64 {
        let full_speed = Vector3::new(limits.horizontal_mps, 0.0, limits.vertical_mps);
        energy.step_energy_j(full_speed, Vector3::zeros(), limits.step_s)
    }

    /// Whether a UAV at `p` with `spare_j` above its reserve must head home now: what it has
    /// left, less one more step at full speed, is what it needs to get there and land. The
    /// straight way bounds the way round the zones from below, so the paths are only searched
    /// once even three times the straight way's energy is within reach of the battery.
    pub fn is_due(
        &self,
        energy: &EnergyModel,
        limits: Limits,
        p: Point3,
        height_agl_m: f64,
        spare_j: f64,
    ) -> bool {
        let spare_j = spare_j - Home::step_kept_j(energy, limits);
        let straight = Home {
            pad: self.pad,
            airspace: &Airspace::default(),
        };
        spare_j <= 3.0 * straight.energy_j(energy, limits, p, height_agl_m)
            && spare_j <= self.energy_j(energy, limits, p, height_agl_m)
    }
}

/// The height above ground UAV `uav` flies home at: the band cut into layers two collision
/// distances deep, one per UAV in turn, so UAVs coming home together pass above each other.
pub fn return_height_m(band: FlightBand, collision_distance_m: f64, uav: usize) -> f64 {
    let usable = band.shrunk(1.0);
    let depth_m = (2.0 * collision_distance_m).max(1.0);
    let layers = ((usable.max_m - usable.min_m) / depth_m).floor().max(1.0) as usize;
    usable.min_m + ((uav % layers) as f64 + 0.5) * depth_m.min(usable.max_m - usable.min_m)
}

/// The autopilot's next position for a UAV that climbs, returns or lands (`ground_at` gives
/// the ground's elevation), and its next phase. `None` for the phases it does not fly.
pub fn autopilot_step(
    phase: Phase,
    p: Point3,
    pad: Point2,
    return_agl_m: f64,
    limits: Limits,
    airspace: &Airspace,
    ground_at: impl Fn(Point2) -> f64,
) -> Option<(Point3, Phase)> {
    let band = limits.band;
    let climb_m = limits.vertical_mps * limits.step_s;
    let reach_m = limits.horizontal_mps * limits.step_s;
    match phase {
        Phase::Climbing => {
            let target = ground_at(p.xy()) + band.mid_m();
            let z = (p.z + climb_m).min(target);
            let next = if z >= target - 1e-9 {
                Phase::Surveying
            } else {
                Phase::Climbing
            };
            Some((Point3::new(p.x, p.y, z), next))
        }
        Phase::Returning => {
            let to = airspace.next_point(p.xy(), pad) - p.xy();
            let step = to * (reach_m / to.abs().max()).min(1.0);
            let xy = if to.abs().max() > 0.0 {
                p.xy() + step
            } else {
                p.xy()
            };
            // Its own height over the ground there, within the vertical limit and the band.
            let ground = ground_at(xy);
            let (lo, hi) = band.over(ground);
            let z = (ground + return_agl_m)
                .clamp(p.z - climb_m, p.z + climb_m)
                .clamp(lo, hi);
            let home = (xy - pad).norm() < 1e-6;
            Some((
                Point3::new(xy.x, xy.y, z),
                if home {
                    Phase::Landing
                } else {
                    Phase::Returning
                },
            ))
        }
        Phase::Landing => {
            let ground = ground_at(p.xy());
            let z = (p.z - climb_m).max(ground);
            // On the ground: the caller decides between a swap and the end.
            let next = if z <= ground + 1e-9 {
                Phase::Landed
            } else {
                Phase::Landing
            };
            Some((Point3::new(p.x, p.y, z), next))
        }
        Phase::Surveying | Phase::Swapping { .. } | Phase::Landed => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Vector2;

    const LIMITS: Limits = Limits {
        band: BAND,
        horizontal_mps: 10.0,
        vertical_mps: 5.0,
        step_s: 1.0,
    };
    const BAND: FlightBand = FlightBand {
        min_m: 50.0,
        max_m: 100.0,
    };

    #[test]
    fn a_uav_climbs_to_mid_band_flies_home_in_band_and_lands_on_its_pad() {
        let flat = |_: Point2| 100.0;
        let airspace = Airspace::default();
        let pad = Point2::new(0.0, 0.0);
        let (mut p, mut phase) = (Point3::new(0.0, 0.0, 100.0), Phase::Climbing);
        let mut steps = 0;
        while phase == Phase::Climbing {
            (p, phase) = autopilot_step(phase, p, pad, 75.0, LIMITS, &airspace, flat).unwrap();
            steps += 1;
        }
        assert_eq!((steps, phase, p.z), (15, Phase::Surveying, 175.0));
        p = Point3::new(95.0, 30.0, 175.0);
        phase = Phase::Returning;
        steps = 0;
        while phase == Phase::Returning {
            (p, phase) = autopilot_step(phase, p, pad, 75.0, LIMITS, &airspace, flat).unwrap();
            assert!(BAND.contains(p.z - 100.0));
            steps += 1;
        }
        assert_eq!((steps, p.xy()), (10, pad));
        while phase == Phase::Landing {
            (p, phase) = autopilot_step(phase, p, pad, 75.0, LIMITS, &airspace, flat).unwrap();
        }
        assert_eq!((phase, p.z), (Phase::Landed, 100.0));
    }

    #[test]
    fn the_way_home_costs_more_round_a_zone_and_from_further() {
        let e = EnergyModel::new(&Default::default(), &Default::default());
        let open = Airspace::default();
        let p = Point3::new(1000.0, 0.0, 75.0);
        let home = Home {
            pad: Point2::origin(),
            airspace: &open,
        };
        let near = home.energy_j(&e, LIMITS, Point3::new(100.0, 0.0, 75.0), 75.0);
        let far = home.energy_j(&e, LIMITS, p, 75.0);
        // The same descent, nine more legs of 100 m.
        assert!(far > 5.0 * near && far < 10.0 * near, "{near} {far}");
        let zone = vec![
            Point2::new(400.0, -200.0),
            Point2::new(600.0, -200.0),
            Point2::new(600.0, 200.0),
            Point2::new(400.0, 200.0),
        ];
        let walled = Airspace::new(&[zone], 20.0, 2000.0);
        let round = Home {
            pad: Point2::origin(),
            airspace: &walled,
        };
        assert!(round.energy_j(&e, LIMITS, p, 75.0) > far * 1.05);
        assert_eq!(
            pads(&[Point2::new(5.0, 5.0)], 3, 15.0)[2],
            Point2::new(35.0, 5.0)
        );
        let _ = Vector2::zeros();
    }
}
