//! CRC-8 SAE J1850 (AUTOSAR `Crc_CalculateCRC8`): polynomial 0x1D, initial value 0xFF, final
//! XOR 0xFF, no reflection; check value 0x4B for the ASCII bytes `"123456789"`.
//!
//! Our frames carry it in their last byte, computed over all payload bytes before it
//! (see the `CM_` comments of `dbc/amb-hil*.dbc`).

/// Table of the 0x1D polynomial, built at compile time.
const TABLE: [u8; 256] = {
    let mut t = [0u8; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u8;
        let mut k = 0;
        while k < 8 {
            c = if c & 0x80 != 0 {
                (c << 1) ^ 0x1D
            } else {
                c << 1
            };
            k += 1;
        }
        t[i] = c;
        i += 1;
    }
    t
};

/// CRC-8 SAE J1850 of `data`.
pub fn crc8_j1850(data: &[u8]) -> u8 {
    let mut crc = 0xFFu8;
    for &b in data {
        crc = TABLE[usize::from(crc ^ b)];
    }
    crc ^ 0xFF
}

/// Writes the CRC of `frame[..len-1]` into `frame[len-1]`; no-op for an empty frame.
pub fn seal(frame: &mut [u8]) {
    if let Some((last, body)) = frame.split_last_mut() {
        *last = crc8_j1850(body);
    }
}

/// Whether the last byte of `frame` is the CRC of the bytes before it (false when empty).
pub fn verify(frame: &[u8]) -> bool {
    frame
        .split_last()
        .is_some_and(|(last, body)| *last == crc8_j1850(body))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// AUTOSAR SWS CRC Library, CRC8 (SAE J1850) check values.
    #[test]
    fn autosar_check_values() {
        assert_eq!(crc8_j1850(b"123456789"), 0x4B);
        assert_eq!(crc8_j1850(&[0x00, 0x00, 0x00, 0x00]), 0x59);
        assert_eq!(crc8_j1850(&[0xF2, 0x01, 0x83]), 0x37);
        assert_eq!(crc8_j1850(&[0x0F, 0xAA, 0x00, 0x55]), 0x79);
        assert_eq!(crc8_j1850(&[0xFF, 0xFF, 0xFF, 0xFF]), 0x74);
    }

    #[test]
    fn seal_then_verify() {
        let mut f = [1u8, 2, 3, 4, 5, 6, 7, 0];
        seal(&mut f);
        assert!(verify(&f));
        f[3] ^= 0x10;
        assert!(!verify(&f));
        assert!(!verify(&[]));
    }
}
