//! The agent's state (SPEC §4): six occupancy digits and one sign digit, packed
//! into a small integer for the learner and printed as the paper prints it.

use glance_world::SignValue;

/// Number of distinct states: 2⁶ occupancy patterns × 3 sign digits.
pub const N_STATES: usize = 64 * 3;

/// The sign digit: `9` nothing readable attended, `2` red, `3` green.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SignDigit {
    None = 0,
    Red = 1,
    Green = 2,
}

impl SignDigit {
    /// The digit as the paper prints it.
    pub fn digit(self) -> char {
        match self {
            SignDigit::None => '9',
            SignDigit::Red => '2',
            SignDigit::Green => '3',
        }
    }

    /// The digit of a sign value, or `None` when no sign was read.
    pub fn of(value: Option<SignValue>) -> SignDigit {
        match value {
            None => SignDigit::None,
            Some(SignValue::Red) => SignDigit::Red,
            Some(SignValue::Green) => SignDigit::Green,
        }
    }
}

/// Pack occupancy bits (`FL` most significant) and a sign digit into a state index.
#[inline]
pub fn encode(occupancy: u8, sign: SignDigit) -> usize {
    occupancy as usize | (sign as usize) << 6
}

/// The seven-digit form, e.g. `1010002`.
pub fn format(state: usize) -> String {
    let occ = state & 63;
    let mut s: String = (0..6)
        .map(|i| if occ >> (5 - i) & 1 == 1 { '1' } else { '0' })
        .collect();
    s.push(match state >> 6 {
        1 => '2',
        2 => '3',
        _ => '9',
    });
    s
}

/// Parse the seven-digit form: six `0`/`1` digits and a sign digit `9`, `2` or `3`.
pub fn parse(code: &str) -> Option<usize> {
    let b = code.as_bytes();
    if b.len() != 7 {
        return None;
    }
    let mut occ = 0u8;
    for &d in &b[..6] {
        occ = occ << 1
            | match d {
                b'0' => 0,
                b'1' => 1,
                _ => return None,
            };
    }
    let sign = match b[6] {
        b'9' => SignDigit::None,
        b'2' => SignDigit::Red,
        b'3' => SignDigit::Green,
        _ => return None,
    };
    Some(encode(occ, sign))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seven_digits_round_trip() {
        for s in 0..N_STATES {
            assert_eq!(parse(&format(s)), Some(s));
        }
        assert_eq!(format(encode(0b101000, SignDigit::Red)), "1010002");
        assert_eq!(parse("0001019"), Some(encode(0b000101, SignDigit::None)));
        assert_eq!(parse("1010004"), None);
        assert_eq!(parse("101000"), None);
    }
}
