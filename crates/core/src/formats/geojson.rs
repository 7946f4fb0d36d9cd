//! GeoJSON (RFC 7946) polygons: read from any GeoJSON object (a geometry, a feature or a
//! feature collection, polygons and multipolygons with their holes) with the `geojson` crate,
//! and written as a feature collection (what the app saves a drawn area or zone as).

use crate::formats::LonLatPolygon;

/// Every polygon in a GeoJSON text. The geometry is parsed by the `geojson` crate and turned
/// into polygons here: its own conversion indexes a position's second number without looking
/// (`[[[[1, 1], [3]]]]` panicked; found by `scripts/fuzz geojson`), so a position with fewer
/// than two numbers is an error instead.
pub fn read_polygons(text: &str) -> Result<Vec<LonLatPolygon>, String> {
    let gj: ::geojson::GeoJson = text
        .parse()
        .map_err(|e: ::geojson::Error| format!("not GeoJSON: {e}"))?;
    let mut out = Vec::new();
    match gj {
        ::geojson::GeoJson::Geometry(g) => polygons_in(&g, &mut out)?,
        ::geojson::GeoJson::Feature(f) => {
            if let Some(g) = &f.geometry {
                polygons_in(g, &mut out)?;
            }
        }
        ::geojson::GeoJson::FeatureCollection(fc) => {
            for f in &fc.features {
                if let Some(g) = &f.geometry {
                    polygons_in(g, &mut out)?;
                }
            }
        }
    }
    Ok(out)
}

/// The polygons and multipolygons of a geometry (in collections too); points and lines are
/// not areas and are passed over.
fn polygons_in(g: &::geojson::Geometry, out: &mut Vec<LonLatPolygon>) -> Result<(), String> {
    use ::geojson::GeometryValue as V;
    let ring = |positions: &[::geojson::Position]| -> Result<geo::LineString<f64>, String> {
        positions
            .iter()
            .map(|p| match p.as_slice() {
                [x, y, ..] => Ok(geo::coord! { x: *x, y: *y }),
                other => Err(format!(
                    "a position has {} number(s); it needs a longitude and a latitude",
                    other.len()
                )),
            })
            .collect::<Result<Vec<_>, _>>()
            .map(geo::LineString::new)
    };
    let polygon = |rings: &[Vec<::geojson::Position>]| -> Result<Option<LonLatPolygon>, String> {
        let Some((outer, holes)) = rings.split_first() else {
            return Ok(None);
        };
        let holes = holes
            .iter()
            .map(|h| ring(h))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Some(geo::Polygon::new(ring(outer)?, holes)))
    };
    match &g.value {
        V::Polygon { coordinates } => out.extend(polygon(coordinates)?),
        V::MultiPolygon { coordinates } => {
            for p in coordinates {
                out.extend(polygon(p)?);
            }
        }
        V::GeometryCollection { geometries } => {
            for g in geometries {
                polygons_in(g, out)?;
            }
        }
        _ => {}
    }
    Ok(())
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
    fn issue_fuzz_geojson_a_position_with_one_number_is_an_error_not_a_panic() {
        // scripts/fuzz geojson's first find: the geojson crate's own conversion indexed the
        // second number of `[3]`.
        let text = r#"{"type": "MultiPolygon", "coordinates": [[[[1, 1, 3.1], [3]]]]}"#;
        assert!(read_polygons(text).unwrap_err().contains("1 number"));
    }

    #[test]
    fn what_is_written_reads_back() {
        let p: LonLatPolygon =
            polygon![(x: 138.7, y: 35.3), (x: 138.71, y: 35.3), (x: 138.71, y: 35.31)];
        let text = write_polygons(std::slice::from_ref(&p), "area");
        assert_eq!(read_polygons(&text).unwrap(), vec![p]);
    }
}
