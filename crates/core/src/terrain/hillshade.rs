//! A grey hillshade of a DEM: the tile picker's preview of where the task space goes.
//!
//! Each pixel is a post's slope lit from the side of the last column and the first row (the
//! north-east on a north-up DEM), seen from straight above. Voids shade as 0 m. The
//! shading is plain numbers, so the app only has to turn the grey levels into a texture.

use crate::geometry::Vector2;
use crate::terrain::raster::Raster;

/// Grey levels, row by row from the raster's first row.
#[derive(Debug, Clone, PartialEq)]
pub struct Hillshade {
    pub width: usize,
    pub height: usize,
    /// `width * height` levels: 40 for a slope facing away from the light, 240 for one facing it.
    pub grey: Vec<u8>,
}

/// Shades the raster at most `max_side` pixels on its longer side: a larger raster is sampled
/// every so many posts, with slopes taken over that many posts either side.
pub fn hillshade(raster: &Raster, max_side: usize) -> Hillshade {
    let r = raster;
    let scale = (r.width.max(r.height) as f64 / max_side as f64).max(1.0);
    let (w, h) = (
        (r.width as f64 / scale) as usize,
        (r.height as f64 / scale) as usize,
    );
    let at = |c: f64, row: f64| {
        let e = r.at(
            (c as usize).min(r.width - 1),
            (row as usize).min(r.height - 1),
        );
        if e.is_nan() { 0.0 } else { e as f64 }
    };
    // One scale for the whole preview: it is a picture, not a measurement (and where the CRS
    // cannot project the raster's centre, unit scale still draws one).
    let m = r
        .crs
        .metres_per_unit(r.transform.xy(r.width as f64 / 2.0, r.height as f64 / 2.0))
        .unwrap_or(Vector2::repeat(1.0));
    let (dx, dy) = (
        (r.transform.step[0] * m[0]).abs() * scale,
        (r.transform.step[1] * m[1]).abs() * scale,
    );
    let mut grey = Vec::with_capacity(w * h);
    for y in 0..h {
        for x in 0..w {
            let (c, row) = (x as f64 * scale, y as f64 * scale);
            let gx = (at(c + scale, row) - at((c - scale).max(0.0), row)) / (2.0 * dx);
            let gy = (at(c, row + scale) - at(c, (row - scale).max(0.0))) / (2.0 * dy);
            // The light is along (+1 column, -1 row, +1 up); the surface's normal is (-gx, -gy, 1).
            let shade = ((1.0 - gx + gy) / (1.0 + gx * gx + gy * gy).sqrt()).clamp(0.0, 1.5) / 1.5;
            grey.push((40.0 + 200.0 * shade) as u8);
        }
    }
    Hillshade {
        width: w,
        height: h,
        grey,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Point2, Vector2};
    use crate::terrain::crs::Crs;
    use crate::terrain::raster::PostTransform;

    /// A north-up raster of 30 m posts in metres, elevations from (column, row).
    fn raster(w: usize, h: usize, elevation: impl Fn(usize, usize) -> f32) -> Raster {
        let elevations = (0..h)
            .flat_map(|row| (0..w).map(move |col| (col, row)))
            .map(|(col, row)| elevation(col, row))
            .collect();
        Raster::new(
            w,
            h,
            elevations,
            Crs::from_epsg(32654).unwrap(),
            PostTransform {
                origin: Point2::new(300_000.0, 3_900_000.0),
                step: Vector2::new(30.0, -30.0),
            },
        )
        .unwrap()
    }

    fn mean(shade: &Hillshade) -> f64 {
        shade.grey.iter().map(|&g| g as f64).sum::<f64>() / shade.grey.len() as f64
    }

    #[test]
    fn a_flat_plane_has_one_shade() {
        let shade = hillshade(&raster(20, 10, |_, _| 500.0), 320);
        assert_eq!((shade.width, shade.height), (20, 10));
        assert_eq!(shade.grey.len(), 200);
        assert!(shade.grey.iter().all(|&g| g == shade.grey[0]));
        assert!((40..240).contains(&shade.grey[0]));
    }

    #[test]
    fn a_slope_facing_the_light_is_brighter_than_one_facing_away() {
        // Falling to the east and rising to the south face the north-east light.
        let east = hillshade(&raster(16, 16, |col, _| 1000.0 - 10.0 * col as f32), 320);
        let west = hillshade(&raster(16, 16, |col, _| 10.0 * col as f32), 320);
        assert!(mean(&east) > mean(&west) + 50.0);
        let north = hillshade(&raster(16, 16, |_, row| 10.0 * row as f32), 320);
        let south = hillshade(&raster(16, 16, |_, row| 1000.0 - 10.0 * row as f32), 320);
        assert!(mean(&north) > mean(&south) + 50.0);
        let flat = hillshade(&raster(16, 16, |_, _| 0.0), 320);
        assert!(mean(&east) > mean(&flat) && mean(&flat) > mean(&west));
    }

    #[test]
    fn a_large_raster_is_shaded_at_the_preview_size() {
        let shade = hillshade(&raster(1000, 500, |col, row| (col + row) as f32), 320);
        assert_eq!((shade.width, shade.height), (320, 160));
        assert_eq!(shade.grey.len(), 320 * 160);
    }

    #[test]
    fn voids_shade_as_zero_metres() {
        let shade = hillshade(&raster(8, 8, |_, _| f32::NAN), 320);
        let flat = hillshade(&raster(8, 8, |_, _| 0.0), 320);
        assert_eq!(shade, flat);
    }
}
