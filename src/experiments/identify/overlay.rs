//! The overlay data of a dynamic fit as CSV, one row per session and tick: `session, t_s,
//! theta_recorded_deg, theta_start_deg, theta_fitted_deg, psi_recorded_deg, psi_start_deg,
//! psi_fitted_deg` (angles in degrees, numbers in shortest round-trip form), for a figure or
//! the Identify panel. An axis left out of the fit is still written.
//!
//! Must not: open files (it writes to the writer it is given).

use super::outcome::Overlay;
use crate::units::rad_to_deg;
use std::io::Write;

/// Column names of the overlay CSV.
pub const OVERLAY_COLUMNS: [&str; 8] = [
    "session",
    "t_s",
    "theta_recorded_deg",
    "theta_start_deg",
    "theta_fitted_deg",
    "psi_recorded_deg",
    "psi_start_deg",
    "psi_fitted_deg",
];

/// Write the overlays as CSV.
pub fn write_overlay_csv(w: &mut dyn Write, overlays: &[Overlay]) -> std::io::Result<()> {
    let mut c = csv::Writer::from_writer(w);
    c.write_record(OVERLAY_COLUMNS)?;
    for o in overlays {
        for k in 0..o.t_s.len() {
            let (r, s, f) = (o.recorded_rad[k], o.start_rad[k], o.fitted_rad[k]);
            let mut row = vec![o.session.clone(), o.t_s[k].to_string()];
            for a in 0..2 {
                row.extend([r[a], s[a], f[a]].map(|v| rad_to_deg(v).to_string()));
            }
            c.write_record(&row)?;
        }
    }
    c.flush()
}
