//! Sensor models fed by the true motion and a seeded RNG (SPEC §4): the UM7 IMU
//! (calibration model eq. 3.36, white noise, gyro bias random walk, vibration growing with
//! motor speed, specific force at the mounting point) and the quadrature encoders.
//!
//! IMU axes (documented in docs/decisions.md): x toward the main-beam end, y to the left,
//! z up (FLU), so at rest and level the accelerometer reads +g on z (thesis Fig. 3.15).
//! Body rates are then ω = (ψ̇ sin θ, −θ̇, ψ̇ cos θ): a positive q tips the main beam down.
//! The magnetometer sees the Earth field pointing to magnetic north at ψ = 0, dipping down.
//!
//! Must not: know about UM7 bytes or the estimator.

pub mod calibration;
pub mod encoder;
pub mod imu;

pub use calibration::RigCalibration;
pub use encoder::{EncoderConfig, EncoderRate, EncoderReading};
pub use imu::{ImuCalibration, ImuConfig, ImuModel, ImuSample, SensorAxes};
