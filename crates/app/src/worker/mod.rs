//! The background worker: a thread with simulators of its own. Idle, it runs episodes back to
//! back (with the current pilot, across the Fuji task spaces or on the mission's terrain with
//! new seeds) and streams each episode's metrics to the plots; asked to, it trains FA-EIMARL or
//! an ablation ([`training`]) and hands the flying mission the latest actor. It hands the
//! mission its pilot either way. Commands go in and events come out through channels; a frame
//! only ever polls them.

pub mod training;

use crate::mission::{LiveMission, MissionCommand, RewardSettings};
use crate::{LaunchOptions, RenderMode};
use bevy::prelude::*;
use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use terrasweep_core::planner::{PilotChoice, fly};
use terrasweep_core::scenario::RewardSection;
use terrasweep_core::sim::{Env, Mission};
use terrasweep_core::terrain::fuji;
use training::{TrainingCommand, TrainingEvent, TrainingStatus};

/// Where the worker's episodes fly.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WorkerMode {
    /// The mission's terrain, a new seed each episode.
    NewSeeds,
    /// The ten Fuji task spaces in turn.
    AcrossTiles,
}

#[derive(Debug, Clone)]
pub enum WorkerCommand {
    SetMission(Arc<Mission>),
    SetPlanner(PilotChoice),
    SetReward(RewardSection),
    SetMode(WorkerMode),
    /// Episodes per second at most.
    SetRate(f64),
    Run(bool),
    Training(TrainingCommand),
    /// Stop (a training writes its checkpoint first) and end the thread.
    Shutdown,
}

/// One finished episode.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeReport {
    pub index: u64,
    pub terrain: String,
    pub seed: u64,
    pub coverage: f64,
    pub completion_time_s: Option<f64>,
    /// The completion time no pilot can beat from this episode's start (`sim::bound`).
    pub bound_s: Option<f64>,
    pub reward_per_agent: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub enum WorkerEvent {
    /// Who flies now: what the worker hands the mission.
    Pilot(PilotChoice),
    Episode(EpisodeReport),
    Training(TrainingEvent),
    Error(String),
}

/// What the worker thread is doing, for [`WorkerLink`]'s drop.
const PHASE_IDLE: u8 = 0;
/// Setting a training up (pretraining): nothing to save yet, and it cannot be interrupted.
const PHASE_PREPARING: u8 = 1;
/// Training: a checkpoint is due before the thread may end.
const PHASE_TRAINING: u8 = 2;

/// The app's end of the channels.
#[derive(Resource)]
pub struct WorkerLink {
    commands: Sender<WorkerCommand>,
    events: Mutex<Receiver<WorkerEvent>>,
    thread: Option<JoinHandle<()>>,
    phase: Arc<AtomicU8>,
}

impl WorkerLink {
    pub fn spawn(mission: Arc<Mission>, planner: PilotChoice, running: bool) -> WorkerLink {
        let (command_tx, command_rx) = channel();
        let (event_tx, event_rx) = channel();
        let phase = Arc::new(AtomicU8::new(PHASE_IDLE));
        let worker = Worker::new(
            mission,
            planner,
            running,
            command_rx,
            event_tx,
            phase.clone(),
        );
        let thread = std::thread::Builder::new()
            .name("terrasweep-worker".into())
            .spawn(move || worker.run())
            .ok();
        WorkerLink {
            commands: command_tx,
            events: Mutex::new(event_rx),
            thread,
            phase,
        }
    }

    /// Sends a command; a worker that has stopped is ignored.
    pub fn send(&self, command: WorkerCommand) {
        let _ = self.commands.send(command);
    }

    /// Everything the worker has sent since the last call, without waiting.
    pub fn drain(&self) -> Vec<WorkerEvent> {
        match self.events.lock() {
            Ok(rx) => rx.try_iter().collect(),
            Err(_) => Vec::new(),
        }
    }

    /// Stops the worker and waits for it: a training writes its checkpoint first. A training
    /// still pretraining has nothing to save and is left to end with the process. Commands
    /// sent after are ignored.
    pub fn stop(&mut self) {
        let _ = self.commands.send(WorkerCommand::Shutdown);
        if let Some(thread) = self.thread.take()
            && self.phase.load(Ordering::SeqCst) != PHASE_PREPARING
        {
            let _ = thread.join();
        }
    }

    pub fn is_stopped(&self) -> bool {
        self.thread.is_none()
    }
}

impl Drop for WorkerLink {
    fn drop(&mut self) {
        self.stop();
    }
}

/// What the worker has reported, for the UI.
#[derive(Resource, Debug, Clone)]
pub struct WorkerStatus {
    pub episodes: Vec<EpisodeReport>,
    pub running: bool,
    pub mode: WorkerMode,
    pub rate: f64,
    pub last_error: Option<String>,
}

pub struct WorkerPlugin;

impl Plugin for WorkerPlugin {
    fn build(&self, app: &mut App) {
        let options = app
            .world()
            .get_resource::<LaunchOptions>()
            .map(|o| o.0.clone());
        // Offscreen snapshots are frame-exact: the worker waits until asked to run.
        let running = options
            .as_ref()
            .is_none_or(|o| o.render == RenderMode::Window);
        let (spec, planner) = {
            let m = app.world().resource::<LiveMission>();
            (m.env.mission().clone(), m.planner.clone())
        };
        app.insert_resource(WorkerLink::spawn(spec, planner, running))
            .init_resource::<TrainingStatus>()
            .add_message::<TrainingCommand>()
            .insert_resource(WorkerStatus {
                episodes: Vec::new(),
                running,
                mode: WorkerMode::NewSeeds,
                rate: DEFAULT_RATE,
                last_error: None,
            })
            .add_systems(
                Update,
                (poll_worker, forward_to_worker)
                    .chain()
                    .in_set(crate::mission::MissionSet::Commands),
            )
            .add_systems(First, training::pace_frames_while_training)
            .add_systems(Last, stop_worker_on_exit);
    }
}

/// The app is exiting (the window closed, the frames of a scripted run are done): the worker
/// stops now, so a training writes its checkpoint before the process ends.
fn stop_worker_on_exit(mut exits: MessageReader<AppExit>, mut link: ResMut<WorkerLink>) {
    if exits.read().next().is_some() {
        link.stop();
    }
}

pub const DEFAULT_RATE: f64 = 2.0;

fn poll_worker(
    link: Res<WorkerLink>,
    mission: Res<LiveMission>,
    mut status: ResMut<WorkerStatus>,
    mut training: ResMut<TrainingStatus>,
    mut rewards: ResMut<RewardSettings>,
    mut commands: MessageWriter<MissionCommand>,
) {
    for event in link.drain() {
        match event {
            WorkerEvent::Pilot(spec) => {
                commands.write(MissionCommand::SetPilot(spec));
            }
            WorkerEvent::Episode(report) => status.episodes.push(report),
            WorkerEvent::Training(e) => {
                // Through a plain reference: the sliders are marked changed only if it writes.
                let mut weights = *rewards;
                commands.write_batch(training.receive(e, &mission, &mut weights));
                if weights != *rewards {
                    *rewards = weights;
                }
            }
            WorkerEvent::Error(e) => status.last_error = Some(e),
        }
    }
}

/// Slider changes, a replaced mission and the Training panel's requests reach the worker.
fn forward_to_worker(
    link: Res<WorkerLink>,
    rewards: Res<RewardSettings>,
    mission: Res<LiveMission>,
    mut training: MessageReader<TrainingCommand>,
    mut status: ResMut<TrainingStatus>,
    mut last_generation: Local<Option<u64>>,
) {
    for command in training.read() {
        match command {
            TrainingCommand::Start(_) if status.is_active() => {
                status.message = Some(training::ALREADY_TRAINING.into());
                continue;
            }
            TrainingCommand::Start(_) => {
                status.phase = training::TrainingPhase::Preparing("starting".into());
            }
            TrainingCommand::HandOverEvery(n) => status.hand_over_every = *n,
            _ => {}
        }
        link.send(WorkerCommand::Training(command.clone()));
    }
    if rewards.is_changed() && !rewards.is_added() {
        link.send(WorkerCommand::SetReward(rewards.0));
    }
    if last_generation.is_some_and(|g| g != mission.generation) {
        link.send(WorkerCommand::SetMission(mission.env.mission().clone()));
    }
    *last_generation = Some(mission.generation);
}

struct Worker {
    phase: Arc<AtomicU8>,
    hand_over_every: u64,
    mission: Arc<Mission>,
    planner: PilotChoice,
    reward: RewardSection,
    mode: WorkerMode,
    rate: f64,
    running: bool,
    episode: u64,
    tiles: Vec<Option<Arc<Mission>>>,
    commands: Receiver<WorkerCommand>,
    events: Sender<WorkerEvent>,
}

impl Worker {
    fn new(
        mission: Arc<Mission>,
        planner: PilotChoice,
        running: bool,
        commands: Receiver<WorkerCommand>,
        events: Sender<WorkerEvent>,
        phase: Arc<AtomicU8>,
    ) -> Worker {
        Worker {
            phase,
            hand_over_every: training::DEFAULT_HAND_OVER_EVERY,
            reward: mission.scenario.reward,
            mission,
            planner,
            mode: WorkerMode::NewSeeds,
            rate: DEFAULT_RATE,
            running,
            episode: 0,
            tiles: vec![None; fuji::TILE_COUNT],
            commands,
            events,
        }
    }

    fn run(mut self) {
        let _ = self.events.send(WorkerEvent::Pilot(self.planner.clone()));
        loop {
            // Paused: wait for a command. Running: take what has come, then fly.
            if !self.running {
                match self.commands.recv() {
                    Ok(c) => {
                        if !self.apply(c) {
                            return;
                        }
                    }
                    Err(_) => return,
                }
                continue;
            }
            let started = Instant::now();
            match self.fly_episode() {
                Ok(report) => {
                    if self.events.send(WorkerEvent::Episode(report)).is_err() {
                        return;
                    }
                }
                Err(e) => {
                    self.running = false;
                    let _ = self.events.send(WorkerEvent::Error(e));
                }
            }
            // Keep to the rate, listening for commands meanwhile.
            let period = Duration::from_secs_f64(1.0 / self.rate.max(0.01));
            loop {
                let left = period.saturating_sub(started.elapsed());
                match self.commands.recv_timeout(left) {
                    Ok(c) => {
                        if !self.apply(c) {
                            return;
                        }
                    }
                    Err(RecvTimeoutError::Timeout) => break,
                    Err(RecvTimeoutError::Disconnected) => return,
                }
            }
        }
    }

    /// Applies a command; false means stop.
    fn apply(&mut self, command: WorkerCommand) -> bool {
        match command {
            WorkerCommand::SetMission(m) => {
                self.reward = m.scenario.reward;
                self.mission = m;
                self.tiles.fill(None);
            }
            WorkerCommand::SetPlanner(p) => {
                self.planner = p.clone();
                let _ = self.events.send(WorkerEvent::Pilot(p));
            }
            WorkerCommand::SetReward(r) => self.reward = r,
            WorkerCommand::SetMode(m) => self.mode = m,
            WorkerCommand::SetRate(r) => self.rate = r,
            WorkerCommand::Run(r) => self.running = r,
            WorkerCommand::Training(TrainingCommand::Start(request)) => {
                return self.train(*request);
            }
            WorkerCommand::Training(TrainingCommand::HandOverEvery(n)) => {
                self.hand_over_every = n.max(1);
            }
            // Pause, stop and changes with no training running: nothing to do.
            WorkerCommand::Training(_) => {}
            WorkerCommand::Shutdown => return false,
        }
        true
    }

    fn fly_episode(&mut self) -> Result<EpisodeReport, String> {
        let index = self.episode;
        self.episode += 1;
        let spec = match self.mode {
            WorkerMode::NewSeeds => self.mission.clone(),
            WorkerMode::AcrossTiles => self.tile_mission(index as usize % fuji::TILE_COUNT)?,
        };
        let seed = spec.scenario.fleet.seed.wrapping_add(index + 1);
        let mut env = Env::with_seed(spec, seed);
        env.set_reward_section(self.reward);
        let bound = terrasweep_core::sim::bound::completion_bound(&env);
        let mut pilot = self.planner.pilot(seed);
        fly(&mut env, pilot.as_mut(), |_| {});
        let m = env.metrics();
        Ok(EpisodeReport {
            index,
            terrain: env.terrain().name.clone(),
            seed,
            coverage: m.coverage,
            completion_time_s: m.completion_time_s,
            bound_s: bound.bound_s,
            reward_per_agent: m.reward_per_agent,
        })
    }

    /// The mission's scenario over Fuji task space `tile`, loaded once.
    fn tile_mission(&mut self, tile: usize) -> Result<Arc<Mission>, String> {
        if let Some(m) = &self.tiles[tile] {
            return Ok(m.clone());
        }
        let scenario = self
            .mission
            .scenario
            .clone()
            .over_terrain(&format!("fuji:{tile}"));
        let m =
            Arc::new(Mission::new(scenario, std::path::Path::new(".")).map_err(|e| e.to_string())?);
        self.tiles[tile] = Some(m.clone());
        Ok(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use terrasweep_core::planner::PlannerKind;
    use terrasweep_core::scenario::Scenario;

    fn spec() -> Arc<Mission> {
        let mut s = Scenario::default();
        s.terrain.source = "flat".into();
        s.fleet.uavs = 10;
        Arc::new(Mission::new(s, std::path::Path::new(".")).unwrap())
    }

    fn wait_for(
        link: &WorkerLink,
        mut wanted: impl FnMut(&WorkerEvent) -> bool,
    ) -> Vec<WorkerEvent> {
        let mut seen = Vec::new();
        let deadline = Instant::now() + Duration::from_secs(60);
        while Instant::now() < deadline {
            for e in link.drain() {
                let hit = wanted(&e);
                seen.push(e);
                if hit {
                    return seen;
                }
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        panic!("the worker never sent the event; it sent {seen:?}");
    }

    #[test]
    fn the_worker_streams_episodes_and_hands_over_its_pilot() {
        let link = WorkerLink::spawn(spec(), PlannerKind::Lawnmower.into(), false);
        wait_for(&link, |e| {
            *e == WorkerEvent::Pilot(PlannerKind::Lawnmower.into())
        });
        link.send(WorkerCommand::SetRate(1000.0));
        link.send(WorkerCommand::Run(true));
        let mut episodes = Vec::new();
        wait_for(&link, |e| {
            if let WorkerEvent::Episode(r) = e {
                episodes.push(r.clone());
            }
            episodes.len() >= 2
        });
        assert_eq!((episodes[0].index, episodes[1].index), (0, 1));
        assert_ne!(episodes[0].seed, episodes[1].seed);
        assert!(
            episodes
                .iter()
                .all(|r| r.coverage >= 0.85 && r.terrain == "flat")
        );
        // Each episode carries its bound, never above what was flown (issue 34).
        for r in &episodes {
            let (t, b) = (r.completion_time_s.unwrap(), r.bound_s.unwrap());
            assert!(b > 0.0 && t >= b, "{r:?}");
        }
        link.send(WorkerCommand::SetPlanner(PlannerKind::Hold.into()));
        wait_for(&link, |e| {
            *e == WorkerEvent::Pilot(PlannerKind::Hold.into())
        });
    }

    #[test]
    fn a_reward_change_reaches_the_workers_episodes() {
        let link = WorkerLink::spawn(spec(), PlannerKind::Hold.into(), false);
        let zero = RewardSection {
            a1: 0.0,
            a2: 0.0,
            pr: 0.0,
            ph: 0.0,
            po: 0.0,
            pn: 0.0,
            pc: 0.0,
            ..RewardSection::default()
        };
        link.send(WorkerCommand::SetReward(zero));
        link.send(WorkerCommand::SetRate(1000.0));
        link.send(WorkerCommand::Run(true));
        let mut reward = None;
        wait_for(&link, |e| {
            if let WorkerEvent::Episode(r) = e {
                reward = Some(r.reward_per_agent);
            }
            reward.is_some()
        });
        assert_eq!(reward, Some(0.0));
    }
}
