//! MAVLink against independent implementations (`bash scripts/setup` installs them into
//! .mavlink/): MAVSDK (its C++ library, through PyPI's mavsdk) and pymavlink, on loopback.
//! - out: MAVSDK's telemetry and a pymavlink ground station see the simulated fleet, and
//!   pymavlink downloads each vehicle's mission;
//! - upload: to MAVSDK's MissionRawServer, and to pymavlink vehicles that drop every fifth
//!   message, duplicate every message, refuse or never answer;
//! - in: pymavlink vehicles played into the app's `--mavlink-in` are drawn in its snapshot.

use crate::common::{Scratch, terrasweep};
use std::net::UdpSocket;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};
use terrasweep_core::formats::qgc_plan::{self, Plan, PlanItem};
use terrasweep_core::geometry::Point2;
use terrasweep_core::scenario::Scenario;
use terrasweep_core::sim::Mission;

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

pub(crate) fn python() -> PathBuf {
    let p = repo().join(".mavlink/venv/bin/python");
    assert!(
        p.exists(),
        "{} is missing: bash scripts/setup installs the MAVLink test clients",
        p.display()
    );
    p
}

pub(crate) fn script(name: &str) -> PathBuf {
    repo().join("tests/mavlink").join(name)
}

/// A loopback UDP port nobody holds now.
pub(crate) fn free_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A child process killed when the test is done with it.
pub(crate) struct Running(Child);

impl Drop for Running {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn spawn_terrasweep(args: &[&str]) -> Running {
    Running(
        Command::new(env!("CARGO_BIN_EXE_terrasweep"))
            .args(args)
            .current_dir(repo())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    )
}

pub(crate) fn spawn_python(args: &[&str]) -> Running {
    Running(
        Command::new(python())
            .args(args)
            .current_dir(repo())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    )
}

/// Runs a client script to its end (killed after `limit`), its JSON report from stdout.
pub(crate) fn run_python_json(args: &[&str], limit: Duration) -> serde_json::Value {
    python_json(spawn_python_piped(args), args, limit)
}

fn spawn_python_piped(args: &[&str]) -> Child {
    Command::new(python())
        .args(args)
        .current_dir(repo())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// A client script's JSON report, once it has ended (killed after `limit`).
fn python_json(mut child: Child, args: &[&str], limit: Duration) -> serde_json::Value {
    let started = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if started.elapsed() > limit {
            let _ = child.kill();
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "{args:?} printed no JSON ({e}): {}",
            String::from_utf8_lossy(&out.stdout)
        )
    })
}

/// The paper mission's task space (Fuji tile 0) as latitude and longitude bounds.
fn task_space_box() -> ([f64; 2], [f64; 2]) {
    let mission = Mission::new(Scenario::default(), repo()).unwrap();
    let terrain = &mission.terrain;
    let georef = terrain.georef.as_ref().unwrap();
    let s = terrain.size_m;
    let corners: Vec<Point2> = [(0.0, 0.0), (s, 0.0), (0.0, s), (s, s)]
        .iter()
        .map(|&(x, y)| georef.lonlat_from_local(Point2::new(x, y)))
        .collect();
    let lat = corners.iter().map(|c| c.y);
    let lon = corners.iter().map(|c| c.x);
    (
        [
            lat.clone().fold(f64::MAX, f64::min),
            lat.fold(f64::MIN, f64::max),
        ],
        [
            lon.clone().fold(f64::MAX, f64::min),
            lon.fold(f64::MIN, f64::max),
        ],
    )
}

fn inside(b: &([f64; 2], [f64; 2]), lat: f64, lon: f64) -> bool {
    // A UAV may stand a little beyond the edge (its fence allows one step of slack).
    let slack = 0.0005;
    (b.0[0] - slack..=b.0[1] + slack).contains(&lat)
        && (b.1[0] - slack..=b.1[1] + slack).contains(&lon)
}

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("{v} is not a number"))
}

#[test]
fn mavsdk_sees_every_simulated_uav_as_a_system_in_the_task_space_with_a_falling_battery() {
    let port = free_port();
    let _sim = spawn_terrasweep(&[
        "simulate",
        "--mavlink",
        &format!("udpout:127.0.0.1:{port}"),
        "--realtime",
        "20",
    ]);
    let report = run_python_json(
        &[
            script("mavsdk_telemetry.py").to_str().unwrap(),
            "--url",
            &format!("udpin://127.0.0.1:{port}"),
            "--systems",
            "4",
            "--seconds",
            "4",
        ],
        Duration::from_secs(60),
    );
    let systems = report["systems"].as_object().unwrap();
    let ids: Vec<&str> = systems.keys().map(String::as_str).collect();
    assert_eq!(ids, ["1", "2", "3", "4"], "{report}");
    let b = task_space_box();
    for (id, s) in systems {
        assert_eq!(s["autopilot"], true, "system {id}: {s}");
        assert!(f(&s["positions"]) >= 12.0, "system {id}: {s}");
        for key in ["first_position", "last_position"] {
            let p = &s[key];
            assert!(
                inside(&b, f(&p[0]), f(&p[1])),
                "system {id}'s {key} {p} is outside {b:?}"
            );
        }
        assert!(
            f(&s["last_battery"]) < f(&s["first_battery"]),
            "system {id}'s battery does not fall: {s}"
        );
    }
}

#[test]
fn pymavlink_sees_each_vehicles_heartbeat_and_telemetry_and_downloads_its_mission_intact() {
    let port = free_port();
    let _sim = spawn_terrasweep(&[
        "simulate",
        "--mavlink",
        &format!("udpout:127.0.0.1:{port}"),
        "--mavlink-sysid-base",
        "11",
        "--realtime",
        "20",
    ]);
    let listen = |seconds: &str, download: bool| {
        let url = format!("udpin:127.0.0.1:{port}");
        let mut args = vec![
            script("gcs.py").to_str().unwrap().to_string(),
            "--url".into(),
            url,
            "--systems".into(),
            "4".into(),
            "--seconds".into(),
            seconds.into(),
        ];
        if download {
            args.push("--download".into());
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        run_python_json(&args, Duration::from_secs(90))
    };
    let heard = listen("4", true);
    let vehicles = heard.as_object().unwrap();
    let ids: Vec<&str> = vehicles.keys().map(String::as_str).collect();
    assert_eq!(ids, ["11", "12", "13", "14"], "{heard}");
    let b = task_space_box();
    for (id, v) in vehicles {
        let hb = &v["heartbeat"];
        assert_eq!(hb["type"], 2, "{id}: a quadrotor: {hb}");
        assert_ne!(hb["autopilot"], 8, "{id}: an autopilot, not INVALID: {hb}");
        assert_eq!(hb["armed"], true, "{id} flies, so it is armed: {hb}");
        assert_eq!(hb["system_status"], 4, "{id}: MAV_STATE_ACTIVE: {hb}");
        assert_eq!(hb["component"], 1);
        assert!(f(&v["position_hz"]) >= 4.0, "{id}: {v}");
        assert!(f(&v["attitude_hz"]) >= 4.0, "{id}: {v}");
        assert_eq!(v["landed_state"], 2, "{id}: in the air: {v}");
        for kind in [
            "SYS_STATUS",
            "BATTERY_STATUS",
            "EXTENDED_SYS_STATE",
            "MISSION_CURRENT",
        ] {
            assert!(f(&v["counts"][kind]) >= 2.0, "{id}: {kind} at 1 Hz: {v}");
        }
        let p = &v["last_position"];
        assert!(inside(&b, f(&p[0]), f(&p[1])), "{id} at {p}");
        assert!(f(&p[3]) > 10.0, "{id}: height above take-off {p}");
        // The mission: whole, every item a waypoint in the task space, the lawnmower's route
        // (the points flown so far, then the DPs still to fly) a DP apart or more.
        let mission = &v["mission"];
        assert!(mission.get("error").is_none(), "{id}: {mission}");
        let items = mission["items"].as_array().unwrap();
        assert_eq!(f(&mission["count"]) as usize, items.len());
        assert!(items.len() >= 20, "{id}: {} items", items.len());
        for it in items {
            assert_eq!(it[0], 16, "{id}: MAV_CMD_NAV_WAYPOINT: {it}");
            assert!(inside(&b, f(&it[2]), f(&it[3])), "{id}: item {it}");
        }
        let current = &v["mission_current"];
        assert!(
            f(&current[0]) < f(&current[1]),
            "{id}: MISSION_CURRENT {current}"
        );
    }
    // The ground station goes away and comes back: the fleet is there at once, as before.
    std::thread::sleep(Duration::from_secs(1));
    let again = listen("2", false);
    assert_eq!(again.as_object().unwrap().len(), 4, "{again}");
    for v in again.as_object().unwrap().values() {
        assert!(f(&v["position_hz"]) >= 4.0, "{v}");
    }
}

/// A plan of `n` waypoints around Fuji's tile 0, with a geofence (the area as inclusion, one
/// hole as exclusion) and a rally point, as `export` writes them.
fn test_plan(path: &Path, n: usize) {
    use geo::polygon;
    let (lat, lon) = (35.3450, 138.6160);
    let mut area = polygon![(x: lon - 0.01, y: lat - 0.01), (x: lon + 0.01, y: lat - 0.01),
        (x: lon + 0.01, y: lat + 0.01), (x: lon - 0.01, y: lat + 0.01)];
    area.interiors_push(
        polygon![(x: lon, y: lat), (x: lon + 0.001, y: lat), (x: lon + 0.001, y: lat + 0.001)]
            .exterior()
            .clone(),
    );
    let items = (0..n)
        .map(|k| {
            PlanItem::waypoint(
                lon + 1e-4 * k as f64,
                lat + 3e-5 * k as f64,
                900.0 + k as f64,
            )
        })
        .chain([PlanItem {
            command: qgc_plan::MAV_CMD_NAV_RETURN_TO_LAUNCH,
            ..PlanItem::waypoint(0.0, 0.0, 0.0)
        }])
        .collect();
    let plan = Plan {
        items,
        home: [lon, lat, 850.0],
        inclusion: vec![area],
        exclusion: vec![],
        rally: vec![[lon, lat, 850.0]],
    };
    std::fs::write(path, qgc_plan::write(&plan)).unwrap();
}

/// The lists a pymavlink vehicle holds, as MAVLink items: [frame, command, p1-p4, x, y, z,
/// autocontinue] per item.
fn held(path: &Path, sysid: u8) -> Vec<Vec<serde_json::Value>> {
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
    (0..3)
        .map(|k| {
            v["held"][sysid.to_string()][k.to_string()]
                .as_array()
                .cloned()
                .unwrap_or_default()
        })
        .collect()
}

/// What the plan file says each list is, in the held form's fields that matter: command,
/// latitude and longitude in 1e-7 degrees, altitude.
fn expected_lists(plan: &Path) -> [Vec<(u64, i64, i64, f64)>; 3] {
    let text = std::fs::read_to_string(plan).unwrap();
    let p = qgc_plan::read_protocol_plan(&text).unwrap();
    let of = |items: &[qgc_plan::ProtocolItem]| {
        items
            .iter()
            .map(|i| {
                let e7 = |d: f64| {
                    if d.is_finite() {
                        (d * 1e7).round() as i64
                    } else {
                        0
                    }
                };
                (
                    u64::from(i.command),
                    e7(i.params[4]),
                    e7(i.params[5]),
                    i.params[6] as f32 as f64,
                )
            })
            .collect::<Vec<_>>()
    };
    [of(&p.mission), of(&p.fence), of(&p.rally)]
}

fn assert_vehicle_holds_the_plan(held_json: &Path, sysid: u8, plan: &Path) {
    let held = held(held_json, sysid);
    let expected = expected_lists(plan);
    for (k, (got, want)) in held.iter().zip(&expected).enumerate() {
        assert_eq!(
            got.len(),
            want.len(),
            "list {k}: {} items held, {} planned",
            got.len(),
            want.len()
        );
        for (g, w) in got.iter().zip(want) {
            let g = (
                g[1].as_u64().unwrap(),
                g[6].as_i64().unwrap(),
                g[7].as_i64().unwrap(),
                f(&g[8]),
            );
            let w_alt = if w.3.is_nan() { 0.0 } else { w.3 };
            assert_eq!((g.0, g.1, g.2), (w.0, w.1, w.2), "list {k}");
            assert!(
                (g.3 - w_alt).abs() < 1e-3 || (g.3.is_nan() && w.3.is_nan()),
                "list {k}: {g:?} {w:?}"
            );
        }
    }
}

pub(crate) fn upload(plans: &[&Path], port: u16, extra: &[&str]) -> Output {
    let url = format!("udpout:127.0.0.1:{port}");
    let mut args: Vec<&str> = vec!["upload"];
    args.extend(plans.iter().map(|p| p.to_str().unwrap()));
    args.extend(["--to", &url]);
    args.extend(extra);
    terrasweep(&args)
}

/// Waits for a vehicle script to write its report (it does at the end of its --seconds).
pub(crate) fn wait_for_file(path: &Path, limit: Duration) {
    let started = Instant::now();
    while !path.exists() {
        assert!(started.elapsed() < limit, "{} never came", path.display());
        std::thread::sleep(Duration::from_millis(100));
    }
    std::thread::sleep(Duration::from_millis(200));
}

#[test]
fn plans_uploaded_to_pymavlink_vehicles_that_drop_or_duplicate_messages_arrive_intact() {
    let dir = Scratch::new("mavlink-upload");
    let (one, two) = (dir.path("uav0.plan"), dir.path("uav1.plan"));
    test_plan(&one, 30);
    test_plan(&two, 12);
    for fault in [&["--drop-every", "5"][..], &["--duplicate"][..]] {
        let port = free_port();
        let held_json = dir.path(&format!("held{}.json", fault[0]));
        let url = format!("udpin:127.0.0.1:{port}");
        let mut args = vec![
            script("vehicle.py").to_str().unwrap().to_string(),
            "--url".into(),
            url,
            "--sysids".into(),
            "1,2".into(),
            "--seconds".into(),
            "60".into(),
            "--out".into(),
            held_json.to_str().unwrap().to_string(),
        ];
        args.extend(fault.iter().map(|s| s.to_string()));
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let _vehicles = spawn_python(&args);
        std::thread::sleep(Duration::from_millis(800));
        let out = upload(&[&one, &two], port, &["--timeout", "0.3"]);
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{fault:?}: {}{stdout}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(
            stdout.contains("vehicle 1: ")
                && stdout.contains(
                    "(mission 31 items, geofence 7, rally points 1) uploaded and read back intact"
                )
                && stdout.contains("vehicle 2: "),
            "{stdout}"
        );
        if fault[0] == "--drop-every" {
            assert!(
                !stdout.contains("; 0 messages sent again"),
                "drops cost retries: {stdout}"
            );
        }
        // What each vehicle holds, as it tells it, is the plan item for item.
        assert_vehicle_holds_the_plan(&held_json, 1, &one);
        assert_vehicle_holds_the_plan(&held_json, 2, &two);
    }
}

#[test]
fn a_vehicle_that_refuses_or_never_answers_ends_the_upload_in_one_clear_error() {
    let dir = Scratch::new("mavlink-refused");
    let plan = dir.path("uav0.plan");
    test_plan(&plan, 10);
    let cases: [(&[&str], &str); 3] = [
        (
            &["--nack"],
            "vehicle 1 refused its mission: MAV_MISSION_ERROR",
        ),
        (
            &["--silent"],
            "vehicle 1 did not answer the mission upload (0 of 11 items sent)",
        ),
        (&[], "vehicle 1 was not heard (no HEARTBEAT in 3 s)"),
    ];
    for (fault, message) in cases {
        let port = free_port();
        let _vehicle = (!fault.is_empty()).then(|| {
            let mut args = vec![
                script("vehicle.py").to_str().unwrap().to_string(),
                "--url".into(),
                format!("udpin:127.0.0.1:{port}"),
                "--seconds".into(),
                "20".into(),
            ];
            args.extend(fault.iter().map(|s| s.to_string()));
            let args: Vec<&str> = args.iter().map(String::as_str).collect();
            spawn_python(&args)
        });
        std::thread::sleep(Duration::from_millis(800));
        let out = upload(&[&plan], port, &["--timeout", "0.2", "--tries", "3"]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{fault:?}: {stderr}");
        assert!(stderr.contains(message), "{fault:?}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "one error line: {stderr}");
        assert!(!stderr.contains("panicked"));
        assert!(
            !String::from_utf8_lossy(&out.stdout).contains("uploaded"),
            "nothing reported as done"
        );
    }
}

#[test]
fn a_plan_uploaded_to_mavsdks_mission_raw_server_arrives_intact() {
    let dir = Scratch::new("mavlink-mavsdk-upload");
    // The paper mission flown and exported as the operator would: UAV 0's plan.
    let csv = dir.path("flown.csv");
    let out = terrasweep(&["simulate", "--trajectory", csv.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = terrasweep(&[
        "export",
        "--trajectory",
        csv.to_str().unwrap(),
        "--format",
        "qgc",
        "--out",
        dir.path("paper.plan").to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let plan = dir.path("paper-uav0.plan");
    let port = free_port();
    let received = dir.path("received.json");
    let _autopilot = spawn_python(&[
        script("mavsdk_vehicle.py").to_str().unwrap(),
        "--url",
        &format!("udpin://127.0.0.1:{port}"),
        "--out",
        received.to_str().unwrap(),
        "--seconds",
        "60",
    ]);
    std::thread::sleep(Duration::from_millis(1500));
    let out = upload(&[&plan], port, &[]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}{stdout}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("uploaded and read back intact"), "{stdout}");
    wait_for_file(&received, Duration::from_secs(10));
    let got: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&received).unwrap()).unwrap();
    let items = got[0]["items"].as_array().unwrap();
    let [mission, _, _] = expected_lists(&plan);
    assert!(mission.len() >= 10, "{} items", mission.len());
    assert_eq!(items.len(), mission.len());
    for (k, (g, w)) in items.iter().zip(&mission).enumerate() {
        assert_eq!(f(&g[0]) as usize, k, "seq");
        assert_eq!(
            (
                g[2].as_u64().unwrap(),
                g[7].as_i64().unwrap(),
                g[8].as_i64().unwrap()
            ),
            (w.0, w.1, w.2),
            "item {k}"
        );
        assert!(
            (f(&g[9]) - w.3).abs() < 1e-3,
            "item {k}: altitude {} against {}",
            g[9],
            w.3
        );
    }
}

#[test]
fn vehicles_played_into_the_apps_mavlink_in_are_drawn_over_the_terrain_and_its_fleet_goes_out() {
    let dir = Scratch::new("mavlink-app");
    let png = dir.path("shot.png");
    let (port_in, port_out) = (free_port(), free_port());
    // Two vehicles circling the task space's centre, 120 m above its ground.
    let mission = Mission::new(Scenario::default(), repo()).unwrap();
    let t = &mission.terrain;
    let c = t.size_m / 2.0;
    let centre = t
        .georef
        .as_ref()
        .unwrap()
        .lonlat_from_local(Point2::new(c, c));
    let alt = t.elevation_m(c, c) + t.base_elevation_m + 120.0;
    let _vehicles = spawn_python(&[
        script("vehicle.py").to_str().unwrap(),
        "--url",
        &format!("udpout:127.0.0.1:{port_in}"),
        "--sysids",
        "21,22",
        "--seconds",
        "120",
        "--fly",
        &format!("{},{},{alt}", centre.y, centre.x),
    ]);
    let app = Command::new(env!("CARGO_BIN_EXE_terrasweep"))
        .args([
            "app",
            "--render",
            "offscreen",
            "--view",
            "top",
            "--frames",
            "90",
            "--size",
            "1280x720",
            "--out",
            png.to_str().unwrap(),
            "--mavlink-in",
            &format!("udpin:127.0.0.1:{port_in}"),
            "--mavlink",
            &format!("udpout:127.0.0.1:{port_out}"),
        ])
        .current_dir(repo())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Meanwhile a ground station sees the app's fleet.
    let heard = run_python_json(
        &[
            script("gcs.py").to_str().unwrap(),
            "--url",
            &format!("udpin:127.0.0.1:{port_out}"),
            "--systems",
            "4",
            "--seconds",
            "3",
        ],
        Duration::from_secs(120),
    );
    let out = app.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert_eq!(
        heard.as_object().unwrap().len(),
        4,
        "the app's fleet: {heard}"
    );
    for id in [21, 22] {
        assert!(
            stderr.contains(&format!("MAVLink: heard vehicle {id} (quadrotor)")),
            "{stderr}"
        );
    }
    let img = image::open(&png).unwrap().to_rgb8();
    let magenta = img
        .pixels()
        .filter(|p| p.0[0] > 235 && p.0[1] < 20 && p.0[2] > 235)
        .count();
    assert!(
        magenta > 50,
        "{magenta} magenta pixels: the heard vehicles are not drawn"
    );
}

#[test]
fn bad_mavlink_options_and_plans_are_one_clear_error_each() {
    use crate::common::terrasweep_fails;
    let plan = "fuzz/seeds/plan_upload/mission.plan";
    let cases: [(&[&str], &str); 8] = [
        (
            &["simulate", "--mavlink", "bogus"],
            "\"bogus\" is not a MAVLink link",
        ),
        (
            &["simulate", "--realtime", "0"],
            "--realtime 0 is not 0.1-1000",
        ),
        (
            &[
                "simulate",
                "--mavlink",
                "udpout:127.0.0.1:9",
                "--terrain",
                "procedural:1",
            ],
            "generated terrain, which lies nowhere: MAVLink vehicles need",
        ),
        (
            &[
                "simulate",
                "--mavlink",
                "udpout:127.0.0.1:9",
                "--mavlink-sysid-base",
                "254",
            ],
            "4 UAVs from system id 254 need ids up to 257",
        ),
        (
            &["upload", "/nonexistent.plan", "--to", "udpout:127.0.0.1:9"],
            "cannot read /nonexistent.plan",
        ),
        (
            &["upload", "README.md", "--to", "udpout:127.0.0.1:9"],
            "README.md: not a QGroundControl plan",
        ),
        (
            &[
                "upload",
                plan,
                plan,
                "--to",
                "udpout:127.0.0.1:9",
                "--sysid",
                "3",
            ],
            "2 plans and 1 --sysid",
        ),
        (
            &["upload", plan, "--to", "tcpout:127.0.0.1:9"],
            "cannot open the MAVLink link tcpout:127.0.0.1:9",
        ),
    ];
    for (args, message) in cases {
        let stderr = terrasweep_fails(args);
        assert!(stderr.contains(message), "{args:?}: {stderr}");
    }
}

/// A survey over the Fuji DEM (scenarios/survey-fuji.toml's area, its hut as the zone, its
/// road-head takeoff site) for two simulated minutes, its paths absolute.
fn survey_scenario(dir: &Scratch) -> PathBuf {
    let root = repo().display().to_string();
    let path = dir.path("survey.toml");
    std::fs::write(
        &path,
        format!(
            "name = \"survey for the ground station\"\n\
             [terrain]\nsource = \"dem:{root}/terrain/fuji_utm54n_30m.tif\"\n\
             [area]\nfile = \"{root}/scenarios/areas/fuji-slope.geojson\"\n\
             no_fly = [\"{root}/scenarios/areas/fuji-hut.kml\"]\nno_fly_margin_m = 30.0\n\
             [fleet]\nuavs = 4\ntakeoff = [[138.6405, 35.3305]]\n\
             [time]\nend_s = 120.0\n"
        ),
    )
    .unwrap();
    path
}

/// A plan's geofence or rally list as the protocol carries it: command, latitude and
/// longitude in 1e-7 degrees, altitude, param 1 (a polygon's vertex count).
fn protocol_list(items: &[qgc_plan::ProtocolItem]) -> Vec<(u64, i64, i64, f64, f64)> {
    let e7 = |d: f64| (d * 1e7).round() as i64;
    items
        .iter()
        .map(|i| {
            (
                u64::from(i.command),
                e7(i.params[4]),
                e7(i.params[5]),
                i.params[6],
                i.params[0],
            )
        })
        .collect()
}

/// A list pymavlink downloaded: [command, frame, x, y, z, param1] per item.
fn downloaded(list: &serde_json::Value) -> Vec<(u64, i64, i64, f64, f64)> {
    assert!(list.get("error").is_none(), "{list}");
    list["items"]
        .as_array()
        .unwrap()
        .iter()
        .map(|i| {
            (
                i[0].as_u64().unwrap(),
                i[2].as_i64().unwrap(),
                i[3].as_i64().unwrap(),
                f(&i[4]),
                f(&i[5]),
            )
        })
        .collect()
}

/// Equal lists: commands exactly, places within `e7` units of 1e-7 degrees, altitudes and
/// param 1 within a millimetre.
fn same_lists(
    got: &[(u64, i64, i64, f64, f64)],
    want: &[(u64, i64, i64, f64, f64)],
    e7: i64,
    what: &str,
) {
    assert_eq!(got.len(), want.len(), "{what}: {got:?} against {want:?}");
    for (g, w) in got.iter().zip(want) {
        assert_eq!(g.0, w.0, "{what}");
        assert!(
            (g.1 - w.1).abs() <= e7 && (g.2 - w.2).abs() <= e7,
            "{what}: {g:?} against {w:?}"
        );
        assert!(
            (g.3 - w.3).abs() < 1e-3 && (g.4 - w.4).abs() < 1e-3,
            "{what}: {g:?} against {w:?}"
        );
    }
}

#[test]
fn issue_30_a_ground_station_downloads_each_vehicles_geofence_and_rally_point_as_export_writes_them()
 {
    // A fleet flown with an area and a no-fly zone answered a geofence download and a rally
    // download with 0 items and set no geofence bit (a ground station saw a breach on every
    // vehicle). Now pymavlink downloads, item for item, the fence and rally point that
    // `export` writes into each UAV's plan (the area as inclusion, the zone as exclusion, the
    // pad), sees the geofence present, enabled and healthy with FENCE_STATUS at 1 Hz and no
    // breach (the lawnmower keeps out of the zone), and its parameter FTP request is refused
    // at once with a NAK.
    let dir = Scratch::new("mavlink-fence");
    let scenario = survey_scenario(&dir);
    let scenario = scenario.to_str().unwrap();
    let flown = dir.path("flown.csv");
    let out = terrasweep(&[
        "simulate",
        "--scenario",
        scenario,
        "--trajectory",
        flown.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let plan = dir.path("m.plan");
    let area = repo().join("scenarios/areas/fuji-slope.geojson");
    let zone = repo().join("scenarios/areas/fuji-hut.kml");
    let out = terrasweep(&[
        "export",
        "--trajectory",
        flown.to_str().unwrap(),
        "--format",
        "qgc",
        "--out",
        plan.to_str().unwrap(),
        "--area",
        area.to_str().unwrap(),
        "--no-fly",
        zone.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let port = free_port();
    let _sim = spawn_terrasweep(&[
        "simulate",
        "--scenario",
        scenario,
        "--mavlink",
        &format!("udpout:127.0.0.1:{port}"),
        "--realtime",
        "4",
    ]);
    let heard = run_python_json(
        &[
            script("gcs.py").to_str().unwrap(),
            "--url",
            &format!("udpin:127.0.0.1:{port}"),
            "--systems",
            "4",
            "--seconds",
            "3.5",
            "--lists",
            "--ftp",
        ],
        Duration::from_secs(90),
    );
    let vehicles = heard.as_object().unwrap();
    assert_eq!(vehicles.len(), 4, "{heard}");
    for (id, v) in vehicles {
        let uav: usize = id.parse::<usize>().unwrap() - 1;
        // The UAV's first plan: mission-uavN.plan, or -sortie1 where it flew several.
        let first = [
            dir.path(&format!("m-uav{uav}.plan")),
            dir.path(&format!("m-uav{uav}-sortie1.plan")),
        ]
        .into_iter()
        .find(|p| p.is_file())
        .unwrap_or_else(|| panic!("no plan of UAV {uav}"));
        let exported =
            qgc_plan::read_protocol_plan(&std::fs::read_to_string(&first).unwrap()).unwrap();
        let fence = protocol_list(&exported.fence);
        assert!(fence.len() >= 7, "{id}: area and zone: {fence:?}");
        // The polygons are the files' in both: exactly.
        same_lists(
            &downloaded(&v["fence"]),
            &fence,
            0,
            &format!("{id}'s geofence"),
        );
        let rally = protocol_list(&exported.rally);
        assert_eq!(rally.len(), 1, "{id}: its pad");
        // The plan's pad went through the trajectory CSV (8 decimals): within 1e-7 degrees.
        same_lists(
            &downloaded(&v["rally"]),
            &rally,
            1,
            &format!("{id}'s rally point"),
        );
        // Present, enabled and healthy: no breach announced outside the zones.
        assert_eq!(
            v["geofence"],
            serde_json::json!([true, true, true]),
            "{id}: {v}"
        );
        assert!(v.get("geofence_unhealthy").is_none(), "{id}: {v}");
        assert!(f(&v["counts"]["FENCE_STATUS"]) >= 2.0, "{id}: 1 Hz: {v}");
        assert_eq!(v["most_breaches"], 0, "{id}: {v}");
        assert_eq!(v["fence_status"]["breach_status"], 0, "{id}: {v}");
        // FTP: refused by a NAK (129) for the OpenFileRO (4) asked, file not found (10).
        let ftp = &v["ftp"];
        assert_eq!(
            (&ftp["opcode"], &ftp["req_opcode"], &ftp["error"]),
            (
                &serde_json::json!(129),
                &serde_json::json!(4),
                &serde_json::json!(10)
            ),
            "{id}: {ftp}"
        );
        assert!(f(&ftp["seconds"]) < 1.0, "{id}: at once: {ftp}");
    }
}

#[test]
fn issue_30_a_breach_is_counted_when_a_pilot_without_the_fence_is_steered_into_a_zone() {
    // Every pilot's step passes the fence (`Airspace::fence`, in the controller); steps given
    // to the simulator straight, as here, do not. UAV 0 is steered into the hut's zone: the
    // ground station hears its FENCE_STATUS count the breach (one entry, boundary, breached
    // now) and its SYS_STATUS call the geofence unhealthy; UAV 1, outside, stays healthy.
    use terrasweep_core::planner::PlannerKind;
    use terrasweep_core::sim::Env;
    use terrasweep_mavlink::fleet::{FleetLink, FleetTracker};
    let mut s = Scenario::default();
    s.terrain.source = "dem:terrain/fuji_utm54n_30m.tif".into();
    s.area.file = "scenarios/areas/fuji-slope.geojson".into();
    s.area.no_fly = vec!["scenarios/areas/fuji-hut.kml".into()];
    s.fleet.uavs = 2;
    let georef = Mission::new(s.clone(), repo())
        .unwrap()
        .terrain
        .georef
        .clone()
        .unwrap();
    // The hut: 138.652-138.657 E, 35.340-35.344 N.
    let west_edge = georef.local_from_lonlat(Point2::new(138.652, 35.342));
    let centre = georef.local_from_lonlat(Point2::new(138.6545, 35.342));
    s.fleet.starts = vec![
        vec![west_edge.x - 150.0, west_edge.y],
        vec![west_edge.x - 400.0, west_edge.y - 400.0],
    ];
    let mission = std::sync::Arc::new(Mission::new(s, repo()).unwrap());
    let mut env = Env::new(mission.clone());
    let pilot = PlannerKind::Hold.pilot(0);
    let mut tracker = FleetTracker::new(&env, &georef);
    let port = free_port();
    let gcs_args = [
        script("gcs.py").to_str().unwrap().to_string(),
        "--url".into(),
        format!("udpin:127.0.0.1:{port}"),
        "--systems".into(),
        "2".into(),
        "--seconds".into(),
        "4".into(),
    ];
    let gcs_args: Vec<&str> = gcs_args.iter().map(String::as_str).collect();
    let gcs = spawn_python_piped(&gcs_args);
    let address = format!("udpout:127.0.0.1:{port}").parse().unwrap();
    let link = FleetLink::start(&address, 1, 2).unwrap();
    let (mut entered_at, started) = (None, Instant::now());
    while started.elapsed() < Duration::from_secs(9) {
        let p = env.uavs()[0].position_m.xy();
        let inside = mission.area.in_no_fly_zone(p);
        if inside && entered_at.is_none() {
            entered_at = Some(env.step_index());
        }
        let to = centre - p;
        let ahead = if inside {
            Point2::origin().coords
        } else {
            to / to.norm()
        };
        let actions = [[ahead.x, ahead.y, 0.0], [0.0; 3]];
        env.step(&actions).unwrap();
        link.publish(tracker.frame(&env, pilot.as_ref()));
        std::thread::sleep(Duration::from_millis(40));
    }
    assert!(entered_at.is_some(), "UAV 0 never reached the zone");
    let heard = python_json(gcs, &gcs_args, Duration::from_secs(60));
    let (inside, outside) = (&heard["1"], &heard["2"]);
    assert_eq!(
        (
            &inside["fence_status"]["breach_count"],
            &inside["fence_status"]["breach_status"],
            &inside["fence_status"]["breach_type"]
        ),
        (
            &serde_json::json!(1),
            &serde_json::json!(1),
            &serde_json::json!(3)
        ),
        "one breach, breached now, of the boundary: {inside}"
    );
    assert_eq!(
        inside["geofence"],
        serde_json::json!([true, true, false]),
        "{inside}"
    );
    assert_eq!(outside["most_breaches"], 0, "{outside}");
    assert_eq!(
        outside["geofence"],
        serde_json::json!([true, true, true]),
        "{outside}"
    );
}
