//! Fuzz the UM7 packet decoder and register interpretation.
#![no_main]

use dtras::um7::{register_value, Decoder};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let cut = data.first().map(|b| (*b as usize % 16) + 1).unwrap_or(1);
    let mut d = Decoder::new();
    let mut n = 0u64;
    for c in data.chunks(cut) {
        d.feed(c, |p| {
            n += 1;
            for (a, w) in p.registers() {
                let _ = register_value(a, w);
            }
        });
    }
    d.finish();
    assert_eq!(n, d.stats().valid_packets);
});
