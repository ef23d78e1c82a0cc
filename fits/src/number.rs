//! Fast, correctly rounded parsing of the decimal numbers found in cohort files.
//!
//! Plain decimals (`-123.456789`, at most 18 digits, at most 22 after the point) are read as an
//! integer mantissa m < 2⁵³ divided by 10^k (k ≤ 22): both are exact in binary64 and IEEE
//! division rounds correctly, so the result equals the correctly rounded value (Clinger's fast
//! path). Anything else (exponents, long mantissas, `NaN`, `inf`) falls back to `str::parse`.

/// Exact powers of ten 10^0 … 10^22 in binary64.
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// Parses a cell as a number; surrounding spaces and tabs are ignored. `None` if it is not one.
pub fn parse_f64(cell: &[u8]) -> Option<f64> {
    fast_path(cell).or_else(|| {
        let cell = trim(cell);
        fast_path(cell).or_else(|| std::str::from_utf8(cell).ok()?.parse::<f64>().ok())
    })
}

/// A number as messages write it: plain decimals at ordinary magnitudes, scientific notation
/// below 1e-6 and from 1e15 (so that 1e308 is not written out in 309 digits).
pub fn show(v: f64) -> String {
    let a = v.abs();
    if a.is_finite() && a != 0.0 && !(1e-6..1e15).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// The cell without leading and trailing spaces and tabs.
pub fn trim(cell: &[u8]) -> &[u8] {
    let start = cell
        .iter()
        .position(|&c| c != b' ' && c != b'\t')
        .unwrap_or(cell.len());
    let end = cell
        .iter()
        .rposition(|&c| c != b' ' && c != b'\t')
        .map_or(start, |e| e + 1);
    &cell[start..end]
}

fn fast_path(s: &[u8]) -> Option<f64> {
    let (negative, s) = match s.first()? {
        b'-' => (true, &s[1..]),
        b'+' => (false, &s[1..]),
        _ => (false, s),
    };
    let digit = |c: u8| c.wrapping_sub(b'0');
    let mut mantissa: u64 = 0;
    let mut i = 0;
    while i < s.len() && digit(s[i]) < 10 {
        mantissa = mantissa
            .wrapping_mul(10)
            .wrapping_add(u64::from(digit(s[i])));
        i += 1;
    }
    let int_digits = i;
    let mut frac_digits = 0;
    if i < s.len() && s[i] == b'.' {
        i += 1;
        let start = i;
        while i < s.len() && digit(s[i]) < 10 {
            mantissa = mantissa
                .wrapping_mul(10)
                .wrapping_add(u64::from(digit(s[i])));
            i += 1;
        }
        frac_digits = i - start;
    }
    let count = int_digits + frac_digits;
    // 18 digits cannot overflow u64; m ≤ 2⁵³ and k ≤ 22 keep both operands exact.
    if i != s.len()
        || count == 0
        || count > 18
        || mantissa > (1u64 << 53)
        || frac_digits >= POW10.len()
    {
        return None;
    }
    let v = mantissa as f64 / POW10[frac_digits];
    Some(if negative { -v } else { v })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn plain_and_odd_numbers() {
        assert_eq!(parse_f64(b"170").map(f64::to_bits), Some(170f64.to_bits()));
        assert_eq!(
            parse_f64(b" -0.5 ").map(f64::to_bits),
            Some((-0.5f64).to_bits())
        );
        assert_eq!(parse_f64(b"1e3").map(f64::to_bits), Some(1000f64.to_bits()));
        assert_eq!(parse_f64(b".25").map(f64::to_bits), Some(0.25f64.to_bits()));
        assert!(parse_f64(b"NaN").is_some_and(f64::is_nan));
        assert!(parse_f64(b"abc").is_none());
        assert!(parse_f64(b"").is_none());
        assert!(parse_f64(b"1.2.3").is_none());
        assert!(parse_f64(b"-").is_none());
        assert_eq!(
            parse_f64(b"0.12345678901234567891").map(f64::to_bits),
            "0.12345678901234567891"
                .parse::<f64>()
                .ok()
                .map(f64::to_bits)
        );
    }

    #[test]
    fn messages_show_huge_and_tiny_numbers_briefly() {
        assert_eq!(show(170.5), "170.5");
        assert_eq!(show(-0.25), "-0.25");
        assert_eq!(show(0.0), "0");
        assert_eq!(show(1e308), "1e308");
        assert_eq!(show(-2.5e-300), "-2.5e-300");
        assert_eq!(show(f64::NAN), "NaN");
        assert_eq!(show(f64::INFINITY), "inf");
    }

    proptest! {
        #[test]
        fn equals_std_parse(m in 0u64..100_000_000_000, k in 0usize..12, neg in any::<bool>()) {
            let digits = m.to_string();
            let s = if k == 0 || k >= digits.len() {
                format!("{}{}", if neg { "-" } else { "" }, digits)
            } else {
                let (a, b) = digits.split_at(digits.len() - k);
                format!("{}{a}.{b}", if neg { "-" } else { "" })
            };
            let want: f64 = s.parse().unwrap();
            prop_assert_eq!(parse_f64(s.as_bytes()).map(f64::to_bits), Some(want.to_bits()));
        }
    }
}
