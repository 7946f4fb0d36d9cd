//! Seeded procedural terrain: fractal value-noise hills, for tests and for runs without data.

/// Rolling hills whose elevation over the task space spans `relief_m`.
#[derive(Debug, Clone)]
pub struct Hills {
    seed: u64,
    base_wavelength_m: f64,
    scale: f64,
    offset_m: f64,
}

const OCTAVES: u32 = 5;

impl Hills {
    pub fn new(seed: u64, size_m: f64, relief_m: f64) -> Hills {
        let mut hills = Hills {
            seed,
            base_wavelength_m: size_m / 2.0,
            scale: 1.0,
            offset_m: 0.0,
        };
        // Normalise on a fine grid so the task space spans the requested relief.
        const SAMPLES: usize = 200;
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for j in 0..=SAMPLES {
            for i in 0..=SAMPLES {
                let z = hills.raw(
                    i as f64 * size_m / SAMPLES as f64,
                    j as f64 * size_m / SAMPLES as f64,
                );
                lo = lo.min(z);
                hi = hi.max(z);
            }
        }
        hills.scale = if hi > lo { relief_m / (hi - lo) } else { 0.0 };
        hills.offset_m = -lo * hills.scale;
        hills
    }

    pub fn elevation_m(&self, x: f64, y: f64) -> f64 {
        self.raw(x, y) * self.scale + self.offset_m
    }

    fn raw(&self, x: f64, y: f64) -> f64 {
        let mut sum = 0.0;
        let mut amplitude = 1.0;
        let mut wavelength = self.base_wavelength_m;
        for octave in 0..OCTAVES {
            sum += amplitude * self.noise(octave, x / wavelength, y / wavelength);
            amplitude *= 0.5;
            wavelength *= 0.5;
        }
        sum
    }

    /// Value noise: hashed lattice values in [-1, 1], smoothstep-interpolated.
    fn noise(&self, octave: u32, x: f64, y: f64) -> f64 {
        let (ix, iy) = (x.floor(), y.floor());
        let (fx, fy) = (x - ix, y - iy);
        let smooth = |t: f64| t * t * (3.0 - 2.0 * t);
        let (sx, sy) = (smooth(fx), smooth(fy));
        let at = |dx: i64, dy: i64| self.lattice(octave, ix as i64 + dx, iy as i64 + dy);
        let south = at(0, 0) + sx * (at(1, 0) - at(0, 0));
        let north = at(0, 1) + sx * (at(1, 1) - at(0, 1));
        south + sy * (north - south)
    }

    fn lattice(&self, octave: u32, ix: i64, iy: i64) -> f64 {
        let mut h = self.seed ^ (octave as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        h = splitmix64(h ^ (ix as u64).wrapping_mul(0xBF58_476D_1CE4_E5B9));
        h = splitmix64(h ^ (iy as u64).wrapping_mul(0x94D0_49BB_1331_11EB));
        (h >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hills_are_seeded_and_span_their_relief() {
        let a = Hills::new(7, 2000.0, 300.0);
        let b = Hills::new(7, 2000.0, 300.0);
        let c = Hills::new(8, 2000.0, 300.0);
        assert_eq!(a.elevation_m(123.0, 456.0), b.elevation_m(123.0, 456.0));
        assert_ne!(a.elevation_m(123.0, 456.0), c.elevation_m(123.0, 456.0));
        let samples: Vec<f64> = (0..=100)
            .flat_map(|j| (0..=100).map(move |i| (i as f64 * 20.0, j as f64 * 20.0)))
            .map(|(x, y)| a.elevation_m(x, y))
            .collect();
        let lo = samples.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = samples.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        assert!(lo >= -1e-9 && hi <= 300.0 + 1e-9);
        assert!(hi - lo > 280.0, "{lo}..{hi}");
    }
}
