//! The in-memory position log of a GNSS receiver or a reference trajectory.

use serde::{Deserialize, Serialize};

/// One epoch: geodetic position, and what the source adds (velocity, σ, quality, attitude).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fix {
    /// Time [s]: seconds since the GPS epoch for week/seconds sources, else as in the file.
    pub time_s: f64,
    /// Geodetic latitude [rad].
    pub lat_rad: f64,
    /// Longitude [rad].
    pub lon_rad: f64,
    /// Ellipsoidal height [m].
    pub height_m: f64,
    /// Velocity north, east, down [m/s].
    pub vel_ned_m_s: Option<[f64; 3]>,
    /// Position standard deviations north, east, down [m].
    pub sd_ned_m: Option<[f64; 3]>,
    /// Solution quality (RTKLIB Q: 1 fix, 2 float, 3 sbas, 4 dgps, 5 single, 6 ppp).
    pub quality: Option<u8>,
    /// Roll, pitch, yaw (ZYX, body FRD w.r.t. NED) [rad], for reference trajectories.
    pub attitude_rad: Option<[f64; 3]>,
}

/// Epochs in increasing time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PositionLog {
    pub fixes: Vec<Fix>,
}
