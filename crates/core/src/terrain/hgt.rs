//! SRTM `.hgt` reader: a square of 1201 (3 arc-second) or 3601 (1 arc-second) big-endian int16
//! posts, -32768 for voids, positioned by the file name (`N35E138.hgt` has its south-west post at
//! 35 N, 138 E; rows run from north to south). Also inside the zip (`N35E138.hgt.zip`, as the
//! tiles are distributed) or gzip (`.hgt.gz`) they come in.

use crate::geometry::{Point2, Vector2};
use crate::terrain::TerrainError;
use crate::terrain::crs::Crs;
use crate::terrain::raster::{PostTransform, Raster};

const VOID: i16 = -32768;

/// Parses `N35E138` (any case, any extension) into the south-west corner's (lon, lat).
pub fn corner_from_file_name(name: &str) -> Result<[f64; 2], TerrainError> {
    let stem = name.split('.').next().unwrap_or("").to_ascii_uppercase();
    let bad = || {
        TerrainError::Invalid(format!(
            "the .hgt file name {name:?} does not say where it is: expected a name like \
             N35E138.hgt"
        ))
    };
    let bytes = stem.as_bytes();
    if bytes.len() != 7 {
        return Err(bad());
    }
    let lat_sign = match bytes[0] {
        b'N' => 1.0,
        b'S' => -1.0,
        _ => return Err(bad()),
    };
    let lon_sign = match bytes[3] {
        b'E' => 1.0,
        b'W' => -1.0,
        _ => return Err(bad()),
    };
    let lat: f64 = stem[1..3].parse().map_err(|_| bad())?;
    let lon: f64 = stem[4..7].parse().map_err(|_| bad())?;
    if lat > 89.0 || lon > 180.0 {
        return Err(bad());
    }
    Ok([lon_sign * lon, lat_sign * lat])
}

/// The posts along a side of an `.hgt` file of `len` bytes.
fn side_of(len: u64) -> Result<usize, TerrainError> {
    const SMALL: u64 = 1201 * 1201 * 2;
    const LARGE: u64 = 3601 * 3601 * 2;
    match len {
        SMALL => Ok(1201),
        LARGE => Ok(3601),
        n => Err(TerrainError::Invalid(format!(
            "an .hgt file holds 1201 x 1201 or 3601 x 3601 int16 posts ({SMALL} or {LARGE} \
             bytes), this one has {n} bytes"
        ))),
    }
}

/// Refuses a file of `len` bytes before reading it, unless an `.hgt` can be that long.
pub fn check_size(len: u64) -> Result<(), TerrainError> {
    side_of(len).map(|_| ())
}

/// The largest `.hgt` there is, in bytes.
const MAX_BYTES: u64 = 3601 * 3601 * 2;

/// Reads the one `.hgt` inside a zip archive; `archive_name` places it if the entry's own name
/// does not.
pub fn read_hgt_zip<R: std::io::Read + std::io::Seek>(
    source: R,
    archive_name: &str,
) -> Result<Raster, TerrainError> {
    let invalid =
        |e: zip::result::ZipError| TerrainError::Invalid(format!("not a readable zip: {e}"));
    let mut archive = zip::ZipArchive::new(source).map_err(invalid)?;
    let mut entries = Vec::new();
    for i in 0..archive.len() {
        if archive
            .by_index_raw(i)
            .map_err(invalid)?
            .name()
            .to_ascii_lowercase()
            .ends_with(".hgt")
        {
            entries.push(i);
        }
    }
    let [index] = entries[..] else {
        return Err(TerrainError::Invalid(format!(
            "the zip holds {} .hgt files; a DEM archive must hold exactly one",
            entries.len()
        )));
    };
    let mut entry = archive.by_index(index).map_err(invalid)?;
    check_size(entry.size())?;
    let name = entry.name().rsplit('/').next().unwrap_or("").to_string();
    let bytes = read_at_most(&mut entry, MAX_BYTES)?;
    let placed = if corner_from_file_name(&name).is_ok() {
        name
    } else {
        archive_name.to_string()
    };
    read_hgt(&bytes, &placed)
}

/// Reads a gzipped `.hgt` (`N35E138.hgt.gz`).
pub fn read_hgt_gz<R: std::io::Read>(source: R, file_name: &str) -> Result<Raster, TerrainError> {
    let bytes = read_at_most(&mut flate2::read::GzDecoder::new(source), MAX_BYTES)?;
    read_hgt(&bytes, file_name)
}

/// Decompresses up to `limit` bytes; more is an error, before it is held.
fn read_at_most(source: &mut impl std::io::Read, limit: u64) -> Result<Vec<u8>, TerrainError> {
    use std::io::Read;
    let mut bytes = Vec::new();
    source
        .take(limit + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| TerrainError::Invalid(format!("cannot decompress it: {e}")))?;
    if bytes.len() as u64 > limit {
        return Err(TerrainError::Invalid(format!(
            "it decompresses to more than the {limit} bytes an .hgt can have"
        )));
    }
    Ok(bytes)
}

/// Reads an `.hgt` file's bytes, named `file_name`.
pub fn read_hgt(bytes: &[u8], file_name: &str) -> Result<Raster, TerrainError> {
    let side = side_of(bytes.len() as u64)?;
    let [lon, lat] = corner_from_file_name(file_name)?;
    let step_deg = 1.0 / (side - 1) as f64;
    let elevations_m = bytes
        .chunks_exact(2)
        .map(|b| match i16::from_be_bytes([b[0], b[1]]) {
            VOID => f32::NAN,
            e => e as f32,
        })
        .collect();
    Raster::new(
        side,
        side,
        elevations_m,
        Crs::wgs84(),
        PostTransform {
            origin: Point2::new(lon, lat + 1.0),
            step: Vector2::new(step_deg, -step_deg),
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn file_name_gives_the_south_west_corner() {
        assert_eq!(corner_from_file_name("N35E138.hgt").unwrap(), [138.0, 35.0]);
        assert_eq!(
            corner_from_file_name("s12w077.HGT").unwrap(),
            [-77.0, -12.0]
        );
        assert!(corner_from_file_name("fuji.hgt").is_err());
        assert!(corner_from_file_name("X35E138.hgt").is_err());
        assert!(corner_from_file_name("N3aE138.hgt").is_err());
    }

    #[test]
    fn reads_posts_big_endian_with_voids() {
        let side = 1201usize;
        let mut bytes = vec![0u8; side * side * 2];
        // North-west post 1000 m, the next one a void, south-east post 2 m.
        bytes[0..2].copy_from_slice(&1000i16.to_be_bytes());
        bytes[2..4].copy_from_slice(&VOID.to_be_bytes());
        let last = bytes.len() - 2;
        bytes[last..].copy_from_slice(&2i16.to_be_bytes());
        let r = read_hgt(&bytes, "N35E138.hgt").unwrap();
        assert_eq!((r.width, r.height), (1201, 1201));
        assert_eq!(r.at(0, 0), 1000.0);
        assert!(r.at(1, 0).is_nan());
        assert_eq!(r.at(1200, 1200), 2.0);
        assert_eq!(r.lonlat(0.0, 0.0).unwrap(), Point2::new(138.0, 36.0));
        let se = r.lonlat(1200.0, 1200.0).unwrap();
        assert!((se[0] - 139.0).abs() < 1e-12 && (se[1] - 35.0).abs() < 1e-12);
        assert_eq!(r.void_count(), 1);
    }

    #[test]
    fn a_wrong_size_is_a_clear_error() {
        let err = read_hgt(&[0u8; 1000], "N35E138.hgt").unwrap_err();
        assert!(err.to_string().contains("1000 bytes"), "{err}");
    }
}
