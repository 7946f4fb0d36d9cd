//! Coordinate reference systems a DEM may come in, and the projections between them and
//! geographic longitude/latitude (degrees, WGS84).
//!
//! Two families are supported: geographic lon/lat (EPSG:4326 and the datums that differ from it by
//! less than a DEM post: NAD83, ETRS89, JGD2000/2011, GDA94/2020) and Universal Transverse Mercator
//! (WGS84 UTM, EPSG 326zz/327zz, and the NAD83 UTM families, which are treated as the WGS84 zone of
//! the same number: their datum offset is about a metre, far below a 30 m post).

use crate::geometry::{Point2, Vector2};
use crate::terrain::TerrainError;

/// A horizontal coordinate reference system.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Crs {
    /// Longitude and latitude in degrees.
    Geographic { epsg: u32 },
    /// UTM easting and northing in metres.
    Utm { epsg: u32, zone: u8, north: bool },
}

impl Crs {
    pub const WGS84: Crs = Crs::Geographic { epsg: 4326 };

    /// Interprets an EPSG code, either a geographic or a projected one.
    pub fn from_epsg(code: u32) -> Result<Crs, TerrainError> {
        if let Some(crs) = geographic_from_epsg(code) {
            return Ok(crs);
        }
        if let Some((zone, north)) = utm_zone_from_epsg(code) {
            return Ok(Crs::Utm {
                epsg: code,
                zone,
                north,
            });
        }
        Err(TerrainError::UnsupportedCrs(format!(
            "EPSG:{code} (supported: geographic lon/lat such as EPSG:4326, and UTM zones: \
             EPSG:326zz, 327zz and the NAD83 UTM codes)"
        )))
    }

    /// `EPSG:nnnn`.
    pub fn name(&self) -> String {
        match self {
            Crs::Geographic { epsg } | Crs::Utm { epsg, .. } => format!("EPSG:{epsg}"),
        }
    }

    pub fn is_geographic(&self) -> bool {
        matches!(self, Crs::Geographic { .. })
    }

    /// Longitude and latitude (degrees) of a point given in this CRS.
    pub fn lonlat_from_xy(&self, xy: Point2) -> Point2 {
        match *self {
            Crs::Geographic { .. } => xy,
            Crs::Utm { zone, north, .. } => utm_inverse(zone, north, xy),
        }
    }

    /// This CRS's coordinates of a longitude/latitude (degrees).
    pub fn xy_from_lonlat(&self, lonlat: Point2) -> Point2 {
        match *self {
            Crs::Geographic { .. } => lonlat,
            Crs::Utm { zone, north, .. } => utm_forward(zone, north, lonlat),
        }
    }

    /// Metres per unit of x and of y near `xy`: 1 for projected CRSs, the WGS84 radii of
    /// curvature for geographic ones.
    pub fn metres_per_unit(&self, xy: Point2) -> Vector2 {
        match self {
            Crs::Geographic { .. } => metres_per_degree(xy[1]),
            Crs::Utm { .. } => Vector2::repeat(1.0),
        }
    }
}

fn geographic_from_epsg(code: u32) -> Option<Crs> {
    // WGS84, NAD83, ETRS89, GDA94, JGD2000, JGD2011, NAD83(2011), NAD83(CSRS), GDA2020.
    const GEOGRAPHIC: [u32; 9] = [4326, 4269, 4258, 4283, 4612, 6668, 6318, 4617, 7844];
    GEOGRAPHIC
        .contains(&code)
        .then_some(Crs::Geographic { epsg: code })
}

/// The UTM zone and hemisphere of an EPSG code, for the WGS84 and NAD83 UTM families.
fn utm_zone_from_epsg(code: u32) -> Option<(u8, bool)> {
    let zone = |z: u32| (1..=60).contains(&z).then_some(z as u8);
    match code {
        32601..=32660 => zone(code - 32600).map(|z| (z, true)),
        32701..=32760 => zone(code - 32700).map(|z| (z, false)),
        // NAD83 / UTM zones 1N-23N.
        26901..=26923 => zone(code - 26900).map(|z| (z, true)),
        // NAD83(2011) / UTM zones 59N, 60N, then 1N-19N.
        6328 => Some((59, true)),
        6329 => Some((60, true)),
        6330..=6348 => zone(code - 6329).map(|z| (z, true)),
        // NAD83(MA11) / UTM zones 54N, 55N (Mariana Islands) and NAD83(PA11) / UTM 4N, 5N, 2S.
        8692 => Some((54, true)),
        8693 => Some((55, true)),
        6634 => Some((4, true)),
        6635 => Some((5, true)),
        6636 => Some((2, false)),
        _ => None,
    }
}

const WGS84_A_M: f64 = 6_378_137.0;
const WGS84_F: f64 = 1.0 / 298.257_223_563;
const UTM_K0: f64 = 0.9996;
const UTM_FALSE_EASTING_M: f64 = 500_000.0;
const UTM_FALSE_NORTHING_SOUTH_M: f64 = 10_000_000.0;

/// Metres per degree of longitude and of latitude at a latitude (degrees), from the WGS84 radii
/// of curvature: the local scale of an equirectangular projection about that latitude.
pub fn metres_per_degree(lat_deg: f64) -> Vector2 {
    let e2 = WGS84_F * (2.0 - WGS84_F);
    let phi = lat_deg.to_radians();
    let w = (1.0 - e2 * phi.sin().powi(2)).sqrt();
    let prime_vertical = WGS84_A_M / w;
    let meridional = WGS84_A_M * (1.0 - e2) / (w * w * w);
    let per_radian_to_per_degree = std::f64::consts::PI / 180.0;
    Vector2::new(
        prime_vertical * phi.cos() * per_radian_to_per_degree,
        meridional * per_radian_to_per_degree,
    )
}

/// Coefficients of Krüger's series for the transverse Mercator projection (to n^4, accurate to
/// well under a millimetre inside a UTM zone).
struct Kruger {
    rectifying_radius_m: f64,
    alpha: [f64; 4],
    beta: [f64; 4],
    n: f64,
}

fn kruger() -> Kruger {
    let n = WGS84_F / (2.0 - WGS84_F);
    let (n2, n3, n4) = (n * n, n * n * n, n * n * n * n);
    Kruger {
        rectifying_radius_m: WGS84_A_M / (1.0 + n) * (1.0 + n2 / 4.0 + n4 / 64.0),
        alpha: [
            n / 2.0 - 2.0 * n2 / 3.0 + 5.0 * n3 / 16.0 + 41.0 * n4 / 180.0,
            13.0 * n2 / 48.0 - 3.0 * n3 / 5.0 + 557.0 * n4 / 1440.0,
            61.0 * n3 / 240.0 - 103.0 * n4 / 140.0,
            49561.0 * n4 / 161280.0,
        ],
        beta: [
            n / 2.0 - 2.0 * n2 / 3.0 + 37.0 * n3 / 96.0 - n4 / 360.0,
            n2 / 48.0 + n3 / 15.0 - 437.0 * n4 / 1440.0,
            17.0 * n3 / 480.0 - 37.0 * n4 / 840.0,
            4397.0 * n4 / 161280.0,
        ],
        n,
    }
}

fn central_meridian_deg(zone: u8) -> f64 {
    -183.0 + 6.0 * zone as f64
}

fn utm_forward(zone: u8, north: bool, lonlat: Point2) -> Point2 {
    let k = kruger();
    let phi = lonlat[1].to_radians();
    let lambda = (lonlat[0] - central_meridian_deg(zone)).to_radians();
    let e = 2.0 * k.n.sqrt() / (1.0 + k.n);
    let t = (phi.sin().atanh() - e * (e * phi.sin()).atanh()).sinh();
    let xi = t.atan2(lambda.cos());
    let eta = (lambda.sin() / (1.0 + t * t).sqrt()).atanh();
    let mut x = eta;
    let mut y = xi;
    for (j, a) in k.alpha.iter().enumerate() {
        let m = 2.0 * (j + 1) as f64;
        x += a * (m * xi).cos() * (m * eta).sinh();
        y += a * (m * xi).sin() * (m * eta).cosh();
    }
    let false_northing = if north {
        0.0
    } else {
        UTM_FALSE_NORTHING_SOUTH_M
    };
    Point2::new(
        UTM_FALSE_EASTING_M + UTM_K0 * k.rectifying_radius_m * x,
        false_northing + UTM_K0 * k.rectifying_radius_m * y,
    )
}

fn utm_inverse(zone: u8, north: bool, en: Point2) -> Point2 {
    let k = kruger();
    let false_northing = if north {
        0.0
    } else {
        UTM_FALSE_NORTHING_SOUTH_M
    };
    let xi = (en[1] - false_northing) / (UTM_K0 * k.rectifying_radius_m);
    let eta = (en[0] - UTM_FALSE_EASTING_M) / (UTM_K0 * k.rectifying_radius_m);
    let mut xi_p = xi;
    let mut eta_p = eta;
    for (j, b) in k.beta.iter().enumerate() {
        let m = 2.0 * (j + 1) as f64;
        xi_p -= b * (m * xi).sin() * (m * eta).cosh();
        eta_p -= b * (m * xi).cos() * (m * eta).sinh();
    }
    let chi = (xi_p.sin() / eta_p.cosh()).asin();
    let lambda = eta_p.sinh().atan2(xi_p.cos());
    // Conformal latitude chi to geodetic latitude phi, by fixed-point iteration on tan(phi).
    let e2 = WGS84_F * (2.0 - WGS84_F);
    let e = e2.sqrt();
    let tau_conformal = chi.tan();
    let mut tau = tau_conformal;
    for _ in 0..8 {
        let sigma = (e * (e * tau / (1.0 + tau * tau).sqrt()).atanh()).sinh();
        let tau_c = tau * (1.0 + sigma * sigma).sqrt() - sigma * (1.0 + tau * tau).sqrt();
        let dtau = (tau_conformal - tau_c) / (1.0 + tau_c * tau_c).sqrt()
            * (1.0 + (1.0 - e2) * tau * tau)
            / ((1.0 - e2) * (1.0 + tau * tau).sqrt());
        tau += dtau;
        if dtau.abs() < 1e-14 {
            break;
        }
    }
    Point2::new(
        central_meridian_deg(zone) + lambda.to_degrees(),
        tau.atan().to_degrees(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utm_matches_published_values() {
        // Mt Fuji summit region, zone 54N, against an independent Krüger implementation.
        let en = Crs::from_epsg(32654)
            .unwrap()
            .xy_from_lonlat(Point2::new(138.7272, 35.3608));
        assert!((en[0] - 293_499.68).abs() < 0.05, "{en:?}");
        assert!((en[1] - 3_915_426.62).abs() < 0.05, "{en:?}");
        // The central meridian maps to the false easting; the equator to northing 0.
        let on_meridian = utm_forward(33, true, Point2::new(15.0, 0.0));
        assert!((on_meridian[0] - 500_000.0).abs() < 1e-6);
        assert!(on_meridian[1].abs() < 1e-6);
    }

    #[test]
    fn utm_round_trips_within_a_millimetre() {
        for &(zone, north, lon, lat) in &[
            (54u8, true, 138.6, 35.3),
            (54, true, 140.9, 60.0),
            (33, false, 12.5, -45.0),
            (1, true, -179.0, 0.5),
        ] {
            let en = utm_forward(zone, north, Point2::new(lon, lat));
            let back = utm_inverse(zone, north, en);
            let m = metres_per_degree(lat);
            let err_m = ((back[0] - lon) * m[0]).hypot((back[1] - lat) * m[1]);
            assert!(err_m < 1e-3, "zone {zone} ({lon}, {lat}): {err_m} m");
        }
    }

    #[test]
    fn nad83_utm_codes_are_their_utm_zone() {
        let crs = Crs::from_epsg(8692).unwrap();
        assert_eq!(
            crs,
            Crs::Utm {
                epsg: 8692,
                zone: 54,
                north: true
            }
        );
        assert!(matches!(
            Crs::from_epsg(26910),
            Ok(Crs::Utm { zone: 10, .. })
        ));
        assert!(matches!(
            Crs::from_epsg(32733),
            Ok(Crs::Utm {
                zone: 33,
                north: false,
                ..
            })
        ));
        assert!(Crs::from_epsg(3857).is_err());
    }

    #[test]
    fn metres_per_degree_at_fuji() {
        let m = metres_per_degree(35.35);
        assert!((m[0] - 90_940.0).abs() < 50.0, "{m:?}");
        assert!((m[1] - 110_950.0).abs() < 50.0, "{m:?}");
    }
}
