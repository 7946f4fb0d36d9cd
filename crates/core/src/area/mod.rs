//! The survey area and the no-fly zones of a mission, in the task space's local frame.
//!
//! An operator's area (a KML, GeoJSON or QGroundControl polygon in longitude and latitude,
//! holes included) decides where the task space lies: the square about the area's bounding box
//! in the east-north plane tangent at its centre, grown by the no-fly margin on every side and
//! rounded up to whole DPs. (A square rather than the box itself: the DP grid, the belief maps
//! and the observations are square; the DPs outside the area cost memory, not time, since
//! nothing is surveyed there.) Only the DPs whose centre lies inside the area and outside
//! every zone's keep-out are surveyed, and coverage is the fraction of those sensed.
//!
//! No-fly zones (same formats) are kept out of with a margin: [`airspace`] has the keep-outs,
//! the paths round them and the fence.

pub mod airspace;

use crate::formats::{self, FormatError, LonLatPolygon, PolygonRole};
use crate::geometry::Point2;
use crate::terrain::Georef;
use crate::terrain::crs::Crs;
pub use airspace::Airspace;
use geo::{Area, BoundingRect, Contains, CoordsIter, Validation};
use std::path::{Path, PathBuf};

/// The largest task space an area may make, metres (the scenario's `terrain.size_m` bound).
pub const MAX_SIDE_M: f64 = 20_000.0;
/// The smallest (the scenario's `terrain.size_m` bound).
const MIN_SIDE_M: f64 = 200.0;

#[derive(Debug, thiserror::Error)]
pub enum AreaError {
    #[error(transparent)]
    Format(#[from] FormatError),
    #[error("{path}: {message}")]
    Invalid { path: PathBuf, message: String },
}

/// A polygon with the file it came from, for messages.
#[derive(Debug, Clone, PartialEq)]
pub struct SourcedPolygon {
    pub file: PathBuf,
    pub lonlat: LonLatPolygon,
}

/// Reads the area's polygons and the zones' polygons from their files.
pub fn read(
    area_file: Option<&Path>,
    no_fly_files: &[PathBuf],
) -> Result<(Vec<SourcedPolygon>, Vec<SourcedPolygon>), AreaError> {
    let sourced = |file: &Path, role| -> Result<Vec<SourcedPolygon>, AreaError> {
        Ok(formats::read_polygons(file, role)?
            .into_iter()
            .map(|lonlat| SourcedPolygon {
                file: file.to_path_buf(),
                lonlat,
            })
            .collect())
    };
    let area = match area_file {
        Some(f) => sourced(f, PolygonRole::Area)?,
        None => Vec::new(),
    };
    let mut zones = Vec::new();
    for f in no_fly_files {
        zones.extend(sourced(f, PolygonRole::NoFly)?);
    }
    Ok((area, zones))
}

/// Where the task space of an area lies: its centre (longitude, latitude) and its side,
/// metres (see the module's documentation); `also_lonlat` (the takeoff sites) lie in it too.
pub fn locate(
    area: &[SourcedPolygon],
    also_lonlat: &[Point2],
    plot_size_m: f64,
    margin_m: f64,
) -> Result<(Point2, f64), AreaError> {
    let first = area.first().ok_or_else(|| AreaError::Invalid {
        path: PathBuf::new(),
        message: "no area polygon".into(),
    })?;
    let mut lo = Point2::new(f64::INFINITY, f64::INFINITY);
    let mut hi = -lo;
    for p in area {
        if let Some(r) = p.lonlat.bounding_rect() {
            lo = lo.inf(&Point2::new(r.min().x, r.min().y));
            hi = hi.sup(&Point2::new(r.max().x, r.max().y));
        }
    }
    let mut centre = nalgebra::center(&lo, &hi);
    let mut side_m = 0.0;
    // The box in the plane tangent at the centre, twice: the second centre is the first box's.
    for _ in 0..3 {
        let frame = Georef::new(Crs::wgs84(), centre, 0.0);
        let mut lo = Point2::new(f64::INFINITY, f64::INFINITY);
        let mut hi = -lo;
        let points = area
            .iter()
            .flat_map(|p| {
                p.lonlat
                    .exterior_coords_iter()
                    .map(|c| Point2::new(c.x, c.y))
            })
            .chain(also_lonlat.iter().copied());
        for ll in points {
            let q = frame.local_from_lonlat(ll);
            lo = lo.inf(&q);
            hi = hi.sup(&q);
        }
        centre = frame.lonlat_from_local(nalgebra::center(&lo, &hi));
        side_m = (hi - lo).max();
    }
    let grown_m = side_m + 2.0 * margin_m;
    let side = ((grown_m / plot_size_m).ceil().max(1.0)) * plot_size_m;
    if side > MAX_SIDE_M || !side.is_finite() {
        return Err(AreaError::Invalid {
            path: first.file.clone(),
            message: format!(
                "the area is {:.1} km across; an area may be at most {:.0} km across",
                side_m / 1000.0,
                MAX_SIDE_M / 1000.0
            ),
        });
    }
    let smallest = (MIN_SIDE_M / plot_size_m).ceil().max(2.0) * plot_size_m;
    Ok((centre, side.max(smallest)))
}

/// A mission's area and zones in the local frame.
#[derive(Debug, Clone)]
pub struct SurveyArea {
    /// The area's polygons (longitude, latitude) and their files; empty: the whole task space.
    pub area: Vec<SourcedPolygon>,
    pub no_fly: Vec<SourcedPolygon>,
    /// The same in local metres.
    area_local: geo::MultiPolygon<f64>,
    zones_local: Vec<geo::Polygon<f64>>,
    zone_boxes: Vec<geo::Rect<f64>>,
    pub margin_m: f64,
    pub airspace: Airspace,
}

impl SurveyArea {
    /// The whole task space, no zones.
    pub fn whole() -> SurveyArea {
        SurveyArea {
            area: Vec::new(),
            no_fly: Vec::new(),
            area_local: geo::MultiPolygon(Vec::new()),
            zones_local: Vec::new(),
            zone_boxes: Vec::new(),
            margin_m: 0.0,
            airspace: Airspace::default(),
        }
    }

    /// The area and zones over a task space of side `size_m` placed by `georef`; a polygon
    /// with fewer than three points, that crosses itself, or (for the area) covers less than
    /// one DP, is an error naming its file.
    pub fn new(
        area: Vec<SourcedPolygon>,
        no_fly: Vec<SourcedPolygon>,
        georef: &Georef,
        size_m: f64,
        plot_size_m: f64,
        margin_m: f64,
    ) -> Result<SurveyArea, AreaError> {
        let local =
            |p: &SourcedPolygon, k: usize, what: &str| -> Result<geo::Polygon<f64>, AreaError> {
                let invalid = |message: String| AreaError::Invalid {
                    path: p.file.clone(),
                    message: format!("{what} polygon {k}: {message}"),
                };
                let polygon = p.lonlat.map_coords_local(georef);
                let mut distinct: Vec<(i64, i64)> = polygon
                    .exterior()
                    .coords()
                    .map(|c| ((c.x * 1000.0) as i64, (c.y * 1000.0) as i64))
                    .collect();
                distinct.sort_unstable();
                distinct.dedup();
                if distinct.len() < 3 {
                    return Err(invalid(format!(
                        "has {} distinct points; a polygon needs at least 3",
                        distinct.len()
                    )));
                }
                polygon
                    .check_validation()
                    .map_err(|e| invalid(format!("is not a simple polygon: {e}")))?;
                Ok(polygon)
            };
        let mut area_local = Vec::new();
        for (k, p) in area.iter().enumerate() {
            let polygon = local(p, k, "area")?;
            let area_m2 = polygon.unsigned_area();
            if area_m2 < plot_size_m * plot_size_m {
                return Err(AreaError::Invalid {
                    path: p.file.clone(),
                    message: format!(
                        "area polygon {k} covers {area_m2:.0} m², less than one {plot_size_m} m DP"
                    ),
                });
            }
            area_local.push(polygon);
        }
        let mut zones_local = Vec::new();
        for (k, p) in no_fly.iter().enumerate() {
            zones_local.push(local(p, k, "no-fly")?);
        }
        let zone_vertices: Vec<Vec<Point2>> = zones_local
            .iter()
            .map(|z| {
                z.exterior()
                    .coords()
                    .map(|c| Point2::new(c.x, c.y))
                    .collect()
            })
            .collect();
        let zone_boxes = zones_local
            .iter()
            .filter_map(|z| z.bounding_rect())
            .collect();
        Ok(SurveyArea {
            area,
            no_fly,
            area_local: geo::MultiPolygon(area_local),
            zones_local,
            zone_boxes,
            margin_m,
            airspace: Airspace::new(&zone_vertices, margin_m, size_m),
        })
    }

    /// The area's polygons in longitude and latitude (none: the whole task space), as a
    /// plan's geofence or a KML carries them.
    pub fn area_lonlat(&self) -> Vec<LonLatPolygon> {
        self.area.iter().map(|p| p.lonlat.clone()).collect()
    }

    /// The no-fly zones' polygons in longitude and latitude.
    pub fn no_fly_lonlat(&self) -> Vec<LonLatPolygon> {
        self.no_fly.iter().map(|p| p.lonlat.clone()).collect()
    }

    /// Whether the area covers the whole task space (no area polygon given).
    pub fn is_whole(&self) -> bool {
        self.area.is_empty()
    }

    /// Whether a DP centred at `centre_m` is surveyed: inside the area (any, without one) and
    /// outside every keep-out.
    pub fn surveys(&self, centre_m: Point2) -> bool {
        let inside = self.is_whole()
            || self
                .area_local
                .contains(&geo::Point::new(centre_m.x, centre_m.y));
        inside && !self.airspace.in_keep_out(centre_m)
    }

    /// Whether `p` lies inside a no-fly zone itself (not its margin).
    pub fn in_no_fly_zone(&self, p: Point2) -> bool {
        let q = geo::Point::new(p.x, p.y);
        self.zones_local
            .iter()
            .zip(&self.zone_boxes)
            .any(|(z, b)| b.contains(&q) && z.contains(&q))
    }

    /// The area's polygons in local metres, holes included (empty: the whole task space).
    pub fn area_polygons_m(&self) -> &geo::MultiPolygon<f64> {
        &self.area_local
    }

    /// The area's polygons in local metres (outer rings, then holes), for drawing.
    pub fn area_rings_m(&self) -> Vec<Vec<Point2>> {
        rings_of(&self.area_local.0)
    }

    /// The zones' polygons in local metres, for drawing.
    pub fn zone_rings_m(&self) -> Vec<Vec<Point2>> {
        rings_of(&self.zones_local)
    }

    pub fn has_no_fly_zones(&self) -> bool {
        !self.zones_local.is_empty()
    }
}

fn rings_of(polygons: &[geo::Polygon<f64>]) -> Vec<Vec<Point2>> {
    polygons
        .iter()
        .flat_map(|p| std::iter::once(p.exterior()).chain(p.interiors()))
        .map(|r| r.coords().map(|c| Point2::new(c.x, c.y)).collect())
        .collect()
}

/// A longitude-latitude polygon in a task space's local metres.
trait LocalPolygon {
    fn map_coords_local(&self, georef: &Georef) -> geo::Polygon<f64>;
}

impl LocalPolygon for LonLatPolygon {
    fn map_coords_local(&self, georef: &Georef) -> geo::Polygon<f64> {
        use geo::MapCoords;
        self.map_coords(|c| {
            let q = georef.local_from_lonlat(Point2::new(c.x, c.y));
            geo::coord! { x: q.x, y: q.y }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Vector2;

    /// A polygon of local offsets (metres east and north of lon 138.7, lat 35.35).
    fn lonlat_polygon(offsets_m: &[(f64, f64)], file: &str) -> SourcedPolygon {
        let frame = Georef::new(Crs::wgs84(), Point2::new(138.7, 35.35), 0.0);
        let ring: Vec<geo::Coord<f64>> = offsets_m
            .iter()
            .map(|&(e, n)| {
                let ll = frame.lonlat_from_local(Point2::new(e, n));
                geo::coord! { x: ll.x, y: ll.y }
            })
            .collect();
        SourcedPolygon {
            file: PathBuf::from(file),
            lonlat: geo::Polygon::new(geo::LineString::new(ring), vec![]),
        }
    }

    #[test]
    fn the_task_space_is_the_areas_box_grown_by_the_margin_in_whole_dps() {
        let l = lonlat_polygon(
            &[(0.0, 0.0), (1500.0, 0.0), (1500.0, 700.0), (0.0, 700.0)],
            "l.kml",
        );
        let (centre, side) = locate(std::slice::from_ref(&l), &[], 100.0, 30.0).unwrap();
        assert_eq!(side, 1600.0);
        let frame = Georef::new(Crs::wgs84(), Point2::new(138.7, 35.35), 0.0);
        let c = frame.local_from_lonlat(centre);
        assert!((c - Point2::new(750.0, 350.0)).norm() < 0.5, "{c}");
        let huge = lonlat_polygon(&[(0.0, 0.0), (25_000.0, 0.0), (0.0, 100.0)], "huge.kml");
        let err = locate(&[huge], &[], 100.0, 0.0).unwrap_err().to_string();
        assert!(
            err.contains("huge.kml") && err.contains("at most 20 km"),
            "{err}"
        );
    }

    #[test]
    fn only_dps_inside_the_area_and_outside_the_keep_outs_are_surveyed() {
        let area = lonlat_polygon(
            &[(-500.0, -500.0), (500.0, -500.0), (-500.0, 500.0)],
            "tri.geojson",
        );
        let zone = lonlat_polygon(
            &[
                (-400.0, -400.0),
                (-300.0, -400.0),
                (-300.0, -300.0),
                (-400.0, -300.0),
            ],
            "zone.kml",
        );
        let (centre, side) = locate(std::slice::from_ref(&area), &[], 100.0, 20.0).unwrap();
        let georef = Georef::new(Crs::wgs84(), centre, side);
        let s = SurveyArea::new(vec![area], vec![zone], &georef, side, 100.0, 20.0).unwrap();
        let at = |e: f64, n: f64| {
            let frame = Georef::new(Crs::wgs84(), Point2::new(138.7, 35.35), 0.0);
            georef.local_from_lonlat(frame.lonlat_from_local(Point2::new(e, n)))
        };
        assert!(s.surveys(at(-100.0, -100.0)));
        assert!(!s.surveys(at(200.0, 200.0)), "outside the triangle");
        assert!(!s.surveys(at(-350.0, -350.0)), "in the zone");
        assert!(!s.surveys(at(-290.0, -350.0)), "in the zone's margin");
        assert!(s.in_no_fly_zone(at(-350.0, -350.0)) && !s.in_no_fly_zone(at(-290.0, -350.0)));
        assert!(
            s.airspace
                .in_keep_out(at(-290.0, -350.0) + Vector2::new(0.0, 0.0))
        );
    }

    #[test]
    fn a_polygon_that_crosses_itself_or_is_too_small_is_refused_naming_its_file() {
        let georef = Georef::new(Crs::wgs84(), Point2::new(138.7, 35.35), 2000.0);
        let bowtie = lonlat_polygon(
            &[(0.0, 0.0), (500.0, 500.0), (500.0, 0.0), (0.0, 500.0)],
            "bowtie.kml",
        );
        let err = SurveyArea::new(vec![bowtie], vec![], &georef, 2000.0, 100.0, 0.0)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("bowtie.kml") && err.contains("simple"),
            "{err}"
        );
        let tiny = lonlat_polygon(&[(0.0, 0.0), (50.0, 0.0), (0.0, 50.0)], "tiny.kml");
        let err = SurveyArea::new(vec![tiny], vec![], &georef, 2000.0, 100.0, 0.0)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("tiny.kml") && err.contains("less than one"),
            "{err}"
        );
        let line = lonlat_polygon(&[(0.0, 0.0), (500.0, 0.0), (0.0, 0.0)], "line.kml");
        let err = SurveyArea::new(vec![], vec![line], &georef, 2000.0, 100.0, 0.0)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("line.kml") && err.contains("at least 3"),
            "{err}"
        );
    }
}
