//! Frame decoder: push bytes, pull messages; counts CRC errors, malformed frames and
//! sequence gaps. Bounded buffer; resynchronises at every 0x00 delimiter.
//!
//! ```text
//!  bytes ──► accumulate until 0x00 ──► COBS decode ──► CRC ok? ──► known type/len? ──► Message
//!              │ overflow: malformed,      │ bad: malformed  │ bad: crc_error │ bad length: malformed
//!              └ skip to next 0x00 ────────┴─────────────────┴────────────────┘ unknown type: ignored
//! ```

use super::cobs;
use super::crc::crc16;
use super::message::{Message, MAX_BODY, MAX_FRAME};

/// Link counters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LinkStats {
    /// Round-trip latency (filled in by the hardware loop, which stamps what it sends; a bare
    /// decoder leaves it empty).
    pub rtt: super::rtt::RttSummary,
    /// Valid frames.
    pub frames_ok: u64,
    /// Frames whose CRC failed.
    pub crc_errors: u64,
    /// Frames that were not valid COBS, too long, shorter than type+seq+CRC, or of a known
    /// type with the wrong payload length (an unknown type with a good CRC is ignored).
    pub malformed: u64,
    /// Frames lost, inferred from sequence gaps.
    pub dropped: u64,
}

/// The decoder (see module doc).
#[derive(Debug, Clone)]
pub struct FrameDecoder {
    buf: [u8; MAX_FRAME],
    len: usize,
    overflow: bool,
    last_seq: Option<u8>,
    stats: LinkStats,
}

impl Default for FrameDecoder {
    fn default() -> Self {
        Self::new()
    }
}

impl FrameDecoder {
    /// A decoder with an empty buffer.
    pub fn new() -> Self {
        Self {
            buf: [0; MAX_FRAME],
            len: 0,
            overflow: false,
            last_seq: None,
            stats: LinkStats::default(),
        }
    }

    /// Counters so far.
    pub fn stats(&self) -> LinkStats {
        self.stats
    }

    /// A new connection: drop a partial frame and forget the last `seq` (the first frame of the
    /// new connection is no gap); the counters stay.
    pub fn resync(&mut self) {
        self.len = 0;
        self.overflow = false;
        self.last_seq = None;
    }

    /// Feed bytes; `on_msg(seq, message)` for every valid frame they complete.
    pub fn feed(&mut self, bytes: &[u8], mut on_msg: impl FnMut(u8, Message)) {
        for &b in bytes {
            if b != 0 {
                if self.len < self.buf.len() {
                    self.buf[self.len] = b;
                    self.len += 1;
                } else {
                    self.overflow = true;
                }
                continue;
            }
            // Delimiter: decode what we have.
            if self.overflow {
                self.stats.malformed += 1;
            } else if self.len > 0 {
                if let Some((seq, m)) = self.decode_current() {
                    on_msg(seq, m);
                }
            }
            self.len = 0;
            self.overflow = false;
        }
    }

    fn decode_current(&mut self) -> Option<(u8, Message)> {
        let mut body = [0u8; MAX_BODY];
        let Some(n) = cobs::decode(&self.buf[..self.len], &mut body) else {
            self.stats.malformed += 1;
            return None;
        };
        if n < 4 {
            self.stats.malformed += 1;
            return None;
        }
        let crc = u16::from_le_bytes([body[n - 2], body[n - 1]]);
        if crc16(&body[..n - 2]) != crc {
            self.stats.crc_errors += 1;
            return None;
        }
        // An unknown type with a good CRC is ignored (docs/link-protocol.md, Versioning): not
        // malformed, no message; its seq still counts, so it shows as no gap.
        let known = Message::payload_len(body[0]).is_some();
        let parsed = if known {
            match Message::from_body(&body[..n]) {
                Some(p) => Some(p),
                None => {
                    self.stats.malformed += 1;
                    return None;
                }
            }
        } else {
            None
        };
        let seq = body[1];
        if let Some(last) = self.last_seq {
            let gap = seq.wrapping_sub(last).wrapping_sub(1);
            // A gap of 255 means a repeated frame, not 255 lost ones.
            if gap != 255 {
                self.stats.dropped += u64::from(gap);
            }
        }
        self.last_seq = Some(seq);
        let (seq, m) = parsed?;
        self.stats.frames_ok += 1;
        Some((seq, m))
    }
}

#[cfg(test)]
mod tests {
    use super::super::message::{encode_frame, Telemetry};
    use super::*;
    use proptest::prelude::*;

    fn telem(i: u32) -> Message {
        Message::Telemetry(Telemetry {
            mcu_time_us: i * 2000,
            enc_pitch: -(i as i32),
            enc_yaw: 7,
            gyro: [1, -2, 0],
            accel: [0, 0, 981],
            mag: [250, 0, -400],
            duty_echo: [5000, 5150, 0, 0],
            status: 1,
            faults: 0,
            cmd_echo: i as u8,
        })
    }

    fn stream(n: u32) -> Vec<u8> {
        let mut v = Vec::new();
        let mut f = [0u8; MAX_FRAME];
        for i in 0..n {
            let k = encode_frame(&telem(i), i as u8, &mut f);
            v.extend_from_slice(&f[..k]);
        }
        v
    }

    #[test]
    fn every_message_round_trips() {
        let msgs = [
            Message::Hello { version: 1 },
            Message::SetDuties {
                duties: [0, 10000, 5000, 7400],
            },
            Message::Arm {
                magic: super::super::ARM_MAGIC,
            },
            Message::Disarm,
            Message::Heartbeat { pc_time_ms: 65535 },
            Message::HelloAck {
                version: 1,
                duty_ceiling: 7400,
                telemetry_hz: 500,
            },
            telem(3),
            Message::Status {
                status: 1,
                faults: 4,
                echo_type: 3,
            },
        ];
        let mut d = FrameDecoder::new();
        let mut f = [0u8; MAX_FRAME];
        for (i, m) in msgs.iter().enumerate() {
            let n = encode_frame(m, i as u8, &mut f);
            assert!(f[..n - 1].iter().all(|b| *b != 0));
            let mut got = None;
            d.feed(&f[..n], |s, m| got = Some((s, m)));
            assert_eq!(got, Some((i as u8, *m)));
        }
        assert_eq!(
            d.stats(),
            LinkStats {
                frames_ok: 8,
                ..Default::default()
            }
        );
    }

    #[test]
    fn sequence_gaps_count_as_drops_and_bad_crc_is_counted() {
        let s = stream(10);
        let frames: Vec<&[u8]> = s.split_inclusive(|b| *b == 0).collect();
        let mut d = FrameDecoder::new();
        let mut n = 0;
        for (i, f) in frames.iter().enumerate() {
            if i == 3 || i == 4 {
                continue; // lost
            }
            let mut f = f.to_vec();
            if i == 7 {
                f[5] ^= 0x10; // corrupted payload byte (never the delimiter)
                if f[5] == 0 {
                    f[5] = 1;
                }
            }
            d.feed(&f, |_, _| n += 1);
        }
        let st = d.stats();
        assert_eq!(n, 7);
        assert_eq!(st.crc_errors + st.malformed, 1);
        // Gap 2→5 is two drops; the corrupted frame 7 shows as one more gap (6→8).
        assert_eq!(st.dropped, 3);
    }

    #[test]
    fn resync_forgets_the_sequence_and_a_partial_frame_but_keeps_the_counters() {
        let s = stream(5);
        let mut d = FrameDecoder::new();
        let mut n = 0;
        d.feed(&s, |_, _| n += 1);
        // Half a frame from the old connection, then frames numbered from 100.
        d.feed(&s[..10], |_, _| n += 1);
        d.resync();
        let mut f = [0u8; MAX_FRAME];
        for i in 100..103u8 {
            let k = encode_frame(&telem(u32::from(i)), i, &mut f);
            d.feed(&f[..k], |_, _| n += 1);
        }
        let st = d.stats();
        assert_eq!(n, 8);
        assert_eq!(st.frames_ok, 8);
        assert_eq!((st.dropped, st.malformed, st.crc_errors), (0, 0, 0));
    }

    #[test]
    fn an_unknown_type_with_a_good_crc_is_ignored_not_malformed_and_is_no_gap() {
        let mut f = [0u8; MAX_FRAME];
        let mut s = Vec::new();
        let k = encode_frame(&telem(0), 0, &mut f);
        s.extend_from_slice(&f[..k]);
        // Type 0x42 (unknown), seq 1, three payload bytes, good CRC.
        let mut body = vec![0x42, 1, 9, 8, 7];
        let crc = crc16(&body);
        body.extend_from_slice(&crc.to_le_bytes());
        let mut enc = [0u8; MAX_FRAME];
        let n = cobs::encode(&body, &mut enc).expect("room");
        s.extend_from_slice(&enc[..n]);
        s.push(0);
        let k = encode_frame(&telem(2), 2, &mut f);
        s.extend_from_slice(&f[..k]);
        let mut d = FrameDecoder::new();
        let mut got = Vec::new();
        d.feed(&s, |seq, _| got.push(seq));
        assert_eq!(got, vec![0, 2]);
        let st = d.stats();
        assert_eq!(
            (st.frames_ok, st.malformed, st.crc_errors, st.dropped),
            (2, 0, 0, 0)
        );
        // The same frame with a bad CRC is a CRC error.
        let mut bad = body.clone();
        bad[2] ^= 1;
        let n = cobs::encode(&bad, &mut enc).expect("room");
        let mut t = enc[..n].to_vec();
        t.push(0);
        d.feed(&t, |_, _| panic!("no message"));
        assert_eq!(d.stats().crc_errors, 1);
    }

    proptest! {
        #[test]
        fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..3000)) {
            let mut d = FrameDecoder::new();
            d.feed(&bytes, |_, _| {});
        }

        #[test]
        fn junk_then_frames_in_any_chunking_decode_all_frames(junk in proptest::collection::vec(1u8..=255, 0..100), cut in 1usize..50) {
            let mut s = junk.clone();
            s.push(0);
            s.extend(stream(20));
            let mut d = FrameDecoder::new();
            let mut got = Vec::new();
            for c in s.chunks(cut) {
                d.feed(c, |seq, _| got.push(seq));
            }
            prop_assert_eq!(got, (0..20u8).collect::<Vec<_>>());
        }

        #[test]
        fn one_flipped_byte_loses_at_most_the_frames_it_touches(pos in 0usize..900, bit in 0u8..8) {
            let s = stream(20);
            let mut t = s.clone();
            let p = pos % t.len();
            t[p] ^= 1 << bit;
            let mut d = FrameDecoder::new();
            let mut got = 0;
            d.feed(&t, |_, _| got += 1);
            // A flip can merge two frames (a delimiter destroyed) or split one: ≤ 2 lost.
            prop_assert!(got >= 18, "got {}", got);
        }
    }
}
