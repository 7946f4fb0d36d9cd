//! A survey's targets: the GSD on the ground, the front and side overlaps, the height
//! tolerance; what they ask of the flight (the height above the ground, the heights allowed,
//! the spacings on level ground, the photos a cell should be seen by).

use crate::scenario::FlightBand;
use crate::survey::SurveyError;
use crate::survey::camera::Camera;

/// How far inside the flight band's edges a survey keeps (the simulator clamps at them).
pub const BAND_MARGIN_M: f64 = 1.0;

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Targets {
    /// Ground sampling distance, cm per pixel.
    pub gsd_cm: f64,
    /// The share of a photo the next one along the line sees again.
    pub front_overlap: f64,
    /// The share of a photo the neighbouring line's sees again.
    pub side_overlap: f64,
    /// How far the height above the ground under the camera may be from the one the GSD
    /// asks for, as a share of it.
    pub height_tolerance: f64,
}

/// Targets a survey form starts from before the operator sets their own (the command line
/// asks for every one): 2.5 cm per pixel, 80 % front and 70 % side overlap, usual for
/// photogrammetry over relief.
pub const SUGGESTED_GSD_CM: f64 = 2.5;
pub const SUGGESTED_FRONT_OVERLAP: f64 = 0.8;
pub const SUGGESTED_SIDE_OVERLAP: f64 = 0.7;

/// The heights above the ground a survey line may fly at: the tolerance about the height the
/// GSD asks for, inside the flight band.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct HeightWindow {
    pub target_m: f64,
    pub min_m: f64,
    pub max_m: f64,
}

impl Targets {
    /// Targets a camera can fly within the band, or the error saying why not: a GSD whose
    /// height lies outside the band, an overlap outside [0, 1), a tolerance outside (0, 0.5].
    pub fn checked(
        gsd_cm: f64,
        front_overlap: f64,
        side_overlap: f64,
        height_tolerance: f64,
        camera: &Camera,
        band: FlightBand,
    ) -> Result<Targets, SurveyError> {
        let bad = |m: String| Err(SurveyError::Target(m));
        if !(gsd_cm.is_finite() && gsd_cm > 0.0) {
            return bad(format!(
                "--gsd-cm {gsd_cm}: a ground sampling distance is a positive number of cm per pixel"
            ));
        }
        for (flag, v) in [
            ("--front-overlap", front_overlap),
            ("--side-overlap", side_overlap),
        ] {
            if !(v.is_finite() && (0.0..1.0).contains(&v)) {
                return bad(format!(
                    "{flag} {v}: an overlap is a share of the photo, at least 0 and less than 1 \
                     (0.8 for 80 %)"
                ));
            }
        }
        if !(height_tolerance > 0.0 && height_tolerance <= 0.5) {
            return bad(format!(
                "survey.height_tolerance {height_tolerance}: allowed above 0 and up to 0.5"
            ));
        }
        let t = Targets {
            gsd_cm,
            front_overlap,
            side_overlap,
            height_tolerance,
        };
        let h = t.height_agl_m(camera);
        let flyable = band.shrunk(BAND_MARGIN_M);
        if !(flyable.min_m..=flyable.max_m).contains(&h) {
            return bad(format!(
                "--gsd-cm {gsd_cm} with the {} camera needs {h:.1} m above the ground, outside \
                 the flight band's {:.0}-{:.0} m ({:.2}-{:.2} cm with this camera; the band is \
                 [flight] band_min_m and band_max_m, {BAND_MARGIN_M} m kept from each edge)",
                camera.name,
                flyable.min_m,
                flyable.max_m,
                camera.gsd_cm_at(flyable.min_m),
                camera.gsd_cm_at(flyable.max_m),
            ));
        }
        Ok(t)
    }

    /// Whether the camera can keep the photos' interval at `speed_mps`: level ground's photo
    /// spacing over the speed, at least its shortest interval.
    pub fn check_interval(&self, camera: &Camera, speed_mps: f64) -> Result<(), SurveyError> {
        let [photo_m, _] = self.flat_spacing_m(camera);
        let every_s = photo_m / speed_mps;
        if camera.min_interval_s > 0.0 && every_s < camera.min_interval_s {
            return Err(SurveyError::Target(format!(
                "{photo_m:.1} m between photos at {speed_mps} m/s is a photo every {every_s:.2} s, \
                 and the {} camera needs {} s between photos: lower [flight] \
                 max_speed_horizontal_mps to {:.1} m/s or less, or the front overlap",
                camera.name,
                camera.min_interval_s,
                photo_m / camera.min_interval_s
            )));
        }
        Ok(())
    }

    /// The height above the ground under a nadir camera that gives the GSD on level ground.
    pub fn height_agl_m(&self, camera: &Camera) -> f64 {
        camera.height_for_gsd_m(self.gsd_cm)
    }

    /// The heights a line may fly at: the target +- the tolerance, inside the band (less its
    /// margin).
    pub fn window(&self, camera: &Camera, band: FlightBand) -> HeightWindow {
        let h = self.height_agl_m(camera);
        let flyable = band.shrunk(BAND_MARGIN_M);
        HeightWindow {
            target_m: h,
            min_m: (h * (1.0 - self.height_tolerance)).max(flyable.min_m),
            max_m: (h * (1.0 + self.height_tolerance)).min(flyable.max_m),
        }
    }

    /// Photo and line spacing on level ground at the target height: (1 - front) times the
    /// footprint's length along the line, (1 - side) times its width across.
    pub fn flat_spacing_m(&self, camera: &Camera) -> [f64; 2] {
        let [across, along] = camera.footprint_m(self.height_agl_m(camera));
        [
            (1.0 - self.front_overlap) * along,
            (1.0 - self.side_overlap) * across,
        ]
    }

    /// The photos a cell must be seen by to meet the overlap targets: the lines that cover
    /// it on level ground, floor(1 / (1 - side)), each with the photos along it,
    /// floor(1 / (1 - front)), less one (a photo's spacing to spare per line, where the
    /// ground shifts the footprint). 80 % and 70 %: 3 lines of 4, 12; 15 on level ground.
    pub fn min_photos(&self) -> u32 {
        let along = (1.0 / (1.0 - self.front_overlap) + 1e-9).floor() as u32;
        let across = (1.0 / (1.0 - self.side_overlap) + 1e-9).floor() as u32;
        (along.saturating_sub(1).max(1)) * across.max(1)
    }

    /// The coarsest best GSD a cell may have and meet the target: 10 % above it (a finer
    /// one, on a ridge or a slope facing a photo, meets it too).
    pub fn max_gsd_cm(&self) -> f64 {
        self.gsd_cm * (1.0 + GSD_SLACK)
    }
}

/// How much coarser than the target a cell's best GSD may be and still meet it.
pub const GSD_SLACK: f64 = 0.1;

#[cfg(test)]
mod tests {
    use super::*;

    fn band() -> FlightBand {
        FlightBand {
            min_m: 50.0,
            max_m: 120.0,
        }
    }

    #[test]
    fn spacings_and_counts_are_the_hand_worked_ones() {
        // Mavic 3E at 2.5 cm: 93.773 m; its footprint 132.000 m across, 99.191 m along;
        // 80 % front leaves 19.838 m between photos, 70 % side 39.600 m between lines.
        let c = Camera::built_in("mavic3e").unwrap();
        let t = Targets::checked(2.5, 0.8, 0.7, 0.1, &c, band()).unwrap();
        let [photo, line] = t.flat_spacing_m(&c);
        assert!(
            (photo - 19.838).abs() < 1e-3 && (line - 39.600).abs() < 1e-3,
            "{photo} {line}"
        );
        assert_eq!(t.min_photos(), 12);
        let w = t.window(&c, band());
        assert!(
            (w.min_m - 84.396).abs() < 1e-3 && (w.max_m - 103.151).abs() < 1e-3,
            "{w:?}"
        );
        // A band that ends at 100 m cuts the window at 99 m.
        let low = FlightBand {
            min_m: 50.0,
            max_m: 100.0,
        };
        assert_eq!(t.window(&c, low).max_m, 99.0);
        let half = Targets::checked(2.5, 0.5, 0.5, 0.1, &c, band()).unwrap();
        assert_eq!(half.min_photos(), 2);
    }

    #[test]
    fn impossible_targets_are_refused_with_what_the_band_allows() {
        let c = Camera::built_in("mavic3e").unwrap();
        let err = Targets::checked(0.5, 0.8, 0.7, 0.1, &c, band())
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("18.8 m above the ground") && err.contains("1.36-3.17 cm"),
            "{err}"
        );
        for (f, s) in [(1.0, 0.7), (0.8, -0.1), (f64::NAN, 0.7)] {
            let err = Targets::checked(2.5, f, s, 0.1, &c, band()).unwrap_err();
            assert!(err.to_string().contains("overlap"), "{err}");
        }
        assert!(Targets::checked(0.0, 0.8, 0.7, 0.1, &c, band()).is_err());
        // 95 % front leaves 4.96 m between photos: 0.50 s at 10 m/s, under the 0.7 s the
        // Mavic 3E needs; 7.0 m/s would do.
        let dense = Targets::checked(2.5, 0.95, 0.7, 0.1, &c, band()).unwrap();
        let err = dense.check_interval(&c, 10.0).unwrap_err().to_string();
        assert!(
            err.contains("every 0.50 s") && err.contains("7.1 m/s"),
            "{err}"
        );
        assert!(dense.check_interval(&c, 7.0).is_ok());
    }
}
