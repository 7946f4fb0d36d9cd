//! ESRI ASCII grid (`.asc`, GDAL's AAIGrid) reader: a header of `ncols`, `nrows`,
//! `xllcorner`/`xllcenter`, `yllcorner`/`yllcenter`, `cellsize` (or `dx` and `dy`) and an optional
//! `NODATA_value`, then the posts as text, row by row from the north. The CRS comes from the
//! `.prj` beside it (WKT, as ESRI and GDAL write it).

use crate::geometry::{Point2, Vector2};
use crate::terrain::TerrainError;
use crate::terrain::crs::Crs;
use crate::terrain::raster::{PostTransform, Raster};
use std::io::BufRead;

/// The longest header line or value accepted: a grid's lines are short, a hostile file's
/// need not be.
const MAX_TOKEN_BYTES: usize = 64;

/// Reads a grid of `file_bytes` bytes from `source`, in `crs`.
pub fn read_ascii_grid<R: BufRead>(
    mut source: R,
    file_bytes: u64,
    crs: Crs,
) -> Result<Raster, TerrainError> {
    let mut tokens = Tokens::new(&mut source);
    let mut header: Vec<(String, f64)> = Vec::new();
    // The header is the leading `key value` pairs; the first number where a key should be is
    // the first post.
    let first_value = loop {
        let Some(token) = tokens.next()? else {
            return Err(TerrainError::Invalid("the grid ends in its header".into()));
        };
        if let Ok(v) = token.parse::<f64>() {
            break v;
        }
        let key = token.to_ascii_lowercase();
        let value = tokens
            .next()?
            .and_then(|t| t.parse::<f64>().ok())
            .ok_or_else(|| {
                TerrainError::Invalid(format!("the header's {key} has no numeric value"))
            })?;
        if header.iter().any(|(k, _)| *k == key) {
            return Err(TerrainError::Invalid(format!(
                "the header names {key} twice"
            )));
        }
        header.push((key, value));
    };
    let get = |key: &str| header.iter().find(|(k, _)| k == key).map(|(_, v)| *v);
    let count = |key: &str| -> Result<u64, TerrainError> {
        match get(key) {
            Some(v) if v >= 1.0 && v.fract() == 0.0 && v < 1e9 => Ok(v as u64),
            Some(v) => Err(TerrainError::Invalid(format!(
                "{key} {v} is not a post count"
            ))),
            None => Err(TerrainError::Invalid(format!("the header has no {key}"))),
        }
    };
    let (cols, rows) = (count("ncols")?, count("nrows")?);
    Raster::check_dimensions(cols, rows)?;
    // Every post takes at least two bytes (a digit and a separator): a header that promises
    // more posts than that is refused before room is made for them.
    if cols * rows > file_bytes / 2 + 1 {
        return Err(TerrainError::Invalid(format!(
            "the header promises {cols} x {rows} posts but the file has only {file_bytes} bytes"
        )));
    }
    let (dx, dy) = match (get("cellsize"), get("dx"), get("dy")) {
        (Some(c), None, None) => (c, c),
        (None, Some(dx), Some(dy)) => (dx, dy),
        _ => {
            return Err(TerrainError::Invalid(
                "the header needs either cellsize or both dx and dy".into(),
            ));
        }
    };
    if !(dx > 0.0 && dy > 0.0 && dx.is_finite() && dy.is_finite()) {
        return Err(TerrainError::Invalid(format!(
            "the cell size {dx} x {dy} is not positive"
        )));
    }
    // The lower-left corner of the grid's cells, or the centre of its lower-left post.
    let (x0, y0) = match (
        (get("xllcorner"), get("xllcenter")),
        (get("yllcorner"), get("yllcenter")),
    ) {
        ((Some(x), None), (Some(y), None)) => (x + 0.5 * dx, y + 0.5 * dy),
        ((None, Some(x)), (None, Some(y))) => (x, y),
        _ => {
            return Err(TerrainError::Invalid(
                "the header needs xllcorner and yllcorner, or xllcenter and yllcenter".into(),
            ));
        }
    };
    let nodata = get("nodata_value");
    let total = (cols * rows) as usize;
    let mut elevations_m = Vec::with_capacity(total);
    let post = |v: f64| {
        let void =
            nodata.is_some_and(|nd| v == nd) || !v.is_finite() || v.abs() > f64::from(f32::MAX);
        if void { f32::NAN } else { v as f32 }
    };
    elevations_m.push(post(first_value));
    while elevations_m.len() < total {
        let Some(token) = tokens.next()? else {
            return Err(TerrainError::Invalid(format!(
                "the grid ends after {} of its {total} posts",
                elevations_m.len()
            )));
        };
        let v = token.parse::<f64>().map_err(|_| {
            TerrainError::Invalid(format!(
                "post {} is {token:?}, not a number",
                elevations_m.len() + 1
            ))
        })?;
        elevations_m.push(post(v));
    }
    if let Some(extra) = tokens.next()? {
        return Err(TerrainError::Invalid(format!(
            "the grid has more than its {total} posts (then {extra:?})"
        )));
    }
    let north_post = y0 + (rows - 1) as f64 * dy;
    Raster::new(
        cols as usize,
        rows as usize,
        elevations_m,
        crs,
        PostTransform {
            origin: Point2::new(x0, north_post),
            step: Vector2::new(dx, -dy),
        },
    )
}

/// Whitespace-separated tokens of a text, each at most [`MAX_TOKEN_BYTES`].
struct Tokens<'a, R: BufRead> {
    source: &'a mut R,
    token: Vec<u8>,
}

impl<'a, R: BufRead> Tokens<'a, R> {
    fn new(source: &'a mut R) -> Self {
        Tokens {
            source,
            token: Vec::new(),
        }
    }

    fn next(&mut self) -> Result<Option<String>, TerrainError> {
        self.token.clear();
        loop {
            let buf = self
                .source
                .fill_buf()
                .map_err(|e| TerrainError::Invalid(format!("cannot read the grid: {e}")))?;
            if buf.is_empty() {
                break;
            }
            let mut used = 0;
            let mut done = false;
            for &b in buf {
                used += 1;
                if b.is_ascii_whitespace() {
                    if !self.token.is_empty() {
                        done = true;
                        break;
                    }
                } else {
                    if self.token.len() == MAX_TOKEN_BYTES {
                        return Err(TerrainError::Invalid(format!(
                            "the grid has a word longer than {MAX_TOKEN_BYTES} bytes"
                        )));
                    }
                    self.token.push(b);
                }
            }
            self.source.consume(used);
            if done {
                break;
            }
        }
        if self.token.is_empty() {
            return Ok(None);
        }
        std::str::from_utf8(&self.token)
            .map(|t| Some(t.to_string()))
            .map_err(|_| TerrainError::Invalid("the grid is not text".into()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> Result<Raster, TerrainError> {
        read_ascii_grid(text.as_bytes(), text.len() as u64, Crs::wgs84())
    }

    #[test]
    fn a_grid_is_its_header_and_rows_from_the_north() {
        let r = read(
            "ncols 3\nNROWS 2\nxllcorner 138.0\nyllcorner 35.0\ncellsize 0.5\nNODATA_value -9999\n\
             1 2 3\n4 -9999 6\n",
        )
        .unwrap();
        assert_eq!((r.width, r.height), (3, 2));
        assert_eq!(r.at(0, 0), 1.0);
        assert!(r.at(1, 1).is_nan());
        // The north-west post's centre: half a cell in from the corners' extent.
        assert_eq!(r.transform.origin, Point2::new(138.25, 35.75));
        assert_eq!(r.transform.step, Vector2::new(0.5, -0.5));
        let centred = read("ncols 2 nrows 2 xllcenter 10 yllcenter 20 dx 2 dy 3 5 6 7 8").unwrap();
        assert_eq!(centred.transform.origin, Point2::new(10.0, 23.0));
        assert_eq!(centred.at(1, 1), 8.0);
    }

    #[test]
    fn broken_grids_are_clear_errors() {
        for (text, says) in [
            (
                "ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 3",
                "ends after 3",
            ),
            (
                "ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 3 4 5",
                "more than",
            ),
            (
                "ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 x 3 4",
                "\"x\"",
            ),
            (
                "ncols 2\nnrows 2\nxllcorner 0\ncellsize 1\n1 2 3 4",
                "yllcorner",
            ),
            (
                "ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize -1\n1 2 3 4",
                "positive",
            ),
            (
                "ncols 100000\nnrows 100000\nxllcorner 0\nyllcorner 0\ncellsize 1\n1",
                "more than",
            ),
            (
                "ncols 3000\nnrows 3000\nxllcorner 0\nyllcorner 0\ncellsize 1\n1",
                "only",
            ),
            (
                "ncols 2.5\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2",
                "not a post count",
            ),
            ("ncols", "no numeric value"),
            ("", "ends in its header"),
        ] {
            let err = read(text).unwrap_err().to_string();
            assert!(err.contains(says), "{text:?}: {err}");
        }
    }
}
