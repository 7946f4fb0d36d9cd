//! What the kml and geojson fuzz targets share: any bytes as a polygon file (an operator's
//! survey area or no-fly zones) give an error or polygons, never a panic or a hang; polygons
//! that read are placed on a task space about their first vertex, validated in metres, tested
//! against DP centres and, as no-fly zones, flown round: none of it may panic either.

use std::path::{Path, PathBuf};
use terrasweep_core::area::{SourcedPolygon, SurveyArea};
use terrasweep_core::formats::{PolygonRole, polygons_from_text};
use terrasweep_core::geometry::Point2;
use terrasweep_core::terrain::Georef;
use terrasweep_core::terrain::crs::Crs;

/// Feeds `data` to the polygon readers as the file `name` (its extension picks the format;
/// none: sniffed), then places, validates and flies round what they read.
pub fn polygons(name: &str, data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    for role in [PolygonRole::Area, PolygonRole::NoFly] {
        let Ok(polygons) = polygons_from_text(Path::new(name), text, role) else {
            continue;
        };
        let Some(first) = polygons.first().and_then(|p| p.exterior().0.first()) else {
            continue;
        };
        if first.y.abs() > 85.0 {
            continue;
        }
        let georef = Georef::new(Crs::wgs84(), Point2::new(first.x, first.y), 20_000.0);
        let sourced: Vec<SourcedPolygon> = polygons
            .into_iter()
            .map(|lonlat| SourcedPolygon { file: PathBuf::from("input"), lonlat })
            .collect();
        let (area, zones) = match role {
            PolygonRole::Area => (sourced, Vec::new()),
            PolygonRole::NoFly => (Vec::new(), sourced),
        };
        if let Ok(survey) = SurveyArea::new(area, zones, &georef, 20_000.0, 100.0, 20.0) {
            for k in 0..20 {
                let p = Point2::new(500.0 + 1000.0 * k as f64, 10_000.0);
                let _ = survey.surveys(p);
                let _ = survey.airspace.path(p, Point2::new(19_500.0 - 1000.0 * k as f64, 9_000.0));
            }
        }
    }
}
