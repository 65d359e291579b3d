//! Fixed-decimal formatting of the numbers a run's CSV holds, byte for byte
//! what `format!("{x:.d$}")` writes, without its cost.
//!
//! Why: the standard library's exact mode (`{:.6}`) runs Grisu with a
//! fallback to bignum Dragon for every value, about 100 ns each; a run writes
//! seven or eight numbers per load-cell sample, so an import of a 500 MB
//! table spent most of its time there. Almost every value the recorder writes
//! is small (|x| · 10^d < 2^50) and not within an ulp of a rounding tie
//! after scaling, so one multiplication by the exact power of ten and one
//! rounding give the digits. What is not (ties, large magnitudes, more than
//! nine decimals, NaN, infinities) goes to `std::fmt`, so the output is
//! std's in every case, by construction where it matters and by the
//! property test below for the rest. The decimals (up to eight) are
//! written all at once from one word ([`eight_digits`]), not a pair at a
//! time.

use std::io::Write as _;

/// Exact powers of ten as f64 (every one up to 10^22 is exact).
const POW10_F: [f64; 10] = [1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9];

/// Two-digit pairs "00" … "99".
const PAIRS: &[u8; 200] = b"\
0001020304050607080910111213141516171819\
2021222324252627282930313233343536373839\
4041424344454647484950515253545556575859\
6061626364656667686970717273747576777879\
8081828384858687888990919293949596979899";

/// `n` split at its d-th decimal digit: (n / 10^d, n % 10^d), by constant
/// divisors (multiplications) for every d written.
#[inline(always)]
fn split(n: u64, d: usize) -> (u64, u64) {
    macro_rules! by {
        ($($k:literal => $p:literal),*) => {
            match d { $($k => (n / $p, n % $p),)* _ => (n, 0) }
        };
    }
    if d == 0 {
        return (n, 0);
    }
    by!(1 => 10, 2 => 100, 3 => 1_000, 4 => 10_000, 5 => 100_000, 6 => 1_000_000,
        7 => 10_000_000, 8 => 100_000_000, 9 => 1_000_000_000)
}

/// Write the decimal digits of `v` ending just before `b[end]` (zeros
/// before them are the buffer's own).
#[inline(always)]
fn digits_rev(b: &mut [u8; 32], mut end: usize, mut v: u64) {
    while v >= 100 {
        let r = (v % 100) as usize * 2;
        v /= 100;
        end -= 2;
        b[end] = PAIRS[r];
        b[end + 1] = PAIRS[r + 1];
    }
    if v >= 10 {
        let r = v as usize * 2;
        b[end - 2] = PAIRS[r];
        b[end - 1] = PAIRS[r + 1];
    } else {
        b[end - 1] = b'0' + v as u8;
    }
}

/// The eight decimal digits of `n` < 10^8, leading zeros included, as
/// ASCII bytes in a `u64` whose lowest byte is the first digit (so
/// `to_le_bytes` gives them in reading order).
///
/// Why: a digit pair at a time is a chain of dependent multiplications,
/// three for six decimals; here the eight digits are split in halves, the
/// halves in pairs and the pairs in digits, each step one multiplication
/// on all lanes of the word at once (4 × 4 digits in 32-bit lanes, 4 × 2
/// in 16-bit lanes, 8 × 1 in bytes): `(x · 5243) >> 19` is x / 100 for
/// every x < 10 000 and `(x · 103) >> 10` is x / 10 for every x < 100
/// (test `eight_digits_of_every_kind_of_number`).
#[inline(always)]
fn eight_digits(n: u32) -> u64 {
    debug_assert!(n < 100_000_000);
    let n = u64::from(n);
    let hi = n / 10_000;
    let x = hi | ((n - hi * 10_000) << 32);
    let hundreds = ((x * 5243) >> 19) & 0x0000_007F_0000_007F;
    let x = hundreds | ((x - hundreds * 100) << 16);
    let tens = ((x * 103) >> 10) & 0x000F_000F_000F_000F;
    let x = tens | ((x - tens * 10) << 8);
    x + 0x3030_3030_3030_3030
}

/// Append `x` to `out` with `d` decimals (ASCII), as `write!(out, "{x:.d$}")` does
/// (round half to even on the exact binary value; `-` on every negative
/// value, `-0.000` included).
#[inline]
pub(crate) fn push_fixed(out: &mut Vec<u8>, x: f64, d: usize) {
    if d < POW10_F.len() && x.is_finite() {
        let a = x.abs();
        // a · 10^d with one rounding: within half an ulp of the exact product.
        let y = a * POW10_F[d];
        if y < (1u64 << 50) as f64 {
            // floor(y) (y >= 0), by truncation: no libm call.
            // (Through i64, y < 2^50: one instruction each way on x86-64.)
            let whole = y as i64;
            let floor = whole as f64;
            // Exact: y and floor(y) share an exponent or floor(y) is 0.
            let frac = y - floor;
            let ulp = f64::from_bits(y.to_bits() + 1) - y;
            // The exact product rounds like y unless y is within an ulp of a
            // tie (…​.5): then leave it to std, which decides on exact digits.
            if (frac - 0.5).abs() > ulp {
                let n = whole as u64 + u64::from(frac > 0.5);
                // Written in place, right to left, into 32 bytes of `out`
                // (then cut to length): no variable-length copies, and no
                // bytes read back. n < 2^50 has at most 16 digits; with the
                // point, the sign and up to nine zeros it fits in 32.
                let (whole, frac) = split(n, d);
                let neg = usize::from(x.is_sign_negative());
                let int_digits = whole.checked_ilog10().map_or(1, |k| k as usize + 1);
                let len = neg + int_digits + if d > 0 { d + 1 } else { 0 };
                let at = out.len();
                out.extend_from_slice(&[b'0'; 32]);
                let o: &mut [u8; 32] = (&mut out[at..at + 32]).try_into().expect("32 bytes");
                let mut i = len;
                if d > 0 {
                    if d <= 8 {
                        // The last d of the eight digits, stored eight bytes
                        // wide at their place (the bytes after `len` are cut).
                        let w = eight_digits(frac as u32) >> (8 * (8 - d));
                        o[len - d..len - d + 8].copy_from_slice(&w.to_le_bytes());
                    } else {
                        digits_rev(o, i, frac);
                    }
                    i -= d + 1;
                    o[i] = b'.';
                }
                digits_rev(o, i, whole);
                if neg == 1 {
                    o[0] = b'-';
                }
                out.truncate(at + len);
                return;
            }
        }
    }
    let _ = write!(out, "{x:.d$}");
}

/// Append the decimal digits of `n`, as `write!(out, "{n}")` does. Below
/// 10^16 they are written in place, right to left, into 32 bytes of `out`
/// (then cut to length), as [`push_fixed`]'s are: no copy of a variable
/// length (a `memcpy` call) for every line's `seq`.
#[inline]
pub(crate) fn push_whole(out: &mut Vec<u8>, n: u64) {
    if n >= 10_000_000_000_000_000 {
        out.extend_from_slice(itoa::Buffer::new().format(n).as_bytes());
        return;
    }
    let len = n.checked_ilog10().map_or(1, |k| k as usize + 1);
    let at = out.len();
    out.extend_from_slice(&[b'0'; 32]);
    let o: &mut [u8; 32] = (&mut out[at..at + 32]).try_into().expect("32 bytes");
    digits_rev(o, len, n);
    out.truncate(at + len);
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn std_fmt(x: f64, d: usize) -> String {
        format!("{x:.d$}")
    }

    fn ours(x: f64, d: usize) -> String {
        let mut s = Vec::new();
        push_fixed(&mut s, x, d);
        String::from_utf8(s).expect("ASCII")
    }

    #[test]
    fn edge_values_match_std() {
        let xs = [
            0.0,
            -0.0,
            1e-9,
            -1e-9,
            0.5,
            1.5,
            2.5,
            -2.5,
            0.0000005,
            0.0000015,
            0.0000025,
            1.0000005,
            123.4567895,
            0.1 + 0.2,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
            5e-324,
            1e15,
            -1e15,
            9.007199254740993e15,
            1e300,
            f64::MAX,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for d in 0..12 {
            for &x in &xs {
                assert_eq!(ours(x, d), std_fmt(x, d), "x = {x:e}, d = {d}");
            }
        }
    }

    #[test]
    fn eight_digits_of_every_kind_of_number() {
        let check = |n: u32| assert_eq!(eight_digits(n).to_le_bytes(), *format!("{n:08}").as_bytes(), "{n}");
        // Every value of each lane's range (what the lane arithmetic must
        // get right for all), with the other lanes at their extremes.
        for k in 0..10_000u32 {
            for n in [k, k * 10_000, k * 10_000 + 9_999, 9_999 * 10_000 + k] {
                check(n);
            }
        }
        let mut rng = crate::rng::Rng::new(3);
        for _ in 0..200_000 {
            check((rng.uniform() * 1e8) as u32 % 100_000_000);
        }
        check(99_999_999);
    }

    #[test]
    fn whole_numbers_match_std() {
        let mut rng = crate::rng::Rng::new(11);
        let mut xs =
            vec![0, 9, 10, 99, 100, 999_999, u64::MAX, 9_999_999_999_999_999, 10_000_000_000_000_000];
        xs.extend((0..20).map(|k| 10u64.pow(k)));
        xs.extend((0..100_000).map(|k| (rng.uniform() * 10f64.powi(k % 17)) as u64));
        for n in xs {
            let mut s = b"x,".to_vec();
            push_whole(&mut s, n);
            assert_eq!(s, format!("x,{n}").into_bytes(), "{n}");
        }
    }

    #[test]
    fn ties_of_every_scale_match_std() {
        // k / 2^m · 10^-d lands on or next to a rounding tie.
        for d in 0..10 {
            for k in 0..2000u32 {
                let x = (f64::from(k) + 0.5) / POW10_F[d];
                for x in [x, f64::from_bits(x.to_bits() + 1), f64::from_bits(x.to_bits() - 1), -x] {
                    assert_eq!(ours(x, d), std_fmt(x, d), "x = {x:e}, d = {d}");
                }
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(20_000))]
        #[test]
        fn any_bits_match_std(bits in any::<u64>(), d in 0usize..11) {
            let x = f64::from_bits(bits);
            prop_assert_eq!(ours(x, d), std_fmt(x, d));
        }

        #[test]
        fn instrument_sized_values_match_std(x in -5000.0f64..5000.0, d in 0usize..10) {
            prop_assert_eq!(ours(x, d), std_fmt(x, d));
        }

        #[test]
        fn values_on_the_written_grid_match_std(n in -10_000_000_000i64..10_000_000_000, d in 0usize..10) {
            // What a resolution-limited instrument gives: integers of counts.
            let x = n as f64 / POW10_F[d];
            prop_assert_eq!(ours(x, d), std_fmt(x, d));
        }
    }
}
