//! Where one flipped bit lies, from a CRC-32 alone. CRC-32 is affine over GF(2): for two
//! inputs of one length, the XOR of their CRCs (the syndrome) depends only on the bits
//! that differ, and a single bit `k` bits from the end gives `M^k(1)`, `M` one step of the
//! reflected shift register with a zero input bit. Stepping the register through the data
//! section's bits finds the one position whose flip explains a mismatch, if any (unique:
//! the polynomial's order is 2^32 - 1, more bits than any section searched). The integrity
//! walk uses it when every record with a check of its own passes it. See docs/design.md
//! section 6.

/// The reflected CRC-32 polynomial (IEEE 802.3), as `crc32fast` and MCAP use it.
const POLY: u32 = 0xEDB8_8320;

/// Largest data section searched, bits (256 MiB: about a second of shifts).
const MAX_BITS: u64 = 1 << 31;

/// A bit of the data section: byte offset from the file's start and bit (`1 << bit`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct FlippedBit {
    /// Byte offset in the file.
    pub byte: u64,
    /// Bit within the byte, 0 (least significant) to 7.
    pub bit: u8,
}

/// The bit of `[0, len)` whose flip alone turns CRC-32 `stored` into `computed`, or `None`
/// when no single bit does (more than one bit differs) or the section is longer than
/// [`MAX_BITS`].
pub(crate) fn single_flipped_bit(stored: u32, computed: u32, len: u64) -> Option<FlippedBit> {
    let syndrome = stored ^ computed;
    let bits = len.checked_mul(8).filter(|&b| b <= MAX_BITS)?;
    if syndrome == 0 {
        return None;
    }
    let mut v: u32 = 1;
    for k in 1..=bits {
        v = (v >> 1) ^ if v & 1 != 0 { POLY } else { 0 };
        if v == syndrome {
            let from_end = k.div_ceil(8);
            return Some(FlippedBit {
                byte: len - from_end,
                bit: (8 * from_end - k) as u8,
            });
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every bit of a short buffer, and a few of a long one, is found where it was
    /// flipped; two flipped bits are not taken for one.
    #[test]
    fn a_single_flip_is_found_where_it_is() {
        let data: Vec<u8> = (0..64u32).map(|i| (i * 37 % 251) as u8).collect();
        let stored = crc32fast::hash(&data);
        for byte in 0..data.len() {
            for bit in 0..8u8 {
                let mut d = data.clone();
                d[byte] ^= 1 << bit;
                let found = single_flipped_bit(stored, crc32fast::hash(&d), d.len() as u64);
                assert_eq!(
                    found,
                    Some(FlippedBit {
                        byte: byte as u64,
                        bit
                    })
                );
            }
        }
        let long: Vec<u8> = (0..200_000u32).map(|i| (i % 253) as u8).collect();
        let stored = crc32fast::hash(&long);
        for (byte, bit) in [(0usize, 0u8), (123_457, 6), (199_999, 7)] {
            let mut d = long.clone();
            d[byte] ^= 1 << bit;
            let found = single_flipped_bit(stored, crc32fast::hash(&d), d.len() as u64);
            assert_eq!(found.map(|f| (f.byte, f.bit)), Some((byte as u64, bit)));
        }
        let mut two = data.clone();
        two[3] ^= 1;
        two[40] ^= 4;
        let short = crc32fast::hash(&data);
        assert_eq!(single_flipped_bit(short, crc32fast::hash(&two), 64), None);
        assert_eq!(single_flipped_bit(5, 5, 64), None);
    }
}
