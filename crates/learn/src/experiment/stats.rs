//! The statistics the products use: mean and spread, the moving average of a learning curve,
//! and M4, the episode a curve converges at.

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
}
