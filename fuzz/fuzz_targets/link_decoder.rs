//! Fuzz the link frame decoder: any bytes, any chunking; it must never panic and its counters
//! must account for what it returned.
#![no_main]

use dtras::link::FrameDecoder;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let cut = data.first().map(|b| (*b as usize % 32) + 1).unwrap_or(1);
    let mut d = FrameDecoder::new();
    let mut n = 0u64;
    for c in data.chunks(cut) {
        d.feed(c, |_, _| n += 1);
    }
    assert_eq!(n, d.stats().frames_ok);
});
