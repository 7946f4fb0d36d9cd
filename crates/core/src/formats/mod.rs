//! The file formats operators bring polygons in and take plans out in: KML, GeoJSON,
//! QGroundControl's `.plan`, DJI's WPML `.kmz` and a survey's photos CSV, each a module
//! holding its reader and its writer. Everything here
//! is longitude and latitude (WGS84 degrees, x = longitude, y = latitude); the local frame is
//! reached through `terrain::Georef` by the layers above.
//!
//! The parsing is the `kml` and `geojson` crates' and `serde_json`'s; the polygons are
//! `geo`'s types, which the area layer validates and tests points against.

pub mod geojson;
pub mod kml;
pub mod photos_csv;
pub mod qgc_plan;
pub mod wpml;

use std::path::{Path, PathBuf};

/// A polygon in longitude and latitude (degrees, WGS84), holes included.
pub type LonLatPolygon = geo::Polygon<f64>;

/// Which polygons of a file are wanted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PolygonRole {
    /// The survey area: every polygon of a KML or GeoJSON file; a `.plan`'s survey polygons,
    /// or its geofence inclusion polygons when it has no survey.
    Area,
    /// Zones not to enter: every polygon of a KML or GeoJSON file; a `.plan`'s geofence
    /// exclusion polygons and circles.
    NoFly,
}

impl PolygonRole {
    pub fn noun(self) -> &'static str {
        match self {
            PolygonRole::Area => "survey area",
            PolygonRole::NoFly => "no-fly zone",
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum FormatError {
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Invalid { path: PathBuf, message: String },
}

/// The format a polygon file is in, from its extension, else from its first bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Format {
    Kml,
    GeoJson,
    QgcPlan,
}

fn format_of(path: &Path, text: &str) -> Format {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    match ext.as_deref() {
        Some("kml") => Format::Kml,
        Some("plan") => Format::QgcPlan,
        Some("geojson" | "json") => Format::GeoJson,
        _ if text.trim_start().starts_with('<') => Format::Kml,
        _ if text.contains("\"fileType\"") && text.contains("\"Plan\"") => Format::QgcPlan,
        _ => Format::GeoJson,
    }
}

/// The polygons of `role` in a KML, GeoJSON or `.plan` file. A file that cannot be parsed, or
/// holds no polygon of the role, is an error naming it. Coordinates are checked to be
/// longitudes and latitudes; the shape itself (ring closure, self-intersection, size) is the
/// area layer's to judge, in metres.
pub fn read_polygons(path: &Path, role: PolygonRole) -> Result<Vec<LonLatPolygon>, FormatError> {
    let text = crate::io::read_text(path).map_err(|source| FormatError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    polygons_from_text(path, &text, role).map_err(|message| FormatError::Invalid {
        path: path.to_path_buf(),
        message,
    })
}

/// [`read_polygons`] on a file's text (`path` only names its format): what the fuzzers feed.
pub fn polygons_from_text(
    path: &Path,
    text: &str,
    role: PolygonRole,
) -> Result<Vec<LonLatPolygon>, String> {
    let polygons = match format_of(path, text) {
        Format::Kml => kml::read_polygons(text),
        Format::GeoJson => geojson::read_polygons(text),
        Format::QgcPlan => qgc_plan::read_polygons(text, role),
    }?;
    if polygons.is_empty() {
        return Err(format!("holds no polygon for a {}", role.noun()));
    }
    for (k, polygon) in polygons.iter().enumerate() {
        check_lonlat(polygon).map_err(|m| format!("polygon {k}: {m}"))?;
    }
    Ok(polygons)
}

/// Every vertex a finite longitude in [-180, 180] and latitude in [-90, 90].
fn check_lonlat(polygon: &LonLatPolygon) -> Result<(), String> {
    use geo::CoordsIter;
    for c in polygon.coords_iter() {
        if !(c.x.is_finite() && c.y.is_finite() && c.x.abs() <= 180.0 && c.y.abs() <= 90.0) {
            return Err(format!(
                "({}, {}) is not a longitude and latitude in degrees",
                c.x, c.y
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_format_is_the_extension_else_the_first_bytes() {
        assert_eq!(format_of(Path::new("a.KML"), "{"), Format::Kml);
        assert_eq!(format_of(Path::new("a.plan"), "<"), Format::QgcPlan);
        assert_eq!(format_of(Path::new("a.json"), ""), Format::GeoJson);
        assert_eq!(format_of(Path::new("a"), "  <?xml"), Format::Kml);
        assert_eq!(
            format_of(Path::new("a"), r#"{"fileType": "Plan"}"#),
            Format::QgcPlan
        );
        assert_eq!(format_of(Path::new("a"), "{}"), Format::GeoJson);
    }

    #[test]
    fn a_file_without_a_polygon_or_with_a_bad_coordinate_is_an_error_naming_it() {
        let dir = std::env::temp_dir().join(format!("ts-formats-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let point = dir.join("point.geojson");
        std::fs::write(&point, r#"{"type": "Point", "coordinates": [138.7, 35.3]}"#).unwrap();
        let err = read_polygons(&point, PolygonRole::Area)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("point.geojson") && err.contains("no polygon"),
            "{err}"
        );
        let far = dir.join("far.geojson");
        std::fs::write(
            &far,
            r#"{"type": "Polygon", "coordinates": [[[0, 0], [500, 0], [0, 1], [0, 0]]]}"#,
        )
        .unwrap();
        let err = read_polygons(&far, PolygonRole::NoFly)
            .unwrap_err()
            .to_string();
        assert!(err.contains("far.geojson") && err.contains("500"), "{err}");
        let missing = read_polygons(&dir.join("none.kml"), PolygonRole::Area).unwrap_err();
        assert!(missing.to_string().contains("none.kml"), "{missing}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
