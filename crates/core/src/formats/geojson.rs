//! GeoJSON (RFC 7946) polygons: read from any GeoJSON object (a geometry, a feature or a
//! feature collection, polygons and multipolygons with their holes) with the `geojson` crate,
//! and written as a feature collection (what the app saves a drawn area or zone as).

use crate::formats::{LonLatPolygon, polygons_of};

/// Every polygon in a GeoJSON text.
pub fn read_polygons(text: &str) -> Result<Vec<LonLatPolygon>, String> {
    let gj: ::geojson::GeoJson = text
        .parse()
        .map_err(|e: ::geojson::Error| format!("not GeoJSON: {e}"))?;
    let collection = geo::GeometryCollection::<f64>::try_from(&gj)
        .map_err(|e| format!("unreadable GeoJSON geometry: {e}"))?;
    Ok(polygons_of(collection))
}

/// The polygons as a GeoJSON feature collection, one feature each, named.
pub fn write_polygons(polygons: &[LonLatPolygon], name: &str) -> String {
    let features: Vec<::geojson::Feature> = polygons
        .iter()
        .map(|p| {
            let mut f = ::geojson::Feature::from(::geojson::Geometry::from(p));
            f.set_property("name", name);
            f
        })
        .collect();
    ::geojson::FeatureCollection::from_iter(features).to_string()
}

#[cfg(test)]
mod tests {
    use super::*;
    use geo::polygon;

    #[test]
    fn polygons_multipolygons_and_holes_are_read_from_features_and_collections() {
        let text = r#"{"type": "FeatureCollection", "features": [
            {"type": "Feature", "properties": {}, "geometry": {"type": "Polygon", "coordinates":
              [[[138.70, 35.30], [138.72, 35.30], [138.72, 35.32], [138.70, 35.30]],
               [[138.71, 35.305], [138.715, 35.305], [138.715, 35.31], [138.71, 35.305]]]}},
            {"type": "Feature", "properties": {}, "geometry": {"type": "MultiPolygon",
              "coordinates": [[[[1, 1], [2, 1], [2, 2], [1, 1]]], [[[3, 3], [4, 3], [4, 4], [3, 3]]]]}},
            {"type": "Feature", "properties": {}, "geometry": {"type": "Point", "coordinates": [0, 0]}}
        ]}"#;
        let polygons = read_polygons(text).unwrap();
        assert_eq!(polygons.len(), 3);
        assert_eq!(polygons[0].interiors().len(), 1);
        assert_eq!(polygons[0].exterior().0[1].x, 138.72);
        assert_eq!(polygons[2].exterior().0[0].y, 3.0);
        assert!(read_polygons("{ nope").unwrap_err().contains("not GeoJSON"));
    }

    #[test]
    fn what_is_written_reads_back() {
        let p: LonLatPolygon =
            polygon![(x: 138.7, y: 35.3), (x: 138.71, y: 35.3), (x: 138.71, y: 35.31)];
        let text = write_polygons(std::slice::from_ref(&p), "area");
        assert_eq!(read_polygons(&text).unwrap(), vec![p]);
    }
}
