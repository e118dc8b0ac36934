//! Accuracy bar of the identification on synthetic sessions from the WSC model,
//! generated at 4.8 kHz with the paper's protocol and sampled at 240 Hz.
//!
//! Each case simulates ~100–130 s of protocol (≈ 2–3 s per case in a debug build),
//! so the property test runs a modest 8 cases per run (new random chairs each run).

use ergo_identify::synth::{degrade, protocol_session, random_chair, Rng, SynthOptions};
use ergo_identify::*;
use ergo_model::{ChairDynamics, ChairGeometry};
use proptest::prelude::*;

fn errors(f: &WscFit, d: &ChairDynamics) -> [f64; 3] {
    [
        f.mass.value / d.mass() - 1.0,
        f.yaw_inertia.value / d.yaw_inertia() - 1.0,
        f.rolling_resistance.value / d.rolling_resistance() - 1.0,
    ]
}

fn exact_session(seed: u64) -> (ChairGeometry, ChairDynamics, Session) {
    let (g, d) = random_chair(&mut Rng::new(seed));
    let s = protocol_session(g, d, &SynthOptions::exact(seed));
    (g, d, s)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 8, failure_persistence: None, ..ProptestConfig::default() })]

    /// Noise-free: < 0.5 % on all three (no bias). With 4096-tick encoders and
    /// σ = 0.3 N·m torque noise: m within 2 %, I0y within 3 %, Froll within 3 %.
    #[test]
    fn wsc_identification_meets_the_accuracy_bar(seed in any::<u64>()) {
        let (g, d, exact) = exact_session(seed);
        let f = identify_wsc(&exact, &g, &WscOptions::default()).unwrap();
        let e = errors(&f, &d);
        for (k, e) in e.iter().enumerate() {
            prop_assert!(e.abs() < 0.005, "noise-free seed {seed}: parameter {k} error {:.3} %", 100.0 * e);
        }
        prop_assert!(f.r_squared > 0.999, "R² {}", f.r_squared);
        let noisy = degrade(&exact, &SynthOptions { seed, ..SynthOptions::default() });
        let f = identify_wsc(&noisy, &g, &WscOptions::default()).unwrap();
        let e = errors(&f, &d);
        prop_assert!(e[0].abs() < 0.02, "noisy seed {seed}: m error {:.3} %", 100.0 * e[0]);
        prop_assert!(e[1].abs() < 0.03, "noisy seed {seed}: I0y error {:.3} %", 100.0 * e[1]);
        prop_assert!(e[2].abs() < 0.03, "noisy seed {seed}: Froll error {:.3} %", 100.0 * e[2]);
        // The standard errors are honest: the true value is within 4 of them.
        for (k, est) in [f.mass, f.yaw_inertia, f.rolling_resistance].iter().enumerate() {
            let se = est.std_error.unwrap();
            let truth = [d.mass(), d.yaw_inertia(), d.rolling_resistance()][k];
            prop_assert!((est.value - truth).abs() < 4.0 * se + 1e-3 * truth,
                "seed {seed}: parameter {k}: {} vs {truth} ± {se}", est.value);
        }
    }
}

/// The pitfall of the equation sheet, measured: SG deriv-2 with SG deriv-0 of the
/// same 131-point window biases m and I0y by several %, the matched pair does not.
#[test]
fn mismatched_savitzky_golay_pair_is_biased_and_matched_pair_is_not() {
    for seed in [11u64, 12] {
        let (g, d, s) = exact_session(seed);
        let matched = identify_wsc(&s, &g, &WscOptions::default()).unwrap();
        let mismatched = identify_wsc(
            &s,
            &g,
            &WscOptions {
                pair: FilterPair::SavitzkyGolayMismatched,
                ..WscOptions::default()
            },
        )
        .unwrap();
        let em = errors(&matched, &d);
        let ex = errors(&mismatched, &d);
        assert!(em[0].abs() < 0.005 && em[1].abs() < 0.005, "matched {em:?}");
        assert!(
            ex[0] > 0.03,
            "mismatched m bias only {:.2} %",
            100.0 * ex[0]
        );
        assert!(
            ex[1] > 0.03,
            "mismatched I0y bias only {:.2} %",
            100.0 * ex[1]
        );
        assert!(mismatched.r_squared < matched.r_squared);
    }
}

/// One wheel copied to both sides: no yaw acceleration, I0y must be refused, and
/// with I0y held fixed the other two are still found.
#[test]
fn mirrored_session_reports_yaw_inertia_unobservable() {
    let (g, d, s) = exact_session(21);
    let mut m = s.clone();
    m.wheel_angle[1] = m.wheel_angle[0].clone();
    m.torque[1] = m.torque[0].clone();
    m.mirrored = true;
    // Keep only the bilateral part (the unilateral pushes make no sense mirrored).
    let e = identify_wsc(&m, &g, &WscOptions::default()).unwrap_err();
    assert!(
        matches!(
            e,
            IdentifyError::Unobservable {
                param: Param::YawInertia,
                ..
            }
        ),
        "{e}"
    );
    assert!(!e.is_input_error());
    assert!(
        e.to_string().contains("I0y") && e.to_string().contains("--mirror"),
        "{e}"
    );
    let fixed = WscOptions {
        fixed: [None, Some(d.yaw_inertia()), None],
        ..WscOptions::default()
    };
    let f = identify_wsc(&m, &g, &fixed).unwrap();
    assert_eq!(f.yaw_inertia.std_error, None);
    assert!(f.mass.value > 0.0 && f.rolling_resistance.value > 0.0);
    // On the bilateral pushes the mirrored data is still close to the truth.
    let n_bilateral = s.len() / 2;
    let mut b = s.clone();
    for v in [&mut b.wheel_angle, &mut b.torque] {
        v[0].truncate(n_bilateral);
        v[1].truncate(n_bilateral);
        v[1] = v[0].clone();
    }
    b.time_s.truncate(n_bilateral);
    b.accel_x = None;
    b.mirrored = true;
    let f = identify_wsc(&b, &g, &fixed).unwrap();
    assert!(
        (f.mass.value / d.mass() - 1.0).abs() < 0.05,
        "{}",
        f.mass.value
    );
}

/// IRE: Froll from the coast-downs, eq. (17) and (16), with m given.
#[test]
fn ire_froll_from_coast_downs() {
    let (g, d, s) = exact_session(31);
    let noisy = degrade(
        &s,
        &SynthOptions {
            seed: 31,
            ..SynthOptions::default()
        },
    );
    for sess in [&s, &noisy] {
        let f = identify_ire(sess, &g, d.mass(), &IreOptions::default()).unwrap();
        let e = f.rolling_resistance / d.rolling_resistance() - 1.0;
        assert!(e.abs() < 0.01, "eq. 17 error {:.3} %", 100.0 * e);
        let ea = f.rolling_resistance_accel.unwrap() / d.rolling_resistance() - 1.0;
        assert!(ea.abs() < 0.01, "eq. 16 error {:.3} %", 100.0 * ea);
        // Only the straight coasts (after the 10 bilateral pushes) are used.
        assert_eq!(f.coasts.len(), 10);
        assert!(f.r_squared > 0.999);
    }
}

/// Short sessions, sessions without a push.
#[test]
fn unusable_sessions_are_input_errors() {
    let (g, _, s) = exact_session(41);
    let mut short = s.clone();
    for v in [&mut short.wheel_angle, &mut short.torque] {
        v[0].truncate(100);
        v[1].truncate(100);
    }
    short.time_s.truncate(100);
    short.accel_x = None;
    let e = identify_wsc(&short, &g, &WscOptions::default()).unwrap_err();
    assert!(
        matches!(e, IdentifyError::TooShort { window: 131, .. }),
        "{e}"
    );
    assert!(e.is_input_error());
    let mut still = s.clone();
    for t in still.torque.iter_mut() {
        t.iter_mut().for_each(|x| *x = 0.1);
    }
    let e = identify_wsc(&still, &g, &WscOptions::default()).unwrap_err();
    assert!(matches!(e, IdentifyError::NoPush { .. }), "{e}");
    let e = identify_ire(&still, &g, 80.0, &IreOptions::default()).unwrap_err();
    assert!(matches!(e, IdentifyError::NoPush { .. }), "{e}");
}

/// Two real (independently quantised and noisy) wheels that never turn: the yaw
/// acceleration is only encoder noise, and I0y must be refused, not printed.
#[test]
fn straight_only_two_wheel_session_refuses_yaw_inertia() {
    let (g, _, s) = exact_session(51);
    let mut straight = s.clone();
    straight.wheel_angle[1] = s.wheel_angle[0].iter().map(|a| a + 0.37e-3).collect();
    straight.torque[1] = s.torque[0].clone();
    let noisy = degrade(
        &straight,
        &SynthOptions {
            seed: 51,
            ..SynthOptions::default()
        },
    );
    let e = identify_wsc(&noisy, &g, &WscOptions::default()).unwrap_err();
    assert!(
        matches!(
            e,
            IdentifyError::Unobservable {
                param: Param::YawInertia,
                ..
            }
        ),
        "{e}"
    );
}

/// Continuous propulsion with curves and no stops (no rest samples at all) also
/// identifies all three parameters.
#[test]
fn continuous_propulsion_with_curves_identifies_all_three() {
    let (g, d) = random_chair(&mut Rng::new(61));
    let s = ergo_identify::synth::continuous_session(
        g,
        d,
        40,
        &SynthOptions {
            seed: 61,
            ..SynthOptions::default()
        },
    );
    let f = identify_wsc(&s, &g, &WscOptions::default()).unwrap();
    let e = errors(&f, &d);
    assert!(
        e[0].abs() < 0.02 && e[1].abs() < 0.03 && e[2].abs() < 0.03,
        "{e:?}"
    );
}
