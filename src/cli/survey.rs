//! `terrasweep survey`: a mapping survey planned on the terrain and the flat way, verified on
//! the area's cells, the terrain plan flown in the simulator, and its files written.

use crate::cli::{MissionArgs, print_json};
use anyhow::Context as _;
use clap::Args;
use std::path::PathBuf;
use std::sync::Arc;
use terrasweep_core::lock::{FolderLock, LOCK_FILE};
use terrasweep_core::survey::camera::Camera;
use terrasweep_core::survey::report::PlanReport;
use terrasweep_core::survey::targets::Targets;
use terrasweep_core::survey::{self, output};

#[derive(Debug, Args)]
pub struct SurveyArgs {
    /// The terrain (fuji:N or dem:FILE), the area (--area, required), no-fly zones, the
    /// scenario and UAV losses (--fail), as for `simulate`.
    #[command(flatten)]
    pub mission: MissionArgs,
    /// A built-in camera (mavic3e, phantom4rtk, zenmuse-p1-35) or a camera file (TOML:
    /// sensor_width_mm, sensor_height_mm, focal_length_mm, image_width_px, image_height_px,
    /// and optionally min_interval_s, gimbal_pitch_deg); the scenario's [camera] without it.
    #[arg(long, value_name = "NAME|FILE")]
    pub camera: Option<String>,
    /// Ground sampling distance on the ground, cm per pixel.
    #[arg(long, value_name = "CM")]
    pub gsd_cm: f64,
    /// Front overlap between photos along a line, a share (0.8 for 80 %).
    #[arg(long, value_name = "F")]
    pub front_overlap: f64,
    /// Side overlap between neighbouring lines, a share (0.7 for 70 %).
    #[arg(long, value_name = "S")]
    pub side_overlap: f64,
    /// Number of UAVs (1-64), overriding the scenario's.
    #[arg(long)]
    pub uavs: Option<usize>,
    /// Seed of the start positions, overriding the scenario's.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Plans only the flat way (one altitude above the takeoff, level ground's spacings) and
    /// exports that plan.
    #[arg(long)]
    pub flat: bool,
    /// The folder the plans, photos.csv, survey.kml, coverage.tif and report.json go to.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Prints report.json on stdout instead of the summary.
    #[arg(long)]
    pub json: bool,
}

pub fn survey(args: SurveyArgs) -> anyhow::Result<()> {
    let (scenario, base_dir) = super::mission::scenario_from(&args.mission, |s| {
        if let Some(n) = args.uavs {
            s.fleet.uavs = n;
        }
        if let Some(seed) = args.seed {
            s.fleet.seed = seed;
        }
    })?;
    let camera = Camera::chosen(args.camera.as_deref(), scenario.camera.as_ref())?;
    let targets = Targets::checked(
        args.gsd_cm,
        args.front_overlap,
        args.side_overlap,
        scenario.survey.height_tolerance,
        &camera,
        scenario.flight.band(),
    )?;
    targets.check_interval(&camera, scenario.flight.max_speed_horizontal_mps)?;
    // One writer per folder (README "One writer per folder"), from before the planning, so a
    // second survey into DIR is refused at once; a folder this run made is gone again if the
    // planning fails.
    let existed = args.out.exists();
    let lock = FolderLock::acquire(&args.out)?;
    let outcome = match survey::mission_for(scenario, &base_dir, &camera, args.gsd_cm)
        .and_then(|mission| survey::survey(Arc::new(mission), camera, targets, args.flat))
    {
        Ok(o) => o,
        Err(e) => {
            drop(lock);
            if !existed {
                let _ = std::fs::remove_file(args.out.join(LOCK_FILE));
                let _ = std::fs::remove_dir(&args.out);
            }
            return Err(e.into());
        }
    };
    let report_json = serde_json::to_string_pretty(&outcome.report)?;
    let (plan, verification, flight) = outcome.chosen();
    let files = output::files(
        &outcome.mission,
        &outcome.camera,
        plan,
        flight,
        verification,
        &report_json,
    )?;
    let paths = output::write(&args.out, &files)
        .with_context(|| format!("writing the survey into {}", args.out.display()))?;
    if args.json {
        return print_json(&outcome.report);
    }
    print_summary(&outcome, paths.len(), &args.out);
    Ok(())
}

fn print_summary(o: &survey::Outcome, files: usize, out: &std::path::Path) {
    let r = &o.report;
    let m = &o.mission;
    println!(
        "survey on {}: {} UAVs, {}, {} cm at {:.1} m above the ground ({:.1}-{:.1} m), {:.0} % front, {:.0} % side",
        m.terrain.name,
        r.uavs,
        o.camera.name,
        r.targets.gsd_cm,
        r.figures.height_agl_m,
        r.targets.height_window_m[0],
        r.targets.height_window_m[1],
        100.0 * r.targets.front_overlap,
        100.0 * r.targets.side_overlap,
    );
    println!(
        "  the area: {} cells of {} m, relief {:.0} m, slopes up to {:.0} degrees ({:.0} % at 20 or more)",
        r.figures.cells,
        r.cell_size_m,
        r.ground.relief_m,
        r.ground.max_slope_deg,
        100.0 * r.ground.share_over_20_deg
    );
    let chosen = if r.plan == "terrain" {
        "terrain-following"
    } else {
        "flat (exported)"
    };
    println!("  {:<44}{chosen:<28}flat (one altitude)", "");
    let row = |label: &str, f: &dyn Fn(&PlanReport) -> String| {
        println!("  {label:<44}{:<28}{}", f(&r.figures), f(&r.flat));
    };
    row("images", &|p| p.images.to_string());
    row("completion time", &|p| match p.completion_time_s {
        Some(t) => format!("{t:.0} s ({})", if p.flown { "flown" } else { "planned" }),
        None => "not finished".into(),
    });
    row("planned: equal-time split / searched", &|p| {
        format!(
            "{:.0} / {:.0} s",
            p.split.equal_time_planned_s, p.split.searched_planned_s
        )
    });
    row("sorties per UAV", &|p| {
        p.sorties
            .iter()
            .map(|n| n.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    });
    row("photos per cell: min / p5 / median", &|p| {
        format!(
            "{:.0} / {:.0} / {:.0}",
            p.overlap_count.min, p.overlap_count.p5, p.overlap_count.p50
        )
    });
    row("best GSD, cm: p50 / max", &|p| {
        format!("{:.2} / {:.2}", p.gsd_cm.p50, p.gsd_cm.max)
    });
    row(
        &format!(
            "area meeting targets (>= {}, <= {:.2} cm)",
            r.targets.min_photos, r.targets.max_gsd_cm
        ),
        &|p| format!("{:.1} %", 100.0 * p.area_meeting_targets),
    );
    row("photo height above ground, m", &|p| {
        format!(
            "{:.1}-{:.1}",
            p.photo_height_agl_m.min, p.photo_height_agl_m.max
        )
    });
    row("photos off the height window", &|p| {
        let below = if p.photos_below_ground > 0 {
            format!(" ({} under the ground)", p.photos_below_ground)
        } else {
            String::new()
        };
        format!("{}{below}", p.photos_outside_height_tolerance)
    });
    row("fastest climb or descent, m/s", &|p| {
        format!("{:.2}", p.max_vertical_speed_mps)
    });
    row("waypoints (dense points)", &|p| {
        format!("{} ({})", p.waypoints, p.dense_points)
    });
    for s in &r.figures.shortfalls {
        println!(
            "  falls short: {:.1} % of the area ({} cells) {}, around lon {:.5}, lat {:.5}",
            100.0 * s.share,
            s.cells,
            s.says,
            s.centre[0],
            s.centre[1]
        );
    }
    println!(
        "  planned in {:.1} s, verified in {:.1} s, flown in {:.1} s",
        r.timings_s.plan_s, r.timings_s.verify_s, r.timings_s.fly_s
    );
    println!("wrote {files} files into {}", out.display());
}
