//! The session's IMU source settings (rig link, or a UM7 on its own port; remembered between
//! runs with the app's state) and the UM7 commands the Source panel sends, each checked here
//! before it goes to the hardware loop.
//!
//! Must not: talk to the UM7 or the loop's internals (commands go as `HwCommand`s).

use super::Session;
use crate::hardware::ImuSourceChoice;
use crate::um7::command;

/// Where the hardware loop takes its IMU from, as the Source panel sets it (persisted).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct ImuSourceSettings {
    /// Take the IMU from a UM7 on its own port (else from the rig link's telemetry).
    pub use_um7: bool,
    /// The UM7's port (kept while the rig link is chosen).
    pub um7_port: String,
    /// The UM7 port's baud rate.
    pub um7_baud_bd: u32,
    /// The broadcast rate the Source panel sets [Hz].
    pub um7_rate_hz: u8,
}

impl Default for ImuSourceSettings {
    fn default() -> Self {
        Self {
            use_um7: false,
            um7_port: "/dev/ttyUSB1".into(),
            // The UM7's factory setting.
            um7_baud_bd: 115_200,
            um7_rate_hz: 100,
        }
    }
}

/// Baud rates the Source panel accepts (as for the rig's port).
pub const BAUD_RANGE_BD: std::ops::RangeInclusive<u32> = 300..=4_000_000;

impl ImuSourceSettings {
    /// Why these settings cannot be used (one line), if they cannot. With the rig link chosen
    /// the UM7 fields are kept as they are, unchecked.
    pub fn validate(&self) -> Result<(), String> {
        if !self.use_um7 {
            return Ok(());
        }
        if !BAUD_RANGE_BD.contains(&self.um7_baud_bd) {
            return Err(format!(
                "UM7 baud {} is not a baud rate (300–4000000)",
                self.um7_baud_bd
            ));
        }
        if self.um7_port.trim().is_empty() {
            return Err("UM7 port: give the port path (e.g. /dev/ttyUSB1)".into());
        }
        command::valid_rate(f64::from(self.um7_rate_hz), Some(self.um7_baud_bd))
            .map(|_| ())
            .map_err(|e| e.to_string())
    }

    /// The hardware loop's IMU source these settings choose.
    pub fn choice(&self) -> ImuSourceChoice {
        if self.use_um7 {
            ImuSourceChoice::Um7Port {
                path: self.um7_port.trim().to_string(),
                baud_bd: self.um7_baud_bd,
            }
        } else {
            ImuSourceChoice::RigLink
        }
    }
}

impl Session {
    /// Check and keep new IMU source settings (used at the next connection). Err: why (nothing
    /// changed).
    pub fn set_imu_source(&mut self, s: ImuSourceSettings) -> Result<(), String> {
        s.validate()?;
        self.imu_source = s;
        Ok(())
    }

    /// The connected rig's UM7 port and baud, or why there is none.
    #[cfg(feature = "hardware")]
    fn um7_link(
        &self,
        what: &str,
    ) -> Result<(&super::super::hardware_link::HardwareLink, u32), String> {
        let hw = self
            .hardware
            .as_ref()
            .ok_or_else(|| format!("UM7 {what}: not connected to a rig"))?;
        let baud = hw
            .um7_baud_bd
            .ok_or_else(|| format!("UM7 {what}: the IMU comes from the rig link (no UM7 port)"))?;
        Ok((hw, baud))
    }

    /// Ask the UM7 on its own port to broadcast at `rate_hz` (checked against its baud); the
    /// outcome shows in the link snapshot. Err: why it was not sent.
    #[cfg(feature = "hardware")]
    pub fn um7_set_rate(&mut self, rate_hz: f64) -> Result<(), String> {
        let what = format!("set broadcast rate {rate_hz} Hz");
        let (hw, baud) = self.um7_link(&what)?;
        let r = command::valid_rate(rate_hz, Some(baud)).map_err(|e| e.to_string())?;
        hw.send(crate::hardware::HwCommand::Um7(
            crate::hardware::Um7Command::SetBroadcastRate { rate_hz: r },
        ));
        self.imu_source.um7_rate_hz = r;
        Ok(())
    }

    /// Ask the UM7 on its own port to zero its gyros (refused while armed: the UM7 must be
    /// still, and running motors shake it). Err: why it was not sent.
    #[cfg(feature = "hardware")]
    pub fn um7_zero_gyros(&mut self) -> Result<(), String> {
        let (hw, _) = self.um7_link("zero gyros")?;
        if hw.armed() {
            return Err("UM7 zero gyros: disarm first (the rig must be still)".into());
        }
        hw.send(crate::hardware::HwCommand::Um7(
            crate::hardware::Um7Command::ZeroGyros,
        ));
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_are_checked_and_choose_the_source() {
        let mut s = ImuSourceSettings::default();
        assert_eq!(s.validate(), Ok(()));
        assert_eq!(s.choice(), ImuSourceChoice::RigLink);
        s.um7_baud_bd = 1;
        assert_eq!(s.validate(), Ok(()), "the rig link needs no UM7 baud");
        s.use_um7 = true;
        assert!(s.validate().unwrap_err().contains("baud 1"));
        s.um7_baud_bd = 115_200;
        assert_eq!(
            s.choice(),
            ImuSourceChoice::Um7Port {
                path: "/dev/ttyUSB1".into(),
                baud_bd: 115_200
            }
        );
        s.um7_port = " ".into();
        assert!(s.validate().unwrap_err().contains("port"));
        s.um7_port = "/dev/ttyS0".into();
        s.um7_rate_hz = 250;
        assert!(s.validate().unwrap_err().contains("115200 baud"));
    }

    #[test]
    fn settings_persist_and_missing_fields_take_their_defaults() {
        let s = ImuSourceSettings {
            use_um7: true,
            um7_port: "/dev/serial/by-id/usb-FTDI-um7".into(),
            um7_baud_bd: 230_400,
            um7_rate_hz: 150,
        };
        let text = serde_json::to_string(&s).expect("serialises");
        let back: ImuSourceSettings = serde_json::from_str(&text).expect("reads back");
        assert_eq!(back, s);
        // State written before a field existed still loads.
        let old: ImuSourceSettings =
            serde_json::from_str(r#"{"use_um7": true}"#).expect("reads back");
        assert_eq!(old.um7_baud_bd, 115_200);
        assert!(old.use_um7);
    }
}
