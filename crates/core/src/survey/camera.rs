//! The camera a mapping survey flies: its published figures (a scenario's `[camera]`, a TOML
//! file with the same keys, or a built-in model) and the pinhole model's flat-ground formulas.
//!
//! Built-in models and where their figures come from (the manufacturer's published
//! specifications; the focal length in millimetres is the one the camera writes into its
//! photos' EXIF, which the photogrammetry tools use, where the specification gives only the
//! 35 mm equivalent):
//!
//! - `mavic3e`: DJI Mavic 3 Enterprise (M3E), its wide camera. DJI's specifications
//!   (enterprise.dji.com/mavic-3-enterprise/specs): 4/3 CMOS, 20 MP, 5280 x 3956 pixels,
//!   24 mm equivalent, 84 degrees FOV, shortest photo interval 0.7 s. Sensor 17.3 x 13.0 mm,
//!   focal length 12.29 mm (EXIF).
//! - `phantom4rtk`: DJI Phantom 4 RTK. DJI's specifications (dji.com/phantom-4-rtk/info):
//!   1" CMOS, 20 MP, 5472 x 3648 pixels (3:2), lens 8.8 mm / 24 mm equivalent, 84 degrees
//!   FOV; sensor 13.2 x 8.8 mm; its timed shooting's shortest interval, 2 s.
//! - `zenmuse-p1-35`: DJI Zenmuse P1 with its 35 mm lens. DJI's specifications
//!   (enterprise.dji.com/zenmuse-p1/specs): full-frame 35.9 x 24 mm, 45 MP, 8192 x 5460
//!   pixels, shortest photo interval 0.7 s.

use crate::scenario::{CameraSection, ScenarioError};
use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    #[error("cannot read the camera file {path}: {source}")]
    Io {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
    #[error("the camera file {path}: {message}")]
    Invalid {
        path: std::path::PathBuf,
        message: String,
    },
    #[error(
        "no camera {0:?}: give a camera file (TOML with sensor_width_mm, sensor_height_mm, \
         focal_length_mm, image_width_px, image_height_px) or a built-in model ({list})",
        list = BUILT_IN.iter().map(|(name, _)| *name).collect::<Vec<_>>().join(", ")
    )]
    Unknown(String),
    #[error("{0}")]
    Section(#[from] ScenarioError),
    #[error(
        "a survey needs a camera: give --camera with a built-in model ({list}) or a camera \
         file, or a [camera] section in the scenario",
        list = BUILT_IN.iter().map(|(name, _)| *name).collect::<Vec<_>>().join(", ")
    )]
    Missing,
}

/// The built-in models: name, figures (see the module's documentation for the sources).
const BUILT_IN: [(&str, CameraFigures); 3] = [
    (
        "mavic3e",
        CameraFigures {
            title: "DJI Mavic 3 Enterprise (wide)",
            sensor_mm: [17.3, 13.0],
            focal_length_mm: 12.29,
            image_px: [5280, 3956],
            min_interval_s: 0.7,
        },
    ),
    (
        "phantom4rtk",
        CameraFigures {
            title: "DJI Phantom 4 RTK",
            sensor_mm: [13.2, 8.8],
            focal_length_mm: 8.8,
            image_px: [5472, 3648],
            min_interval_s: 2.0,
        },
    ),
    (
        "zenmuse-p1-35",
        CameraFigures {
            title: "DJI Zenmuse P1, 35 mm lens",
            sensor_mm: [35.9, 24.0],
            focal_length_mm: 35.0,
            image_px: [8192, 5460],
            min_interval_s: 0.7,
        },
    ),
];

struct CameraFigures {
    title: &'static str,
    sensor_mm: [f64; 2],
    focal_length_mm: f64,
    image_px: [u32; 2],
    min_interval_s: f64,
}

/// A checked camera: a pinhole of the sensor and focal length given, its image's width
/// across the flight line and its height along it.
#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    pub name: String,
    pub sensor_width_mm: f64,
    pub sensor_height_mm: f64,
    pub focal_length_mm: f64,
    pub image_width_px: u32,
    pub image_height_px: u32,
    /// -90: nadir.
    pub gimbal_pitch_deg: f64,
    pub min_interval_s: f64,
}

impl Camera {
    /// The camera of a `[camera]` section (or a camera file), its keys checked.
    pub fn from_section(section: &CameraSection, what: &str) -> Result<Camera, ScenarioError> {
        section.check(what)?;
        Ok(Camera {
            name: if section.name.is_empty() {
                what.to_string()
            } else {
                section.name.clone()
            },
            sensor_width_mm: section.sensor_width_mm,
            sensor_height_mm: section.sensor_height_mm,
            focal_length_mm: section.focal_length_mm,
            image_width_px: section.image_width_px,
            image_height_px: section.image_height_px,
            gimbal_pitch_deg: section.gimbal_pitch_deg,
            min_interval_s: section.min_interval_s,
        })
    }

    /// The section that makes this camera (a scenario's `[camera]`).
    pub fn section(&self) -> CameraSection {
        CameraSection {
            name: self.name.clone(),
            sensor_width_mm: self.sensor_width_mm,
            sensor_height_mm: self.sensor_height_mm,
            focal_length_mm: self.focal_length_mm,
            image_width_px: self.image_width_px,
            image_height_px: self.image_height_px,
            gimbal_pitch_deg: self.gimbal_pitch_deg,
            min_interval_s: self.min_interval_s,
        }
    }

    /// A built-in model by name (`mavic3e`, `phantom4rtk`, `zenmuse-p1-35`).
    pub fn built_in(name: &str) -> Option<Camera> {
        let (_, f) = BUILT_IN.iter().find(|(n, _)| *n == name)?;
        Some(Camera {
            name: format!("{name} ({})", f.title),
            sensor_width_mm: f.sensor_mm[0],
            sensor_height_mm: f.sensor_mm[1],
            focal_length_mm: f.focal_length_mm,
            image_width_px: f.image_px[0],
            image_height_px: f.image_px[1],
            gimbal_pitch_deg: -90.0,
            min_interval_s: f.min_interval_s,
        })
    }

    /// The built-in models' names.
    pub fn built_in_names() -> impl Iterator<Item = &'static str> {
        BUILT_IN.iter().map(|(n, _)| *n)
    }

    /// A camera file (TOML, the `[camera]` keys at its top level).
    pub fn from_file(path: &Path) -> Result<Camera, CameraError> {
        let text = crate::io::read_text(path).map_err(|source| CameraError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let invalid = |message: String| CameraError::Invalid {
            path: path.to_path_buf(),
            message,
        };
        let section: CameraSection = toml::from_str(&text).map_err(|e| {
            // One line: toml's own message draws the line it found.
            let line = e.span().map_or(1, |s| {
                text[..s.start.min(text.len())].lines().count().max(1)
            });
            invalid(format!("line {line}: {}", e.message().trim_end()))
        })?;
        // Its keys are at the file's top level: an error names the key alone (the file's
        // name only names the camera).
        section.check("").map_err(|e| invalid(e.to_string()))?;
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        Camera::from_section(&section, &stem).map_err(|e| invalid(e.to_string()))
    }

    /// The camera a survey flies: `--camera NAME|FILE` where given, else the scenario's
    /// `[camera]` section.
    pub fn chosen(
        name_or_file: Option<&str>,
        section: Option<&CameraSection>,
    ) -> Result<Camera, CameraError> {
        match (name_or_file, section) {
            (Some(name), _) => Camera::named(name),
            (None, Some(section)) => Ok(Camera::from_section(section, "camera")?),
            (None, None) => Err(CameraError::Missing),
        }
    }

    /// `--camera NAME|FILE`: a built-in model's name, else a file.
    pub fn named(name_or_file: &str) -> Result<Camera, CameraError> {
        if let Some(c) = Camera::built_in(name_or_file) {
            return Ok(c);
        }
        let path = Path::new(name_or_file);
        let looks_like_a_file = path.extension().is_some() || path.components().count() > 1;
        if path.exists() || looks_like_a_file {
            return Camera::from_file(path);
        }
        Err(CameraError::Unknown(name_or_file.to_string()))
    }

    /// tan of half the field of view across (the image's width) and along (its height).
    pub fn half_tan(&self) -> [f64; 2] {
        [
            self.sensor_width_mm / (2.0 * self.focal_length_mm),
            self.sensor_height_mm / (2.0 * self.focal_length_mm),
        ]
    }

    /// A pixel's angular pitch at the image's centre, radians (the sensor's pixel pitch over
    /// the focal length).
    pub fn pixel_angle_rad(&self) -> f64 {
        self.sensor_width_mm / (self.focal_length_mm * self.image_width_px as f64)
    }

    /// GSD on level ground `height_m` straight below a nadir camera, cm per pixel:
    /// 100 H s_w / (f w).
    pub fn gsd_cm_at(&self, height_m: f64) -> f64 {
        100.0 * height_m * self.pixel_angle_rad()
    }

    /// The height above level ground that gives a nadir GSD of `gsd_cm`.
    pub fn height_for_gsd_m(&self, gsd_cm: f64) -> f64 {
        gsd_cm / 100.0 / self.pixel_angle_rad()
    }

    /// The ground a nadir photo covers on level ground `height_m` below: across the line
    /// (the image's width) and along it, metres: H s / f.
    pub fn footprint_m(&self, height_m: f64) -> [f64; 2] {
        self.half_tan().map(|t| 2.0 * t * height_m)
    }

    /// Whether it looks straight down.
    pub fn is_nadir(&self) -> bool {
        (self.gimbal_pitch_deg + 90.0).abs() < 1e-9
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_flat_ground_formulas_match_hand_worked_figures() {
        // Mavic 3E at 100 m: GSD = 100 m * 17.3 mm / (12.29 mm * 5280) = 2.6660 cm; the
        // footprint 100 * 17.3 / 12.29 = 140.76 m across, 100 * 13 / 12.29 = 105.78 m along.
        let c = Camera::built_in("mavic3e").unwrap();
        assert!(
            (c.gsd_cm_at(100.0) - 2.666_0).abs() < 1e-4,
            "{}",
            c.gsd_cm_at(100.0)
        );
        let [w, l] = c.footprint_m(100.0);
        assert!(
            (w - 140.765).abs() < 1e-3 && (l - 105.777).abs() < 1e-3,
            "{w} {l}"
        );
        // 2.5 cm asks for 2.5 / 2.6660 * 100 = 93.77 m.
        assert!((c.height_for_gsd_m(2.5) - 93.773).abs() < 1e-3);
        assert!((c.gsd_cm_at(c.height_for_gsd_m(1.7)) - 1.7).abs() < 1e-12);
        // Phantom 4 RTK at 50 m: 50 * 13.2 / (8.8 * 5472) = 1.3706 cm.
        let p = Camera::built_in("phantom4rtk").unwrap();
        assert!((p.gsd_cm_at(50.0) - 1.370_6).abs() < 1e-4);
        assert!(c.is_nadir());
    }

    #[test]
    fn a_camera_file_is_read_and_a_bad_one_is_named_with_its_key() {
        let dir = std::env::temp_dir().join(format!("ts-camera-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let good = dir.join("mycam.toml");
        std::fs::write(
            &good,
            "sensor_width_mm = 13.2\nsensor_height_mm = 8.8\nfocal_length_mm = 8.8\n\
             image_width_px = 5472\nimage_height_px = 3648\nmin_interval_s = 2\n",
        )
        .unwrap();
        let c = Camera::named(good.to_str().unwrap()).unwrap();
        assert_eq!((c.name.as_str(), c.gimbal_pitch_deg), ("mycam", -90.0));
        for (text, says) in [
            ("sensor_width_mm = 13.2\n", "missing field"),
            (
                "sensor_width_mm = 13.2\nsensor_height_mm = 8.8\nfocal_length_mm = 0\n\
                 image_width_px = 5472\nimage_height_px = 3648\n",
                // Issue 36: the key, not the file's name taken for a section.
                ": focal_length_mm = 0 is out of range",
            ),
            (
                "sensor_width_mm = 8.8\nsensor_height_mm = 13.2\nfocal_length_mm = 8.8\n\
                 image_width_px = 5472\nimage_height_px = 3648\n",
                "not square",
            ),
            (
                "sensor_width_mm = 13.2\nsensor_height_mm = 8.8\nfocal_length_mm = 8.8\n\
                 image_width_px = 5472\nimage_height_px = 3648\nzoom = 2\n",
                "unknown field",
            ),
        ] {
            std::fs::write(&good, text).unwrap();
            let err = Camera::named(good.to_str().unwrap())
                .unwrap_err()
                .to_string();
            assert!(err.contains(says) && err.contains("mycam.toml"), "{err}");
        }
        let err = Camera::named("hasselblad").unwrap_err().to_string();
        assert!(
            err.contains("mavic3e") && err.contains("hasselblad"),
            "{err}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_survey_without_a_camera_is_told_every_way_to_give_one() {
        // The rule: --camera wins over the scenario's [camera]; with neither, one error names
        // every built-in model, the file and the section.
        assert_eq!(
            Camera::chosen(Some("mavic3e"), None).unwrap(),
            Camera::built_in("mavic3e").unwrap()
        );
        let e = Camera::chosen(None, None).unwrap_err().to_string();
        for name in Camera::built_in_names() {
            assert!(e.contains(name), "{e}");
        }
        assert!(e.contains("camera file") && e.contains("[camera]"), "{e}");
    }
}
