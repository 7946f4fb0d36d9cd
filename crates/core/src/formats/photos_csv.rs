//! A survey's photos as CSV, one row per photo, for photogrammetry tools that take geotags
//! from a table: `uav,sortie,time_s,lon,lat,alt_amsl_m,yaw_deg,pitch_deg`. Yaw is clockwise
//! from north (the image's height runs along it, its width across), pitch from the horizon
//! (-90: nadir); the altitude is above the DEM's datum.

use std::fmt::Write as _;

/// The header, exactly.
pub const HEADER: &str = "uav,sortie,time_s,lon,lat,alt_amsl_m,yaw_deg,pitch_deg";

/// One photo's row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhotoRow {
    pub uav: usize,
    /// From 1.
    pub sortie: u32,
    pub time_s: f64,
    pub lon: f64,
    pub lat: f64,
    pub alt_amsl_m: f64,
    pub yaw_deg: f64,
    pub pitch_deg: f64,
}

pub fn write(rows: &[PhotoRow]) -> String {
    let mut s = String::with_capacity(64 * (rows.len() + 1));
    s.push_str(HEADER);
    s.push('\n');
    for r in rows {
        let _ = writeln!(
            s,
            "{},{},{:.2},{:.8},{:.8},{:.2},{:.2},{:.1}",
            r.uav, r.sortie, r.time_s, r.lon, r.lat, r.alt_amsl_m, r.yaw_deg, r.pitch_deg
        );
    }
    s
}

/// The rows of a photos CSV; a wrong header, a short row or a field that is not a number is
/// an error naming its line.
pub fn read(text: &str) -> Result<Vec<PhotoRow>, String> {
    let mut lines = text.lines().enumerate();
    match lines.next() {
        Some((_, h)) if h.trim() == HEADER => {}
        other => {
            return Err(format!(
                "the header is {:?}; a photos CSV starts with {HEADER:?}",
                other.map(|(_, h)| h).unwrap_or("")
            ));
        }
    }
    let mut rows = Vec::new();
    for (k, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        let bad = |what: &str| format!("line {}: {what}", k + 1);
        if f.len() != 8 {
            return Err(bad(&format!("{} fields where the header has 8", f.len())));
        }
        let num = |i: usize| -> Result<f64, String> {
            f[i].parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(&format!("{:?} is not a number", f[i])))
        };
        rows.push(PhotoRow {
            uav: f[0]
                .parse()
                .map_err(|_| bad("the UAV is not a whole number"))?,
            sortie: f[1]
                .parse()
                .map_err(|_| bad("the sortie is not a whole number"))?,
            time_s: num(2)?,
            lon: num(3)?,
            lat: num(4)?,
            alt_amsl_m: num(5)?,
            yaw_deg: num(6)?,
            pitch_deg: num(7)?,
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_round_trip_and_bad_files_name_their_line() {
        let rows = vec![PhotoRow {
            uav: 2,
            sortie: 1,
            time_s: 12.5,
            lon: -118.92653,
            lat: 34.52014,
            alt_amsl_m: 1234.56,
            yaw_deg: 185.0,
            pitch_deg: -90.0,
        }];
        let text = write(&rows);
        assert!(text.starts_with("uav,sortie,time_s,lon,lat,alt_amsl_m,yaw_deg,pitch_deg\n"));
        assert_eq!(read(&text).unwrap(), rows);
        assert!(read("uav,lon\n").unwrap_err().contains("header"));
        let short = format!("{HEADER}\n1,2,3\n");
        assert!(read(&short).unwrap_err().contains("line 2"));
    }
}
