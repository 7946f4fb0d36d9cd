//! The paper's own figures, printed beside ours in the products: Table 3's completion times,
//! Table 4's and Table 8's inference times, Table 5's rewards.

use crate::config::Algorithm;

/// Table 3: each algorithm's completion time, seconds, and how the paper writes it.
pub fn table3(a: Algorithm) -> Option<(f64, &'static str)> {
    match a {
        Algorithm::FaEimarl => Some((1236.0, "1236")),
        Algorithm::Matd3 => Some((1839.0, "1839")),
        Algorithm::Maddpg => Some((1842.0, "1842")),
        Algorithm::Masac => Some((1927.0, "1927")),
        Algorithm::Mappo => Some((2000.0, "> 2000")),
        _ => None,
    }
}

/// Table 8: inference time per decision, milliseconds.
pub fn table8_ms(a: Algorithm) -> Option<f64> {
    match a {
        Algorithm::FaEimarl => Some(34.76),
        Algorithm::Matd3 => Some(172.74),
        Algorithm::Maddpg => Some(162.39),
        Algorithm::Masac => Some(320.21),
        Algorithm::Mappo => Some(59.79),
        _ => None,
    }
}

/// Table 4: inference time per decision by fleet size (4, 6, 10, 12, 15 UAVs), milliseconds.
pub const TABLE4_MS: [f64; 5] = [34.71, 35.36, 37.28, 37.42, 39.61];
/// Table 5: reward per agent by fleet size.
pub const TABLE5_REWARD: [f64; 5] = [4541.68, 4356.57, 4069.32, 3932.35, 3614.98];
