//! The experiments' PNG plots: curves with a spread band, grouped bars (ours beside the
//! paper's), and the top view of trajectories over an elevation heatmap. plotters draws into
//! an RGB buffer (its text in the Ubuntu font egui ships, through ab_glyph); the png crate
//! writes it, atomically.

use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

pub const WIDTH: u32 = 1000;
pub const HEIGHT: u32 = 600;
const FONT: &str = "sans-serif";

/// Colours by series index, distinguishable in print.
const PALETTE: [RGBColor; 8] = [
    RGBColor(213, 62, 79),
    RGBColor(50, 136, 189),
    RGBColor(102, 166, 30),
    RGBColor(152, 78, 163),
    RGBColor(255, 127, 0),
    RGBColor(90, 90, 90),
    RGBColor(166, 86, 40),
    RGBColor(0, 150, 150),
];

pub fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("cannot draw {path}: {message}")]
    Draw { path: String, message: String },
    #[error("cannot write {path}: {source}")]
    Write {
        path: String,
        source: std::io::Error,
    },
}

/// A curve: its points (x, mean, low, high); the band between low and high is drawn faintly.
#[derive(Debug, Clone)]
pub struct Curve {
    pub label: String,
    pub points: Vec<(f64, f64, f64, f64)>,
}

fn register_font() -> Result<(), String> {
    static FONT_READY: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    FONT_READY
        .get_or_init(|| {
            plotters::style::register_font(
                FONT,
                FontStyle::Normal,
                epaint_default_fonts::UBUNTU_LIGHT,
            )
            .map_err(|_| "the bundled font did not load".to_string())
        })
        .clone()
}

/// Draws with `draw` onto a white canvas and writes the PNG.
fn render(
    path: &Path,
    (width, height): (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend, Shift>) -> Result<(), String>,
) -> Result<(), PlotError> {
    let fail = |message: String| PlotError::Draw {
        path: path.display().to_string(),
        message,
    };
    register_font().map_err(fail)?;
    let mut pixels = vec![255u8; (width * height * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, (width, height)).into_drawing_area();
        draw(&root).map_err(fail)?;
        root.present().map_err(|e| fail(e.to_string()))?;
    }
    let mut bytes = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut bytes, width, height);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header().map_err(|e| fail(e.to_string()))?;
        writer
            .write_image_data(&pixels)
            .map_err(|e| fail(e.to_string()))?;
    }
    terrasweep_core::io::write_atomically(path, &bytes).map_err(|source| PlotError::Write {
        path: path.display().to_string(),
        source,
    })
}

fn text<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// `v` to three significant digits (no exponent).
fn significant(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let decimals = (2 - v.abs().log10().floor() as i32).max(0) as usize;
    format!("{v:.decimals$}")
}

/// Axis numbers with as many decimals as a span of `span` needs.
fn number_format(span: f64) -> impl Fn(&f64) -> String {
    let decimals = if span >= 50.0 {
        0
    } else if span >= 5.0 {
        1
    } else if span >= 0.5 {
        2
    } else {
        4
    };
    move |v: &f64| format!("{v:.decimals$}")
}

fn range_of(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-9);
    (lo - pad, hi + pad)
}

/// Curves against x, each with its spread band, and a legend.
pub fn curves(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    curves: &[Curve],
) -> Result<(), PlotError> {
    let (x0, x1) = range_of(curves.iter().flat_map(|c| c.points.iter().map(|p| p.0)));
    let (y0, y1) = range_of(
        curves
            .iter()
            .flat_map(|c| c.points.iter().flat_map(|p| [p.2, p.3])),
    );
    render(path, (WIDTH, HEIGHT), |root| {
        root.fill(&WHITE).map_err(text)?;
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FONT, 26))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(72)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(text)?;
        let y_format = number_format(y1 - y0);
        chart
            .configure_mesh()
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_label_formatter(&y_format)
            .x_desc(x_label)
            .y_desc(y_label)
            .label_style((FONT, 16))
            .axis_desc_style((FONT, 18))
            .draw()
            .map_err(text)?;
        for (i, c) in curves.iter().enumerate() {
            let col = colour(i);
            let band: Vec<(f64, f64)> = c
                .points
                .iter()
                .map(|p| (p.0, p.3))
                .chain(c.points.iter().rev().map(|p| (p.0, p.2)))
                .collect();
            chart
                .draw_series(std::iter::once(Polygon::new(band, col.mix(0.15).filled())))
                .map_err(text)?;
            chart
                .draw_series(LineSeries::new(
                    c.points.iter().map(|p| (p.0, p.1)),
                    col.stroke_width(2),
                ))
                .map_err(text)?
                .label(c.label.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], col.stroke_width(3))
                });
        }
        chart
            .configure_series_labels()
            .label_font((FONT, 16))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .position(SeriesLabelPosition::LowerRight)
            .draw()
            .map_err(text)?;
        Ok(())
    })
}

/// Grouped bars: one group per label, one bar per series (`None`: no value), a legend of the
/// series; `log` for values that span orders of magnitude.
pub fn bars(
    path: &Path,
    title: &str,
    y_label: &str,
    series: &[&str],
    groups: &[(String, Vec<Option<f64>>)],
    log: bool,
) -> Result<(), PlotError> {
    let values: Vec<f64> = groups
        .iter()
        .flat_map(|g| g.1.iter().flatten().copied())
        .filter(|v| v.is_finite() && (!log || *v > 0.0))
        .collect();
    let max = values.iter().copied().fold(0.0, f64::max).max(1e-9);
    let min = values.iter().copied().fold(f64::INFINITY, f64::min);
    let k = series.len().max(1) as f64;
    let n = groups.len();
    render(path, (WIDTH, HEIGHT), |root| {
        root.fill(&WHITE).map_err(text)?;
        let mut builder = ChartBuilder::on(root);
        builder
            .caption(title, (FONT, 26))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(80);
        let x_range = 0.0..n as f64;
        let label_of = |x: &f64| {
            let i = (*x - 0.5).round();
            if (x - 0.5 - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < n {
                groups[i as usize].0.clone()
            } else {
                String::new()
            }
        };
        macro_rules! draw_bars {
            ($chart:expr, $floor:expr) => {{
                let mut chart = $chart;
                chart
                    .configure_mesh()
                    .disable_x_mesh()
                    .x_labels(2 * n + 1)
                    .x_label_formatter(&label_of)
                    .y_label_formatter(&|v| significant(*v))
                    .y_desc(y_label)
                    .label_style((FONT, 16))
                    .axis_desc_style((FONT, 18))
                    .draw()
                    .map_err(text)?;
                for (s, name) in series.iter().enumerate() {
                    let col = colour(s);
                    let bars = groups.iter().enumerate().filter_map(|(g, (_, vals))| {
                        let v = vals.get(s).copied().flatten()?;
                        let left = g as f64 + 0.1 + 0.8 * s as f64 / k;
                        let right = left + 0.8 / k;
                        Some(Rectangle::new([(left, $floor), (right, v)], col.filled()))
                    });
                    chart
                        .draw_series(bars)
                        .map_err(text)?
                        .label(name.to_string())
                        .legend(move |(x, y)| {
                            Rectangle::new([(x, y - 6), (x + 16, y + 6)], col.filled())
                        });
                }
                chart
                    .configure_series_labels()
                    .label_font((FONT, 16))
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK.mix(0.4))
                    .position(SeriesLabelPosition::UpperRight)
                    .draw()
                    .map_err(text)?;
            }};
        }
        if log {
            let floor = (min / 2.0).max(1e-12);
            let chart = builder
                .build_cartesian_2d(x_range, (floor..max * 3.0).log_scale())
                .map_err(text)?;
            draw_bars!(chart, floor);
        } else {
            let chart = builder
                .build_cartesian_2d(x_range, 0.0..max * 1.15)
                .map_err(text)?;
            draw_bars!(chart, 0.0);
        }
        Ok(())
    })
}

/// An elevation heatmap (`heights` row-major from the south-west corner, `side_m` square)
/// with paths over it (east, north in metres from the south-west corner).
pub fn top_view(
    path: &Path,
    title: &str,
    heights: &[f32],
    posts: usize,
    side_m: f64,
    paths: &[(String, Vec<(f64, f64)>)],
) -> Result<(), PlotError> {
    let (lo, hi) = range_of(heights.iter().map(|&h| h as f64));
    let cell = side_m / posts.max(1) as f64;
    render(path, (860, 800), |root| {
        root.fill(&WHITE).map_err(text)?;
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FONT, 24))
            .margin(16)
            .x_label_area_size(44)
            .y_label_area_size(64)
            .build_cartesian_2d(0.0..side_m, 0.0..side_m)
            .map_err(text)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_label_formatter(&|y| format!("{y:.0}"))
            .x_desc("east (m)")
            .y_desc("north (m)")
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .draw()
            .map_err(text)?;
        let shade = |h: f32| {
            let t = ((h as f64 - lo) / (hi - lo)).clamp(0.0, 1.0);
            // Low green through tan to white at the top.
            let (r, g, b) = if t < 0.5 {
                let u = t * 2.0;
                (60.0 + 150.0 * u, 120.0 + 70.0 * u, 60.0 + 60.0 * u)
            } else {
                let u = (t - 0.5) * 2.0;
                (210.0 + 45.0 * u, 190.0 + 65.0 * u, 120.0 + 135.0 * u)
            };
            RGBColor(r as u8, g as u8, b as u8)
        };
        let step = posts.div_ceil(250).max(1);
        let cells = (0..posts)
            .step_by(step)
            .flat_map(|row| (0..posts).step_by(step).map(move |col| (row, col)));
        chart
            .draw_series(cells.map(|(row, col)| {
                let (x, y) = (col as f64 * cell, row as f64 * cell);
                let w = cell * step as f64;
                Rectangle::new(
                    [(x, y), (x + w, y + w)],
                    shade(heights[row * posts + col]).filled(),
                )
            }))
            .map_err(text)?;
        for (i, (label, points)) in paths.iter().enumerate() {
            let col = colour(i);
            chart
                .draw_series(LineSeries::new(points.iter().copied(), col.stroke_width(2)))
                .map_err(text)?
                .label(label.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], col.stroke_width(3))
                });
            if let Some(&start) = points.first() {
                chart
                    .draw_series(std::iter::once(Circle::new(start, 5, col.filled())))
                    .map_err(text)?;
            }
        }
        chart
            .configure_series_labels()
            .label_font((FONT, 15))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(text)?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decoded(path: &Path) -> (png::OutputInfo, Vec<u8>) {
        let decoder =
            png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        (info, buf)
    }

    #[test]
    fn axis_numbers_have_the_digits_their_size_needs() {
        assert_eq!(significant(1839.0), "1839");
        assert_eq!(significant(0.02661), "0.0266");
        assert_eq!(significant(34.76), "34.8");
        assert_eq!(number_format(2000.0)(&1500.0), "1500");
        assert_eq!(number_format(1.0)(&0.5), "0.50");
    }

    #[test]
    fn plots_are_pngs_of_their_size_with_the_series_colours_in_them() {
        let dir = std::env::temp_dir().join(format!("terrasweep-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let c = Curve {
            label: "a".into(),
            points: (0..50)
                .map(|i| {
                    (
                        i as f64,
                        (i as f64).sqrt(),
                        (i as f64).sqrt() - 0.5,
                        (i as f64).sqrt() + 0.5,
                    )
                })
                .collect(),
        };
        let curve_png = dir.join("curves.png");
        curves(&curve_png, "title", "x", "y", &[c]).unwrap();
        let bar_png = dir.join("bars.png");
        let groups = vec![
            ("one".to_string(), vec![Some(1.0), Some(30.0)]),
            ("two".to_string(), vec![Some(0.05), None]),
        ];
        bars(&bar_png, "t", "ms", &["ours", "paper"], &groups, true).unwrap();
        for p in [&curve_png, &bar_png] {
            let (info, pixels) = decoded(p);
            assert_eq!((info.width, info.height), (WIDTH, HEIGHT));
            let first = colour(0);
            let has = pixels
                .chunks_exact(3)
                .any(|px| px == [first.0, first.1, first.2]);
            assert!(
                has,
                "{} has no pixel of the first series' colour",
                p.display()
            );
            // Text was drawn: dark pixels beside the axes.
            assert!(
                pixels
                    .chunks_exact(3)
                    .filter(|px| px[0] < 60 && px[1] < 60 && px[2] < 60)
                    .count()
                    > 500
            );
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
