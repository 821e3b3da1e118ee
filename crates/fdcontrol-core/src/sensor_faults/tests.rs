//! Each model's gain and offset against a hand computation on a short run.

use super::*;

/// `(gain, offset)` of sensor `j` over `n` samples, the sensors reporting `reported(k)`.
fn trace(
    faults: Vec<SensorFault>,
    ny: usize,
    j: usize,
    n: usize,
    reported: impl Fn(usize) -> f64,
) -> Vec<(f64, f64)> {
    let mut sf = SensorFaults::new(faults, ny, 0.5).unwrap();
    (0..n)
        .map(|k| {
            sf.prepare();
            let out = (sf.gain()[j], sf.offset()[j]);
            sf.record(&vec![reported(k); ny]);
            out
        })
        .collect()
}

fn fault(sensor: usize, kind: SensorFaultKind, onset: usize, end: Option<usize>) -> SensorFault {
    SensorFault {
        sensor,
        kind,
        onset,
        end,
    }
}

#[test]
fn bias_drift_intermittent_by_hand() {
    let bias = trace(
        vec![fault(1, SensorFaultKind::Bias { size: 0.25 }, 2, Some(4))],
        2,
        1,
        5,
        |_| 0.0,
    );
    assert_eq!(
        bias.iter().map(|p| p.1).collect::<Vec<_>>(),
        [0.0, 0.0, 0.25, 0.25, 0.0]
    );
    // dt = 0.5 s, rate 2 /s: 0, 1, 2 after the onset at sample 1.
    let drift = trace(
        vec![fault(0, SensorFaultKind::Drift { rate: 2.0 }, 1, None)],
        1,
        0,
        4,
        |_| 0.0,
    );
    assert_eq!(
        drift.iter().map(|p| p.1).collect::<Vec<_>>(),
        [0.0, 0.0, 1.0, 2.0]
    );
    let kind = SensorFaultKind::Intermittent {
        size: -1.0,
        period: 3,
        width: 2,
    };
    let inter = trace(vec![fault(0, kind, 1, Some(7))], 1, 0, 8, |_| 0.0);
    assert_eq!(
        inter.iter().map(|p| p.1).collect::<Vec<_>>(),
        [0.0, -1.0, -1.0, 0.0, -1.0, -1.0, 0.0, 0.0]
    );
    assert!(bias.iter().chain(&drift).chain(&inter).all(|p| p.0 == 1.0));
}

#[test]
fn gain_and_stuck_at_by_hand() {
    let gain = trace(
        vec![fault(0, SensorFaultKind::Gain { gain: 1.5 }, 1, None)],
        1,
        0,
        3,
        |_| 0.0,
    );
    assert_eq!(gain, [(1.0, 0.0), (1.5, 0.0), (1.5, 0.0)]);
    // Reported 10, 11, 12, ...: stuck from sample 2 at the value reported at sample 1.
    let stuck = trace(
        vec![fault(0, SensorFaultKind::StuckAt, 2, Some(4))],
        1,
        0,
        5,
        |k| 10.0 + k as f64,
    );
    assert_eq!(
        stuck,
        [(1.0, 0.0), (1.0, 0.0), (0.0, 11.0), (0.0, 11.0), (1.0, 0.0)]
    );
    // A gain after a bias scales it; a stuck-at overrides both.
    let both = vec![
        fault(0, SensorFaultKind::Bias { size: 2.0 }, 1, None),
        fault(0, SensorFaultKind::Gain { gain: 3.0 }, 1, None),
        fault(0, SensorFaultKind::StuckAt, 2, None),
    ];
    assert_eq!(
        trace(both, 1, 0, 3, |_| 7.0),
        [(1.0, 0.0), (3.0, 6.0), (0.0, 7.0)]
    );
}

#[test]
fn noise_burst_is_the_seeded_box_muller_stream() {
    let kind = SensorFaultKind::NoiseBurst { std: 0.5, seed: 42 };
    let noise = trace(vec![fault(0, kind, 1, Some(3))], 1, 0, 4, |_| 0.0);
    let mut s = NormalStream::new(42);
    let (w1, w2) = (s.next_normal(), s.next_normal());
    assert_eq!(
        noise.iter().map(|p| p.1).collect::<Vec<_>>(),
        [0.0, 0.5 * w1, 0.5 * w2, 0.0]
    );
    // splitmix64 of seed 0: first output 0xE220A8397B1DCDAF (the reference sequence).
    let mut z = NormalStream::new(0);
    assert_eq!(z.next_u64(), 0xE220_A839_7B1D_CDAF);
}

#[test]
fn normal_stream_moments() {
    let mut s = NormalStream::new(7);
    let n = 200_000;
    let w: Vec<f64> = (0..n).map(|_| s.next_normal()).collect();
    let mean = w.iter().sum::<f64>() / n as f64;
    let var = w.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1) as f64;
    // 5 standard errors: mean se = 1/sqrt(n), variance se = sqrt(2/n).
    assert!(mean.abs() < 5.0 / (n as f64).sqrt(), "mean {mean}");
    assert!(
        (var - 1.0).abs() < 5.0 * (2.0 / n as f64).sqrt(),
        "variance {var}"
    );
}

#[test]
fn bad_faults_are_named() {
    let err = |f: SensorFault| SensorFaults::new(vec![f], 2, 1e-3).unwrap_err().to_string();
    let msg = err(fault(2, SensorFaultKind::Bias { size: 1.0 }, 1, None));
    assert!(
        msg.contains("faults[0].sensor") && msg.contains("ny = 2"),
        "{msg}"
    );
    assert!(
        err(fault(0, SensorFaultKind::Bias { size: f64::NAN }, 1, None)).contains("faults[0].size")
    );
    assert!(
        err(fault(
            0,
            SensorFaultKind::Drift {
                rate: f64::INFINITY
            },
            1,
            None
        ))
        .contains(".rate")
    );
    assert!(err(fault(0, SensorFaultKind::Gain { gain: f64::NAN }, 1, None)).contains(".gain"));
    let noise = SensorFaultKind::NoiseBurst { std: -1.0, seed: 0 };
    assert!(err(fault(0, noise, 1, None)).contains(".std"));
    assert!(err(fault(0, SensorFaultKind::StuckAt, 0, None)).contains(".onset"));
    assert!(err(fault(0, SensorFaultKind::Bias { size: 1.0 }, 3, Some(3))).contains(".end"));
    let inter = SensorFaultKind::Intermittent {
        size: 1.0,
        period: 2,
        width: 3,
    };
    assert!(err(fault(0, inter, 1, None)).contains(".width"));
    let sf =
        SensorFaults::new(vec![fault(0, SensorFaultKind::StuckAt, 10, None)], 1, 1e-3).unwrap();
    assert!(
        sf.check_horizon(10)
            .unwrap_err()
            .to_string()
            .contains("faults[0].onset")
    );
    assert!(sf.check_horizon(11).is_ok());
}
