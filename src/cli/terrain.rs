//! `terrasweep terrain ...`

use crate::cli::print_json;
use anyhow::Context;
use std::path::Path;
use terrasweep_core::terrain::{fuji, read_dem};

pub fn info(file: &Path, json: bool) -> anyhow::Result<()> {
    let raster = read_dem(file)?;
    let info = raster
        .info()
        .with_context(|| format!("{}", file.display()))?;
    if json {
        return print_json(&info);
    }
    println!("{}", file.display());
    println!("  size        {} x {} posts", info.width, info.height);
    println!("  crs         {}", info.crs);
    // A user-defined CRS's name is its PROJ string already.
    if info.epsg.is_some() {
        println!("  proj        {}", info.proj_string);
    }
    if let Some(note) = info.accuracy_note {
        println!("  accuracy    {note}");
    }
    let [lon0, lat0, lon1, lat1] = info.bounds_lonlat;
    println!("  bounds      lon {lon0:.5} .. {lon1:.5}, lat {lat0:.5} .. {lat1:.5}");
    println!(
        "  resolution  {:.2} m x {:.2} m",
        info.resolution_m[0], info.resolution_m[1]
    );
    println!(
        "  elevation   {:.1} .. {:.1} m (highest at lon {:.5}, lat {:.5})",
        info.min_m, info.max_m, info.max_lonlat[0], info.max_lonlat[1]
    );
    println!("  voids       {}", info.voids);
    Ok(())
}

pub fn tiles(json: bool) -> anyhow::Result<()> {
    let tiles = fuji::tiles().context("cannot list the Fuji task spaces")?;
    if json {
        return print_json(&serde_json::json!({ "tiles": tiles }));
    }
    println!(
        "tile  UTM square's SW corner  task space's SW corner  relief   mean slope  lowest (AMSL)\n\
         \x20     (54N, the rule's pick)  (lon, lat, east-north)"
    );
    for t in tiles {
        println!(
            "{:>4}  {:>9.0} {:>10.0}    {:.5}, {:.5}    {:>5.0} m   {:>6.1} deg   {:>7.0} m",
            t.index,
            t.corner_utm_m[0],
            t.corner_utm_m[1],
            t.corner_lonlat[0],
            t.corner_lonlat[1],
            t.relief_m,
            t.mean_slope_deg,
            t.base_elevation_m
        );
    }
    Ok(())
}
