//! Hardware-protocol tests that need no hardware: the UM7 decoder through `dtras um7 decode`.

use dtras::um7::command;
use std::process::Command;

fn float_batch(addr: u8, vals: &[f32]) -> Vec<u8> {
    let mut d = Vec::new();
    for v in vals {
        d.extend_from_slice(&v.to_be_bytes());
    }
    command::packet(0x80 | 0x40 | ((vals.len() as u8) << 2), addr, &d)
}

#[test]
fn um7_decode_prints_one_json_line_per_register_and_the_counts() {
    let mut s = b"\x00\xffjunk".to_vec();
    s.extend(float_batch(0x61, &[1.25, -2.5, 0.5]));
    // Euler batch 0x70..0x73: roll 10°, pitch −20°; yaw 90°; rates 1.5, −2 deg/s; yaw rate 4.
    let e = |hi: f64, lo: f64, k: f64| -> [u8; 4] {
        let h = ((hi * k).round() as i16) as u16 as u32;
        let l = ((lo * k).round() as i16) as u16 as u32;
        ((h << 16) | l).to_be_bytes()
    };
    let mut d = Vec::new();
    d.extend(e(10.0, -20.0, 91.02222));
    d.extend(e(90.0, 0.0, 91.02222));
    d.extend(e(1.5, -2.0, 16.0));
    d.extend(e(4.0, 0.0, 16.0));
    s.extend(command::packet(0x80 | 0x40 | (4 << 2), 0x70, &d));
    // A corrupted packet and a raw gyro XY packet.
    let mut bad = float_batch(0x65, &[9.81]);
    bad[6] ^= 0x40;
    s.extend(bad);
    let xy = (((-300i16) as u16 as u32) << 16) | 1200u32;
    s.extend(command::write_register(0x56, xy));
    s.extend(&command::read_firmware_revision()[..4]); // truncated at the end
    let dir = tempfile::tempdir().expect("tmp");
    let f = dir.path().join("cap.bin");
    std::fs::write(&f, &s).expect("write");
    let o = Command::new(env!("CARGO_BIN_EXE_dtras"))
        .args(["um7", "decode"])
        .arg(&f)
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("json line"))
        .collect();
    assert_eq!(lines.len(), 3 + 4 + 1 + 1);
    assert_eq!(
        lines[0],
        serde_json::json!({"address": 97, "name": "GYRO_PROC_X", "values": [1.25]})
    );
    assert_eq!(lines[2]["name"], "GYRO_PROC_Z");
    let v = |i: usize, k: usize| lines[i]["values"][k].as_f64().expect("number");
    assert_eq!(lines[3]["name"], "EULER_PHI_THETA");
    assert!((v(3, 0) - 10.0).abs() < 0.01 && (v(3, 1) + 20.0).abs() < 0.01);
    assert!((v(4, 0) - 90.0).abs() < 0.01);
    assert_eq!((v(5, 0), v(5, 1)), (1.5, -2.0));
    assert_eq!(v(6, 0), 4.0);
    assert_eq!(lines[7]["name"], "GYRO_RAW_XY");
    assert_eq!((v(7, 0), v(7, 1)), (-300.0, 1200.0));
    assert_eq!(
        lines[8],
        serde_json::json!({"valid_packets": 3, "rejected_packets": 2})
    );
}
