//! Where a step's time goes, model by model, for `bench sim`: a lap clock `Env::step` reads at
//! each model's end. Off unless asked for (one branch a lap); on, each lap is one monotonic
//! clock read, so the split it gives carries that cost too (`bench sim` reports the throughput
//! it measured it at beside the untimed one).

use serde::Serialize;
use std::time::Instant;

/// The parts of a step, in the order `Env::step` runs them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StepPart {
    /// The checks and failures before the fleet moves.
    Start,
    /// Flight: each UAV's move (`kinematics::advance`, or the autopilot's climb, return and
    /// landing).
    Kinematics,
    /// The energy each move draws (`energy`).
    Energy,
    /// Batteries, sorties and returns, the height and fly-out terms.
    Sorties,
    /// The detection cycle: each UAV's DP evaluated (`detection`), the detections credited.
    Detection,
    /// Records sent to the base station, their retries and relays, the broadcasts (`comm`).
    Communication,
    /// Nearest neighbours, near misses and collisions.
    Proximity,
    /// The reward closed, coverage and completion.
    RewardAndCoverage,
    /// Every UAV's observation written (`observation`).
    Observation,
}

impl StepPart {
    pub const ALL: [StepPart; 9] = [
        StepPart::Start,
        StepPart::Kinematics,
        StepPart::Energy,
        StepPart::Sorties,
        StepPart::Detection,
        StepPart::Communication,
        StepPart::Proximity,
        StepPart::RewardAndCoverage,
        StepPart::Observation,
    ];
}

/// Seconds spent in each part over the steps timed.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PartTimes {
    pub seconds: [f64; StepPart::ALL.len()],
}

impl PartTimes {
    pub fn of(&self, part: StepPart) -> f64 {
        self.seconds[part as usize]
    }

    pub fn total_s(&self) -> f64 {
        self.seconds.iter().sum()
    }

    pub fn add(&mut self, other: &PartTimes) {
        for (a, b) in self.seconds.iter_mut().zip(other.seconds) {
            *a += b;
        }
    }
}

/// The lap clock: off, each lap is a branch; on, the time since the last lap goes to the part
/// that just ended.
#[derive(Debug, Clone, Default)]
pub struct LapClock {
    on: bool,
    last: Option<Instant>,
    times: PartTimes,
}

impl LapClock {
    pub fn set_on(&mut self, on: bool) {
        self.on = on;
        self.last = None;
    }

    /// A step begins.
    #[inline]
    pub fn start(&mut self) {
        if self.on {
            self.last = Some(Instant::now());
        }
    }

    /// `part` just ended.
    #[inline]
    pub fn lap(&mut self, part: StepPart) {
        if let (true, Some(last)) = (self.on, self.last) {
            let now = Instant::now();
            self.times.seconds[part as usize] += (now - last).as_secs_f64();
            self.last = Some(now);
        }
    }

    pub fn times(&self) -> PartTimes {
        self.times
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_idle_clock_counts_nothing_and_a_running_one_gives_each_lap_to_its_part() {
        let mut clock = LapClock::default();
        clock.start();
        clock.lap(StepPart::Detection);
        assert_eq!(clock.times().total_s(), 0.0);
        clock.set_on(true);
        clock.start();
        std::hint::black_box((0..10_000).sum::<u64>());
        clock.lap(StepPart::Detection);
        clock.lap(StepPart::Observation);
        let t = clock.times();
        assert!(t.of(StepPart::Detection) > 0.0);
        assert_eq!(t.of(StepPart::Kinematics), 0.0);
        assert_eq!(
            t.total_s(),
            t.of(StepPart::Detection) + t.of(StepPart::Observation)
        );
    }
}
