//! KML: polygons read (every `Polygon` of a document, in folders and multi-geometries too,
//! holes included) with the `kml` crate; a mission written for Google Earth and GIS tools: the
//! survey area, the no-fly zones and each UAV's track at absolute altitude.

use crate::formats::LonLatPolygon;
use std::fmt::Write as _;

/// Every polygon in a KML text.
pub fn read_polygons(text: &str) -> Result<Vec<LonLatPolygon>, String> {
    check_well_formed(text)?;
    let document: ::kml::Kml<f64> = text.parse().map_err(|e| format!("not KML: {e}"))?;
    let collection = geo::GeometryCollection::<f64>::try_from(document)
        .map_err(|e| format!("unreadable KML geometry: {e}"))?;
    Ok(polygons_of(collection))
}

/// Refuses XML that is not well formed (a parse error, an element left open, a closing tag
/// without its opening one) before the `kml` crate sees it: on a document cut short its
/// parser never returns (found by the test that feeds it `<kml><Document><Placemark>`).
fn check_well_formed(text: &str) -> Result<(), String> {
    use quick_xml::events::Event;
    const MAX_DEPTH: usize = 256;
    let mut reader = quick_xml::Reader::from_str(text);
    let mut depth = 0usize;
    loop {
        let position = reader.buffer_position();
        match reader.read_event() {
            Ok(Event::Start(_)) => {
                depth += 1;
                if depth > MAX_DEPTH {
                    return Err(format!("not KML: elements nested deeper than {MAX_DEPTH}"));
                }
            }
            Ok(Event::End(_)) => depth = depth.saturating_sub(1),
            Ok(Event::Eof) if depth == 0 => return Ok(()),
            Ok(Event::Eof) => {
                return Err(format!(
                    "not KML: the document ends with {depth} element(s) left open"
                ));
            }
            Ok(_) => {}
            Err(e) => return Err(format!("not KML: {e} (at byte {position})")),
        }
    }
}

/// The polygons of the geometry collection a KML document converts to (polygons and multipolygons, nested collections
/// too); other geometries (points, lines) are not areas and are passed over.
fn polygons_of(collection: geo::GeometryCollection<f64>) -> Vec<LonLatPolygon> {
    fn walk(g: geo::Geometry<f64>, out: &mut Vec<LonLatPolygon>) {
        match g {
            geo::Geometry::Polygon(p) => out.push(p),
            geo::Geometry::MultiPolygon(mp) => out.extend(mp.0),
            geo::Geometry::GeometryCollection(gc) => gc.0.into_iter().for_each(|g| walk(g, out)),
            geo::Geometry::Rect(r) => out.push(r.to_polygon()),
            _ => {}
        }
    }
    let mut out = Vec::new();
    collection.0.into_iter().for_each(|g| walk(g, &mut out));
    out
}

/// One UAV's track: longitude, latitude and altitude above the DEM's datum, metres.
pub struct KmlTrack {
    pub uav: usize,
    pub points: Vec<[f64; 3]>,
}

/// The mission as KML: the area (green outline), the no-fly zones (red, filled) and one
/// absolute-altitude line per UAV.
pub fn write_mission(
    area: &[LonLatPolygon],
    no_fly: &[LonLatPolygon],
    tracks: &[KmlTrack],
) -> String {
    const COLOURS: [&str; 8] = [
        "ff3c14dc", "ff00a5ff", "ff32cd32", "ffff901e", "ffd355ba", "ff00d7ff", "ffd0e040",
        "ff8b008b",
    ];
    let mut s = String::from(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<kml xmlns=\"http://www.opengis.net/kml/2.2\">\n<Document>\n  <name>terrasweep mission</name>\n",
    );
    s.push_str("  <Style id=\"area\"><LineStyle><color>ff00ff00</color><width>2</width></LineStyle><PolyStyle><fill>0</fill></PolyStyle></Style>\n");
    s.push_str("  <Style id=\"nofly\"><LineStyle><color>ff0000ff</color><width>2</width></LineStyle><PolyStyle><color>600000ff</color></PolyStyle></Style>\n");
    for t in tracks {
        let _ = writeln!(
            s,
            "  <Style id=\"uav{}\"><LineStyle><color>{}</color><width>3</width></LineStyle></Style>",
            t.uav,
            COLOURS[t.uav % COLOURS.len()]
        );
    }
    for (k, p) in area.iter().enumerate() {
        polygon_placemark(&mut s, &format!("Survey area {k}"), "area", p);
    }
    for (k, p) in no_fly.iter().enumerate() {
        polygon_placemark(&mut s, &format!("No-fly zone {k}"), "nofly", p);
    }
    for t in tracks {
        let _ = write!(
            s,
            "  <Placemark>\n    <name>UAV {uav}</name>\n    <styleUrl>#uav{uav}</styleUrl>\n    <LineString>\n      <altitudeMode>absolute</altitudeMode>\n      <coordinates>\n",
            uav = t.uav
        );
        for [lon, lat, alt] in &t.points {
            let _ = writeln!(s, "        {lon:.8},{lat:.8},{alt:.2}");
        }
        s.push_str("      </coordinates>\n    </LineString>\n  </Placemark>\n");
    }
    s.push_str("</Document>\n</kml>\n");
    s
}

/// A photo's footprint on the ground: its UAV and the image's corners (longitude, latitude,
/// altitude of the ground there).
pub struct KmlFootprint {
    pub uav: usize,
    pub corners: [[f64; 3]; 4],
}

/// A mapping survey as KML: the area and zones, each UAV's flight lines at absolute altitude
/// (one line per flight), and every photo's footprint on the ground (a folder per UAV).
pub fn write_survey(
    area: &[LonLatPolygon],
    no_fly: &[LonLatPolygon],
    tracks: &[KmlTrack],
    footprints: &[KmlFootprint],
) -> String {
    let mission = write_mission(area, no_fly, tracks);
    let Some(end) = mission.rfind("</Document>") else {
        return mission;
    };
    let mut s = mission[..end].to_string();
    s.push_str("  <Style id=\"footprint\"><LineStyle><color>a0ffffff</color><width>1</width></LineStyle><PolyStyle><color>2000ffff</color></PolyStyle></Style>\n");
    let mut uavs: Vec<usize> = footprints.iter().map(|f| f.uav).collect();
    uavs.sort_unstable();
    uavs.dedup();
    for uav in uavs {
        let _ = writeln!(s, "  <Folder>\n    <name>UAV {uav} footprints</name>");
        for (k, f) in footprints.iter().filter(|f| f.uav == uav).enumerate() {
            let _ = write!(
                s,
                "    <Placemark><name>photo {k}</name><styleUrl>#footprint</styleUrl><Polygon><altitudeMode>absolute</altitudeMode><outerBoundaryIs><LinearRing><coordinates>"
            );
            for c in f.corners.iter().chain(std::iter::once(&f.corners[0])) {
                let _ = write!(s, "{:.8},{:.8},{:.2} ", c[0], c[1], c[2]);
            }
            s.push_str("</coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark>\n");
        }
        s.push_str("  </Folder>\n");
    }
    s.push_str("</Document>\n</kml>\n");
    s
}

fn polygon_placemark(s: &mut String, name: &str, style: &str, p: &LonLatPolygon) {
    let ring = |s: &mut String, tag: &str, ring: &geo::LineString<f64>| {
        let _ = write!(s, "      <{tag}><LinearRing><coordinates>");
        for c in ring.coords() {
            let _ = write!(s, "{:.8},{:.8} ", c.x, c.y);
        }
        let _ = writeln!(s, "</coordinates></LinearRing></{tag}>");
    };
    let _ = writeln!(
        s,
        "  <Placemark>\n    <name>{name}</name>\n    <styleUrl>#{style}</styleUrl>\n    <Polygon>\n      <tessellate>1</tessellate>"
    );
    ring(s, "outerBoundaryIs", p.exterior());
    for hole in p.interiors() {
        ring(s, "innerBoundaryIs", hole);
    }
    s.push_str("    </Polygon>\n  </Placemark>\n");
}

#[cfg(test)]
mod tests {
    use super::*;
    use geo::polygon;

    #[test]
    fn polygons_in_folders_and_multigeometries_are_read_with_their_holes() {
        let text = r#"<?xml version="1.0" encoding="UTF-8"?>
<kml xmlns="http://www.opengis.net/kml/2.2"><Document><Folder>
  <Placemark><name>field</name><Polygon><outerBoundaryIs><LinearRing><coordinates>
    138.70,35.30,0 138.72,35.30,0 138.72,35.32,0 138.70,35.30,0
  </coordinates></LinearRing></outerBoundaryIs><innerBoundaryIs><LinearRing><coordinates>
    138.71,35.305 138.715,35.305 138.715,35.31 138.71,35.305
  </coordinates></LinearRing></innerBoundaryIs></Polygon></Placemark>
  <Placemark><MultiGeometry><Point><coordinates>1,1</coordinates></Point>
    <Polygon><outerBoundaryIs><LinearRing><coordinates>1,1 2,1 2,2 1,1</coordinates></LinearRing></outerBoundaryIs></Polygon>
  </MultiGeometry></Placemark>
</Folder></Document></kml>"#;
        let polygons = read_polygons(text).unwrap();
        assert_eq!(polygons.len(), 2);
        assert_eq!(polygons[0].interiors().len(), 1);
        assert_eq!(polygons[0].exterior().0[2].y, 35.32);
        assert_eq!(polygons[1].exterior().0[1].x, 2.0);
        assert!(
            read_polygons("<kml><Document><Placemark><Polygon>")
                .unwrap_err()
                .contains("left open")
        );
        assert!(read_polygons("<kml></Document>").is_err());
        assert!(read_polygons("<kml><Placemark><Polygon><outerBoundaryIs><LinearRing><coordinates>a,b c,d</coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark></kml>").is_err());
    }

    #[test]
    fn a_written_mission_reads_back_its_area_and_zones() {
        let area: LonLatPolygon =
            polygon![(x: 138.7, y: 35.3), (x: 138.71, y: 35.3), (x: 138.71, y: 35.31)];
        let zone: LonLatPolygon =
            polygon![(x: 138.702, y: 35.301), (x: 138.703, y: 35.301), (x: 138.703, y: 35.302)];
        let text = write_mission(
            std::slice::from_ref(&area),
            std::slice::from_ref(&zone),
            &[KmlTrack {
                uav: 1,
                points: vec![[138.7, 35.3, 900.0], [138.705, 35.305, 910.0]],
            }],
        );
        let back = read_polygons(&text).unwrap();
        assert_eq!(back.len(), 2);
        let close = |a: &LonLatPolygon, b: &LonLatPolygon| {
            a.exterior()
                .0
                .iter()
                .zip(&b.exterior().0)
                .all(|(p, q)| (p.x - q.x).abs() < 1e-7 && (p.y - q.y).abs() < 1e-7)
        };
        assert!(close(&back[0], &area) && close(&back[1], &zone));
        assert!(text.contains("138.70500000,35.30500000,910.00"));
    }
}
