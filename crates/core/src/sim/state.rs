//! The global state: the true state of the whole mission, for centralised critics and value
//! functions (the UAVs themselves observe only their own beliefs, `observation`).

use crate::sim::Env;

impl Env {
    /// Values in the global state.
    pub fn global_state_len(&self) -> usize {
        self.visitation.len() + self.uavs.len() * 5 + 1
    }

    /// The true state for centralised critics and value functions, each value about [-1, 1]:
    /// the true visitation map, then per UAV x, y, height offset from mid-band, battery
    /// fraction and active (1 or 0), then the time fraction.
    pub fn write_global_state(&self, out: &mut [f32]) {
        let s = self.scenario();
        let size = s.terrain.size_m;
        let half_band = self.k.band.half_depth_m();
        let plots = self.visitation.len();
        out[..plots].copy_from_slice(&self.visitation);
        for (u, o) in self.uavs.iter().zip(out[plots..].chunks_exact_mut(5)) {
            o[0] = (u.position_m[0] / size * 2.0 - 1.0) as f32;
            o[1] = (u.position_m[1] / size * 2.0 - 1.0) as f32;
            o[2] = ((u.height_agl_m - self.k.band.mid_m()) / half_band) as f32;
            o[3] = (u.battery_j / s.energy.battery_j) as f32;
            o[4] = u.active as u8 as f32;
        }
        out[plots + self.uavs.len() * 5] = self.time_fraction();
    }
}
