//! Plot axes whose ticks are labelled at any range: grid steps of 1, 2 or 5 times a power of
//! ten, the coarsest of them far enough apart for egui_plot to write their values.
//!
//! egui_plot's default grid steps by powers of ten and labels a step only when its marks are
//! at least 60 points apart, so an episode's time axis from 0 to 900 s (100 s = 41 points in a
//! side panel) showed no value but "0"; a 1-2-5 step always has one level between.

use egui_plot::{GridInput, GridMark, Plot};

/// Points between two marks of the labelled level: egui_plot's X axis fades labels in
/// between 60 and 80 points apart, its Y axis between 20 and 30.
const LABELLED_X_PT: f64 = 75.0;
const LABELLED_Y_PT: f64 = 28.0;
/// egui_plot's `base_step_size` is the value spanned by this many points (its default
/// `grid_spacing.min`).
const BASE_STEP_PT: f64 = 8.0;

/// `plot` with 1-2-5 grid steps on both axes.
pub fn readable_axes(plot: Plot<'_>) -> Plot<'_> {
    plot.x_grid_spacer(|input| one_two_five_marks(input, LABELLED_X_PT))
        .y_grid_spacer(|input| one_two_five_marks(input, LABELLED_Y_PT))
        .x_axis_formatter(tick_label)
        .y_axis_formatter(tick_label)
}

/// A tick's value with the decimals its step needs: 0.5 is "0.5" (egui_plot's own rounds the
/// decimals of a 0.5 step to none, and wrote "0").
fn tick_label(mark: GridMark, _range: &std::ops::RangeInclusive<f64>) -> String {
    let decimals = (-mark.step_size.log10() - 1e-9).ceil().max(0.0) as usize;
    format!("{:.*}", decimals, mark.value)
}

/// The next finer 1-2-5 step that divides `step` (500 -> 100, 200 -> 100, 100 -> 20), so a
/// finer level's marks fall on the coarser one's and no value stands labelled between two
/// of the coarser level.
fn finer_step(step: f64) -> f64 {
    let mantissa = step / 10f64.powf(step.log10().floor());
    if (mantissa - 2.0).abs() < 1e-6 {
        step / 2.0
    } else {
        step / 5.0
    }
}

/// The smallest 1, 2 or 5 times a power of ten at or above `value` (> 0).
fn nice_step(value: f64) -> f64 {
    let power = 10f64.powf(value.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * power)
        .find(|&step| step >= value * (1.0 - 1e-9))
        .unwrap_or(10.0 * power)
}

/// Three levels of marks: the coarsest labelled (`labelled_pt` or more apart), each finer one
/// dividing the one above.
fn one_two_five_marks(input: GridInput, labelled_pt: f64) -> Vec<GridMark> {
    let base = input.base_step_size;
    if !(base.is_finite() && base > 0.0) {
        return Vec::new();
    }
    let labelled = nice_step(base * labelled_pt / BASE_STEP_PT);
    let between = finer_step(labelled);
    let finest = finer_step(between);
    let (lo, hi) = input.bounds;
    let mut marks: Vec<GridMark> = Vec::new();
    for step in [labelled, between, finest] {
        let first = (lo / step).ceil() as i64;
        let last = (hi / step).floor() as i64;
        if last - first > 10_000 {
            continue;
        }
        for k in first..=last {
            let value = k as f64 * step;
            // Each value once, at the coarsest level it belongs to (drawn boldest, labelled).
            if !marks.iter().any(|m| (m.value - value).abs() < 1e-6 * step) {
                marks.push(GridMark {
                    value,
                    step_size: step,
                });
            }
        }
    }
    marks
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nice_steps_are_one_two_or_five_times_a_power_of_ten() {
        assert_eq!(nice_step(19.5), 20.0);
        assert_eq!(nice_step(20.0), 20.0);
        assert_eq!(nice_step(58.0), 100.0);
        assert_eq!(nice_step(0.03), 0.05);
        assert_eq!(nice_step(300.0), 500.0);
    }

    #[test]
    fn finer_steps_divide_the_coarser() {
        assert_eq!(finer_step(500.0), 100.0);
        assert_eq!(finer_step(200.0), 100.0);
        assert_eq!(finer_step(100.0), 20.0);
        assert_eq!(finer_step(0.5), 0.1);
    }

    #[test]
    fn tick_labels_keep_the_decimals_their_step_needs() {
        let label = |value, step_size| tick_label(GridMark { value, step_size }, &(0.0..=1.0));
        assert_eq!(label(0.5, 0.5), "0.5");
        assert_eq!(label(0.25, 0.05), "0.25");
        assert_eq!(label(400.0, 200.0), "400");
        assert_eq!(label(1.0, 0.2), "1.0");
    }

    #[test]
    fn an_episodes_time_axis_labels_values_beyond_zero() {
        // The rule: the labelled level's marks are far enough apart to be written and the axis
        // has more of them than "0". 0 to 900 s over 370 points: a point is 2.43 s.
        let s_per_pt = 900.0 / 370.0;
        let marks = one_two_five_marks(
            GridInput {
                bounds: (-20.0, 900.0),
                base_step_size: s_per_pt * BASE_STEP_PT,
            },
            LABELLED_X_PT,
        );
        let coarsest = marks.iter().map(|m| m.step_size).fold(0.0, f64::max);
        assert!(coarsest / s_per_pt >= LABELLED_X_PT, "{coarsest}");
        let labelled: Vec<f64> = marks
            .iter()
            .filter(|m| m.step_size == coarsest)
            .map(|m| m.value)
            .collect();
        assert_eq!(labelled, vec![0.0, 200.0, 400.0, 600.0, 800.0]);
        // Each value once.
        let mut values: Vec<f64> = marks.iter().map(|m| m.value).collect();
        values.sort_by(f64::total_cmp);
        values.dedup();
        assert_eq!(values.len(), marks.len());
    }
}
