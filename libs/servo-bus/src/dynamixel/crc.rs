//! CRC-16 of Dynamixel Protocol 2.0: polynomial 0x8005, initial value 0,
//! not reflected, no final XOR (the algorithm of the ROBOTIS lookup table).

/// The 256-entry lookup table, generated at compile time from the polynomial.
pub const CRC_TABLE: [u16; 256] = build_table();

const fn build_table() -> [u16; 256] {
    let mut table = [0u16; 256];
    let mut i = 0;
    while i < 256 {
        let mut crc = (i as u16) << 8;
        let mut bit = 0;
        while bit < 8 {
            crc = if crc & 0x8000 != 0 {
                (crc << 1) ^ 0x8005
            } else {
                crc << 1
            };
            bit += 1;
        }
        table[i] = crc;
        i += 1;
    }
    table
}

/// Continues a CRC over `bytes` starting from `crc`.
pub fn crc16_update(mut crc: u16, bytes: &[u8]) -> u16 {
    for &b in bytes {
        let idx = ((crc >> 8) as u8 ^ b) as usize;
        crc = (crc << 8) ^ CRC_TABLE[idx];
    }
    crc
}

/// CRC of a whole byte string (header through last parameter).
pub fn crc16(bytes: &[u8]) -> u16 {
    crc16_update(0, bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_matches_published_first_entries() {
        // First row of the ROBOTIS table.
        assert_eq!(
            &CRC_TABLE[..8],
            &[
                0x0000, 0x8005, 0x800F, 0x000A, 0x801B, 0x001E, 0x0014, 0x8011
            ]
        );
        assert_eq!(CRC_TABLE[255], 0x0202);
    }

    #[test]
    fn ping_to_id_1() {
        let body = [0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x03, 0x00, 0x01];
        assert_eq!(crc16(&body), 0x4E19);
    }

    #[test]
    fn incremental_equals_whole() {
        let data: Vec<u8> = (0u8..=200).collect();
        let (a, b) = data.split_at(77);
        assert_eq!(crc16_update(crc16(a), b), crc16(&data));
    }
}
