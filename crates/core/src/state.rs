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

    /// The sign digit a printed digit stands for (`9`, `2` or `3`).
    pub fn parse(digit: u8) -> Option<SignDigit> {
        match digit {
            b'9' => Some(SignDigit::None),
            b'2' => Some(SignDigit::Red),
            b'3' => Some(SignDigit::Green),
            _ => None,
        }
    }

    /// The sign digit of its packed value (0, 1 or 2; anything else reads as nothing).
    pub fn from_packed(v: usize) -> SignDigit {
        match v {
            1 => SignDigit::Red,
            2 => SignDigit::Green,
            _ => SignDigit::None,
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
    let mut s = occupancy_digits(state as u8 & 63);
    s.push(SignDigit::from_packed(state >> 6).digit());
    s
}

/// The six occupancy digits `FL FF FR L F R` of occupancy bits (`FL` most significant).
pub fn occupancy_digits(occupancy: u8) -> String {
    (0..6)
        .map(|i| {
            if occupancy >> (5 - i) & 1 == 1 {
                '1'
            } else {
                '0'
            }
        })
        .collect()
}

/// Occupancy bits from six `0`/`1` digits.
pub fn parse_occupancy(digits: &[u8]) -> Option<u8> {
    if digits.len() != 6 {
        return None;
    }
    let mut occ = 0u8;
    for &d in digits {
        occ = occ << 1
            | match d {
                b'0' => 0,
                b'1' => 1,
                _ => return None,
            };
    }
    Some(occ)
}

/// Parse the seven-digit form: six `0`/`1` digits and a sign digit `9`, `2` or `3`.
pub fn parse(code: &str) -> Option<usize> {
    let b = code.as_bytes();
    if b.len() != 7 {
        return None;
    }
    Some(encode(parse_occupancy(&b[..6])?, SignDigit::parse(b[6])?))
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
