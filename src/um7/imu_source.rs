//! The UM7 as the estimator's IMU source: collects the processed gyro, accelerometer and
//! magnetometer registers of its broadcast packets into [`ImuSample`]s.
//!
//! The UM7 reports in its own axes; `axes_to_rig` maps them to the rig's IMU axes (x toward
//! the main-beam end, y left, z up — see `sensors`). The default mapping assumes the UM7 is
//! mounted with its x forward and its z down (the vendor's NED-like body frame), so y and z flip.

use super::Packet;
use crate::sensors::ImuSample;

/// Sign/permutation from UM7 axes to rig axes: rig[i] = sign[i] · um7[index[i]].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisMap {
    /// Source axis for each rig axis.
    pub index: [usize; 3],
    /// Sign for each rig axis.
    pub sign: [f64; 3],
}

impl Default for AxisMap {
    fn default() -> Self {
        Self {
            index: [0, 1, 2],
            sign: [1.0, -1.0, -1.0],
        }
    }
}

impl AxisMap {
    fn map(&self, v: [f64; 3]) -> [f64; 3] {
        [
            self.sign[0] * v[self.index[0]],
            self.sign[1] * v[self.index[1]],
            self.sign[2] * v[self.index[2]],
        ]
    }

    /// The inverse of the mapping: UM7 axes of a vector in rig axes (what an emulated UM7
    /// sends so that [`Um7ImuSource`] reads `rig` back).
    pub fn to_um7(&self, rig: [f64; 3]) -> [f64; 3] {
        let mut v = [0.0; 3];
        for i in 0..3 {
            v[self.index[i]] = self.sign[i] * rig[i];
        }
        v
    }
}

/// Assembles samples from processed-data packets (gyro 0x61–0x63 °/s, accel 0x65–0x67 m/s²,
/// mag 0x69–0x6B, unit-normalised by the UM7: scaled by `mag_scale_ut`).
#[derive(Debug, Clone)]
pub struct Um7ImuSource {
    gyro: Option<[f64; 3]>,
    accel: Option<[f64; 3]>,
    mag: Option<[f64; 3]>,
    /// Axis mapping.
    pub axes: AxisMap,
    /// Magnetometer scale: the UM7's processed field is unit-normalised; µT per unit.
    pub mag_scale_ut: f64,
    /// Samples refused because a value was not finite.
    pub rejected: u64,
}

impl Default for Um7ImuSource {
    fn default() -> Self {
        Self {
            gyro: None,
            accel: None,
            mag: None,
            axes: AxisMap::default(),
            mag_scale_ut: 48.0,
            rejected: 0,
        }
    }
}

impl Um7ImuSource {
    /// Take one packet; returns a sample when gyro, accel and mag have all been updated since the
    /// last sample (the gyro packet completes it, as the UM7 sends gyro last in a broadcast).
    pub fn push(&mut self, p: &Packet) -> Option<ImuSample> {
        let mut gyro_done = false;
        for (addr, word) in p.registers() {
            let v = f64::from(f32::from_bits(word));
            let slot = match addr {
                0x61..=0x63 => (&mut self.gyro, (addr - 0x61) as usize),
                0x65..=0x67 => (&mut self.accel, (addr - 0x65) as usize),
                0x69..=0x6B => (&mut self.mag, (addr - 0x69) as usize),
                _ => continue,
            };
            let arr = slot.0.get_or_insert([f64::NAN; 3]);
            arr[slot.1] = v;
            if addr == 0x63 {
                gyro_done = true;
            }
        }
        if !gyro_done {
            return None;
        }
        let (Some(g), Some(a), Some(m)) = (self.gyro, self.accel, self.mag) else {
            return None;
        };
        self.gyro = None;
        self.accel = None;
        self.mag = None;
        let s = ImuSample {
            gyro_dps: self.axes.map(g),
            accel_mps2: self.axes.map(a),
            mag_ut: self.axes.map(m).map(|v| v * self.mag_scale_ut),
        };
        if !s.is_finite() {
            self.rejected += 1;
            return None;
        }
        Some(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::um7::{command, decoder::decode_all};

    fn batch(addr: u8, v: [f32; 3]) -> Vec<u8> {
        let mut d = Vec::new();
        for x in v {
            d.extend_from_slice(&x.to_be_bytes());
        }
        command::packet(0x80 | 0x40 | (3 << 2), addr, &d)
    }

    #[test]
    fn a_full_broadcast_becomes_one_sample_in_rig_axes() {
        let mut s = batch(0x65, [0.1, 0.2, -9.81]);
        s.extend(batch(0x69, [0.5, 0.0, 0.8]));
        s.extend(batch(0x61, [1.0, 2.0, 3.0]));
        let (packets, _) = decode_all(&s);
        let mut src = Um7ImuSource::default();
        let out: Vec<_> = packets.iter().filter_map(|p| src.push(p)).collect();
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].gyro_dps, [1.0, -2.0, -3.0]);
        assert!(
            (out[0].accel_mps2[2] - 9.81).abs() < 1e-5,
            "z up reads +g at rest"
        );
        assert!((out[0].mag_ut[0] - 24.0).abs() < 1e-5);
    }

    #[test]
    fn nan_registers_are_refused_and_counted() {
        let mut s = batch(0x65, [f32::NAN, 0.0, -9.81]);
        s.extend(batch(0x69, [0.5, 0.0, 0.8]));
        s.extend(batch(0x61, [1.0, 2.0, 3.0]));
        let (packets, _) = decode_all(&s);
        let mut src = Um7ImuSource::default();
        assert!(packets.iter().filter_map(|p| src.push(p)).next().is_none());
        assert_eq!(src.rejected, 1);
    }
}
