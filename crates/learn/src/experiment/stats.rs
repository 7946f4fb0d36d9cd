//! The statistics the products use: mean and spread, the moving average of a learning curve,
//! M4, the episode a curve converges at, and the held-out figures of an algorithm's seeds with
//! their 95 % bootstrap intervals over the seeds and the paired difference to the lawnmower.

use terrasweep_core::planner::evaluation::{EvalSummary, PairedDifference};
use terrasweep_core::stats::Interval;

/// Episodes of the moving average the curves and M4 use (SPEC 10).
pub const WINDOW: usize = 20;

/// Mean, minimum and maximum.
pub fn spread(values: &[f64]) -> (f64, f64, f64) {
    let n = values.len().max(1) as f64;
    let mean = values.iter().sum::<f64>() / n;
    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (mean, lo, hi)
}

/// The 20-episode moving average (shorter at the start).
pub fn moving_average(values: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(values.len());
    let mut sum = 0.0;
    for (i, v) in values.iter().enumerate() {
        sum += v;
        if i >= WINDOW {
            sum -= values[i - WINDOW];
        }
        out.push(sum / (i + 1).min(WINDOW) as f64);
    }
    out
}

/// M4: the first episode after which the moving average of M1 stays within 5% of its final
/// value.
pub fn convergence_episode(rewards: &[f64]) -> Option<u64> {
    let ma = moving_average(rewards);
    let last = *ma.last()?;
    let tolerance = 0.05 * last.abs();
    let mut first = ma.len();
    for (i, v) in ma.iter().enumerate().rev() {
        if (v - last).abs() > tolerance {
            break;
        }
        first = i;
    }
    Some(first as u64 + 1)
}

/// Held-out figures of an algorithm's runs, one per seed: each seed's figure is the mean over
/// its episodes (all held-out task spaces), and the intervals are over the seeds, since the
/// seed is what a reader would retrain with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OverSeeds {
    pub seeds: usize,
    /// M3 (T_end for an episode that did not reach M_th).
    pub completion_s: Interval,
    pub energy_per_uav_j: Interval,
    pub coverage: f64,
    pub reward_per_agent: f64,
    /// Episodes that reached M_th, of all flown.
    pub completed: usize,
    pub episodes: usize,
    pub near_events: u64,
    pub collisions: u64,
    /// Each seed's mean of (policy - lawnmower) over the same episodes, over the seeds; None
    /// when a seed's episodes are not the lawnmower's.
    pub paired_completion_s: Option<Interval>,
    pub paired_energy_per_uav_j: Option<Interval>,
}

/// `seeds`: each seed's held-out evaluation per task space (with its runs); `lawnmower`: the
/// lawnmower's on the same task spaces and start seeds. None for no seeds.
pub fn over_seeds(
    seeds: &[Vec<EvalSummary>],
    lawnmower: &[EvalSummary],
    end_s: f64,
) -> Option<OverSeeds> {
    let mower = EvalSummary::over_tiles(lawnmower, end_s);
    let overall: Vec<EvalSummary> = seeds
        .iter()
        .map(|tiles| EvalSummary::over_tiles(tiles, end_s))
        .collect();
    let paired: Option<Vec<PairedDifference>> = overall
        .iter()
        .map(|o| PairedDifference::of(o, &mower, "lawnmower", end_s))
        .collect();
    let of = |f: fn(&EvalSummary) -> f64| overall.iter().map(f).collect::<Vec<f64>>();
    let mean = |v: Vec<f64>| v.iter().sum::<f64>() / v.len().max(1) as f64;
    Some(OverSeeds {
        seeds: seeds.len(),
        completion_s: Interval::of(&of(|o| o.completion_time_s))?,
        energy_per_uav_j: Interval::of(&of(|o| o.energy_per_uav_j))?,
        coverage: mean(of(|o| o.coverage)),
        reward_per_agent: mean(of(|o| o.reward_per_agent)),
        completed: overall.iter().map(|o| o.completed).sum(),
        episodes: overall.iter().map(|o| o.episodes).sum(),
        near_events: overall.iter().map(|o| o.near_events).sum(),
        collisions: overall.iter().map(|o| o.collisions).sum(),
        paired_completion_s: paired.as_ref().and_then(|p| {
            Interval::of(
                &p.iter()
                    .map(|d| d.completion_time_s.mean)
                    .collect::<Vec<_>>(),
            )
        }),
        paired_energy_per_uav_j: paired.as_ref().and_then(|p| {
            Interval::of(
                &p.iter()
                    .map(|d| d.energy_per_uav_j.mean)
                    .collect::<Vec<_>>(),
            )
        }),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn convergence_is_where_the_moving_average_settles_within_five_percent() {
        let mut rewards: Vec<f64> = (0..100).map(|i| i as f64).collect();
        rewards.extend(std::iter::repeat_n(100.0, 200));
        let e = convergence_episode(&rewards).unwrap();
        // The moving average reaches 95 about 15 episodes after the plateau begins.
        assert!((100..=120).contains(&e), "{e}");
        assert_eq!(convergence_episode(&[5.0; 50]), Some(1));
        assert_eq!(convergence_episode(&[]), None);
    }

    #[test]
    fn a_moving_average_starts_short_and_then_spans_twenty_episodes() {
        let values: Vec<f64> = (1..=40).map(f64::from).collect();
        let ma = moving_average(&values);
        assert_eq!(ma[0], 1.0);
        assert_eq!(ma[1], 1.5);
        assert_eq!(ma[39], (21..=40).sum::<i32>() as f64 / 20.0);
    }

    fn summary(terrain: &str, times_s: &[Option<f64>], energy_j: f64) -> EvalSummary {
        use terrasweep_core::planner::evaluation::EvalEpisode;
        use terrasweep_core::sim::{CommMetrics, EpisodeMetrics};
        let runs = times_s
            .iter()
            .enumerate()
            .map(|(k, &t)| EvalEpisode {
                seed: 1000 + k as u64,
                bound_s: None,
                gap_to_bound: None,
                metrics: EpisodeMetrics {
                    coverage: if t.is_some() { 0.86 } else { 0.7 },
                    completion_time_s: t,
                    steps: 2000,
                    reward_per_agent: 100.0,
                    energy_j: vec![energy_j, energy_j + 2.0],
                    energy_terms_j: Default::default(),
                    detections: 0,
                    redundant: 0,
                    flyouts: 0,
                    near_events: 1,
                    collisions: 0,
                    sensed_plots: 0,
                    surveyed_plots: 400,
                    nofly_violations_s: 0.0,
                    sorties: vec![1],
                    comm: CommMetrics {
                        broadcasts_sent: 0,
                        broadcasts_received: 0,
                        records_delivered: 0,
                        records_relayed: 0,
                        records_lost: 0,
                    },
                    record_latency_mean_s: None,
                },
            })
            .collect();
        EvalSummary::of(terrain.into(), runs, 2000.0)
    }

    #[test]
    fn table_3_aggregates_seeds_and_pairs_them_with_the_lawnmower() {
        // Each seed is the mean of its episodes over both task spaces (T_end where M_th was
        // missed); the interval is over the seeds; the paired difference subtracts the
        // lawnmower's episode with the same start seed.
        let mower = [
            summary("a", &[Some(900.0), Some(910.0)], 60_000.0),
            summary("b", &[Some(880.0), Some(890.0)], 60_000.0),
        ];
        let seeds = vec![
            vec![
                summary("a", &[Some(850.0), Some(860.0)], 50_000.0),
                summary("b", &[Some(840.0), Some(850.0)], 50_000.0),
            ],
            vec![
                summary("a", &[Some(870.0), None], 70_000.0),
                summary("b", &[Some(860.0), Some(870.0)], 70_000.0),
            ],
        ];
        let h = over_seeds(&seeds, &mower, 2000.0).unwrap();
        assert_eq!(h.seeds, 2);
        // Seed 0: (850 + 860 + 840 + 850) / 4 = 850; seed 1: (870 + 2000 + 860 + 870) / 4 = 1150.
        assert_eq!(h.completion_s.mean, 1000.0);
        assert_eq!((h.completion_s.lo, h.completion_s.hi), (850.0, 1150.0));
        // The lawnmower's mean is 895: paired -45 and +255.
        let d = h.paired_completion_s.unwrap();
        assert_eq!((d.mean, d.lo, d.hi), (105.0, -45.0, 255.0));
        assert!(!d.below_zero());
        let e = h.paired_energy_per_uav_j.unwrap();
        assert_eq!((e.lo, e.hi), (-10_000.0, 10_000.0));
        assert_eq!(h.energy_per_uav_j.mean, 60_001.0);
        assert_eq!((h.completed, h.episodes), (7, 8));
        assert_eq!(h.near_events, 8);
        // Other start seeds than the lawnmower's: no paired difference.
        let mut other = mower.clone();
        other[0].runs[0].seed = 7;
        let h = over_seeds(&seeds, &other, 2000.0).unwrap();
        assert_eq!(h.paired_completion_s, None);
        assert_eq!(over_seeds(&[], &mower, 2000.0), None);
    }
}
