//! The simulated fleet as MAVLink vehicles: each UAV is system `sysid_base + i`, component 1,
//! and sends what a ground station needs to show it (HEARTBEAT, SYS_STATUS, BATTERY_STATUS,
//! EXTENDED_SYS_STATE and MISSION_CURRENT at 1 Hz, and FENCE_STATUS where the mission has an
//! area or a zone; GLOBAL_POSITION_INT and ATTITUDE at 5 Hz, wall time, whatever the
//! simulator's pace), and answers the mission protocol's downloads, so the ground station
//! shows the plan it flies, the geofence it keeps (the area and the zones, as `export` writes
//! them) and the pad it returns to (its rally point). A parameter FTP request gets a NAK (it
//! has no files), so a ground station falls back to the parameter protocol at once.
//!
//! The simulator hands a [`FleetFrame`] to [`FleetLink::publish`] whenever it likes; one thread
//! owns the link, sends the latest frame on its own clock and answers requests, so a ground
//! station that is slow, absent or comes back costs the simulator nothing.

use crate::address::{LinkAddress, LinkError, LiveLink};
use crate::items::{ListKind, WireItem, mission_ack, mission_count};
use crate::{AUTOPILOT_COMPONENT_ID, MavMessage};
use mavlink::dialects::common::*;
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use terrasweep_core::export::{MissionOutline, protocol_fence_and_rally};
use terrasweep_core::formats::qgc_plan::ProtocolItem;
use terrasweep_core::geometry::{Point2, Point3, distance};
use terrasweep_core::planner::Pilot;
use terrasweep_core::sim::Env;
use terrasweep_core::sim::sortie::Phase;
use terrasweep_core::terrain::Georef;

/// GLOBAL_POSITION_INT and ATTITUDE: 5 Hz, above the 4 Hz a ground station wants.
pub const POSITION_PERIOD: Duration = Duration::from_millis(200);
/// HEARTBEAT and the status messages: 1 Hz, as MAVLink asks.
pub const STATUS_PERIOD: Duration = Duration::from_secs(1);
/// A frame handed over more often than this is one the thread never sends: half the position
/// period keeps what it sends at most 100 ms old.
pub const PUBLISH_PERIOD: Duration = Duration::from_millis(100);

/// Where a vehicle is in its flight, as EXTENDED_SYS_STATE and the armed flag say it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flight {
    OnGround,
    TakingOff,
    InAir,
    Landing,
    /// Lost (a failure): it sends nothing more, as a vehicle that went down would.
    Lost,
}

/// One simulated vehicle's state, in the units MAVLink's messages want them converted from.
#[derive(Debug, Clone)]
pub struct VehicleState {
    pub lat_deg: f64,
    pub lon_deg: f64,
    /// Above the DEM's datum.
    pub alt_amsl_m: f64,
    /// Above the ground it took off from (where it started, without takeoff sites).
    pub height_above_home_m: f64,
    pub velocity_enu_mps: [f64; 3],
    /// Remaining energy over the battery's capacity.
    pub battery_fraction: f64,
    pub energy_used_j: f64,
    pub flight: Flight,
    /// The plan it flies: the points flown so far, then (for a pilot that plans) the rest.
    pub mission: Arc<Vec<WireItem>>,
    /// The item it flies to now.
    pub mission_current: u16,
    pub mission_done: bool,
    /// Its geofence (the area as inclusion polygons, the zones as exclusions) and its rally
    /// points (its pad), as the mission protocol carries them: what `export` writes.
    pub fence: Arc<Vec<WireItem>>,
    pub rally: Arc<Vec<WireItem>>,
    /// Where the mission has an area or a zone: whether it is inside a zone now, and how
    /// often it has entered one.
    pub geofence: Option<FenceState>,
}

/// A vehicle against the zones it keeps out of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FenceState {
    /// Inside a no-fly zone now (a breach the ground station is told of).
    pub inside_zone: bool,
    /// Entries into a zone so far this flight.
    pub breaches: u16,
}

/// The fleet at one moment.
#[derive(Debug, Clone, Default)]
pub struct FleetFrame {
    pub vehicles: Vec<VehicleState>,
}

/// Keeps each UAV's mission as a ground station sees it: the points it has flown through (one
/// per DP side flown, so a learned pilot's list is the waypoints it has chosen so far), then
/// the route still planned, where its pilot plans one.
pub struct FleetTracker {
    georef: Georef,
    spacing_m: f64,
    base_elevation_m: f64,
    home_ground_m: Vec<f64>,
    flown: Vec<Vec<Point3>>,
    /// Per UAV: (points flown, points planned) the cached mission was made from.
    made_from: Vec<(usize, usize)>,
    missions: Vec<Arc<Vec<WireItem>>>,
    fence: Arc<Vec<WireItem>>,
    rallies: Vec<Arc<Vec<WireItem>>>,
    /// Per UAV, where the mission has an area or a zone.
    fence_states: Option<Vec<FenceState>>,
}

impl FleetTracker {
    /// For the episode `env` has just been reset to; `georef` places the task space on Earth.
    pub fn new(env: &Env, georef: &Georef) -> FleetTracker {
        let n = env.uav_count();
        let terrain = env.terrain();
        let home_ground_m: Vec<f64> = (0..n)
            .map(|i| {
                let p = env.uavs()[i].position_m;
                let pad = env.mission().pads_m.get(i).copied();
                let at = pad.unwrap_or(Point2::new(p.x, p.y));
                terrain.elevation_m(at.x, at.y)
            })
            .collect();
        let base_elevation_m = terrain.base_elevation_m;
        let area = &env.mission().area;
        let outline = MissionOutline {
            area: area.area_lonlat(),
            no_fly: area.no_fly_lonlat(),
        };
        let geofenced = !outline.area.is_empty() || !outline.no_fly.is_empty();
        let wire = |items: Vec<ProtocolItem>| -> Arc<Vec<WireItem>> {
            Arc::new(
                items
                    .iter()
                    .filter_map(|i| WireItem::of_plan(i).ok())
                    .collect(),
            )
        };
        let (fence, _) = protocol_fence_and_rally(&outline, None).unwrap_or_default();
        let rallies = (0..n)
            .map(|i| {
                let pad = env.mission().pads_m.get(i).map(|&p| {
                    let ll = georef.lonlat_from_local(p);
                    [ll.x, ll.y, home_ground_m[i] + base_elevation_m]
                });
                let (_, rally) =
                    protocol_fence_and_rally(&MissionOutline::default(), pad).unwrap_or_default();
                wire(rally)
            })
            .collect();
        FleetTracker {
            georef: georef.clone(),
            spacing_m: env.scenario().detection.plot_size_m,
            base_elevation_m,
            home_ground_m,
            flown: vec![Vec::new(); n],
            made_from: vec![(usize::MAX, usize::MAX); n],
            missions: (0..n).map(|_| Arc::new(Vec::new())).collect(),
            fence: wire(fence),
            rallies,
            fence_states: geofenced.then(|| vec![FenceState::default(); n]),
        }
    }

    fn wire_point(&self, p: Point3) -> WireItem {
        let ll = self.georef.lonlat_from_local(Point2::new(p.x, p.y));
        WireItem::waypoint(ll.y, ll.x, p.z + self.base_elevation_m)
    }

    /// Records where each UAV is, where it has come a DP side from the last point recorded:
    /// call it after every step, so the plan shown does not depend on how often it is shown.
    pub fn observe(&mut self, env: &Env) {
        if let Some(states) = self.fence_states.as_mut() {
            let area = &env.mission().area;
            for (state, u) in states.iter_mut().zip(env.uavs()) {
                let inside = u.active && area.in_no_fly_zone(u.position_m.xy());
                if inside && !state.inside_zone {
                    state.breaches = state.breaches.saturating_add(1);
                }
                state.inside_zone = inside;
            }
        }
        for (flown, u) in self.flown.iter_mut().zip(env.uavs()) {
            let p = u.position_m;
            if flown
                .last()
                .is_none_or(|&last| distance(&last, &p) >= self.spacing_m)
            {
                flown.push(p);
            }
        }
    }

    /// The fleet as it is in `env`, flown by `pilot` (observed first).
    pub fn frame(&mut self, env: &Env, pilot: &dyn Pilot) -> FleetFrame {
        self.observe(env);
        let capacity_j = env.scenario().energy.battery_j;
        let mut vehicles = Vec::with_capacity(env.uav_count());
        for (i, u) in env.uavs().iter().enumerate() {
            let p = u.position_m;
            let planned = pilot.planned_route_m(env, i);
            let key = (self.flown[i].len(), planned.len());
            if self.made_from[i] != key {
                let items: Vec<WireItem> = self.flown[i]
                    .iter()
                    .chain(&planned)
                    .map(|&q| self.wire_point(q))
                    .take(usize::from(u16::MAX))
                    .collect();
                self.missions[i] = Arc::new(items);
                self.made_from[i] = key;
            }
            let ll = self.georef.lonlat_from_local(Point2::new(p.x, p.y));
            let flight = if !u.active {
                Flight::Lost
            } else {
                match u.phase {
                    Phase::Swapping { .. } | Phase::Landed => Flight::OnGround,
                    Phase::Climbing => Flight::TakingOff,
                    Phase::Landing => Flight::Landing,
                    Phase::Surveying | Phase::Returning => Flight::InAir,
                }
            };
            let count = self.missions[i].len();
            let current = self.flown[i].len().min(count.saturating_sub(1));
            vehicles.push(VehicleState {
                lat_deg: ll.y,
                lon_deg: ll.x,
                alt_amsl_m: p.z + self.base_elevation_m,
                height_above_home_m: p.z - self.home_ground_m[i],
                velocity_enu_mps: [u.velocity_mps.x, u.velocity_mps.y, u.velocity_mps.z],
                battery_fraction: (u.battery_j / capacity_j).clamp(0.0, 1.0),
                energy_used_j: u.energy_used_j,
                flight,
                mission: self.missions[i].clone(),
                mission_current: current as u16,
                mission_done: env.is_done(),
                fence: self.fence.clone(),
                rally: self.rallies.get(i).cloned().unwrap_or_default(),
                geofence: self.fence_states.as_ref().and_then(|s| s.get(i).copied()),
            });
        }
        FleetFrame { vehicles }
    }
}

/// What the link has done, for the app's panel and the tests.
#[derive(Debug, Default)]
pub struct LinkCounters {
    pub messages_sent: AtomicU64,
    pub messages_heard: AtomicU64,
    pub missions_served: AtomicU64,
    /// CPU time the link's thread has used, nanoseconds (updated once a second): what the
    /// telemetry costs, for `bench mavlink`.
    pub thread_cpu_ns: AtomicU64,
}

/// CPU time of the calling thread, nanoseconds (0 where the clock is missing).
pub fn thread_cpu_ns() -> u64 {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec, which lives across the call.
    let ok = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) } == 0;
    if ok {
        t.tv_sec as u64 * 1_000_000_000 + t.tv_nsec as u64
    } else {
        0
    }
}

/// The fleet's link: its thread sends the latest frame and answers requests until dropped.
pub struct FleetLink {
    latest: Arc<Mutex<Option<Arc<FleetFrame>>>>,
    last_publish: Mutex<Option<Instant>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    pub counters: Arc<LinkCounters>,
    pub address: LinkAddress,
    pub sysid_base: u8,
    pub uavs: usize,
}

impl FleetLink {
    /// Opens the link (an error if it cannot be opened now) and starts its thread. The fleet
    /// is `uavs` vehicles, system ids `sysid_base..sysid_base + uavs`.
    pub fn start(
        address: &LinkAddress,
        sysid_base: u8,
        uavs: usize,
    ) -> Result<FleetLink, LinkError> {
        if sysid_base == 0 || usize::from(sysid_base) + uavs > 256 {
            return Err(LinkError::SystemIds {
                base: sysid_base,
                uavs,
                last: usize::from(sysid_base) + uavs - 1,
            });
        }
        let link = address.open()?;
        let latest = Arc::new(Mutex::new(None));
        let stop = Arc::new(AtomicBool::new(false));
        let counters = Arc::new(LinkCounters::default());
        let mut server = Server {
            link: LiveLink::new(address, link),
            sysid_base,
            latest: latest.clone(),
            counters: counters.clone(),
            downloads: HashMap::new(),
            sequence: vec![0; uavs],
            breaches_seen: vec![(0, 0); uavs],
            boot: Instant::now(),
        };
        let stop_flag = stop.clone();
        let thread = std::thread::Builder::new()
            .name("mavlink-fleet".into())
            .spawn(move || server.run(&stop_flag))
            .map_err(|source| LinkError::Open {
                url: address.to_string(),
                source,
            })?;
        Ok(FleetLink {
            latest,
            last_publish: Mutex::new(None),
            stop,
            thread: Some(thread),
            counters,
            address: address.clone(),
            sysid_base,
            uavs,
        })
    }

    /// Whether a new frame would be sent: [`PUBLISH_PERIOD`] has passed since the last.
    pub fn publish_due(&self) -> bool {
        self.last_publish
            .lock()
            .map_or(true, |t| t.is_none_or(|t| t.elapsed() >= PUBLISH_PERIOD))
    }

    /// The fleet as it is now; the thread sends it on its next tick.
    pub fn publish(&self, frame: FleetFrame) {
        if let Ok(mut latest) = self.latest.lock() {
            *latest = Some(Arc::new(frame));
        }
        if let Ok(mut t) = self.last_publish.lock() {
            *t = Some(Instant::now());
        }
    }
}

impl std::fmt::Display for FleetLink {
    /// "4 UAVs as systems 1-4 (component 1) on udpout:127.0.0.1:14550".
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let last = usize::from(self.sysid_base) + self.uavs.max(1) - 1;
        write!(
            f,
            "{} UAVs as systems {}-{last} (component {AUTOPILOT_COMPONENT_ID}) on {}",
            self.uavs, self.sysid_base, self.address
        )
    }
}

impl Drop for FleetLink {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The link's thread.
struct Server {
    link: LiveLink,
    sysid_base: u8,
    latest: Arc<Mutex<Option<Arc<FleetFrame>>>>,
    counters: Arc<LinkCounters>,
    /// Downloads in progress: (vehicle, requester system, requester component, list) to the
    /// list as it was when the requester asked, so a plan that grows meanwhile stays whole.
    downloads: HashMap<(usize, u8, u8, ListKind), Arc<Vec<WireItem>>>,
    sequence: Vec<u8>,
    /// Per vehicle: the breach count last reported and when it rose to it (ms since boot).
    breaches_seen: Vec<(u16, u32)>,
    boot: Instant,
}

impl Server {
    fn run(&mut self, stop: &AtomicBool) {
        self.serve(stop);
        self.counters
            .thread_cpu_ns
            .store(thread_cpu_ns(), Ordering::Relaxed);
    }

    fn serve(&mut self, stop: &AtomicBool) {
        let mut next_position = Instant::now();
        let mut next_status = Instant::now();
        while !stop.load(Ordering::Relaxed) {
            if let Some((header, message)) = self.link.recv() {
                self.counters.messages_heard.fetch_add(1, Ordering::Relaxed);
                self.answer(&header, &message);
            }
            let now = Instant::now();
            let frame = self.latest.lock().ok().and_then(|l| l.clone());
            let Some(frame) = frame else { continue };
            if now >= next_position {
                next_position = catch_up(next_position, POSITION_PERIOD, now);
                for (i, v) in frame.vehicles.iter().enumerate() {
                    if v.flight != Flight::Lost {
                        self.send(i, &position_message(v, self.time_boot_ms()));
                        self.send(i, &attitude_message(v, self.time_boot_ms()));
                    }
                }
            }
            if now >= next_status {
                next_status = catch_up(next_status, STATUS_PERIOD, now);
                self.counters
                    .thread_cpu_ns
                    .store(thread_cpu_ns(), Ordering::Relaxed);
                for (i, v) in frame.vehicles.iter().enumerate() {
                    if v.flight == Flight::Lost {
                        continue;
                    }
                    for m in status_messages(v) {
                        self.send(i, &m);
                    }
                    if let Some(fence) = v.geofence {
                        let status = self.fence_status(i, fence);
                        self.send(i, &status);
                    }
                }
            }
        }
    }

    fn time_boot_ms(&self) -> u32 {
        self.boot.elapsed().as_millis() as u32
    }

    /// FENCE_STATUS of vehicle `i`: its breaches, the last one's time (when this link first
    /// heard of it).
    fn fence_status(&mut self, i: usize, fence: FenceState) -> MavMessage {
        if i >= self.breaches_seen.len() {
            self.breaches_seen.resize(i + 1, (0, 0));
        }
        let now = self.time_boot_ms();
        let seen = &mut self.breaches_seen[i];
        if fence.breaches != seen.0 {
            *seen = (fence.breaches, now);
        }
        MavMessage::FENCE_STATUS(FENCE_STATUS_DATA {
            breach_time: seen.1,
            breach_count: fence.breaches,
            breach_status: u8::from(fence.inside_zone),
            breach_type: if fence.breaches > 0 {
                FenceBreach::FENCE_BREACH_BOUNDARY
            } else {
                FenceBreach::FENCE_BREACH_NONE
            },
            // Nothing stops a UAV that is inside (the fence stops the step into a zone).
            breach_mitigation: FenceMitigate::FENCE_MITIGATE_NONE,
        })
    }

    fn send(&mut self, vehicle: usize, message: &MavMessage) {
        // A fleet grown since the start (the app's fleet size) gets ids while they last.
        if usize::from(self.sysid_base) + vehicle > 255 {
            return;
        }
        if vehicle >= self.sequence.len() {
            self.sequence.resize(vehicle + 1, 0);
        }
        let seq = &mut self.sequence[vehicle];
        let header = mavlink::MavHeader {
            system_id: u32::from(self.sysid_base) + vehicle as u32,
            component_id: AUTOPILOT_COMPONENT_ID,
            sequence: *seq,
        };
        *seq = seq.wrapping_add(1);
        if self.link.send(&header, message) {
            self.counters.messages_sent.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// The vehicle a message is addressed to, if it is one of ours.
    fn vehicle(&self, message: &MavMessage) -> Option<usize> {
        use mavlink::Message;
        let target_system = message.target_system_id()?;
        let target_component = message.target_component_id().unwrap_or(0);
        let vehicles = self
            .latest
            .lock()
            .ok()
            .and_then(|l| l.as_ref().map(|f| f.vehicles.len()))?;
        let i = usize::from(target_system.checked_sub(self.sysid_base)?);
        let for_us = target_component == 0 || target_component == AUTOPILOT_COMPONENT_ID;
        (i < vehicles && for_us).then_some(i)
    }

    /// A vehicle's list as it is now: the mission it flies, its geofence, its rally points.
    fn list_of(&self, vehicle: usize, kind: ListKind) -> Arc<Vec<WireItem>> {
        self.latest
            .lock()
            .ok()
            .and_then(|l| {
                l.as_ref()
                    .and_then(|f| f.vehicles.get(vehicle))
                    .map(|v| match kind {
                        ListKind::Mission => v.mission.clone(),
                        ListKind::Fence => v.fence.clone(),
                        ListKind::Rally => v.rally.clone(),
                    })
            })
            .unwrap_or_default()
    }

    // Older ground stations still ask with MISSION_REQUEST (answered with MISSION_ITEM_INT, as
    // MAVLink says) and for AUTOPILOT_CAPABILITIES.
    #[allow(deprecated)]
    fn answer(&mut self, header: &mavlink::MavHeader, message: &MavMessage) {
        let from = (header.system_id as u8, header.component_id);
        let Some(i) = self.vehicle(message) else {
            return;
        };
        let sysid = u32::from(self.sysid_base) + i as u32;
        match message {
            MavMessage::MISSION_REQUEST_LIST(m) => {
                let Some(kind) = ListKind::of(m.mission_type) else {
                    return;
                };
                let list = self.list_of(i, kind);
                let count = list.len() as u16;
                self.downloads.insert((i, from.0, from.1, kind), list);
                self.send(i, &mission_count(count, kind.mav(), from));
            }
            MavMessage::MISSION_REQUEST_INT(m) => self.serve_item(i, from, m.seq, m.mission_type),
            MavMessage::MISSION_REQUEST(m) => self.serve_item(i, from, m.seq, m.mission_type),
            MavMessage::MISSION_ACK(m) => {
                if let Some(kind) = ListKind::of(m.mission_type)
                    && self.downloads.remove(&(i, from.0, from.1, kind)).is_some()
                {
                    self.counters
                        .missions_served
                        .fetch_add(1, Ordering::Relaxed);
                }
            }
            // A simulated vehicle has no files: a parameter FTP request is refused at once.
            MavMessage::FILE_TRANSFER_PROTOCOL(m) => self.send(i, &ftp_nak(m, from)),
            // An upload to a simulated vehicle: refused, it flies terrasweep's pilot.
            MavMessage::MISSION_COUNT(m) => self.send(
                i,
                &mission_ack(MavMissionResult::MAV_MISSION_DENIED, m.mission_type, from),
            ),
            // Ground stations load a vehicle's parameters first: each simulated vehicle has one,
            // read-only, its system id, so the list is whole at once and nothing hangs on it. A
            // PARAM_SET is refused by saying the value that stays.
            MavMessage::PARAM_REQUEST_LIST(_)
            | MavMessage::PARAM_REQUEST_READ(_)
            | MavMessage::PARAM_SET(_) => self.send(i, &sysid_parameter(sysid)),
            MavMessage::COMMAND_LONG(m) => {
                let wants_version = m.command == MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES
                    || (m.command == MavCmd::MAV_CMD_REQUEST_MESSAGE && m.param1 == 148.0);
                let result = if wants_version {
                    MavResult::MAV_RESULT_ACCEPTED
                } else {
                    MavResult::MAV_RESULT_UNSUPPORTED
                };
                self.send(
                    i,
                    &MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
                        command: m.command,
                        result,
                        progress: 0,
                        result_param2: 0,
                        target_system: from.0,
                        target_component: from.1,
                    }),
                );
                if wants_version {
                    self.send(i, &autopilot_version(sysid));
                }
            }
            _ => {}
        }
    }

    fn serve_item(&mut self, i: usize, from: (u8, u8), seq: u16, mav: MavMissionType) {
        let Some(kind) = ListKind::of(mav) else {
            return;
        };
        let list = match self.downloads.get(&(i, from.0, from.1, kind)) {
            Some(list) => list.clone(),
            None => self.list_of(i, kind),
        };
        let message = match list.get(usize::from(seq)) {
            Some(item) => MavMessage::MISSION_ITEM_INT(item.to_message(seq, kind, from, false)),
            None => mission_ack(MavMissionResult::MAV_MISSION_INVALID_SEQUENCE, mav, from),
        };
        self.send(i, &message);
    }
}

/// The tick after `last` (every `period`), skipping the ticks a stall made us miss.
fn catch_up(last: Instant, period: Duration, now: Instant) -> Instant {
    let next = last + period;
    if next + period < now { now } else { next }
}

fn centi(v: f64) -> i16 {
    (v * 100.0).round().clamp(i16::MIN as f64, i16::MAX as f64) as i16
}

/// Heading in degrees clockwise from north, of a horizontal velocity (none when hovering).
fn heading_deg(v: &VehicleState) -> Option<f64> {
    let [east, north, _] = v.velocity_enu_mps;
    (east.hypot(north) > 0.1).then(|| east.atan2(north).to_degrees().rem_euclid(360.0))
}

fn position_message(v: &VehicleState, time_boot_ms: u32) -> MavMessage {
    let [east, north, up] = v.velocity_enu_mps;
    MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
        time_boot_ms,
        lat: (v.lat_deg * 1e7).round() as i32,
        lon: (v.lon_deg * 1e7).round() as i32,
        alt: (v.alt_amsl_m * 1000.0).round() as i32,
        relative_alt: (v.height_above_home_m * 1000.0).round() as i32,
        vx: centi(north),
        vy: centi(east),
        vz: centi(-up),
        hdg: heading_deg(v).map_or(u16::MAX, |h| ((h * 100.0).round() as u16) % 36000),
    })
}

/// Level flight (the simulator has no attitude), facing where it flies.
fn attitude_message(v: &VehicleState, time_boot_ms: u32) -> MavMessage {
    let yaw = heading_deg(v).map_or(0.0, |h| {
        let r = h.to_radians();
        if r > std::f64::consts::PI {
            r - std::f64::consts::TAU
        } else {
            r
        }
    });
    MavMessage::ATTITUDE(ATTITUDE_DATA {
        time_boot_ms,
        yaw: yaw as f32,
        ..Default::default()
    })
}

fn status_messages(v: &VehicleState) -> [MavMessage; 5] {
    let flying = !matches!(v.flight, Flight::OnGround);
    let mut base_mode = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED
        | MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED
        | MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED;
    if flying {
        base_mode |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    let percent = (v.battery_fraction * 100.0).round() as i8;
    let mut sensors = MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_GPS
        | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_BATTERY;
    let mut healthy = sensors;
    // The geofence, where the mission has one: healthy unless the vehicle is inside a zone.
    if let Some(fence) = v.geofence {
        sensors |= MavSysStatusSensor::MAV_SYS_STATUS_GEOFENCE;
        if !fence.inside_zone {
            healthy |= MavSysStatusSensor::MAV_SYS_STATUS_GEOFENCE;
        }
    }
    let landed_state = match v.flight {
        Flight::OnGround => MavLandedState::MAV_LANDED_STATE_ON_GROUND,
        Flight::TakingOff => MavLandedState::MAV_LANDED_STATE_TAKEOFF,
        Flight::InAir => MavLandedState::MAV_LANDED_STATE_IN_AIR,
        Flight::Landing => MavLandedState::MAV_LANDED_STATE_LANDING,
        Flight::Lost => MavLandedState::MAV_LANDED_STATE_UNDEFINED,
    };
    let mut voltages = [u16::MAX; 10];
    // One 4S pack's voltage for its charge (3.5-4.2 V a cell): a ground station wants one.
    voltages[0] = (4.0 * (3500.0 + 700.0 * v.battery_fraction)).round() as u16;
    [
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_GENERIC,
            base_mode,
            system_status: if flying {
                MavState::MAV_STATE_ACTIVE
            } else {
                MavState::MAV_STATE_STANDBY
            },
            mavlink_version: 3,
        }),
        MavMessage::SYS_STATUS(SYS_STATUS_DATA {
            onboard_control_sensors_present: sensors,
            onboard_control_sensors_enabled: sensors,
            onboard_control_sensors_health: healthy,
            voltage_battery: voltages[0],
            current_battery: -1,
            battery_remaining: percent,
            ..Default::default()
        }),
        MavMessage::BATTERY_STATUS(BATTERY_STATUS_DATA {
            current_consumed: -1,
            energy_consumed: (v.energy_used_j / 100.0).round() as i32,
            temperature: i16::MAX,
            voltages,
            current_battery: -1,
            id: 0,
            battery_function: MavBatteryFunction::MAV_BATTERY_FUNCTION_ALL,
            mavtype: MavBatteryType::MAV_BATTERY_TYPE_LIPO,
            battery_remaining: percent,
            ..Default::default()
        }),
        MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
            vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
            landed_state,
        }),
        MavMessage::MISSION_CURRENT(MISSION_CURRENT_DATA {
            seq: v.mission_current,
            total: v.mission.len() as u16,
            mission_state: if v.mission_done {
                MissionState::MISSION_STATE_COMPLETE
            } else {
                MissionState::MISSION_STATE_ACTIVE
            },
            ..Default::default()
        }),
    ]
}

/// MAVLink FTP's opcodes and payload layout (the FILE_TRANSFER_PROTOCOL message's payload):
/// sequence number (2 bytes), session, opcode, size, the request's opcode, burst complete,
/// padding, offset (4 bytes), then data.
const FTP_NAK: u8 = 129;
const FTP_SIZE: usize = 4;
const FTP_REQUEST_OPCODE: usize = 5;
const FTP_DATA: usize = 12;

/// The NAK a simulated vehicle (which has no files) answers every FTP request with: not found
/// for what reads or lists a path, protected for what writes one, no such session otherwise.
fn ftp_nak(request: &FILE_TRANSFER_PROTOCOL_DATA, to: (u8, u8)) -> MavMessage {
    let asked = request.payload;
    let seq = u16::from_le_bytes([asked[0], asked[1]]).wrapping_add(1);
    let opcode = asked[3];
    let error = match opcode {
        // ListDirectory, OpenFileRO, RemoveFile, RemoveDirectory, Rename, CalcFileCRC32.
        3 | 4 | 8 | 10 | 13 | 14 => MavFtpErr::MAV_FTP_ERR_FILENOTFOUND,
        // CreateFile, WriteFile, CreateDirectory, OpenFileWO, TruncateFile.
        6 | 7 | 9 | 11 | 12 => MavFtpErr::MAV_FTP_ERR_FILEPROTECTED,
        // TerminateSession, ResetSessions, ReadFile, BurstReadFile: no session is open.
        1 | 2 | 5 | 15 => MavFtpErr::MAV_FTP_ERR_INVALIDSESSION,
        _ => MavFtpErr::MAV_FTP_ERR_UNKNOWNCOMMAND,
    };
    let mut payload = [0u8; 251];
    payload[..2].copy_from_slice(&seq.to_le_bytes());
    payload[2] = asked[2];
    payload[3] = FTP_NAK;
    payload[FTP_SIZE] = 1;
    payload[FTP_REQUEST_OPCODE] = opcode;
    payload[FTP_DATA] = error as u8;
    MavMessage::FILE_TRANSFER_PROTOCOL(FILE_TRANSFER_PROTOCOL_DATA {
        target_network: 0,
        target_system: to.0,
        target_component: to.1,
        payload,
    })
}

/// The one parameter a simulated vehicle has.
fn sysid_parameter(system_id: u32) -> MavMessage {
    MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
        param_value: system_id as f32,
        param_count: 1,
        param_index: 0,
        param_id: "SYSID_THISMAV".into(),
        param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
    })
}

fn autopilot_version(system_id: u32) -> MavMessage {
    MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
        capabilities: MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2,
        uid: u64::from(system_id),
        ..Default::default()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(flight: Flight) -> VehicleState {
        VehicleState {
            lat_deg: 35.36,
            lon_deg: 138.73,
            alt_amsl_m: 2500.0,
            height_above_home_m: 60.0,
            velocity_enu_mps: [10.0, 0.0, -1.0],
            battery_fraction: 0.8,
            energy_used_j: 5000.0,
            flight,
            mission: Arc::new(vec![WireItem::waypoint(35.36, 138.73, 2500.0)]),
            mission_current: 0,
            mission_done: false,
            fence: Arc::default(),
            rally: Arc::default(),
            geofence: None,
        }
    }

    #[test]
    fn a_flying_vehicle_is_armed_in_air_and_faces_where_it_flies() {
        let [hb, sys, bat, ext, _] = status_messages(&state(Flight::InAir));
        let MavMessage::HEARTBEAT(hb) = hb else {
            panic!()
        };
        assert!(
            hb.base_mode
                .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
        );
        assert_eq!(hb.mavtype, MavType::MAV_TYPE_QUADROTOR);
        assert_ne!(hb.autopilot, MavAutopilot::MAV_AUTOPILOT_INVALID);
        let MavMessage::SYS_STATUS(sys) = sys else {
            panic!()
        };
        assert_eq!(sys.battery_remaining, 80);
        let MavMessage::BATTERY_STATUS(bat) = bat else {
            panic!()
        };
        assert_eq!(bat.energy_consumed, 50, "hJ");
        let MavMessage::EXTENDED_SYS_STATE(ext) = ext else {
            panic!()
        };
        assert_eq!(ext.landed_state, MavLandedState::MAV_LANDED_STATE_IN_AIR);
        let MavMessage::GLOBAL_POSITION_INT(p) = position_message(&state(Flight::InAir), 7) else {
            panic!()
        };
        assert_eq!(
            (p.lat, p.lon, p.alt, p.relative_alt),
            (353_600_000, 1_387_300_000, 2_500_000, 60_000)
        );
        assert_eq!(
            (p.vx, p.vy, p.vz, p.hdg),
            (0, 1000, 100, 9000),
            "NED cm/s; east is 90 degrees"
        );
        let [hb, ..] = status_messages(&state(Flight::OnGround));
        let MavMessage::HEARTBEAT(hb) = hb else {
            panic!()
        };
        assert!(
            !hb.base_mode
                .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
        );
        assert_eq!(hb.system_status, MavState::MAV_STATE_STANDBY);
    }

    #[test]
    fn a_geofenced_vehicle_reports_its_fence_healthy_until_it_is_inside_a_zone() {
        // Rule: SYS_STATUS says the geofence is present and enabled where the mission has an
        // area or a zone, healthy unless the vehicle is inside a zone; and nothing of it
        // where the mission has neither.
        let geofence = MavSysStatusSensor::MAV_SYS_STATUS_GEOFENCE;
        let sys = |v: &VehicleState| match status_messages(v) {
            [_, MavMessage::SYS_STATUS(s), ..] => s,
            _ => panic!("no SYS_STATUS"),
        };
        let plain = sys(&state(Flight::InAir));
        assert!(!plain.onboard_control_sensors_present.contains(geofence));
        let mut fenced = state(Flight::InAir);
        fenced.geofence = Some(FenceState::default());
        let outside = sys(&fenced);
        for bits in [
            outside.onboard_control_sensors_present,
            outside.onboard_control_sensors_enabled,
            outside.onboard_control_sensors_health,
        ] {
            assert!(bits.contains(geofence), "{bits:?}");
        }
        fenced.geofence = Some(FenceState {
            inside_zone: true,
            breaches: 1,
        });
        let inside = sys(&fenced);
        assert!(inside.onboard_control_sensors_enabled.contains(geofence));
        assert!(!inside.onboard_control_sensors_health.contains(geofence));
    }

    #[test]
    fn an_ftp_request_gets_a_nak_naming_the_request() {
        let mut request = FILE_TRANSFER_PROTOCOL_DATA {
            target_network: 0,
            target_system: 1,
            target_component: 1,
            payload: [0; 251],
        };
        request.payload[..2].copy_from_slice(&41u16.to_le_bytes());
        request.payload[2] = 3;
        request.payload[3] = 4; // OpenFileRO "@PARAM/param.pck", as QGroundControl asks first
        let MavMessage::FILE_TRANSFER_PROTOCOL(nak) = ftp_nak(&request, (255, 190)) else {
            panic!()
        };
        let p = nak.payload;
        assert_eq!((nak.target_system, nak.target_component), (255, 190));
        assert_eq!(
            u16::from_le_bytes([p[0], p[1]]),
            42,
            "the next sequence number"
        );
        assert_eq!((p[2], p[3], p[4], p[5]), (3, FTP_NAK, 1, 4));
        assert_eq!(p[12], MavFtpErr::MAV_FTP_ERR_FILENOTFOUND as u8);
    }

    #[test]
    fn a_ground_station_downloads_exactly_the_mission_published_and_cannot_upload_one() {
        use crate::upload::{UploadSettings, download_list};
        let port = std::net::UdpSocket::bind("127.0.0.1:0")
            .and_then(|s| s.local_addr())
            .map(|a| a.port())
            .unwrap();
        let gcs: LinkAddress = format!("udpin:127.0.0.1:{port}").parse().unwrap();
        let gcs_link = gcs.open().unwrap();
        let to_gcs: LinkAddress = format!("udpout:{}", gcs.host_port).parse().unwrap();
        let fleet = FleetLink::start(&to_gcs, 7, 2).unwrap();
        let mission: Vec<WireItem> = (0..40)
            .map(|k| WireItem::waypoint(35.3 + 1e-4 * f64::from(k), 138.7, 900.0 + f64::from(k)))
            .collect();
        let mut vehicles = vec![state(Flight::InAir), state(Flight::InAir)];
        vehicles[1].mission = Arc::new(mission.clone());
        let fence: Vec<WireItem> = (0..4)
            .map(|k| WireItem::waypoint(35.3 + 1e-3 * f64::from(k % 2), 138.7, 0.0))
            .collect();
        let rally = vec![WireItem::waypoint(35.301, 138.701, 850.0)];
        vehicles[0].fence = Arc::new(fence.clone());
        vehicles[0].rally = Arc::new(rally.clone());
        fleet.publish(FleetFrame { vehicles });
        let settings = UploadSettings {
            answer_timeout: Duration::from_millis(500),
            ..UploadSettings::default()
        };
        let got = download_list(&gcs_link, 8, ListKind::Mission, settings).unwrap();
        assert_eq!(
            got, mission,
            "system 8 is the second vehicle: its mission, item for item"
        );
        let none = download_list(&gcs_link, 8, ListKind::Fence, settings).unwrap();
        assert!(none.is_empty(), "the second vehicle keeps no fence");
        assert_eq!(
            download_list(&gcs_link, 7, ListKind::Fence, settings).unwrap(),
            fence,
            "the first vehicle's geofence"
        );
        assert_eq!(
            download_list(&gcs_link, 7, ListKind::Rally, settings).unwrap(),
            rally
        );
        // An upload to a simulated vehicle is refused: it flies terrasweep's pilot.
        let refused = crate::upload::upload_plan(
            &gcs_link,
            7,
            &[mission.clone(), Vec::new(), Vec::new()],
            settings,
        )
        .unwrap_err();
        assert!(
            refused.to_string().contains("MAV_MISSION_DENIED"),
            "{refused}"
        );
        assert!(fleet.counters.missions_served.load(Ordering::Relaxed) >= 2);
    }
}
