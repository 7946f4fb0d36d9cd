//! The detection plots (DPs, SPEC 6): the task space `[0, size]^2` cut into `per_side x per_side`
//! squares. Plot `[col, row]` has its south-west corner at `(col, row) * plot_size_m`; maps over
//! the plots (beliefs, coverage, heatmaps, the DQPN's summaries) are row-major, `row * per_side +
//! col`. This type is the only place that says so.

use crate::geometry::{Point2, Vector2};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlotGrid {
    per_side: usize,
    plot_size_m: f64,
}

impl PlotGrid {
    /// The plots of side `plot_size_m` covering a task space of side `task_size_m` (the scenario
    /// validates that one is a whole multiple of the other); at least one plot.
    pub fn new(task_size_m: f64, plot_size_m: f64) -> PlotGrid {
        PlotGrid {
            per_side: ((task_size_m / plot_size_m).round() as usize).max(1),
            plot_size_m,
        }
    }

    pub fn per_side(&self) -> usize {
        self.per_side
    }

    /// How many plots there are: `per_side^2`.
    pub fn count(&self) -> usize {
        self.per_side * self.per_side
    }

    pub fn plot_size_m(&self) -> f64 {
        self.plot_size_m
    }

    /// Where `plot` is in a row-major map over the plots.
    pub fn index(&self, plot: [usize; 2]) -> usize {
        plot[1] * self.per_side + plot[0]
    }

    /// The plot at `index` of a row-major map.
    pub fn plot(&self, index: usize) -> [usize; 2] {
        [index % self.per_side, index / self.per_side]
    }

    /// Every plot, in row-major order.
    pub fn plots(&self) -> impl Iterator<Item = [usize; 2]> + use<> {
        let grid = *self;
        (0..grid.count()).map(move |i| grid.plot(i))
    }

    /// The plot's south-west corner.
    pub fn corner_m(&self, plot: [usize; 2]) -> Point2 {
        corner_m(plot, self.plot_size_m)
    }

    pub fn centre_m(&self, plot: [usize; 2]) -> Point2 {
        self.corner_m(plot) + Vector2::repeat(self.plot_size_m / 2.0)
    }

    /// The plot containing (x, y); points outside the task space take the nearest edge plot.
    pub fn plot_at(&self, x: f64, y: f64) -> [usize; 2] {
        let index =
            |v: f64| ((v / self.plot_size_m).floor().max(0.0) as usize).min(self.per_side - 1);
        [index(x), index(y)]
    }

    /// The plot `[col + dc, row + dr]`, None beyond the task space.
    pub fn neighbour(&self, plot: [usize; 2], dc: i64, dr: i64) -> Option<[usize; 2]> {
        let n = self.per_side as i64;
        let (c, r) = (plot[0] as i64 + dc, plot[1] as i64 + dr);
        (c >= 0 && r >= 0 && c < n && r < n).then_some([c as usize, r as usize])
    }
}

/// The south-west corner of `plot` among plots of side `plot_size_m`, for whoever knows the
/// plots' size but not the task space's (the detector).
pub fn corner_m(plot: [usize; 2], plot_size_m: f64) -> Point2 {
    Point2::new(plot[0] as f64, plot[1] as f64) * plot_size_m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_grid_has_400_plots_of_100_m() {
        let g = PlotGrid::new(2000.0, 100.0);
        assert_eq!((g.per_side(), g.count()), (20, 400));
        assert_eq!(g.corner_m([3, 4]), Point2::new(300.0, 400.0));
        assert_eq!(g.centre_m([3, 4]), Point2::new(350.0, 450.0));
        assert_eq!(g.index([3, 4]), 83);
        assert_eq!(g.plot(83), [3, 4]);
    }

    #[test]
    fn every_index_maps_back_to_its_plot() {
        // The rule: plot(index(p)) == p and index(plot(i)) == i, in row-major order.
        let g = PlotGrid::new(2000.0, 250.0);
        for (i, p) in g.plots().enumerate() {
            assert_eq!(g.index(p), i);
            assert_eq!(g.plot(i), p);
            assert_eq!(g.plot_at(g.centre_m(p).x, g.centre_m(p).y), p);
        }
    }

    #[test]
    fn points_outside_take_the_nearest_edge_plot() {
        let g = PlotGrid::new(2000.0, 100.0);
        assert_eq!(g.plot_at(0.0, 0.0), [0, 0]);
        assert_eq!(g.plot_at(150.0, 1999.9), [1, 19]);
        assert_eq!(g.plot_at(2000.0, 2000.0), [19, 19]);
        assert_eq!(g.plot_at(-1.0, 2500.0), [0, 19]);
        assert_eq!(g.plot_at(f64::NAN, 50.0), [0, 0]);
        assert_eq!(g.neighbour([0, 19], -1, 0), None);
        assert_eq!(g.neighbour([0, 19], 1, -1), Some([1, 18]));
    }
}
