//! `trajectory.csv`: one row per agent per recorded frame.

use std::fmt::Write as _;
use std::io::Write;
use std::path::Path;

use coflyers_sim::record::Trajectory;

use crate::{LabError, atomic, validate};

/// File name inside a run directory.
pub const FILE_NAME: &str = "trajectory.csv";

/// Column names, in order.
pub const HEADER: [&str; 15] = [
    "frame",
    "t_s",
    "id",
    "x_m",
    "y_m",
    "z_m",
    "vx_mps",
    "vy_mps",
    "vz_mps",
    "ax_mps2",
    "ay_mps2",
    "az_mps2",
    "yaw_rad",
    "roll_rad",
    "pitch_rad",
];

/// Writes `trajectory` to `path` (atomically). Floats are printed shortest round-trip exact.
pub fn write(path: &Path, trajectory: &Trajectory) -> Result<(), LabError> {
    validate::trajectory(trajectory)?;
    atomic::write_atomic(path, |out| {
        write_to(out, trajectory).map_err(|source| LabError::Csv {
            path: path.to_owned(),
            error: source,
        })
    })
}

/// Streams the table to any writer.
pub fn write_to<W: Write>(out: W, trajectory: &Trajectory) -> Result<(), csv::Error> {
    let mut csv = csv::Writer::from_writer(out);
    csv.write_record(HEADER)?;
    let mut fields: [String; 15] = Default::default();
    for m in 0..trajectory.len() {
        let t = trajectory.times_s[m];
        for a in trajectory.frame(m) {
            fields.iter_mut().for_each(String::clear);
            let _ = write!(fields[0], "{m}");
            let _ = write!(fields[1], "{t}");
            let _ = write!(fields[2], "{}", a.id);
            let vectors = [
                a.position_m,
                a.velocity_mps,
                a.acceleration_mps2,
                a.attitude_rad,
            ];
            for (k, v) in vectors.iter().flatten().enumerate() {
                let _ = write!(fields[3 + k], "{v}");
            }
            csv.write_record(&fields)?;
        }
    }
    csv.flush()?;
    Ok(())
}
