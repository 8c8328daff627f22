//! Consistent Overhead Byte Stuffing into/out of caller buffers (no allocation).

/// Encode `src` into `dst` (no trailing delimiter). Returns the length, or `None` if `dst` is
/// too small (needs `src.len() + src.len() / 254 + 1`).
pub fn encode(src: &[u8], dst: &mut [u8]) -> Option<usize> {
    let mut code_i = 0;
    let mut out = 1;
    let mut code: u8 = 1;
    if dst.is_empty() {
        return None;
    }
    for &b in src {
        if b == 0 {
            *dst.get_mut(code_i)? = code;
            code_i = out;
            out += 1;
            code = 1;
            if out > dst.len() {
                return None;
            }
        } else {
            *dst.get_mut(out)? = b;
            out += 1;
            code += 1;
            if code == 0xFF {
                *dst.get_mut(code_i)? = code;
                code_i = out;
                out += 1;
                code = 1;
            }
        }
    }
    *dst.get_mut(code_i)? = code;
    Some(out)
}

/// Decode one COBS block (without delimiter) into `dst`. `None` if malformed or too long.
pub fn decode(src: &[u8], dst: &mut [u8]) -> Option<usize> {
    let mut i = 0;
    let mut out = 0;
    while i < src.len() {
        let code = src[i] as usize;
        if code == 0 {
            return None;
        }
        i += 1;
        for _ in 1..code {
            let b = *src.get(i)?;
            if b == 0 {
                return None;
            }
            *dst.get_mut(out)? = b;
            out += 1;
            i += 1;
        }
        if code < 0xFF && i < src.len() {
            *dst.get_mut(out)? = 0;
            out += 1;
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn known_vectors() {
        let mut b = [0u8; 16];
        let n = encode(&[0x11, 0x22, 0x00, 0x33], &mut b).expect("room");
        assert_eq!(&b[..n], &[0x03, 0x11, 0x22, 0x02, 0x33]);
        let n = encode(&[0x00], &mut b).expect("room");
        assert_eq!(&b[..n], &[0x01, 0x01]);
    }

    proptest! {
        #[test]
        fn round_trip_and_no_zero_bytes(data in proptest::collection::vec(any::<u8>(), 0..600)) {
            let mut enc = vec![0u8; data.len() + data.len() / 254 + 2];
            let n = encode(&data, &mut enc).expect("room");
            prop_assert!(enc[..n].iter().all(|b| *b != 0));
            let mut dec = vec![0u8; data.len() + 1];
            let m = decode(&enc[..n], &mut dec).expect("valid");
            prop_assert_eq!(&dec[..m], &data[..]);
        }

        #[test]
        fn decoding_garbage_never_panics(data in proptest::collection::vec(any::<u8>(), 0..300)) {
            let mut dec = [0u8; 64];
            let _ = decode(&data, &mut dec);
        }
    }
}
