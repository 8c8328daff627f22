//! Telemetry: the CSV form of the [`LoopRecord`] every loop emits once per control tick (the raw-sensor log
//! format that `dtras sim` writes and `dtras replay` reads; see docs/telemetry-format.md).

pub mod read;

pub use crate::stage::LoopRecord;
use crate::units::rad_to_deg;
use std::io::Write;

/// CSV column names, each with its unit.
pub const CSV_COLUMNS: &[&str] = &[
    "t_s",
    "ref_theta_deg",
    "ref_theta_rate_dps",
    "ref_psi_deg",
    "ref_psi_rate_dps",
    "theta_deg",
    "theta_rate_dps",
    "psi_deg",
    "psi_rate_dps",
    "theta_accel_dps2",
    "psi_accel_dps2",
    "imu_fresh",
    "gyro_x_dps",
    "gyro_y_dps",
    "gyro_z_dps",
    "accel_x_mps2",
    "accel_y_mps2",
    "accel_z_mps2",
    "mag_x_ut",
    "mag_y_ut",
    "mag_z_ut",
    "enc_pitch_counts",
    "enc_yaw_counts",
    "est_theta_deg",
    "est_theta_rate_dps",
    "est_psi_deg",
    "est_psi_rate_dps",
    "est_theta_std_deg",
    "est_theta_rate_std_dps",
    "est_psi_std_deg",
    "est_psi_rate_std_dps",
    "est_theta_accel_dps2",
    "est_psi_accel_dps2",
    "est_rejected_count",
    "duty_down_pct",
    "duty_up_pct",
    "duty_left_pct",
    "duty_right_pct",
    "thrust_down_n",
    "thrust_up_n",
    "thrust_left_n",
    "thrust_right_n",
    "speed_down_rpm",
    "speed_up_rpm",
    "speed_left_rpm",
    "speed_right_rpm",
    "current_down_a",
    "current_up_a",
    "current_left_a",
    "current_right_a",
    "armed",
    // The estimator's measurement update of the tick (Kalman filters; 0 when none).
    "est_innov_theta_deg",
    "est_innov_theta_rate_dps",
    "est_innov_psi_deg",
    "est_innov_psi_rate_dps",
    "est_innov_theta_std_deg",
    "est_innov_theta_rate_std_dps",
    "est_innov_psi_std_deg",
    "est_innov_psi_rate_std_dps",
    "est_gate_sigma",
    "est_update_code",
    // Its normalised innovation squared yᵀ S⁻¹ y (issue 14; 0 when none).
    "est_nis_sigma2",
];

/// `est_update_code` values: no measurement update this tick, an applied one, a refused one.
pub mod update_code {
    /// No update was attempted.
    pub const NONE: f64 = 0.0;
    /// The update was applied.
    pub const APPLIED: f64 = 1.0;
    /// The update was refused (gated, or S or the result not positive definite).
    pub const REFUSED: f64 = 2.0;
}

/// Number of telemetry columns.
pub const N_COLUMNS: usize = CSV_COLUMNS.len();

impl LoopRecord {
    /// Every telemetry value in [`CSV_COLUMNS`] order and units (angles in degrees; counts,
    /// flags and the rejection counter as exact small integers). The one place the column order
    /// is spelled out: the CSV and the rerun log both read it.
    pub fn values(&self) -> [f64; N_COLUMNS] {
        let r = &self.reference;
        let x = &self.truth;
        let e = &self.estimate;
        let s = &e.state;
        let d = rad_to_deg;
        let mut out = [0.0; N_COLUMNS];
        let head = [
            self.t_s,
            d(r.theta_rad),
            d(r.theta_rate_rad_s),
            d(r.psi_rad),
            d(r.psi_rate_rad_s),
            d(x.theta_rad),
            d(x.theta_rate_rad_s),
            d(x.psi_rad),
            d(x.psi_rate_rad_s),
            d(self.truth_accel_rad_s2[0]),
            d(self.truth_accel_rad_s2[1]),
            f64::from(u8::from(self.imu_fresh)),
        ];
        let imu = self
            .imu
            .gyro_dps
            .iter()
            .chain(&self.imu.accel_mps2)
            .chain(&self.imu.mag_ut)
            .copied();
        let enc = [
            self.encoders.pitch_counts as f64,
            self.encoders.yaw_counts as f64,
        ];
        let est = [
            d(s.theta_rad),
            d(s.theta_rate_rad_s),
            d(s.psi_rad),
            d(s.psi_rate_rad_s),
        ]
        .into_iter()
        .chain(e.std_dev.iter().map(|&v| d(v)))
        .chain([
            d(e.accel_rad_s2[0]),
            d(e.accel_rad_s2[1]),
            e.rejected_count as f64,
        ]);
        let motors = self
            .duties
            .to_array()
            .into_iter()
            .chain(self.thrust_n.to_array())
            .chain(self.motor_rpm.to_array())
            .chain(self.current_a.to_array());
        let update = match &e.update {
            Some(u) => {
                let std = |i: usize| d(u.innovation_var[i].max(0.0).sqrt());
                [
                    d(u.innovation[0]),
                    d(u.innovation[1]),
                    d(u.innovation[2]),
                    d(u.innovation[3]),
                    std(0),
                    std(1),
                    std(2),
                    std(3),
                    u.gate_ratio,
                    if u.accepted {
                        update_code::APPLIED
                    } else {
                        update_code::REFUSED
                    },
                    u.nis.unwrap_or(0.0),
                ]
            }
            None => [0.0; 11],
        };
        let all = head
            .into_iter()
            .chain(imu)
            .chain(enc)
            .chain(est)
            .chain(motors)
            .chain([f64::from(u8::from(self.armed))])
            .chain(update);
        let mut n = 0;
        for (slot, v) in out.iter_mut().zip(all) {
            *slot = v;
            n += 1;
        }
        debug_assert_eq!(n, N_COLUMNS, "values() must fill every CSV column");
        out
    }

    /// Write this record as one CSV line (shortest round-trip float formatting, so raw IMU
    /// values read back bit for bit; integers print without a fraction).
    pub fn write_csv<W: Write>(&self, w: &mut W) -> std::io::Result<()> {
        let v = self.values();
        write!(w, "{}", v[0])?;
        for x in &v[1..] {
            write!(w, ",{x}")?;
        }
        writeln!(w)
    }
}

/// Writes telemetry CSV incrementally.
pub struct TelemetryWriter<W: Write> {
    out: W,
}

impl<W: Write> TelemetryWriter<W> {
    /// Start a CSV (writes the header).
    pub fn new(mut out: W) -> std::io::Result<Self> {
        writeln!(out, "{}", CSV_COLUMNS.join(","))?;
        Ok(Self { out })
    }
    /// Append one record.
    pub fn write(&mut self, r: &LoopRecord) -> std::io::Result<()> {
        r.write_csv(&mut self.out)
    }
    /// Flush buffered rows.
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }
    /// Finish and return the writer.
    pub fn into_inner(mut self) -> std::io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}
