//! Numbers as text, the hot paths of the replay: the parse of one cell's number and the
//! shortest round-trip text of an output value.
//!
//! * [`parse_finite`] reads a number with `fast-float2` (exact: correctly rounded, as the
//!   standard library's `str::parse::<f64>`, at about half its cost) and gives `None` for
//!   anything it does not read to a finite double; the caller then asks the standard
//!   library, which decides every message. So what is accepted, and every value, is what
//!   `str::parse` gives: `fast-float2` only ever answers first when it reads a finite
//!   number, and the tests check that it then reads what `str::parse` reads, bit for bit,
//!   over random bit patterns, every kind of spelling and random bytes.
//! * [`push_shortest`] writes a finite double with `zmij` in the bytes `ryu` writes (`1.0`,
//!   `-2.5e-7`, `1e16`): the shortest digits that read back to the same double, in fixed
//!   notation for `1e-5 <= |v| < 1e16`, else `d.ddde-N` / `d.dddeN`. `zmij` writes the
//!   same digits in the same places and spells a positive exponent `e+N`; the `+` is dropped
//!   (it occurs only for `|v| >= 1e16`). The tests check the bytes against `ryu`'s.

/// The value of the number `bytes` (no surrounding blanks) when `fast-float2` reads it as a
/// whole to a finite double, else `None` (the caller falls back to `str::parse`).
#[inline]
pub(crate) fn parse_finite(bytes: &[u8]) -> Option<f64> {
    match fast_float2::parse::<f64, _>(bytes) {
        Ok(v) if v.is_finite() => Some(v),
        _ => None,
    }
}

/// Smallest magnitude written in exponent form with a positive exponent (`1e16`).
const POSITIVE_EXPONENT: f64 = 1e16;

/// Appends the shortest round-trip text of `v` to `line`, as `ryu` writes it, through the
/// reused `buffer` (`NaN`, `inf`, `-inf` as `ryu` spells them, should one occur).
#[inline]
pub(crate) fn push_shortest(line: &mut Vec<u8>, buffer: &mut zmij::Buffer, v: f64) {
    if v == 0.0 {
        // A CUSUM statistic at rest, most rows: as ryu spells the two zeros.
        let zero: &[u8] = if v.is_sign_negative() {
            b"-0.0"
        } else {
            b"0.0"
        };
        line.extend_from_slice(zero);
        return;
    }
    let text = buffer.format(v).as_bytes();
    // Below 1e16 no shortest text reaches 1e16 (1e16 is a double): fixed or `e-N`.
    if v.abs() < POSITIVE_EXPONENT {
        line.extend_from_slice(text);
        return;
    }
    match text.iter().position(|&b| b == b'+') {
        Some(plus) => {
            line.extend_from_slice(&text[..plus]);
            line.extend_from_slice(&text[plus + 1..]);
        }
        None => line.extend_from_slice(text),
    }
}

/// The shortest round-trip text of `v`, as `ryu` writes it (for messages).
pub(crate) fn shortest(v: f64) -> String {
    let mut line = Vec::with_capacity(32);
    push_shortest(&mut line, &mut zmij::Buffer::new(), v);
    String::from_utf8_lossy(&line).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The reference: `ryu`'s text of `v`.
    fn ryu_text(v: f64) -> String {
        ryu::Buffer::new().format_finite(v).to_owned()
    }

    fn ours(v: f64) -> String {
        let mut line = b"x,".to_vec();
        push_shortest(&mut line, &mut zmij::Buffer::new(), v);
        String::from_utf8(line[2..].to_vec()).unwrap()
    }

    /// What the standard library reads from `bytes`, as the parse of a cell asks it.
    fn std_parse(bytes: &[u8]) -> Option<f64> {
        std::str::from_utf8(bytes).ok()?.parse::<f64>().ok()
    }

    /// `parse_finite` answers only where `str::parse` reads a finite double, and then with
    /// its bits.
    fn check_parse(bytes: &[u8]) {
        if let Some(v) = parse_finite(bytes) {
            let want = std_parse(bytes);
            assert!(
                want.is_some_and(|w| w.to_bits() == v.to_bits()),
                "{:?}: fast-float2 {v:e} ({:#x}), str::parse {want:?}",
                String::from_utf8_lossy(bytes),
                v.to_bits()
            );
        }
    }

    /// A double of the bit pattern `bits` mapped onto the finite ones.
    fn finite(bits: u64) -> f64 {
        let v = f64::from_bits(bits);
        if v.is_finite() {
            v
        } else {
            f64::from_bits(bits & !(1 << 62))
        }
    }

    /// Edge values: zeros, subnormals, the extremes, powers of ten and of two, the
    /// boundaries of fixed notation, and their neighbours.
    fn edges() -> Vec<f64> {
        let mut out = vec![
            0.0,
            -0.0,
            f64::MIN_POSITIVE,
            f64::MIN_POSITIVE / 2.0,
            f64::from_bits(1),
            f64::from_bits(0x000f_ffff_ffff_ffff),
            f64::MAX,
            f64::EPSILON,
            0.1,
            1.0 / 3.0,
            2.0f64.powi(53),
            2.0f64.powi(53) + 2.0,
            9007199254740993.0,
            123456789012345680.0,
        ];
        for e in -325..=308 {
            let p: f64 = format!("1e{e}").parse().unwrap();
            out.extend([p, 5.0 * p, 9.999999999999999 * p]);
        }
        for e in -1074..=1023 {
            out.push(2.0f64.powi(e));
        }
        let mut with_neighbours = Vec::new();
        for v in out {
            let b = v.to_bits();
            for w in [b.saturating_sub(1), b, b.saturating_add(1)] {
                let w = finite(w);
                with_neighbours.extend([w, -w]);
            }
        }
        with_neighbours
    }

    #[test]
    fn the_text_is_ryus_on_edge_values_and_reads_back() {
        for v in edges() {
            let text = ours(v);
            assert_eq!(text, ryu_text(v), "{v:e} ({:#x})", v.to_bits());
            assert_eq!(
                text.parse::<f64>().unwrap().to_bits(),
                v.to_bits(),
                "{text}"
            );
            assert_eq!(shortest(v), text);
        }
        for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert_eq!(ours(v), ryu::Buffer::new().format(v), "{v}");
        }
        assert_eq!(ours(1e16), "1e16");
        assert_eq!(ours(-1.5e300), "-1.5e300");
        assert_eq!(ours(9999999999999998.0), "9999999999999998.0");
        assert_eq!(ours(1e-5), "0.00001");
        assert_eq!(ours(-2.5e-7), "-2.5e-7");
        assert_eq!(ours(-0.0), "-0.0");
    }

    #[test]
    fn the_parse_agrees_with_str_parse_on_edge_values_spelled_every_way() {
        for v in edges() {
            for text in [
                ryu_text(v),
                format!("{v}"),
                format!("{v:e}"),
                format!("{v:E}"),
                format!("{v:.30e}"),
                format!("{v:.3e}"),
                format!("{v:+.40}"),
                format!("{v:.0}"),
                format!("{v:0>30}"),
            ] {
                check_parse(text.as_bytes());
                if let Some(read) = parse_finite(text.as_bytes()) {
                    // Every exact spelling is read by the fast path itself.
                    if text == ryu_text(v) {
                        assert_eq!(read.to_bits(), v.to_bits(), "{text}");
                    }
                }
            }
            assert_eq!(
                parse_finite(ryu_text(v).as_bytes()).map(f64::to_bits),
                Some(v.to_bits())
            );
        }
    }

    #[test]
    fn what_the_fast_path_refuses_is_left_to_str_parse() {
        for text in [
            "",
            " 1",
            "1 ",
            "+",
            "-",
            ".",
            "e5",
            "1e",
            "1e+",
            "1e-",
            "1.2.3",
            "1,5",
            "0x10",
            "1_000",
            "--1",
            "+-1",
            "1e5.5",
            "nan",
            "NaN",
            "-nan",
            "inf",
            "-inf",
            "+Infinity",
            "infinity",
            "infinit",
            "1e400",
            "-1e400",
            "1e999999999999",
            "١",
            "1\u{0}",
            "1d5",
            "1f",
            "∞",
        ] {
            check_parse(text.as_bytes());
            let fast = parse_finite(text.as_bytes());
            assert!(
                fast.is_none() || std_parse(text.as_bytes()).is_some_and(f64::is_finite),
                "{text:?}"
            );
        }
        for text in ["nan", "inf", "-Infinity", "1e400", "", "x", "1e", "."] {
            assert_eq!(parse_finite(text.as_bytes()), None, "{text:?}");
        }
        // Denormal, underflowing and very long numbers are read exactly.
        let long = format!("0.{}1e-300", "0".repeat(800));
        for text in [
            "4.9e-324", "2.4e-324", "2.5e-324", "1e-400", "-0", "0e999", &long,
        ] {
            check_parse(text.as_bytes());
            assert!(parse_finite(text.as_bytes()).is_some(), "{text:?}");
        }
        // The sensor files' own numbers are read by the fast path.
        for text in [
            "0.1257302210933933",
            "-0.535669373161111",
            "0.00010490011715303971",
            "3.9999999999999996e-08",
            "2e-08",
            "-0.0",
            "1e22",
            "7.",
            "1.2340000000000002",
            "9999999999999999999e8",
            "1.7976931348623157e-11",
        ] {
            assert!(parse_finite(text.as_bytes()).is_some(), "{text:?}");
        }
        let many_digits = format!("{}.{}e-400", "9".repeat(500), "3".repeat(500));
        // 10^500 scaled back by e-400: a finite 1e100.
        check_parse(many_digits.as_bytes());
        assert!(parse_finite(many_digits.as_bytes()).is_some());
    }

    #[test]
    fn wide_mantissas_at_every_short_exponent_read_as_str_parse_reads() {
        // m beyond 2^53 (and small ones) at every exponent q of the short numbers, and the
        // ties: an odd 54-bit integer is half-way between two doubles.
        let mut state = 0x5EED_u64;
        let mut next = || {
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        };
        let mut read = 0;
        for q in -31i64..=28 {
            for k in 0..4000u64 {
                let m = match k % 4 {
                    0 => next() % 10_000_000_000_000_000_000,
                    1 => (1 << 53) + next() % (1 << 20),
                    2 => ((1u64 << 53) | 1) << (next() % 10),
                    _ => next() % 100_000,
                };
                let text = format!("{m}e{q}");
                check_parse(text.as_bytes());
                read += usize::from(parse_finite(text.as_bytes()).is_some());
            }
        }
        assert_eq!(read, 60 * 4000, "every one is a finite number");
    }

    /// Texts built from the pieces of numbers and of what is not one.
    fn spelling() -> impl Strategy<Value = String> {
        proptest::collection::vec(
            proptest::sample::select(vec![
                "0",
                "1",
                "5",
                "9",
                "00",
                "123",
                "4503599627370497",
                ".",
                "e",
                "E",
                "+",
                "-",
                "e-",
                "e+",
                "inf",
                "INF",
                "inity",
                "nan",
                "NaN",
                " ",
                "_",
                "x",
                "d",
                "308",
                "324",
                "1e22",
                "17976931348623157",
                "2225073858507201",
            ]),
            0..12,
        )
        .prop_map(|pieces| pieces.concat())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(20_000))]

        #[test]
        fn the_text_is_ryus_for_random_bit_patterns(bits in any::<u64>()) {
            let v = finite(bits);
            let text = ours(v);
            prop_assert_eq!(&text, &ryu_text(v));
            prop_assert_eq!(parse_finite(text.as_bytes()).map(f64::to_bits), Some(v.to_bits()));
        }

        #[test]
        fn the_parse_agrees_with_str_parse_on_random_numbers(
            bits in any::<u64>(), digits in 1usize..40, exp in -400i32..400
        ) {
            let v = finite(bits);
            for text in [
                format!("{v:.digits$e}"),
                format!("{:.digits$}e{exp}", v.abs().fract()),
                format!("-{}e{exp}", bits % 1_000_000_000_000_000_000),
            ] {
                check_parse(text.as_bytes());
            }
        }

        #[test]
        fn short_numbers_take_the_fast_path_and_read_as_str_parse_reads(
            m in 0u64..=(1 << 53), q in -22i32..=22, point in 0usize..20, zeros in 0usize..4,
            sign in proptest::sample::select(vec!["", "-", "+"]),
            e in proptest::sample::select(vec!["e", "E", "e+", "e-0"]),
        ) {
            let digits = format!("{}{m}", "0".repeat(zeros));
            let split = point.min(digits.len());
            let with_point = format!("{}.{}", &digits[..split], &digits[split..]);
            let shift = i32::try_from(digits.len() - split).unwrap();
            let (exp, exp_text) = match e {
                "e-0" => (-q.abs(), format!("e-0{}", q.abs())),
                "e+" if q >= 0 => (q, format!("e+{q}")),
                _ => (q, format!("{}{q}", &e[..1])),
            };
            let effective = exp - shift;
            for text in [format!("{sign}{digits}{exp_text}"), format!("{sign}{with_point}{exp_text}")] {
                check_parse(text.as_bytes());
                let fits = if text.contains('.') { effective } else { exp };
                if (-22..=22).contains(&fits) {
                    prop_assert!(parse_finite(text.as_bytes()).is_some(), "{}", text);
                }
            }
        }

        #[test]
        fn the_parse_agrees_with_str_parse_on_spellings(text in spelling()) {
            check_parse(text.as_bytes());
        }

        #[test]
        fn the_parse_agrees_with_str_parse_on_random_bytes(
            bytes in proptest::collection::vec(
                prop_oneof![
                    4 => proptest::sample::select(b"0123456789.eE+-".to_vec()),
                    1 => any::<u8>(),
                ],
                0..30,
            )
        ) {
            check_parse(&bytes);
        }
    }
}
