//! Datum shifts to WGS 84 as PROJ chooses them without grid files: for each common datum, its
//! EPSG Helmert transformations (`shifts.rs`, generated from PROJ's database by
//! `terrain/make-datum-shifts.py`) and the rule PROJ applies to a point (`proj_trans`: the
//! first candidate whose area of use holds it, replaced by any later one onshore that is more
//! accurate). A DEM on such a datum is shifted by the transformation chosen for its centre,
//! as GDAL (through PROJ) would place it; `terrain::crs` applies it through proj4rs's
//! `+towgs84`.
//!
//! What this is not: PROJ picks per point, so a DEM straddling two areas of use is shifted by
//! one transformation here where GDAL would use two; and PROJ tests a projected CRS's areas in
//! its own coordinates, this in longitude and latitude (the same but within a few metres of an
//! area's edge).

mod shifts;

/// One datum and the transformations to WGS 84 that PROJ chooses between.
#[derive(Debug)]
pub struct DatumShifts {
    /// Its EPSG geographic CRS's name ("NAD27").
    pub name: &'static str,
    pub datum_epsg: u32,
    pub geographic_epsg: u32,
    /// Its ellipsoid as PROJ parameters (`+a=... +rf=...`).
    pub ellipsoid: &'static str,
    /// Its names: EPSG's, its aliases (ESRI's `D_...`), PROJ's `+datum=` where it has one.
    pub names: &'static [&'static str],
    /// In PROJ's order of preference.
    pub shifts: &'static [Shift],
}

/// An EPSG Helmert transformation to WGS 84.
#[derive(Debug, PartialEq)]
pub struct Shift {
    pub epsg: u32,
    pub name: &'static str,
    pub accuracy_m: f64,
    /// Its area of use's bounding box: west, south, east, north (degrees; west > east where it
    /// crosses the antimeridian).
    pub area: [f64; 4],
    /// Its area of use is offshore (PROJ prefers an onshore one).
    pub offshore: bool,
    /// As PROJ's `+towgs84` takes it: translations (m), position-vector rotations (arc
    /// seconds), scale (ppm).
    pub towgs84: [f64; 7],
}

impl Shift {
    /// Whether its area of use's bounding box holds `lonlat` (degrees).
    pub fn covers(&self, lonlat: [f64; 2]) -> bool {
        let [west, south, east, north] = self.area;
        let [lon, lat] = lonlat;
        let lon_ok = if west <= east {
            (west..=east).contains(&lon)
        } else {
            lon >= west || lon <= east
        };
        lon_ok && (south..=north).contains(&lat)
    }

    fn is_better_than(&self, other: &Shift) -> bool {
        let [w, s, e, n] = self.area;
        let [ow, os, oe, on] = other.area;
        let inside = w > ow && s > os && e < oe && n < on;
        self.accuracy_m < other.accuracy_m || (self.accuracy_m == other.accuracy_m && inside)
    }

    /// `+towgs84=` with its parameters (3 when it only translates).
    pub fn towgs84_parameter(&self) -> String {
        let p = &self.towgs84;
        let n = if p[3..].iter().all(|&v| v == 0.0) {
            3
        } else {
            7
        };
        let values: Vec<String> = p[..n].iter().map(|v| v.to_string()).collect();
        format!("+towgs84={}", values.join(","))
    }
}

impl DatumShifts {
    /// The datum of an EPSG datum code (6267) or geographic CRS code (4267).
    pub fn of_epsg(code: u32) -> Option<&'static DatumShifts> {
        shifts::DATUMS
            .iter()
            .find(|d| d.datum_epsg == code || d.geographic_epsg == code)
    }

    /// The datum a WKT `DATUM["..."]`, an ESRI name or a PROJ `+datum=` names, in any case,
    /// with spaces or underscores, with or without ESRI's `D_` and the word "datum".
    pub fn named(name: &str) -> Option<&'static DatumShifts> {
        let wanted = normalized(name);
        shifts::DATUMS
            .iter()
            .find(|d| d.names.iter().any(|n| normalized(n) == wanted))
    }

    /// The transformation PROJ (9.1's `proj_trans`) uses for a point at `lonlat` (degrees,
    /// roughly: a datum's shift is small beside its areas): the first whose area holds it,
    /// replaced by each later one onshore that is more accurate, or as accurate within a
    /// smaller area inside its own. None outside every area (PROJ then falls back to its
    /// ballpark).
    pub fn choose(&self, lonlat: [f64; 2]) -> Option<&'static Shift> {
        let mut best: Option<&'static Shift> = None;
        for s in self.shifts.iter().filter(|s| s.covers(lonlat)) {
            best = match best {
                None => Some(s),
                Some(b) if !s.offshore && s.is_better_than(b) => Some(s),
                kept => kept,
            };
        }
        best
    }
}

/// `D_North_American_1927`, `North American Datum 1927` and `north_american_1927` alike.
fn normalized(name: &str) -> String {
    let lower = name.trim().to_lowercase();
    let lower = lower.strip_prefix("d_").unwrap_or(&lower);
    lower
        .replace("datum", "")
        .chars()
        .filter(|c| c.is_alphanumeric())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nad27_in_southern_california_is_shifted_by_epsg_1175_as_proj_does() {
        // What PROJ 9.1.1 without grids uses (`PROJ_DEBUG=2 cs2cs EPSG:4267 EPSG:4326`, its
        // "Using coordinate operation" line): at -117.6, 34.2 NAD27 to WGS 84 (6), CONUS west
        // of the Mississippi, not (4), all CONUS but less accurate; at -80, 35 (4), more
        // accurate than (5) east of the Mississippi; in Alberta (13) over (10); over the Gulf
        // of Mexico's offshore areas, more accurate, the onshore (6) that held the point
        // first.
        let nad27 = DatumShifts::of_epsg(4267).unwrap();
        assert_eq!(nad27.name, "NAD27");
        let s = nad27.choose([-117.6, 34.2]).unwrap();
        assert_eq!((s.epsg, s.name), (1175, "NAD27 to WGS 84 (6)"));
        assert_eq!(s.towgs84_parameter(), "+towgs84=-8,159,175");
        assert_eq!(nad27.choose([-80.0, 35.0]).unwrap().epsg, 1173);
        assert_eq!(nad27.choose([-114.0, 51.0]).unwrap().epsg, 1182);
        assert_eq!(nad27.choose([-96.355, 27.792]).unwrap().epsg, 1175);
        assert_eq!(nad27.choose([10.0, 50.0]), None, "Europe is no NAD27 area");
        // As accurate: a smaller area inside wins (AGD66 (12), the ACT, inside (18)), one
        // merely smaller does not (S-JTSK (4), Slovakia, against (5), Czechia).
        let agd66 = DatumShifts::of_epsg(4202).unwrap();
        assert_eq!(
            agd66.choose([149.199, -35.864]).unwrap().name,
            "AGD66 to WGS 84 (12)"
        );
        let sjtsk = DatumShifts::of_epsg(4156).unwrap();
        assert_eq!(
            sjtsk.choose([17.121, 49.076]).unwrap().name,
            "S-JTSK to WGS 84 (5)"
        );
    }

    #[test]
    fn datums_are_found_by_their_codes_and_every_spelling_of_their_names() {
        for name in [
            "North_American_Datum_1927",
            "D_North_American_1927",
            "NAD27",
            "north american datum 1927",
        ] {
            assert_eq!(
                DatumShifts::named(name).map(|d| d.datum_epsg),
                Some(6267),
                "{name}"
            );
        }
        assert_eq!(
            DatumShifts::named("European_Datum_1950").map(|d| d.name),
            Some("ED50")
        );
        assert_eq!(
            DatumShifts::named("D_OSGB_1936").map(|d| d.name),
            Some("OSGB36")
        );
        assert_eq!(DatumShifts::named("potsdam").map(|d| d.name), Some("DHDN"));
        assert_eq!(DatumShifts::of_epsg(6301).map(|d| d.name), Some("Tokyo"));
        assert!(DatumShifts::named("WGS_1984").is_none());
        assert!(DatumShifts::of_epsg(6326).is_none());
    }

    #[test]
    fn every_shift_has_an_area_an_accuracy_and_parameters() {
        // Rule: each transformation of the table is one PROJ could apply: a real area of use,
        // a known accuracy, finite parameters; and each datum has at least one.
        for d in shifts::DATUMS {
            assert!(!d.shifts.is_empty(), "{}", d.name);
            for s in d.shifts {
                let [w, south, e, north] = s.area;
                assert!(south < north && (-180.0..=180.0).contains(&w), "{s:?}");
                assert!((-180.0..=180.0).contains(&e), "{s:?}");
                assert!(s.accuracy_m > 0.0, "{s:?}");
                assert!(s.towgs84.iter().all(|v| v.is_finite()), "{s:?}");
                assert!(
                    s.name.contains(d.name) || s.name.contains("to WGS 84"),
                    "{s:?}"
                );
            }
        }
    }

    #[test]
    fn an_area_across_the_antimeridian_holds_both_sides() {
        let s = Shift {
            epsg: 0,
            name: "",
            accuracy_m: 1.0,
            area: [170.0, -10.0, -170.0, 10.0],
            offshore: false,
            towgs84: [0.0; 7],
        };
        assert!(s.covers([175.0, 0.0]) && s.covers([-175.0, 0.0]));
        assert!(!s.covers([0.0, 0.0]) && !s.covers([175.0, 20.0]));
    }
}
