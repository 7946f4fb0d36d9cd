//! The geometry's types, on nalgebra, in the task space's local frame unless a name says
//! otherwise: x east, y north, z up, metres, with the origin at the task space's south-west
//! corner on the vertical datum (z is elevation above mean sea level, not above the ground).
//!
//! Points are where something is (`Point3`: a UAV, the base station, a detection plot's centre);
//! vectors are differences and rates (`Vector3`: a velocity, an acceleration, a normal, a ray's
//! direction). Horizontal positions and offsets are `Point2` and `Vector2`. Frames other than
//! the local one (a DEM's CRS, longitude and latitude) are reached through `terrain::Georef`.

pub use nalgebra::distance;

pub type Point3 = nalgebra::Point3<f64>;
pub type Vector3 = nalgebra::Vector3<f64>;
pub type Point2 = nalgebra::Point2<f64>;
pub type Vector2 = nalgebra::Vector2<f64>;
