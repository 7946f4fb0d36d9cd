//! The simulated mission as ECS state: the core simulator and its pilot in a resource, advanced
//! on Bevy's own clocks, and UAV entities that follow it.
//!
//! The clock: `Time<Virtual>` runs at the speed the user sets (`set_relative_speed_f64`) and
//! pauses; `Time<Fixed>`, whose timestep is the scenario's `time.step_s`, runs `FixedUpdate`
//! once per simulator step ([`step_mission`]), so the mission keeps its speed whatever the
//! frame rate. Offscreen snapshots and recordings fly a fixed simulated time per frame by
//! advancing Bevy's time by one frame at their frame rate (`TimeUpdateStrategy::ManualDuration`,
//! capture/recording.rs).

use crate::WorldFrame;
use bevy::prelude::*;
use std::sync::Arc;
use terrasweep_core::planner::{self, Pilot, PilotChoice};
use terrasweep_core::scenario::RewardSection;
use terrasweep_core::sim::Phase;
use terrasweep_core::sim::{Env, Mission};
use terrasweep_core::survey::SurveyPlan;
use terrasweep_core::survey::camera::Camera;
use terrasweep_core::survey::fly::SurveyPilot;
use terrasweep_core::survey::report::Report;
use terrasweep_core::survey::targets::Targets;
use terrasweep_core::survey::verify::Verification;
use terrasweep_core::trajectory::Trajectory;

/// The mission's systems, in this order each frame.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MissionSet {
    /// Apply commands and settings from the UI and the worker.
    Commands,
    /// Advance the simulator.
    Advance,
    /// Bring entities in line with the simulator.
    Sync,
}

/// The mission's speed until the user or the command line sets another, simulated seconds per
/// wall-clock second.
pub const DEFAULT_SPEED: f64 = 10.0;

/// A frame longer than this (wall-clock) flies the mission only this far, at the speed set: a
/// stalled or suspended window does not make the next frame fly a whole mission (at 100x,
/// 20 s are 2000 steps, a whole paper episode).
pub const MAX_FRAME_DELTA: std::time::Duration = std::time::Duration::from_secs(20);

pub struct MissionPlugin {
    initial: Arc<Mission>,
    planner: PilotChoice,
    survey: Option<SurveyStart>,
}

impl MissionPlugin {
    pub fn new(initial: Arc<Mission>, planner: PilotChoice) -> MissionPlugin {
        MissionPlugin {
            initial,
            planner,
            survey: None,
        }
    }

    /// The mapping survey flown from the start (its mission replaces `initial`).
    pub fn with_survey(self, survey: Option<SurveyStart>) -> MissionPlugin {
        MissionPlugin { survey, ..self }
    }
}

impl Plugin for MissionPlugin {
    fn build(&self, app: &mut App) {
        let mission = match &self.survey {
            Some(survey) => LiveMission::surveying(survey, self.planner.clone()),
            None => LiveMission::new(self.initial.clone(), self.planner.clone()),
        };
        // Inserted whether or not TimePlugin came first: it only fills in what is missing.
        let mut virtual_time = Time::<Virtual>::from_max_delta(MAX_FRAME_DELTA);
        virtual_time.set_relative_speed_f64(DEFAULT_SPEED);
        app.insert_resource(virtual_time)
            .insert_resource(Time::<Fixed>::from_seconds(
                mission.env.scenario().time.step_s,
            ))
            .insert_resource(RewardSettings(mission.env.reward_section()))
            .insert_resource(WorldFrame {
                size_m: mission.env.scenario().terrain.size_m as f32,
                ..WorldFrame::default()
            })
            .insert_resource(mission)
            .init_resource::<SingleSteps>()
            .init_resource::<SimSpeed>()
            .add_message::<MissionCommand>()
            .add_systems(FixedUpdate, step_mission)
            .configure_sets(
                Update,
                (MissionSet::Commands, MissionSet::Advance, MissionSet::Sync).chain(),
            )
            .add_systems(
                Update,
                (
                    (apply_commands, apply_reward_settings)
                        .chain()
                        .in_set(MissionSet::Commands),
                    (take_single_steps, measure_speed)
                        .chain()
                        .in_set(MissionSet::Advance),
                    (spawn_uavs, sync_uav_transforms)
                        .chain()
                        .in_set(MissionSet::Sync),
                ),
            );
    }
}

/// Per-step series of the current episode, for the plots.
#[derive(Debug, Clone, Default)]
pub struct History {
    pub time_s: Vec<f64>,
    pub coverage: Vec<f64>,
    /// Reward so far, summed over steps and averaged over the UAVs.
    pub reward_per_agent: Vec<f64>,
    /// When each UAV turned for home, landed for a battery swap or was lost: the timeline.
    pub events: Vec<FleetEvent>,
    /// Each UAV's phase and whether it was lost, when last recorded.
    last: Vec<(Phase, bool)>,
}

impl History {
    /// Empty again, as `History::default()`, keeping the memory the series hold.
    fn clear(&mut self) {
        self.time_s.clear();
        self.coverage.clear();
        self.reward_per_agent.clear();
        self.events.clear();
        self.last.clear();
    }
}

/// Something that happened to one UAV during the episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FleetEvent {
    pub time_s: f64,
    pub uav: usize,
    pub kind: FleetEventKind,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FleetEventKind {
    Returns,
    BatterySwap,
    Lost,
}

impl FleetEventKind {
    pub fn label(self) -> &'static str {
        match self {
            FleetEventKind::Returns => "returns home",
            FleetEventKind::BatterySwap => "battery swap",
            FleetEventKind::Lost => "UAV lost",
        }
    }
}

/// A mapping survey to fly: its mission (the task space about its area), its plan, the plan's
/// verification and report, and the camera and targets it was planned for.
#[derive(Clone)]
pub struct SurveyStart {
    pub mission: Arc<Mission>,
    pub plan: Arc<SurveyPlan>,
    pub verification: Arc<Verification>,
    pub report: Arc<Report>,
    pub camera: Camera,
    pub targets: Targets,
}

impl std::fmt::Debug for SurveyStart {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SurveyStart")
            .field("camera", &self.camera.name)
            .field("targets", &self.targets)
            .field("photos", &self.plan.photo_count())
            .finish_non_exhaustive()
    }
}

impl SurveyStart {
    /// Plans the survey of `scenario`'s area (its paths against `base_dir`) for `camera` and
    /// the targets, the terrain-following way, with its verification and report (the flat
    /// plan's figures beside it): what "Plan and fly" and `app --gsd-cm` fly.
    pub fn plan(
        scenario: terrasweep_core::scenario::Scenario,
        base_dir: &std::path::Path,
        camera: Camera,
        gsd_cm: f64,
        front_overlap: f64,
        side_overlap: f64,
    ) -> anyhow::Result<SurveyStart> {
        use terrasweep_core::survey;
        let targets = Targets::checked(
            gsd_cm,
            front_overlap,
            side_overlap,
            scenario.survey.height_tolerance,
            &camera,
            scenario.flight.band(),
        )?;
        targets.check_interval(&camera, scenario.flight.max_speed_horizontal_mps)?;
        let mission = survey::mission_for(scenario, base_dir, &camera, gsd_cm)?;
        let mut outcome = survey::survey(Arc::new(mission), camera.clone(), targets, false)?;
        let (plan, verification) = outcome
            .terrain
            .take()
            .ok_or_else(|| anyhow::anyhow!("the survey planned no terrain-following plan"))?;
        Ok(SurveyStart {
            mission: outcome.mission.clone(),
            plan: Arc::new(plan),
            verification: Arc::new(verification),
            report: Arc::new(outcome.report),
            camera,
            targets,
        })
    }
}

/// A mapping survey being flown: the pilot flying its plan, and what it was planned from.
pub struct SurveyFlight {
    pub pilot: SurveyPilot,
    pub start: SurveyStart,
}

/// The mission being flown.
#[derive(Resource)]
pub struct LiveMission {
    pub env: Env,
    pub planner: PilotChoice,
    /// A mapping survey's pilot flies instead of `planner` while there is one (a restart
    /// flies the survey again; another pilot ends it).
    survey: Option<SurveyFlight>,
    /// The trained policy the app was given or last flew, offered beside the planners.
    pub policy: Option<PilotChoice>,
    pilot: Box<dyn Pilot>,
    actions: Vec<[f64; 3]>,
    pub trajectory: Trajectory,
    pub history: History,
    /// Changes whenever the mission is replaced or reset, so views rebuild what depends on it.
    pub generation: u64,
    /// Steps flown since the app started, across restarts: how fast it flies.
    steps_flown: u64,
    /// The episode's completion bound from its start (`sim::bound`), None where the target
    /// is out of reach before `time.end_s`: the status bar and the coverage plot show it.
    pub bound_s: Option<f64>,
}

impl LiveMission {
    pub fn new(spec: Arc<Mission>, planner: PilotChoice) -> LiveMission {
        let mut m = LiveMission::new_unplanned(spec, planner);
        m.restart();
        m
    }

    /// Flies a mapping survey's plan from the start, `planner` the pilot picked once it ends.
    pub fn surveying(start: &SurveyStart, planner: PilotChoice) -> LiveMission {
        let mut m = LiveMission::new_unplanned(start.mission.clone(), planner);
        m.fly_survey(start);
        m
    }

    /// The mission with its pilot made but not yet reset (planned): `restart` does that.
    fn new_unplanned(spec: Arc<Mission>, planner: PilotChoice) -> LiveMission {
        let env = Env::new(spec);
        LiveMission {
            pilot: planner.pilot(env.seed()),
            policy: planner.is_learned().then(|| planner.clone()),
            planner,
            actions: vec![[0.0; 3]; env.uav_count()],
            trajectory: Trajectory::default(),
            history: History::default(),
            generation: 0,
            steps_flown: 0,
            survey: None,
            bound_s: None,
            env,
        }
    }

    /// Back to the start: the scenario's start positions, a fresh pilot and empty records.
    pub fn restart(&mut self) {
        let seed = self.env.scenario().fleet.seed;
        self.env.reset(seed);
        self.bound_s = terrasweep_core::sim::bound::completion_bound(&self.env).bound_s;
        self.pilot = self.planner.pilot(seed);
        match self.survey.as_mut() {
            Some(s) => {
                s.pilot = survey_pilot(&s.start);
                s.pilot.reset(&self.env);
            }
            // Only a pilot that flies plans: the route planner's plan of a survey's area
            // took minutes of a debug build's start, three times over, for nothing (another
            // pilot picked ends the survey and is reset then, `set_pilot`).
            None => self.pilot.reset(&self.env),
        }
        // In place, keeping their memory: see Trajectory::restart_at.
        self.trajectory.restart_at(&self.env);
        self.history.clear();
        self.record_history();
        self.generation += 1;
    }

    /// Flies a mapping survey's plan from the start (its mission must be this one's).
    pub fn fly_survey(&mut self, start: &SurveyStart) {
        self.survey = Some(SurveyFlight {
            pilot: survey_pilot(start),
            start: start.clone(),
        });
        self.restart();
    }

    /// The mapping survey being flown, if any.
    pub fn survey(&self) -> Option<&SurveyFlight> {
        self.survey.as_ref()
    }

    /// The episode is over: the simulator's end, or a survey's plan all flown.
    pub fn is_done(&self) -> bool {
        self.env.is_done()
            || self
                .survey
                .as_ref()
                .is_some_and(|s| s.pilot.is_finished(&self.env))
    }

    /// Flies with another pilot from where the UAVs are now (a survey flying goes on when
    /// the pilot named is the one it replaced: the worker hands its pilot over at its start).
    pub fn set_pilot(&mut self, choice: PilotChoice) {
        if self.survey.is_some() && choice == self.planner {
            return;
        }
        self.survey = None;
        self.pilot = choice.pilot(self.env.seed());
        if choice.is_learned() {
            self.policy = Some(choice.clone());
        }
        self.planner = choice;
        self.pilot.reset(&self.env);
    }

    /// Who flies: what it plans is what a ground station shows as each vehicle's mission.
    pub fn pilot(&self) -> &dyn Pilot {
        match &self.survey {
            Some(s) => &s.pilot,
            None => self.pilot.as_ref(),
        }
    }

    /// One simulator step with the pilot's actions (a planned pilot first sends home the
    /// UAVs whose planned sortie ends now, `planner::step`; a survey's pilot after the step).
    pub fn step(&mut self) {
        if self.is_done() {
            return;
        }
        let stepped = match self.survey.as_mut() {
            Some(s) => {
                s.pilot.act(&self.env, &mut self.actions);
                self.env.step(&self.actions)
            }
            None => planner::step(&mut self.env, self.pilot.as_mut(), &mut self.actions),
        };
        if let Err(e) = stepped {
            bevy::log::error!("the mission cannot step: {e}");
            return;
        }
        if let Some(s) = self.survey.as_mut() {
            s.pilot.after_step(&mut self.env);
        }
        self.steps_flown += 1;
        self.trajectory.record(&self.env);
        self.record_history();
    }

    pub fn steps_flown(&self) -> u64 {
        self.steps_flown
    }

    fn record_history(&mut self) {
        let n = self.env.uav_count() as f64;
        let h = &mut self.history;
        h.time_s.push(self.env.time_s());
        h.coverage.push(self.env.coverage());
        h.reward_per_agent
            .push(self.env.episode_rewards().iter().sum::<f64>() / n);
        let now: Vec<(Phase, bool)> = self
            .env
            .uavs()
            .iter()
            .map(|u| (u.phase, u.failed_at_s.is_some()))
            .collect();
        if h.last.len() == now.len() {
            for (uav, (&(before, was_lost), &(phase, lost))) in h.last.iter().zip(&now).enumerate()
            {
                let kind = match (before, phase) {
                    _ if lost && !was_lost => Some(FleetEventKind::Lost),
                    (Phase::Surveying, Phase::Returning) => Some(FleetEventKind::Returns),
                    (p, Phase::Swapping { .. }) if !matches!(p, Phase::Swapping { .. }) => {
                        Some(FleetEventKind::BatterySwap)
                    }
                    _ => None,
                };
                if let Some(kind) = kind {
                    h.events.push(FleetEvent {
                        time_s: self.env.time_s(),
                        uav,
                        kind,
                    });
                }
            }
        }
        h.last = now;
    }
}

/// A survey's pilot, fresh, for its plan.
fn survey_pilot(start: &SurveyStart) -> SurveyPilot {
    SurveyPilot::new(
        start.mission.clone(),
        start.camera.clone(),
        start.targets,
        &start.plan,
    )
}

/// Single steps asked for while paused (the controls' "Step"), flown in the next frame.
#[derive(Resource, Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SingleSteps(pub u32);

/// What the clock achieved: simulated seconds flown in the last frame, and simulated seconds
/// per wall-clock second, smoothed over about a second.
#[derive(Resource, Debug, Clone, Copy, Default, PartialEq)]
pub struct SimSpeed {
    pub advanced_s: f64,
    pub achieved: f64,
}

/// The reward's weights as the sliders set them; applied to the flying mission (and sent to the
/// worker) whenever they change.
#[derive(Resource, Debug, Clone, Copy, PartialEq)]
pub struct RewardSettings(pub RewardSection);

/// Requests to the mission from the UI and the worker.
#[derive(Message, Debug, Clone)]
pub enum MissionCommand {
    /// Fly from the start again.
    Restart,
    /// Replace the mission (new terrain, fleet or scenario).
    Replace(Arc<Mission>),
    /// Fly on with another pilot.
    SetPilot(PilotChoice),
    /// Fly a mapping survey's plan over its mission, from the start.
    Survey(Box<SurveyStart>),
}

/// A UAV of the mission; its Transform follows the simulator.
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq)]
pub struct Uav {
    pub index: usize,
}

fn apply_commands(
    mut commands: MessageReader<MissionCommand>,
    mut mission: ResMut<LiveMission>,
    mut fixed: ResMut<Time<Fixed>>,
    mut rewards: ResMut<RewardSettings>,
    mut frame: ResMut<WorldFrame>,
) {
    for command in commands.read() {
        match command {
            MissionCommand::Restart => mission.restart(),
            MissionCommand::Replace(spec) => {
                let generation = mission.generation;
                let (planner, policy) = (mission.planner.clone(), mission.policy.clone());
                let steps_flown = mission.steps_flown;
                *mission = LiveMission::new(spec.clone(), planner);
                mission.policy = policy;
                mission.steps_flown = steps_flown;
                mission.generation = generation + 1;
                rewards.0 = mission.env.reward_section();
                frame.size_m = spec.scenario.terrain.size_m as f32;
                fixed.set_timestep_seconds(spec.scenario.time.step_s);
            }
            MissionCommand::SetPilot(pilot) => mission.set_pilot(pilot.clone()),
            MissionCommand::Survey(start) => {
                let generation = mission.generation;
                let (planner, policy) = (mission.planner.clone(), mission.policy.clone());
                let steps_flown = mission.steps_flown;
                *mission = LiveMission::surveying(start, planner);
                mission.policy = policy;
                mission.steps_flown = steps_flown;
                mission.generation = generation + 2;
                rewards.0 = mission.env.reward_section();
                frame.size_m = start.mission.scenario.terrain.size_m as f32;
                fixed.set_timestep_seconds(start.mission.scenario.time.step_s);
            }
        }
        // Time owed to the old mission (or pilot) is not flown by the new one.
        let owed = fixed.overstep();
        fixed.discard_overstep(owed);
    }
}

fn apply_reward_settings(settings: Res<RewardSettings>, mut mission: ResMut<LiveMission>) {
    if settings.is_changed() && mission.env.reward_section() != settings.0 {
        mission.env.set_reward_section(settings.0);
    }
}

/// One simulator step: what `Time<Fixed>` runs for every `time.step_s` of virtual time.
pub fn step_mission(mut mission: ResMut<LiveMission>, mut fixed: ResMut<Time<Fixed>>) {
    if mission.is_done() {
        // A finished mission owes nothing: a restart starts from now.
        let owed = fixed.overstep();
        fixed.discard_overstep(owed);
        return;
    }
    mission.step();
}

fn take_single_steps(mut steps: ResMut<SingleSteps>, mut mission: ResMut<LiveMission>) {
    for _ in 0..std::mem::take(&mut steps.0) {
        if mission.is_done() {
            break;
        }
        mission.step();
    }
}

/// Simulated time flown in this frame, and per wall-clock second (an exponential average with a
/// time constant of one second). Wall-clock, whatever Bevy's time is told (offscreen runs
/// advance it by a fixed amount per frame).
fn measure_speed(
    mission: Res<LiveMission>,
    mut speed: ResMut<SimSpeed>,
    mut last: Local<Option<(std::time::Instant, u64)>>,
) {
    let now = (std::time::Instant::now(), mission.steps_flown());
    if let Some((at, steps)) = *last {
        speed.advanced_s = (now.1 - steps) as f64 * mission.env.scenario().time.step_s;
        let dt = now.0.duration_since(at).as_secs_f64();
        if dt > 0.0 {
            let k = dt.min(1.0);
            speed.achieved += k * (speed.advanced_s / dt - speed.achieved);
        }
    }
    *last = Some(now);
}

/// (Re)spawns one entity per UAV when the mission is replaced.
fn spawn_uavs(
    mut commands: Commands,
    mission: Res<LiveMission>,
    existing: Query<(Entity, &Uav)>,
    mut spawned_for: Local<Option<(u64, usize)>>,
) {
    let wanted = (mission.generation, mission.env.uav_count());
    if *spawned_for == Some(wanted) {
        return;
    }
    let current = existing.iter().count();
    if current != mission.env.uav_count() {
        for (entity, _) in &existing {
            commands.entity(entity).despawn();
        }
        for index in 0..mission.env.uav_count() {
            commands.spawn((Uav { index }, Transform::default(), Visibility::default()));
        }
    }
    *spawned_for = Some(wanted);
}

fn sync_uav_transforms(
    mission: Res<LiveMission>,
    frame: Res<WorldFrame>,
    mut uavs: Query<(&Uav, &mut Transform)>,
) {
    let states = mission.env.uavs();
    for (uav, mut transform) in &mut uavs {
        let Some(state) = states.get(uav.index) else {
            continue;
        };
        transform.translation = frame.world_from_local(state.position_m);
        // Face the direction of flight.
        let v = state.velocity_mps;
        if v.xy().norm() > 0.5 {
            let heading = (v.x as f32).atan2(v.y as f32);
            transform.rotation = Quat::from_rotation_y(-heading);
        }
    }
}

/// A UAV's state as a ground station shows it (the app's vehicle markers, `bench app`'s
/// report).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum VehicleState {
    /// Climbing or surveying.
    Flying,
    /// Flying home or coming down onto its pad.
    Returning,
    /// On its pad (a battery swap, the mission done) or out of battery.
    Landed,
    /// Lost (a failure).
    Lost,
}

impl VehicleState {
    pub fn of(uav: &terrasweep_core::sim::UavState) -> VehicleState {
        use terrasweep_core::sim::sortie::Phase;
        if uav.failed_at_s.is_some() {
            VehicleState::Lost
        } else if !uav.active || uav.phase.grounded() {
            VehicleState::Landed
        } else if matches!(uav.phase, Phase::Returning | Phase::Landing) {
            VehicleState::Returning
        } else {
            VehicleState::Flying
        }
    }

    pub fn label(self) -> &'static str {
        match self {
            VehicleState::Flying => "flying",
            VehicleState::Returning => "returning",
            VehicleState::Landed => "landed",
            VehicleState::Lost => "lost",
        }
    }

    pub const ALL: [VehicleState; 4] = [
        VehicleState::Flying,
        VehicleState::Returning,
        VehicleState::Landed,
        VehicleState::Lost,
    ];
}

#[cfg(test)]
mod tests {
    use super::*;
    use bevy::time::TimeUpdateStrategy;
    use std::path::Path;
    use std::time::Duration;
    use terrasweep_core::geometry::Point3;
    use terrasweep_core::planner::PlannerKind;
    use terrasweep_core::scenario::Scenario;
    use terrasweep_core::survey::camera::Camera;

    fn app(speed: f64, uavs: usize) -> App {
        let mut s = Scenario::default();
        s.terrain.source = "procedural:2".into();
        s.fleet.uavs = uavs;
        let spec = Arc::new(Mission::new(s, Path::new(".")).unwrap());
        let mut app = App::new();
        app.add_plugins(MinimalPlugins)
            .add_plugins(MissionPlugin::new(spec, PlannerKind::Lawnmower.into()))
            .insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_millis(
                500,
            )));
        app.world_mut()
            .resource_mut::<Time<Virtual>>()
            .set_relative_speed_f64(speed);
        // The first update starts the clock at zero.
        app.update();
        app
    }

    #[test]
    fn uav_entities_follow_the_simulator() {
        let mut app = app(20.0, 3);
        for _ in 0..8 {
            app.update();
        }
        let world = app.world_mut();
        let positions: Vec<Point3> = world
            .resource::<LiveMission>()
            .env
            .uavs()
            .iter()
            .map(|u| u.position_m)
            .collect();
        let frame = *world.resource::<WorldFrame>();
        let mut query = world.query::<(&Uav, &Transform)>();
        let entities: Vec<(Uav, Transform)> = query.iter(world).map(|(u, t)| (*u, *t)).collect();
        assert_eq!(entities.len(), 3);
        for (uav, transform) in entities {
            let expected = frame.world_from_local(positions[uav.index]);
            assert!(
                transform.translation.distance(expected) < 1e-3,
                "UAV {}",
                uav.index
            );
        }
    }

    #[test]
    fn the_clock_runs_at_the_chosen_speed_whatever_the_frame_rate() {
        // Invariant: at speed s the mission advances s simulated seconds per wall-clock second.
        let mut app = app(100.0, 2);
        let start = app.world().resource::<LiveMission>().env.time_s();
        for _ in 0..4 {
            app.update();
        }
        // Four frames of 0.5 s at 100x.
        let advanced = app.world().resource::<LiveMission>().env.time_s() - start;
        assert_eq!(advanced, 200.0);
        app.world_mut().resource_mut::<Time<Virtual>>().pause();
        app.update();
        assert_eq!(
            app.world().resource::<LiveMission>().env.time_s() - start,
            200.0
        );
        app.world_mut().resource_mut::<SingleSteps>().0 = 1;
        app.update();
        assert_eq!(
            app.world().resource::<LiveMission>().env.time_s() - start,
            201.0
        );
    }

    #[test]
    fn a_slider_change_reaches_the_simulator() {
        let mut app = app(1.0, 2);
        let mut reward = app.world().resource::<RewardSettings>().0;
        reward.pr = 42.0;
        reward.a1 = 3.5;
        app.world_mut().resource_mut::<RewardSettings>().0 = reward;
        app.update();
        let env_reward = app.world().resource::<LiveMission>().env.reward_section();
        assert_eq!((env_reward.pr, env_reward.a1), (42.0, 3.5));
    }

    #[test]
    fn a_survey_flies_its_plan_and_outlives_the_workers_hand_over_of_the_same_pilot() {
        // The survey's pilot takes photos where its plan says; the worker's hand-over of the
        // pilot the mission already had (at its start) keeps it; another pilot ends it.
        let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let dir = std::env::temp_dir().join(format!("ts-app-survey-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let area = dir.join("area.geojson");
        std::fs::write(
            &area,
            r#"{"type": "Polygon", "coordinates": [[[-118.9287, 34.5187], [-118.9243, 34.5187],
            [-118.9243, 34.5223], [-118.9287, 34.5223], [-118.9287, 34.5187]]]}"#,
        )
        .unwrap();
        let scenarios = repo.join("scenarios");
        let mut s = Scenario::load(&scenarios.join("survey-sespe.toml")).unwrap();
        s.area.file = area.display().to_string();
        s.area.no_fly.clear();
        let camera = Camera::built_in("mavic3e").unwrap();
        let start = SurveyStart::plan(s, &scenarios, camera, 2.5, 0.8, 0.7).unwrap();
        let planned = start.plan.photo_count();
        let mut app = App::new();
        app.add_plugins(MinimalPlugins)
            .add_plugins(
                MissionPlugin::new(start.mission.clone(), PlannerKind::Lawnmower.into())
                    .with_survey(Some(start)),
            )
            .insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_millis(
                500,
            )));
        app.world_mut()
            .resource_mut::<Time<Virtual>>()
            .set_relative_speed_f64(100.0);
        app.update();
        app.world_mut()
            .write_message(MissionCommand::SetPilot(PlannerKind::Lawnmower.into()));
        // Flown until its first photos (50 simulated seconds a frame): the survey goes on
        // under the pilot the worker handed over, and is not done yet.
        let mut taken = None;
        for _ in 0..40 {
            app.update();
            let mission = app.world().resource::<LiveMission>();
            taken = mission.survey().map(|s| s.pilot.photos().len());
            if taken.is_some_and(|n| n > 0) {
                break;
            }
        }
        assert!(
            taken.is_some_and(|n| n > 0 && n < planned),
            "{taken:?} of {planned}"
        );
        app.world_mut()
            .write_message(MissionCommand::SetPilot(PlannerKind::Hold.into()));
        app.update();
        assert!(app.world().resource::<LiveMission>().survey().is_none());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn restart_and_replace_rebuild_the_fleet() {
        let mut app = app(50.0, 2);
        app.update();
        let generation = app.world().resource::<LiveMission>().generation;
        app.world_mut().write_message(MissionCommand::Restart);
        app.update();
        let mission = app.world().resource::<LiveMission>();
        assert!(mission.generation > generation);
        assert!(mission.env.time_s() <= 25.0);

        let mut s = Scenario::default();
        s.terrain.source = "flat".into();
        s.fleet.uavs = 5;
        let spec = Arc::new(Mission::new(s, Path::new(".")).unwrap());
        app.world_mut().write_message(MissionCommand::Replace(spec));
        app.update();
        app.update();
        let world = app.world_mut();
        assert_eq!(world.resource::<LiveMission>().env.uav_count(), 5);
        let mut query = world.query::<&Uav>();
        assert_eq!(query.iter(world).count(), 5);
    }

    #[test]
    fn the_live_mission_carries_its_bound_from_the_start() {
        // Issue 34: the status bar and the coverage plot show the bound of the episode
        // flown: the paper's square with 4 UAVs, 340 DPs for 85 % at one per UAV per 10 s
        // cycle, 850 s; 2 UAVs, 1700 s (the mission replaced, the bound made again).
        let mut s = Scenario::default();
        s.terrain.source = "flat".into();
        let spec = Arc::new(Mission::new(s.clone(), Path::new(".")).unwrap());
        let mut mission = LiveMission::new(spec, PlannerKind::Lawnmower.into());
        assert_eq!(mission.bound_s, Some(850.0));
        s.fleet.uavs = 2;
        let spec = Arc::new(Mission::new(s, Path::new(".")).unwrap());
        mission = LiveMission::new(spec, PlannerKind::Lawnmower.into());
        mission.restart();
        assert_eq!(mission.bound_s, Some(1700.0));
    }
}
