//! Two-sided Page CUSUM: hand-computed sequences, alarm/onset/reset rules, calibration,
//! property tests and the in-control average run length.
// Helpers outside #[test] functions unwrap too (clippy.toml only exempts test functions).
#![allow(clippy::unwrap_used)]

mod common;

use common::Rng;
use fdcontrol_core::{
    AfterAlarm, Alarm, Calibration, CoreError, Cusum, CusumChannel, Direction, calibrate,
};
use proptest::prelude::*;

fn run_all(c: &mut Cusum, r: &[f64]) -> (Vec<f64>, Vec<f64>, Vec<Alarm>) {
    let n = r.len() / c.nr();
    let (mut gp, mut gn, mut alarms) = (vec![0.0; r.len()], vec![0.0; r.len()], Vec::new());
    assert_eq!(c.run(0, r, &mut gp, &mut gn, &mut alarms).unwrap(), n);
    (gp, gn, alarms)
}

fn assert_close(got: &[f64], want: &[f64]) {
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(want) {
        assert!((g - w).abs() < 1e-12, "{got:?} vs {want:?}");
    }
}

#[test]
fn hand_computed_sequence_with_reset() {
    // k = 0.5, h = 4 on a standardised residual.
    let mut c = Cusum::new(vec![CusumChannel::new(0.5, 4.0)], AfterAlarm::Reset).unwrap();
    let r = [-1.0, 1.0, 2.0, 3.0, 1.0, -6.0, 0.0];
    let (gp, gn, alarms) = run_all(&mut c, &r);
    // g+: 0, 0.5, 2.0, 4.5 (alarm, reset), 0.5, 0, 0.
    assert_close(&gp, &[0.0, 0.5, 2.0, 4.5, 0.5, 0.0, 0.0]);
    // g-: 0.5, 0, 0, 0, 0, 5.5 (alarm, reset), 0 (from the reset value 0: 0 - 0 - 0.5).
    assert_close(&gn, &[0.5, 0.0, 0.0, 0.0, 0.0, 5.5, 0.0]);
    assert_eq!(
        alarms,
        vec![
            Alarm {
                sample: 3,
                channel: 0,
                direction: Direction::Up,
                onset: Some(0),
                statistic: 4.5
            },
            Alarm {
                sample: 5,
                channel: 0,
                direction: Direction::Down,
                onset: Some(4),
                statistic: 5.5
            },
        ]
    );
}

#[test]
fn reset_restarts_only_the_alarming_direction_and_onset_follows_the_reset() {
    let mut c = Cusum::new(vec![CusumChannel::new(0.5, 4.0)], AfterAlarm::Reset).unwrap();
    // Sustained upward shift of 2.5: g+ grows by 2 per sample from the first sample on.
    let r = [2.5; 6];
    let (gp, gn, alarms) = run_all(&mut c, &r);
    // 2, 4, 6 (alarm at 2, reset), 2, 4, 6 (alarm at 5).
    assert_close(&gp, &[2.0, 4.0, 6.0, 2.0, 4.0, 6.0]);
    assert_close(&gn, &[0.0; 6]);
    let summary: Vec<_> = alarms.iter().map(|a| (a.sample, a.onset)).collect();
    // No zero before the first alarm: onset None. After a reset to 0 at sample 2 the
    // statistic counts as zero there, so the second alarm dates its onset to sample 2.
    assert_eq!(summary, vec![(2, None), (5, Some(2))]);
    // Exactly 4 does not exceed h = 4.
    assert!(alarms.iter().all(|a| a.direction == Direction::Up));
}

#[test]
fn without_reset_one_alarm_per_upward_crossing() {
    let mut c = Cusum::new(vec![CusumChannel::new(0.5, 4.0)], AfterAlarm::Continue).unwrap();
    let r = [-1.0, 5.0, 1.0, 1.0, -3.0, 5.0, -20.0];
    let (gp, gn, alarms) = run_all(&mut c, &r);
    // g+: 0, 4.5 (alarm), 5.0, 5.5, 2.0 (back below), 6.5 (alarm), 0.
    assert_close(&gp, &[0.0, 4.5, 5.0, 5.5, 2.0, 6.5, 0.0]);
    // g-: 0.5, 0, 0, 0, 2.5, 0, 19.5 (alarm).
    assert_close(&gn, &[0.5, 0.0, 0.0, 0.0, 2.5, 0.0, 19.5]);
    let summary: Vec<_> = alarms
        .iter()
        .map(|a| (a.sample, a.direction, a.onset))
        .collect();
    assert_eq!(
        summary,
        vec![
            (1, Direction::Up, Some(0)),
            (5, Direction::Up, Some(0)),
            (6, Direction::Down, Some(5)),
        ]
    );
    assert_close(c.g_pos(), &[0.0]);
    assert_close(c.g_neg(), &[19.5]);
}

#[test]
fn standardisation_head_start_and_per_channel_settings() {
    let channels = vec![
        // Residual with mean 1 and standard deviation 2, head start h/2.
        CusumChannel::new(0.5, 4.0)
            .with_calibration(Calibration {
                mu0: 1.0,
                sigma: 2.0,
            })
            .with_head_start(2.0),
        CusumChannel::new(0.0, 1.0),
    ];
    let mut c = Cusum::new(channels, AfterAlarm::Reset).unwrap();
    assert_eq!(c.g_pos(), &[2.0, 0.0]);
    assert_eq!(c.g_neg(), &[2.0, 0.0]);
    let mut alarms = Vec::new();
    // Channel 0: s = (6.2 - 1) / 2 = 2.6, g+ = 2 + 2.6 - 0.5 = 4.1 > 4: alarm at once.
    // Channel 1: s = 0.6, g+ = 0.6.
    assert_eq!(c.update(10, &[6.2, 0.6], &mut alarms).unwrap(), 1);
    assert_eq!(alarms[0].sample, 10);
    assert_eq!(alarms[0].onset, None);
    assert!((alarms[0].statistic - 4.1).abs() < 1e-12);
    assert_close(c.g_pos(), &[4.1, 0.6]);
    assert_close(c.g_neg(), &[0.0, 0.0]);
    // Channel 0 restarts from the head start 2: s = 0, g+ = 1.5. Channel 1: 0.6 + 0.6 > 1.
    assert_eq!(c.update(11, &[1.0, 0.6], &mut alarms).unwrap(), 1);
    assert_close(c.g_pos(), &[1.5, 1.2]);
    assert_eq!((alarms[1].channel, alarms[1].onset), (1, None));
    // A non-zero head start leaves no zero behind at the reset: onset None until a zero.
    c.reset();
    assert_eq!(c.g_pos(), &[2.0, 0.0]);
}

#[test]
fn run_equals_repeated_updates_and_reports_the_failing_sample() {
    let mut rng = Rng::new(31);
    let channels = vec![
        CusumChannel::new(0.25, 3.0),
        CusumChannel::new(0.5, 5.0).with_head_start(2.5),
    ];
    let n = 2000;
    let r: Vec<f64> = (0..2 * n).map(|_| rng.gaussian() + 0.3).collect();
    let mut a = Cusum::new(channels.clone(), AfterAlarm::Reset).unwrap();
    let mut b = a.clone();
    let (mut gp, mut gn, mut alarms_a) = (vec![0.0; 2 * n], vec![0.0; 2 * n], Vec::new());
    a.run(100, &r, &mut gp, &mut gn, &mut alarms_a).unwrap();
    let mut alarms_b = Vec::new();
    for k in 0..n {
        b.update(100 + k, &r[2 * k..2 * k + 2], &mut alarms_b)
            .unwrap();
        assert_eq!(&gp[2 * k..2 * k + 2], b.g_pos());
        assert_eq!(&gn[2 * k..2 * k + 2], b.g_neg());
    }
    assert_eq!(alarms_a, alarms_b);
    assert!(!alarms_a.is_empty());

    // A NaN at sample 7 of a fresh run: rows 0..7 written, the error names sample 107.
    let mut c = Cusum::new(channels, AfterAlarm::Reset).unwrap();
    let mut bad = r[..20].to_vec();
    bad[15] = f64::NAN;
    let (mut gp, mut gn) = (vec![-1.0; 20], vec![-1.0; 20]);
    let err = c
        .run(100, &bad, &mut gp, &mut gn, &mut Vec::new())
        .unwrap_err();
    assert!(matches!(
        err,
        CoreError::NonFinite { ref name, row: 107, col: 1, .. } if name == "r"
    ));
    assert!(gp[..14].iter().all(|&v| v >= 0.0));
    assert!(gp[14..].iter().all(|&v| v == -1.0));
}

#[test]
fn calibration_estimates_mean_and_sample_deviation() {
    // Two channels: [1, 2, 3, 4] and [10, 10, 10, 14].
    let r = [1.0, 10.0, 2.0, 10.0, 3.0, 10.0, 4.0, 14.0];
    let cal = calibrate(&r, 2).unwrap();
    assert!((cal[0].mu0 - 2.5).abs() < 1e-15);
    assert!((cal[0].sigma - (5.0f64 / 3.0).sqrt()).abs() < 1e-15);
    assert!((cal[1].mu0 - 11.0).abs() < 1e-15);
    assert!((cal[1].sigma - 2.0).abs() < 1e-15);

    // Calibrated on Gaussian noise, the standardised residual has mean 0 and deviation 1.
    let mut rng = Rng::new(32);
    let noise: Vec<f64> = (0..20000).map(|_| 3.0 + 0.5 * rng.gaussian()).collect();
    let cal = calibrate(&noise, 1).unwrap();
    assert!((cal[0].mu0 - 3.0).abs() < 0.02 && (cal[0].sigma - 0.5).abs() < 0.02);

    assert!(matches!(
        calibrate(&[1.0, 2.0], 2),
        Err(CoreError::Length { .. })
    ));
    assert!(matches!(
        calibrate(&[1.0, 2.0, 3.0], 2),
        Err(CoreError::Length { .. })
    ));
    assert!(matches!(
        calibrate(&[1.0], 0),
        Err(CoreError::Length { .. })
    ));
    assert!(matches!(
        calibrate(&[1.0, 5.0, 2.0, 5.0], 2),
        Err(CoreError::Parameter { ref name, .. }) if name == "sigma[1]"
    ));
    assert!(matches!(
        calibrate(&[1.0, 5.0, f64::INFINITY, 5.0], 2),
        Err(CoreError::NonFinite { row: 1, col: 0, .. })
    ));
    assert!(matches!(
        calibrate(&[1e308, -1e308, -1e308, 1e308], 1),
        Err(CoreError::Parameter { ref name, .. }) if name == "sigma[0]"
    ));
}

#[test]
fn parameters_are_validated_by_name() {
    let ok = CusumChannel::new(0.5, 4.0);
    let cases = [
        (CusumChannel { k: -0.1, ..ok }, "k[1]"),
        (CusumChannel { k: f64::NAN, ..ok }, "k[1]"),
        (CusumChannel { h: 0.0, ..ok }, "h[1]"),
        (
            CusumChannel {
                h: f64::INFINITY,
                ..ok
            },
            "h[1]",
        ),
        (
            CusumChannel {
                mu0: f64::NAN,
                ..ok
            },
            "mu0[1]",
        ),
        (CusumChannel { sigma: 0.0, ..ok }, "sigma[1]"),
        (CusumChannel { sigma: -1.0, ..ok }, "sigma[1]"),
        (ok.with_head_start(4.0), "head_start[1]"),
        (ok.with_head_start(-1.0), "head_start[1]"),
    ];
    for (bad, name) in cases {
        let err = Cusum::new(vec![ok, bad], AfterAlarm::Reset).unwrap_err();
        assert!(
            matches!(err, CoreError::Parameter { name: ref n, .. } if n == name),
            "{err}"
        );
    }
    assert!(Cusum::new(vec![], AfterAlarm::Reset).is_err());
}

#[test]
fn residual_and_statistic_slices_are_validated() {
    let ok = CusumChannel::new(0.5, 4.0);
    let mut c = Cusum::new(vec![ok, ok], AfterAlarm::Continue).unwrap();
    let mut alarms = Vec::new();
    assert!(matches!(
        c.update(0, &[1.0], &mut alarms),
        Err(CoreError::Length { .. })
    ));
    assert!(matches!(
        c.update(3, &[1.0, f64::NEG_INFINITY], &mut alarms),
        Err(CoreError::NonFinite { row: 3, col: 1, .. })
    ));
    // Finite residuals whose standardised value overflows are rejected too.
    let mut tiny = Cusum::new(
        vec![ok.with_calibration(Calibration {
            mu0: 0.0,
            sigma: 1e-300,
        })],
        AfterAlarm::Reset,
    )
    .unwrap();
    assert!(matches!(
        tiny.update(0, &[1e300], &mut alarms),
        Err(CoreError::NonFinite { .. })
    ));
    assert_eq!(c.g_pos(), &[0.0, 0.0]);
    let (mut gp, mut gn) = (vec![0.0; 4], vec![0.0; 3]);
    assert!(matches!(
        c.run(0, &[0.0; 4], &mut gp, &mut gn, &mut alarms),
        Err(CoreError::Length { ref name, .. }) if name == "g_neg"
    ));
    assert!(matches!(
        c.run(usize::MAX, &[0.0; 4], &mut gp, &mut [0.0; 4], &mut alarms),
        Err(CoreError::Parameter { .. })
    ));
    assert!(alarms.is_empty());
}

/// Average run length to the first alarm (either direction) of the two-sided CUSUM on
/// in-control unit Gaussian noise, over `runs` independent runs.
fn average_run_length(k: f64, h: f64, runs: usize, seed: u64) -> f64 {
    let mut rng = Rng::new(seed);
    let mut c = Cusum::new(vec![CusumChannel::new(k, h)], AfterAlarm::Reset).unwrap();
    let mut alarms = Vec::new();
    let mut total = 0usize;
    for _ in 0..runs {
        c.reset();
        let mut t = 0;
        loop {
            if c.update(t, &[rng.gaussian()], &mut alarms).unwrap() > 0 {
                break;
            }
            t += 1;
        }
        total += t + 1;
    }
    total as f64 / runs as f64
}

#[test]
fn in_control_average_run_length_matches_the_published_value() {
    // Two-sided tabular CUSUM, k = 0.5, h = 4: ARL0 ~ 168 (Montgomery, Introduction to
    // Statistical Quality Control, Table 9.3). 4000 runs give a standard error of ~1.6%.
    let arl = average_run_length(0.5, 4.0, 4000, 2026);
    eprintln!("Monte Carlo ARL0 (k = 0.5, h = 4, 4000 runs): {arl:.1}");
    assert!((arl - 168.0).abs() < 0.1 * 168.0, "ARL0 = {arl}");
}

proptest! {
    #![proptest_config(ProptestConfig {
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn statistics_stay_non_negative_and_alarms_fire_exactly_on_exceedance(
        r in prop::collection::vec(-6.0f64..6.0, 1..300),
        k in 0.0f64..2.0,
        h in 0.1f64..8.0,
        start_frac in 0.0f64..1.0,
        reset in any::<bool>(),
    ) {
        let start = start_frac * h * 0.99;
        let after = if reset { AfterAlarm::Reset } else { AfterAlarm::Continue };
        let ch = CusumChannel::new(k, h).with_head_start(start);
        let mut c = Cusum::new(vec![ch], after).unwrap();
        let (mut prev_pos, mut prev_neg) = (start, start);
        let mut alarms = Vec::new();
        for (t, &rt) in r.iter().enumerate() {
            let before = alarms.len();
            c.update(t, &[rt], &mut alarms).unwrap();
            let (gp, gn) = (c.g_pos()[0], c.g_neg()[0]);
            prop_assert!(gp >= 0.0 && gn >= 0.0);
            // The recursion, from the previous value or from the head start after a reset.
            prop_assert!((gp - (prev_pos + rt - k).max(0.0)).abs() < 1e-12);
            prop_assert!((gn - (prev_neg - rt - k).max(0.0)).abs() < 1e-12);
            let fired: Vec<Direction> = alarms[before..].iter().map(|a| a.direction).collect();
            let want_up = gp > h && (reset || prev_pos <= h);
            let want_down = gn > h && (reset || prev_neg <= h);
            prop_assert_eq!(fired.contains(&Direction::Up), want_up);
            prop_assert_eq!(fired.contains(&Direction::Down), want_down);
            prop_assert_eq!(fired.len(), usize::from(want_up) + usize::from(want_down));
            for a in &alarms[before..] {
                prop_assert_eq!(a.sample, t);
                prop_assert!(a.statistic > h);
                prop_assert!(a.onset.is_none_or(|o| o < t));
            }
            prev_pos = if reset && want_up { start } else { gp };
            prev_neg = if reset && want_down { start } else { gn };
        }
    }
}

/// A whole number in `0..n`.
fn below(rng: &mut Rng, n: u32) -> u32 {
    ((rng.uniform() * f64::from(n)) as u32).min(n - 1)
}

/// A residual value of the property test below: mostly Gaussian around `shift`, sometimes
/// a value that is not finite or whose standardisation overflows.
fn residual(rng: &mut Rng, shift: f64, bad: u32) -> f64 {
    match below(rng, 1000) {
        k if k < bad => [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e308, -1e308][k as usize % 5],
        _ => shift + rng.gaussian(),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// The batch run (channel by channel over stretches of good samples) equals the
    /// sample-by-sample updates: every `g`, every alarm in order, the state after, and the
    /// error of the first bad sample with the rows before it written.
    #[test]
    fn run_equals_sample_by_sample_updates_whatever_the_channels_and_samples(
        seed in any::<u64>(),
        nr in 1usize..5,
        n in 0usize..400,
        bad in 0u32..8,
        reset in any::<bool>(),
        first in 0usize..1000,
    ) {
        let mut rng = Rng::new(seed);
        let channels: Vec<CusumChannel> = (0..nr)
            .map(|_| {
                let h = 0.5 + 5.0 * rng.uniform();
                let sigma = if below(&mut rng, 4) == 0 { 1e-300 } else { 0.2 + rng.uniform() };
                CusumChannel {
                    k: rng.uniform(),
                    h,
                    mu0: rng.gaussian(),
                    sigma,
                    head_start: if below(&mut rng, 2) == 0 { 0.0 } else { h * rng.uniform() },
                }
            })
            .collect();
        let after = if reset { AfterAlarm::Reset } else { AfterAlarm::Continue };
        let shifts: Vec<f64> = (0..nr).map(|_| 2.0 * rng.gaussian()).collect();
        let r: Vec<f64> = (0..n * nr).map(|i| residual(&mut rng, shifts[i % nr], bad)).collect();
        let mut a = Cusum::new(channels, after).unwrap();
        let mut b = a.clone();
        let (mut gp, mut gn) = (vec![-1.0; n * nr], vec![-1.0; n * nr]);
        let mut alarms_a = vec![];
        let got = a.run(first, &r, &mut gp, &mut gn, &mut alarms_a);
        let (mut want_gp, mut want_gn) = (vec![-1.0; n * nr], vec![-1.0; n * nr]);
        let mut alarms_b = vec![];
        let mut want = Ok(n);
        for k in 0..n {
            if let Err(e) = b.update(first + k, &r[k * nr..(k + 1) * nr], &mut alarms_b) {
                want = Err(e);
                break;
            }
            want_gp[k * nr..(k + 1) * nr].copy_from_slice(b.g_pos());
            want_gn[k * nr..(k + 1) * nr].copy_from_slice(b.g_neg());
        }
        // Debug text: a NaN in the error is not equal to itself.
        prop_assert_eq!(format!("{got:?}"), format!("{want:?}"));
        prop_assert_eq!(gp, want_gp);
        prop_assert_eq!(gn, want_gn);
        prop_assert_eq!(alarms_a, alarms_b);
        prop_assert!(a == b, "the state after the run differs");
    }
}
