//! Detection (SPEC 6, paper Sec 4.3): the exact quality of a detection plot (DP) seen from a UAV.
//!
//! A DP is split into n_grid x n_grid square cells. A cell scores 1 when the distance from the
//! UAV to the cell's centre is at most d_th and the angle between the cell's normal and the line
//! from the cell to the UAV is at most theta_f (and, as an option, no terrain lies on that line);
//! Q_overall is the mean score (Eq. 17). Cell centres lie on the bilinear surface of the DEM and
//! normals come from its gradient.
//!
//! The evaluation is exact over all cells and fast: within one DEM row the bilinear surface under
//! a column of cells is linear in the fraction across that row, so per-cell coefficients are set
//! up once per DEM row and each row of cells is pure arithmetic, eight cells at a time with AVX2
//! when the CPU has it (chosen at run time). Every path does the same IEEE operations in the
//! same order (no fused multiply-add), so results are identical on every machine. (An AVX-512
//! path measured slower than AVX2 on the development machine, so there is none.)

use crate::geometry::Point3;
use crate::scenario::{DetectionSection, MAX_GRID};
use crate::sim::plots::{self, PlotGrid};
use crate::terrain::TaskTerrain;
use serde::Serialize;

/// Cells along a row, rounded up to whole vectors (of 16 lanes, AVX-512's); padding cells
/// always fail.
const ROW_CAPACITY: usize = MAX_GRID.next_multiple_of(16);
/// The rows of a grid up to the paper's 100 cells: a scan sized for the largest grid set up
/// some 30 kB of rows for every DP (a sixth of the simulator's instructions went to memset).
const SMALL_ROW_CAPACITY: usize = 112;
/// Far enough that a padding cell is never within range.
const PADDING_OFFSET_M: f32 = 1e9;

/// The detection model's constants. The fields are private so that the grid always fits the
/// fixed-size rows of the scan: [`Detector::new`] is the only way in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detector {
    plot_size_m: f64,
    grid: usize,
    max_distance_m: f64,
    fov_deg: f64,
    /// Height above a cell where its occlusion ray starts; None: no occlusion test.
    occlusion_clearance_m: Option<f64>,
}

/// How a plot's cells fared.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct CellCounts {
    pub cells: u32,
    pub passed: u32,
    /// Beyond d_th.
    pub too_far: u32,
    /// Within d_th but seen at more than theta_f from the normal.
    pub too_oblique: u32,
    /// Within range and angle but hidden by terrain (occlusion option).
    pub occluded: u32,
}

impl CellCounts {
    /// Q_overall: the share of cells that scored 1.
    pub fn quality(&self) -> f64 {
        self.passed as f64 / self.cells as f64
    }
}

/// Per-call constants of the cell test, in f32 relative to the UAV.
#[derive(Clone, Copy)]
struct CellTest {
    max_distance_sq: f32,
    cos_fov_sq: f32,
}

impl Detector {
    /// The detector of a detection section. A validated scenario's grid is 1 to [`MAX_GRID`]
    /// already; the clamp keeps the scan within its rows whatever section a caller builds.
    pub fn new(d: &DetectionSection) -> Detector {
        Detector {
            plot_size_m: d.plot_size_m,
            grid: d.grid.clamp(1, MAX_GRID),
            max_distance_m: d.distance_threshold_m,
            fov_deg: d.fov_deg,
            occlusion_clearance_m: d.occlusion.then_some(d.occlusion_clearance_m),
        }
    }

    /// The side of a DP.
    pub fn plot_size_m(&self) -> f64 {
        self.plot_size_m
    }

    /// Cells along a side of a DP.
    pub fn grid(&self) -> usize {
        self.grid
    }

    /// d_th: the farthest a cell may be from the UAV.
    pub fn max_distance_m(&self) -> f64 {
        self.max_distance_m
    }

    /// theta_f: the widest angle between a cell's normal and its line to the UAV.
    pub fn fov_deg(&self) -> f64 {
        self.fov_deg
    }

    /// Height above a cell where its occlusion ray starts; None: no occlusion test.
    pub fn occlusion_clearance_m(&self) -> Option<f64> {
        self.occlusion_clearance_m
    }

    /// The DPs of a task space of side `task_size_m`.
    pub fn plot_grid(&self, task_size_m: f64) -> PlotGrid {
        PlotGrid::new(task_size_m, self.plot_size_m)
    }

    /// Q_overall of a DP seen from `uav_m` (local metres, z absolute).
    pub fn quality(&self, terrain: &TaskTerrain, plot: [usize; 2], uav_m: Point3) -> f64 {
        self.evaluate(terrain, plot, uav_m).quality()
    }

    /// Counts of the DP's cells by outcome.
    pub fn evaluate(&self, terrain: &TaskTerrain, plot: [usize; 2], uav_m: Point3) -> CellCounts {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: the CPU supports AVX-512F, checked just above.
                return unsafe { self.evaluate_avx512(terrain, plot, uav_m) };
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2, checked just above.
                return unsafe { self.evaluate_avx2(terrain, plot, uav_m) };
            }
        }
        self.evaluate_portable(terrain, plot, uav_m)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn evaluate_avx512(
        &self,
        terrain: &TaskTerrain,
        plot: [usize; 2],
        uav_m: Point3,
    ) -> CellCounts {
        if self.grid <= SMALL_ROW_CAPACITY {
            self.scan::<SMALL_ROW_CAPACITY>(
                terrain,
                plot,
                uav_m,
                16,
                |row, len, v, ry, test, pass| test_row_avx512(row, len, v, ry, test, pass),
            )
        } else {
            self.scan::<ROW_CAPACITY>(terrain, plot, uav_m, 16, |row, len, v, ry, test, pass| {
                test_row_avx512(row, len, v, ry, test, pass)
            })
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn evaluate_avx2(&self, terrain: &TaskTerrain, plot: [usize; 2], uav_m: Point3) -> CellCounts {
        if self.grid <= SMALL_ROW_CAPACITY {
            self.scan::<SMALL_ROW_CAPACITY>(
                terrain,
                plot,
                uav_m,
                8,
                |row, len, v, ry, test, pass| test_row_avx2(row, len, v, ry, test, pass),
            )
        } else {
            self.scan::<ROW_CAPACITY>(terrain, plot, uav_m, 8, |row, len, v, ry, test, pass| {
                test_row_avx2(row, len, v, ry, test, pass)
            })
        }
    }

    fn evaluate_portable(
        &self,
        terrain: &TaskTerrain,
        plot: [usize; 2],
        uav_m: Point3,
    ) -> CellCounts {
        if self.grid <= SMALL_ROW_CAPACITY {
            self.scan::<SMALL_ROW_CAPACITY>(terrain, plot, uav_m, 1, test_row)
        } else {
            self.scan::<ROW_CAPACITY>(terrain, plot, uav_m, 1, test_row)
        }
    }

    #[inline(always)]
    fn scan<const CAP: usize>(
        &self,
        terrain: &TaskTerrain,
        plot: [usize; 2],
        uav_m: Point3,
        lanes: usize,
        test_row: impl Fn(
            &RowCoefficients<CAP>,
            usize,
            f32,
            f32,
            CellTest,
            Option<&mut Marks<CAP>>,
        ) -> (u32, u32),
    ) -> CellCounts {
        let hf = &terrain.heightfield;
        let n = self.grid;
        let padded = n.next_multiple_of(lanes);
        let cell_m = self.plot_size_m / n as f64;
        let plot_origin = plots::corner_m(plot, self.plot_size_m);
        let test = CellTest {
            max_distance_sq: (self.max_distance_m * self.max_distance_m) as f32,
            cos_fov_sq: self.fov_deg.to_radians().cos().powi(2) as f32,
        };
        let spacing = hf.spacing_m();
        let (inv_dx, inv_dy) = ((1.0 / spacing[0]) as f32, (1.0 / spacing[1]) as f32);
        let uav_z = uav_m[2] as f32;

        // Per column of cells: offset from the UAV and fraction across its DEM cell, and the
        // runs of columns [start, end) that share the DEM post columns `col`, `col + 1`.
        let mut rx = [PADDING_OFFSET_M; CAP];
        let mut u = [0f32; CAP];
        // (DEM post column, first cell, one past the last) in u32s: 12 bytes a run to clear,
        // not 24.
        let mut column_runs = [(0u32, 0u32, 0u32); CAP];
        let mut column_run_count = 0;
        for l in 0..n {
            let x = plot_origin[0] + (l as f64 + 0.5) * cell_m;
            let at = hf.locate(x, plot_origin[1]);
            rx[l] = (uav_m[0] - x) as f32;
            u[l] = at.u as f32;
            match column_runs[..column_run_count].last_mut() {
                Some(run) if run.0 as usize == at.col => run.2 = l as u32 + 1,
                _ => {
                    column_runs[column_run_count] = (at.col as u32, l as u32, l as u32 + 1);
                    column_run_count += 1;
                }
            }
        }
        let column_runs = &column_runs[..column_run_count];
        // rx^2 once per DP rather than once per row of cells: the same f32 product.
        let mut rx2 = [0f32; CAP];
        for (r2, r) in rx2.iter_mut().zip(&rx).take(padded) {
            *r2 = r * r;
        }

        // Within one DEM row the bilinear surface at a column of cells is linear in the
        // fraction v across that row: rz = a + v b and dz/dx = c + v d, while dz/dy is fixed.
        // So the per-cell coefficients are set up once per DEM row, and each row of cells is
        // pure arithmetic.
        let mut row = RowCoefficients {
            rx,
            rx2,
            a: [0.0; CAP],
            b: [0.0; CAP],
            c: [0.0; CAP],
            d: [0.0; CAP],
            gy: [0.0; CAP],
            m0: [1.0; CAP],
        };
        let mut pass = [false; CAP];
        let mut counts = CellCounts {
            cells: (n * n) as u32,
            ..CellCounts::default()
        };
        let mut dem_row = usize::MAX;
        for m in 0..n {
            let y = plot_origin[1] + (m as f64 + 0.5) * cell_m;
            let at = hf.locate(plot_origin[0], y);
            if at.row != dem_row {
                dem_row = at.row;
                for &(col, start, end) in column_runs {
                    let (col, start, end) = (col as usize, start as usize, end as usize);
                    let z00 = hf.post(col, dem_row);
                    let z10 = hf.post(col + 1, dem_row);
                    let z01 = hf.post(col, dem_row + 1);
                    let z11 = hf.post(col + 1, dem_row + 1);
                    let (south_rise, north_rise) = (z10 - z00, z11 - z01);
                    for (l, &u) in u.iter().enumerate().take(end).skip(start) {
                        let south = z00 + u * south_rise;
                        let north = z01 + u * north_rise;
                        let gy = (north - south) * inv_dy;
                        row.a[l] = uav_z - south;
                        row.b[l] = south - north;
                        row.c[l] = south_rise * inv_dx;
                        row.d[l] = (north_rise - south_rise) * inv_dx;
                        row.gy[l] = gy;
                        row.m0[l] = 1.0 + gy * gy;
                    }
                }
            }
            let v = at.v as f32;
            let ry = (uav_m[1] - y) as f32;
            let marks = self.occlusion_clearance_m.is_some().then_some(&mut pass);
            let (passed, near) = test_row(&row, padded, v, ry, test, marks);
            counts.passed += passed;
            counts.too_far += n as u32 - near;
            counts.too_oblique += near - passed;
            if let Some(clearance) = self.occlusion_clearance_m {
                for &(col, start, end) in column_runs {
                    let (col, start, end) = (col as usize, start as usize, end as usize);
                    // The collider splits each DEM cell into two triangles, which stand off the
                    // bilinear surface by up to a quarter of the cell's twist: the ray starts
                    // above both, so a cell never hides behind its own ground.
                    let (z00, z10) = (hf.post(col, dem_row), hf.post(col + 1, dem_row));
                    let (z01, z11) = (hf.post(col, dem_row + 1), hf.post(col + 1, dem_row + 1));
                    let lift = clearance + ((z00 + z11 - z10 - z01).abs() / 4.0) as f64;
                    for l in (start..end).filter(|&l| pass[l]) {
                        let rz = row.a[l] + v * row.b[l];
                        let cell =
                            Point3::new(uav_m.x - row.rx[l] as f64, y, (uav_z - rz) as f64 + lift);
                        if terrain.collider.blocks(cell, uav_m) {
                            counts.passed -= 1;
                            counts.occluded += 1;
                        }
                    }
                }
            }
        }
        counts
    }
}

/// Per column of cells within one DEM row: offset rx from the cell to the UAV (and its
/// square), rz = a + v b (UAV height over the cell), dz/dx = c + v d, dz/dy = gy, and
/// m0 = 1 + gy^2; `CAP` cells a row at most.
struct RowCoefficients<const CAP: usize> {
    rx: [f32; CAP],
    rx2: [f32; CAP],
    a: [f32; CAP],
    b: [f32; CAP],
    c: [f32; CAP],
    d: [f32; CAP],
    gy: [f32; CAP],
    m0: [f32; CAP],
}

type Marks<const CAP: usize> = [bool; CAP];

/// The cell test over the first `len` cells of a row at fraction `v` across its DEM row and
/// offset `ry`: returns (cells passing, cells within range), and marks the passing cells when
/// given `marks`. With r the offset from the cell to the UAV and m = (-dz/dx, -dz/dy, 1) the
/// unnormalised normal, the angle test cos(angle) >= cos(theta_f) is m.r >= 0 and
/// (m.r)^2 >= cos^2(theta_f) |m|^2 |r|^2: no square root, no division.
fn test_row<const CAP: usize>(
    row: &RowCoefficients<CAP>,
    len: usize,
    v: f32,
    ry: f32,
    test: CellTest,
    mut marks: Option<&mut Marks<CAP>>,
) -> (u32, u32) {
    let mut passed = 0u32;
    let mut near = 0u32;
    for l in 0..len {
        let (within, facing) = cell_test(row, l, v, ry, test);
        if let Some(m) = marks.as_deref_mut() {
            m[l] = within & facing;
        }
        passed += (within & facing) as u32;
        near += within as u32;
    }
    (passed, near)
}

/// One cell: (within range, facing the UAV closely enough).
#[inline(always)]
fn cell_test<const CAP: usize>(
    row: &RowCoefficients<CAP>,
    l: usize,
    v: f32,
    ry: f32,
    test: CellTest,
) -> (bool, bool) {
    let rx = row.rx[l];
    let rz = row.a[l] + v * row.b[l];
    let gx = row.c[l] + v * row.d[l];
    let d2 = row.rx2[l] + ry * ry + rz * rz;
    let dot = rz - gx * rx - row.gy[l] * ry;
    let m2 = row.m0[l] + gx * gx;
    (
        d2 <= test.max_distance_sq,
        dot >= 0.0 && dot * dot >= test.cos_fov_sq * m2 * d2,
    )
}

/// [`test_row`] eight cells at a time with AVX2, the same IEEE operations in the same order
/// (no fused multiply-add), so the counts are identical.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn test_row_avx2<const CAP: usize>(
    row: &RowCoefficients<CAP>,
    len: usize,
    v: f32,
    ry: f32,
    test: CellTest,
    mut marks: Option<&mut Marks<CAP>>,
) -> (u32, u32) {
    use std::arch::x86_64::*;
    const LANES: usize = 8;
    debug_assert!(len.is_multiple_of(LANES) && len <= CAP && CAP.is_multiple_of(LANES));
    let v8 = _mm256_set1_ps(v);
    let ry8 = _mm256_set1_ps(ry);
    let ry2 = _mm256_set1_ps(ry * ry);
    let max_d2 = _mm256_set1_ps(test.max_distance_sq);
    let cos2 = _mm256_set1_ps(test.cos_fov_sq);
    let zero = _mm256_setzero_ps();
    let mut passed = _mm256_setzero_si256();
    let mut near = _mm256_setzero_si256();
    // Whole vectors only: CAP is a multiple of LANES for both scans (SMALL_ROW_CAPACITY,
    // ROW_CAPACITY), and a vector past CAP is never loaded.
    let whole = (len.min(CAP) / LANES) * LANES;
    for l in (0..whole).step_by(LANES) {
        // SAFETY: l + LANES <= whole <= CAP, inside every array.
        let load = |a: &[f32; CAP]| unsafe { _mm256_loadu_ps(a.as_ptr().add(l)) };
        let (rx, rx2, a, b, c, d, gy, m0) = (
            load(&row.rx),
            load(&row.rx2),
            load(&row.a),
            load(&row.b),
            load(&row.c),
            load(&row.d),
            load(&row.gy),
            load(&row.m0),
        );
        let rz = _mm256_add_ps(a, _mm256_mul_ps(v8, b));
        let gx = _mm256_add_ps(c, _mm256_mul_ps(v8, d));
        let d2 = _mm256_add_ps(_mm256_add_ps(rx2, ry2), _mm256_mul_ps(rz, rz));
        let dot = _mm256_sub_ps(
            _mm256_sub_ps(rz, _mm256_mul_ps(gx, rx)),
            _mm256_mul_ps(gy, ry8),
        );
        let m2 = _mm256_add_ps(m0, _mm256_mul_ps(gx, gx));
        let within = _mm256_cmp_ps::<_CMP_LE_OQ>(d2, max_d2);
        let facing = _mm256_and_ps(
            _mm256_cmp_ps::<_CMP_GE_OQ>(dot, zero),
            _mm256_cmp_ps::<_CMP_GE_OQ>(
                _mm256_mul_ps(dot, dot),
                _mm256_mul_ps(_mm256_mul_ps(cos2, m2), d2),
            ),
        );
        let pass = _mm256_and_ps(within, facing);
        // A true lane is all ones: -1 as an integer.
        passed = _mm256_sub_epi32(passed, _mm256_castps_si256(pass));
        near = _mm256_sub_epi32(near, _mm256_castps_si256(within));
        if let Some(m) = marks.as_deref_mut() {
            let bits = _mm256_movemask_ps(pass);
            for i in 0..LANES {
                m[l + i] = bits >> i & 1 == 1;
            }
        }
    }
    let mut lanes = [0u32; LANES];
    // SAFETY: lanes holds exactly eight u32.
    unsafe {
        _mm256_storeu_si256(lanes.as_mut_ptr().cast(), passed);
    }
    let passed = lanes.iter().sum();
    // SAFETY: as above.
    unsafe {
        _mm256_storeu_si256(lanes.as_mut_ptr().cast(), near);
    }
    (passed, lanes.iter().sum())
}

/// [`test_row`] sixteen cells at a time with AVX-512, the same IEEE operations in the same
/// order (no fused multiply-add), so the counts are identical; the lanes' outcomes are masks,
/// counted by masked adds into per-lane counters (a popcount of each mask compiled to a
/// nibble table without the popcnt feature and took a third of the scan).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn test_row_avx512<const CAP: usize>(
    row: &RowCoefficients<CAP>,
    len: usize,
    v: f32,
    ry: f32,
    test: CellTest,
    mut marks: Option<&mut Marks<CAP>>,
) -> (u32, u32) {
    use std::arch::x86_64::*;
    const LANES: usize = 16;
    debug_assert!(len.is_multiple_of(LANES) && len <= CAP && CAP.is_multiple_of(LANES));
    let v16 = _mm512_set1_ps(v);
    let ry16 = _mm512_set1_ps(ry);
    let ry2 = _mm512_set1_ps(ry * ry);
    let max_d2 = _mm512_set1_ps(test.max_distance_sq);
    let cos2 = _mm512_set1_ps(test.cos_fov_sq);
    let zero = _mm512_setzero_ps();
    let one = _mm512_set1_epi32(1);
    let mut passed = _mm512_setzero_si512();
    let mut near = _mm512_setzero_si512();
    // Whole vectors only: CAP is a multiple of LANES for both scans, and a vector past CAP is
    // never loaded.
    let whole = (len.min(CAP) / LANES) * LANES;
    for l in (0..whole).step_by(LANES) {
        // SAFETY: l + LANES <= whole <= CAP, inside every array.
        let load = |a: &[f32; CAP]| unsafe { _mm512_loadu_ps(a.as_ptr().add(l)) };
        let (rx, rx2, a, b, c, d, gy, m0) = (
            load(&row.rx),
            load(&row.rx2),
            load(&row.a),
            load(&row.b),
            load(&row.c),
            load(&row.d),
            load(&row.gy),
            load(&row.m0),
        );
        let rz = _mm512_add_ps(a, _mm512_mul_ps(v16, b));
        let gx = _mm512_add_ps(c, _mm512_mul_ps(v16, d));
        let d2 = _mm512_add_ps(_mm512_add_ps(rx2, ry2), _mm512_mul_ps(rz, rz));
        let dot = _mm512_sub_ps(
            _mm512_sub_ps(rz, _mm512_mul_ps(gx, rx)),
            _mm512_mul_ps(gy, ry16),
        );
        let m2 = _mm512_add_ps(m0, _mm512_mul_ps(gx, gx));
        let within = _mm512_cmp_ps_mask::<_CMP_LE_OQ>(d2, max_d2);
        let facing = _mm512_cmp_ps_mask::<_CMP_GE_OQ>(dot, zero)
            & _mm512_cmp_ps_mask::<_CMP_GE_OQ>(
                _mm512_mul_ps(dot, dot),
                _mm512_mul_ps(_mm512_mul_ps(cos2, m2), d2),
            );
        let pass = within & facing;
        passed = _mm512_mask_add_epi32(passed, pass, passed, one);
        near = _mm512_mask_add_epi32(near, within, near, one);
        if let Some(m) = marks.as_deref_mut() {
            for i in 0..LANES {
                m[l + i] = pass >> i & 1 == 1;
            }
        }
    }
    (
        _mm512_reduce_add_epi32(passed) as u32,
        _mm512_reduce_add_epi32(near) as u32,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn detector() -> Detector {
        Detector::new(&DetectionSection::default())
    }

    fn terrain(spec: &str) -> TaskTerrain {
        TaskTerrain::load(&spec.parse().unwrap(), 2000.0, Path::new(".")).unwrap()
    }

    /// The cell test done the obvious way, in f64 per cell: the oracle for the fast scan.
    fn reference(d: &Detector, t: &TaskTerrain, plot: [usize; 2], uav: Point3) -> CellCounts {
        let n = d.grid;
        let cell = d.plot_size_m / n as f64;
        let mut c = CellCounts {
            cells: (n * n) as u32,
            ..CellCounts::default()
        };
        for m in 0..n {
            for l in 0..n {
                let x = plot[0] as f64 * d.plot_size_m + (l as f64 + 0.5) * cell;
                let y = plot[1] as f64 * d.plot_size_m + (m as f64 + 0.5) * cell;
                let z = t.elevation_m(x, y);
                let r = [uav[0] - x, uav[1] - y, uav[2] - z];
                let dist = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
                let nrm = t.heightfield.normal(x, y);
                let cos = (nrm[0] * r[0] + nrm[1] * r[1] + nrm[2] * r[2]) / dist;
                if dist > d.max_distance_m {
                    c.too_far += 1;
                } else if cos < d.fov_deg.to_radians().cos() {
                    c.too_oblique += 1;
                } else {
                    c.passed += 1;
                }
            }
        }
        c
    }

    /// Area of the disc of radius r centred on a square of half-side s, intersected with it.
    fn disc_in_square_area(r: f64, s: f64) -> f64 {
        if r <= s {
            return std::f64::consts::PI * r * r;
        }
        if r >= s * 2f64.sqrt() {
            return 4.0 * s * s;
        }
        // Per quadrant: the disc quarter less the part beyond x = s and beyond y = s.
        let h = (r * r - s * s).sqrt();
        let segment = r * r * (s / r).acos() - s * h;
        std::f64::consts::PI * r * r - 4.0 * segment
    }

    #[test]
    fn flat_ground_passes_a_disc_of_radius_h() {
        // On flat ground the angle test passes cells within a horizontal radius h (45 degrees),
        // the range test within sqrt(150^2 - h^2); the smaller wins.
        let t = terrain("flat");
        let d = detector();
        for h in [40.0, 60.0, 75.0, 100.0, 140.0] {
            let c = d.evaluate(&t, [3, 4], Point3::new(350.0, 450.0, h));
            let radius = f64::min(h, (150.0f64 * 150.0 - h * h).sqrt());
            let area = disc_in_square_area(radius, 50.0);
            let err = (c.passed as f64 - area).abs() / area;
            assert!(
                err < 0.01,
                "h {h}: {} cells against {area:.1} m^2",
                c.passed
            );
            assert_eq!(c.passed + c.too_far + c.too_oblique, 10_000);
        }
    }

    #[test]
    fn mid_band_over_flat_ground_sees_the_whole_plot() {
        // At 75 m the disc's radius (75 m) exceeds the half-diagonal (70.7 m).
        let c = detector().evaluate(&terrain("flat"), [0, 0], Point3::new(50.0, 50.0, 75.0));
        assert_eq!(c.passed, 10_000);
        assert_eq!(c.quality(), 1.0);
    }

    #[test]
    fn a_tilted_plane_passes_an_ellipse() {
        // Over a plane tilted by alpha, a UAV h above the ground below it is p = h cos(alpha)
        // from the plane; the angle test passes a disc of radius p in the plane around the foot
        // of the perpendicular (the cone's axis is the plane's normal), the range test one of
        // radius sqrt(150^2 - p^2). Its horizontal projection is an ellipse of area
        // pi r^2 cos(alpha). The foot lies h sin(alpha) cos(alpha) uphill of the point below the
        // UAV, so the UAV sits that far downhill of the DP centre to centre the ellipse on it.
        let d = detector();
        for alpha in [10.0f64, 20.0, 30.0] {
            let t = terrain(&format!("plane:{alpha}"));
            let (sin, cos) = alpha.to_radians().sin_cos();
            for h in [40.0, 50.0] {
                let x = 1050.0 - h * sin * cos;
                let uav = Point3::new(x, 1050.0, t.elevation_m(x, 1050.0) + h);
                let p = h * cos;
                let r = p.min((150.0f64 * 150.0 - p * p).sqrt());
                let area = std::f64::consts::PI * r * r * cos;
                let c = d.evaluate(&t, [10, 10], uav);
                let err = (c.passed as f64 - area).abs() / area;
                assert!(
                    err < 0.01,
                    "alpha {alpha} h {h}: {} against {area:.1}",
                    c.passed
                );
            }
        }
    }

    #[test]
    fn too_far_above_nothing_passes() {
        let c = detector().evaluate(&terrain("flat"), [5, 5], Point3::new(550.0, 550.0, 151.0));
        assert_eq!((c.passed, c.too_far), (0, 10_000));
    }

    #[test]
    fn the_fast_scan_agrees_with_the_per_cell_reference() {
        // Real terrain, UAVs at several heights and offsets: the f32 interpolated scan may only
        // differ from the f64 reference on cells lying on a threshold.
        let d = detector();
        for spec in ["fuji:9", "procedural:3:500"] {
            let t = terrain(spec);
            for &(plot, dx, dy, h) in &[
                ([10usize, 10usize], 50.0, 50.0, 75.0),
                ([3, 17], 10.0, 90.0, 50.0),
                ([19, 0], 99.0, 1.0, 100.0),
                ([7, 12], 30.0, 60.0, 60.0),
            ] {
                let x = plot[0] as f64 * 100.0 + dx;
                let y = plot[1] as f64 * 100.0 + dy;
                let uav = Point3::new(x, y, t.elevation_m(x, y) + h);
                let fast = d.evaluate(&t, plot, uav);
                let slow = reference(&d, &t, plot, uav);
                let diff = (fast.passed as i64 - slow.passed as i64).abs();
                assert!(diff <= 3, "{spec} {plot:?}: {fast:?} vs {slow:?}");
                assert!((fast.too_far as i64 - slow.too_far as i64).abs() <= 3);
            }
        }
    }

    #[test]
    fn a_grid_past_the_rows_cannot_reach_the_scan() {
        // The fields are private: a section that skipped validation still gets a grid that fits.
        let section = DetectionSection {
            grid: MAX_GRID + 100,
            ..DetectionSection::default()
        };
        let d = Detector::new(&section);
        assert_eq!(d.grid(), MAX_GRID);
        let t = terrain("fuji:5");
        let counts = d.evaluate(
            &t,
            [3, 4],
            Point3::new(350.0, 450.0, t.elevation_m(350.0, 450.0) + 75.0),
        );
        assert_eq!(counts.cells as usize, MAX_GRID * MAX_GRID);
        assert_eq!(
            Detector::new(&DetectionSection { grid: 0, ..section }).grid(),
            1
        );
    }

    #[test]
    fn every_code_path_gives_the_same_counts() {
        // Every kernel, each called by name where the CPU has it, gives the same counts as the
        // portable one, cell for cell: real and synthetic slopes, several positions and heights,
        // with and without occlusion.
        #[cfg(target_arch = "x86_64")]
        let (avx2, avx512) = (
            std::arch::is_x86_feature_detected!("avx2"),
            std::arch::is_x86_feature_detected!("avx512f"),
        );
        #[cfg(not(target_arch = "x86_64"))]
        let (avx2, avx512) = (false, false);
        eprintln!(
            "kernels compared with the portable one: dispatched{}{}",
            if avx2 {
                ", AVX2"
            } else {
                " (this CPU has no AVX2)"
            },
            if avx512 { ", AVX-512" } else { " (no AVX-512)" }
        );
        for spec in ["fuji:5", "fuji:9", "plane:35", "procedural:3:500"] {
            let t = terrain(spec);
            for occlusion_clearance_m in [None, Some(2.0)] {
                let d = Detector {
                    occlusion_clearance_m,
                    ..detector()
                };
                for &(plot, dx, dy, h) in &[
                    ([12usize, 5usize], 34.0, 67.0, 70.0),
                    ([10, 10], 50.0, 50.0, 50.0),
                    ([3, 17], 10.0, 90.0, 100.0),
                    ([19, 0], 99.0, 1.0, 85.0),
                    ([0, 19], -40.0, 130.0, 60.0),
                ] {
                    let x = (plot[0] as f64 * 100.0 + dx).clamp(0.0, 2000.0);
                    let y = (plot[1] as f64 * 100.0 + dy).clamp(0.0, 2000.0);
                    let uav = Point3::new(x, y, t.elevation_m(x, y) + h);
                    let portable = d.evaluate_portable(&t, plot, uav);
                    let what = format!("{spec} {plot:?} {occlusion_clearance_m:?}");
                    assert!(portable.cells > 0, "{what}");
                    assert_eq!(d.evaluate(&t, plot, uav), portable, "{what}: dispatched");
                    #[cfg(target_arch = "x86_64")]
                    if avx2 {
                        // SAFETY: the CPU has AVX2, checked above.
                        let fast = unsafe { d.evaluate_avx2(&t, plot, uav) };
                        assert_eq!(fast, portable, "{what}: AVX2");
                    }
                    #[cfg(target_arch = "x86_64")]
                    if avx512 {
                        // SAFETY: the CPU has AVX-512F, checked above.
                        let fast = unsafe { d.evaluate_avx512(&t, plot, uav) };
                        assert_eq!(fast, portable, "{what}: AVX-512");
                    }
                }
            }
        }
    }

    #[test]
    fn a_coarse_grid_still_counts_every_cell() {
        let d = Detector {
            grid: 7,
            ..detector()
        };
        let c = d.evaluate(&terrain("flat"), [0, 0], Point3::new(50.0, 50.0, 75.0));
        assert_eq!(c.cells, 49);
        assert_eq!(c.passed, 49);
    }

    #[test]
    fn a_saddle_seen_from_overhead_hides_nothing() {
        // Every cell of a saddle sees the UAV above its centre; its cells are twisted, so the
        // collider's two triangles per cell lie above the bilinear surface in places, and an
        // occlusion ray that started on the surface would hit them.
        let t = TaskTerrain::synthetic("saddle".into(), 2000.0, |x, y| {
            ((x - 1050.0).powi(2) - (y - 1050.0).powi(2)) / 400.0
        });
        let d = Detector {
            occlusion_clearance_m: Some(2.0),
            ..detector()
        };
        let uav = Point3::new(1050.0, 1050.0, t.elevation_m(1050.0, 1050.0) + 75.0);
        let counts = d.evaluate(&t, [10, 10], uav);
        assert_eq!(counts.occluded, 0, "{counts:?}");
        assert!(counts.passed > 9_000, "{counts:?}");
    }

    #[test]
    fn a_ridge_occludes_the_cells_behind_it() {
        // A 60 m ridge peaking at x = 1040 (posts every 20 m) on flat ground; the UAV is 100 m
        // up at x = 1000. Flat cells beyond the ridge's foot (x > 1060) face the UAV, but the
        // line to it passes below the crest.
        let t = TaskTerrain::synthetic("ridge".into(), 2000.0, |x, _| {
            if (x - 1040.0).abs() < 1.0 { 60.0 } else { 0.0 }
        });
        let open = detector();
        let occluding = Detector {
            occlusion_clearance_m: Some(2.0),
            ..open
        };
        let uav = Point3::new(1000.0, 1050.0, 100.0);
        let without = open.evaluate(&t, [10, 10], uav);
        let with = occluding.evaluate(&t, [10, 10], uav);
        assert_eq!(without.occluded, 0);
        assert!(with.occluded > 1000, "{with:?}");
        assert_eq!(with.passed + with.occluded, without.passed);
        // Flat ground hides nothing.
        let flat = occluding.evaluate(&terrain("flat"), [0, 0], Point3::new(50.0, 50.0, 75.0));
        assert_eq!((flat.passed, flat.occluded), (10_000, 0));
    }

    #[test]
    fn the_paper_detector_cuts_the_task_space_into_20_by_20_plots() {
        let grid = detector().plot_grid(2000.0);
        assert_eq!((grid.per_side(), grid.plot_size_m()), (20, 100.0));
    }
}
