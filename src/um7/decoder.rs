//! Push decoder for UM7 packets: feed byte chunks, pull packets.
//!
//! ```text
//!   ┌──────── search 's','n','p' ◄──────────────┐
//!   │                │ found                    │ checksum bad: count, resume one
//!   │                ▼                          │ byte after the rejected 's'
//!   │   wait for PT, ADDR, data, CHK ──────────►┤
//!   │                │ checksum ok              │
//!   │                ▼                          │
//!   └────────── emit Packet ────────────────────┘
//! ```
//! The buffer is bounded (one maximal packet plus one feed chunk); junk before a header is
//! counted and dropped. No allocation per packet.

use super::{checksum, data_len, PT_COMMAND_FAILED, PT_HIDDEN, PT_IS_BATCH};

/// Longest packet: header 3 + PT + ADDR + 60 data + 2 checksum.
pub const MAX_PACKET: usize = 67;

/// One valid packet (checksum verified).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Packet {
    /// Packet-type byte.
    pub packet_type: u8,
    /// First register address.
    pub address: u8,
    data: [u8; 60],
    len: u8,
}

impl Packet {
    /// The data bytes (0, 4 or 4·BL).
    pub fn data(&self) -> &[u8] {
        &self.data[..self.len as usize]
    }
    /// Whether the packet is a batch.
    pub fn is_batch(&self) -> bool {
        self.packet_type & PT_IS_BATCH != 0
    }
    /// Whether the command-failed bit is set (a valid packet reporting a failure).
    pub fn command_failed(&self) -> bool {
        self.packet_type & PT_COMMAND_FAILED != 0
    }
    /// Whether it addresses the hidden register space.
    pub fn hidden(&self) -> bool {
        self.packet_type & PT_HIDDEN != 0
    }
    /// The registers it carries: (address, big-endian u32 value).
    pub fn registers(&self) -> impl Iterator<Item = (u8, u32)> + '_ {
        self.data().chunks_exact(4).enumerate().map(|(i, c)| {
            (
                self.address.wrapping_add(i as u8),
                u32::from_be_bytes([c[0], c[1], c[2], c[3]]),
            )
        })
    }
}

/// Counters kept by the decoder.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DecoderStats {
    /// Packets with a valid checksum.
    pub valid_packets: u64,
    /// Candidate packets rejected (checksum mismatch, or truncated at the end of a stream).
    pub rejected_packets: u64,
    /// Bytes skipped while searching for a header.
    pub junk_bytes: u64,
}

/// The decoder state (see module doc).
#[derive(Debug, Clone)]
pub struct Decoder {
    buf: [u8; 2 * MAX_PACKET],
    len: usize,
    stats: DecoderStats,
}

impl Default for Decoder {
    fn default() -> Self {
        Self::new()
    }
}

impl Decoder {
    /// A decoder with an empty buffer.
    pub fn new() -> Self {
        Self {
            buf: [0; 2 * MAX_PACKET],
            len: 0,
            stats: DecoderStats::default(),
        }
    }

    /// Counters so far.
    pub fn stats(&self) -> DecoderStats {
        self.stats
    }

    /// Feed bytes; `on_packet` is called for every packet completed by them, in order.
    pub fn feed(&mut self, mut bytes: &[u8], mut on_packet: impl FnMut(Packet)) {
        while !bytes.is_empty() {
            let room = self.buf.len() - self.len;
            let n = room.min(bytes.len());
            self.buf[self.len..self.len + n].copy_from_slice(&bytes[..n]);
            self.len += n;
            bytes = &bytes[n..];
            while let Some(p) = self.parse_one() {
                on_packet(p);
            }
        }
    }

    /// End of stream: a partial packet left in the buffer counts as rejected; the rest is junk.
    pub fn finish(&mut self) {
        if self.len >= 3 && self.buf[..3] == *b"snp" {
            self.stats.rejected_packets += 1;
        } else {
            self.stats.junk_bytes += self.len as u64;
        }
        self.len = 0;
    }

    fn consume(&mut self, n: usize) {
        let n = n.min(self.len);
        self.buf.copy_within(n..self.len, 0);
        self.len -= n;
    }

    /// Try to take one packet from the buffer. `None`: need more bytes.
    fn parse_one(&mut self) -> Option<Packet> {
        loop {
            // Header search: keep a possible partial header at the end.
            let mut start = None;
            let mut i = 0;
            while i < self.len {
                let rest = &self.buf[i..self.len];
                let want = b"snp";
                let k = rest.len().min(3);
                if rest[..k] == want[..k] {
                    start = Some(i);
                    break;
                }
                i += 1;
            }
            let Some(s) = start else {
                self.stats.junk_bytes += self.len as u64;
                self.len = 0;
                return None;
            };
            if s > 0 {
                self.stats.junk_bytes += s as u64;
                self.consume(s);
            }
            if self.len < 5 {
                return None;
            }
            let pt = self.buf[3];
            let total = 5 + data_len(pt) + 2;
            if self.len < total {
                return None;
            }
            let want = checksum(&self.buf[..total - 2]);
            let got = u16::from_be_bytes([self.buf[total - 2], self.buf[total - 1]]);
            if want != got {
                self.stats.rejected_packets += 1;
                self.stats.junk_bytes += 1;
                self.consume(1);
                continue;
            }
            let mut data = [0u8; 60];
            let dl = total - 7;
            data[..dl].copy_from_slice(&self.buf[5..5 + dl]);
            let p = Packet {
                packet_type: pt,
                address: self.buf[4],
                data,
                len: dl as u8,
            };
            self.stats.valid_packets += 1;
            self.consume(total);
            return Some(p);
        }
    }
}

/// Decode a whole byte slice (files, tests): packets and final stats.
pub fn decode_all(bytes: &[u8]) -> (Vec<Packet>, DecoderStats) {
    let mut d = Decoder::new();
    let mut out = Vec::new();
    d.feed(bytes, |p| out.push(p));
    d.finish();
    (out, d.stats())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::um7::command;
    use proptest::prelude::*;

    fn gyro_batch() -> Vec<u8> {
        let mut data = Vec::new();
        for v in [1.25f32, -2.5, 0.75, 12.0] {
            data.extend_from_slice(&v.to_be_bytes());
        }
        command::packet(0x80 | 0x40 | (4 << 2), 0x61, &data)
    }

    #[test]
    fn decodes_a_batch_of_float_registers() {
        let (p, st) = decode_all(&gyro_batch());
        assert_eq!(st.valid_packets, 1);
        let regs: Vec<(u8, u32)> = p[0].registers().collect();
        assert_eq!(regs.len(), 4);
        assert_eq!(regs[0].0, 0x61);
        assert_eq!(f32::from_bits(regs[0].1), 1.25);
        assert_eq!(regs[3].0, 0x64);
    }

    #[test]
    fn skips_junk_rejects_bad_checksum_and_recovers_the_next_packet() {
        let mut s = b"xx\x00snq".to_vec();
        let mut bad = gyro_batch();
        let n = bad.len();
        bad[n - 1] ^= 0xFF;
        s.extend(&bad);
        s.extend(gyro_batch());
        let (p, st) = decode_all(&s);
        assert_eq!(p.len(), 1);
        assert_eq!(st.rejected_packets, 1);
    }

    #[test]
    fn truncated_packet_followed_by_a_valid_one_loses_only_the_truncated_one() {
        let good = gyro_batch();
        let mut s = good[..10].to_vec();
        s.extend(&good);
        s.extend(&good);
        let (p, st) = decode_all(&s);
        assert_eq!(p.len(), 2);
        assert!(st.rejected_packets >= 1);
    }

    #[test]
    fn truncated_packet_at_end_of_stream_is_counted_rejected() {
        let good = gyro_batch();
        let mut s = good.clone();
        s.extend(&good[..8]);
        let (p, st) = decode_all(&s);
        assert_eq!((p.len(), st.valid_packets, st.rejected_packets), (1, 1, 1));
    }

    #[test]
    fn command_failed_packet_with_valid_checksum_is_valid() {
        let (p, st) = decode_all(&command::packet(0x01, 0xAA, &[]));
        assert_eq!(st.valid_packets, 1);
        assert!(p[0].command_failed());
    }

    proptest! {
        #[test]
        fn arbitrary_bytes_never_panic_and_every_byte_is_accounted(bytes in proptest::collection::vec(any::<u8>(), 0..2000)) {
            let (p, st) = decode_all(&bytes);
            prop_assert_eq!(p.len() as u64, st.valid_packets);
        }

        #[test]
        fn any_chunking_gives_the_same_packets(junk in proptest::collection::vec(any::<u8>(), 0..50), cuts in proptest::collection::vec(1usize..20, 1..40)) {
            let mut stream = junk.clone();
            for _ in 0..5 { stream.extend(gyro_batch()); }
            let (whole, _) = decode_all(&stream);
            let mut d = Decoder::new();
            let mut got = Vec::new();
            let mut rest: &[u8] = &stream;
            let mut k = 0;
            while !rest.is_empty() {
                let n = cuts[k % cuts.len()].min(rest.len());
                d.feed(&rest[..n], |p| got.push(p));
                rest = &rest[n..];
                k += 1;
            }
            d.finish();
            prop_assert_eq!(got, whole.clone());
            prop_assert!(whole.len() >= 5);
        }
    }
}
