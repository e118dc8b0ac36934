//! Behavioural tests of the IRE and WSC models: signs, symmetry, standstill,
//! energy, convergence order, hand-computed values.

mod common;
use common::*;
use ergo_model::kinematics::{body_speeds, caster_rolling_speed, caster_swivel_rate};
use ergo_model::{AnyModel, ChairModel, ChairState, IreModel, ModelKind, WscModel};

/// A push profile: half-sine pushes of `peak` N·m, 0.5 s long, every 1.2 s.
fn pushes(peak_r: f64, peak_l: f64) -> impl Fn(f64) -> (f64, f64) {
    move |t: f64| {
        let ph = t % 1.2;
        if ph < 0.5 {
            let s = (core::f64::consts::PI * ph / 0.5).sin();
            (peak_r * s, peak_l * s)
        } else {
            (0.0, 0.0)
        }
    }
}

#[test]
fn wsc_equals_ire_on_straight_propulsion() {
    let mut ire = IreModel::new(geom(), dynamics());
    let mut wsc = WscModel::new(geom(), dynamics());
    let dt = 1.0 / 2000.0;
    let f = pushes(25.0, 25.0);
    let mut max_diff: f64 = 0.0;
    for k in 0..(12.0 / dt) as usize {
        let (r, l) = f(k as f64 * dt);
        ire.step(r, l, dt);
        wsc.step(r, l, dt);
        for i in 0..2 {
            max_diff = max_diff.max((ire.wheel_speeds()[i] - wsc.wheel_speeds()[i]).abs());
        }
        max_diff = max_diff.max((ire.pose().x_m - wsc.pose().x_m).abs());
    }
    assert!(max_diff <= 1e-12, "max difference {max_diff}");
    assert!(wsc.pose().x_m > 5.0, "chair moved {} m", wsc.pose().x_m);
    assert_eq!(wsc.caster_angles(), [0.0, 0.0]);
    assert_eq!(wsc.pose().y_m, 0.0);
}

#[test]
fn pushing_right_harder_turns_left() {
    for kind in [ModelKind::Ire, ModelKind::Wsc] {
        let mut m = AnyModel::new(kind, geom(), dynamics());
        run(&mut m, pushes(30.0, 15.0), 5e-4, 0.6);
        let (v, w) = body_speeds(m.geometry(), m.wheel_speeds());
        assert!(v > 0.0 && w > 0.0, "{kind:?}: v={v} w={w}");
        assert!(
            m.pose().phi_rad > 0.0 && m.pose().y_m > 0.0,
            "{kind:?}: {:?}",
            m.pose()
        );
    }
}

#[test]
fn mirror_symmetry() {
    for kind in [ModelKind::Ire, ModelKind::Wsc] {
        let mut a = AnyModel::new(kind, geom(), dynamics());
        let mut b = AnyModel::new(kind, geom(), dynamics());
        let fa = pushes(30.0, 12.0);
        let dt = 5e-4;
        for k in 0..(6.0 / dt) as usize {
            let (r, l) = fa(k as f64 * dt);
            a.step(r, l, dt);
            b.step(l, r, dt);
            let (sa, sb) = (a.state(), b.state());
            let tol = 1e-9;
            assert!((sa.wheel_speed[0] - sb.wheel_speed[1]).abs() < tol);
            assert!((sa.wheel_speed[1] - sb.wheel_speed[0]).abs() < tol);
            assert!(
                (sa.caster_angle[0] + sb.caster_angle[1]).abs() < tol,
                "{kind:?} step {k}: {:?} {:?}",
                sa.caster_angle,
                sb.caster_angle
            );
            assert!((sa.caster_angle[1] + sb.caster_angle[0]).abs() < tol);
            assert!((sa.pose.x_m - sb.pose.x_m).abs() < tol);
            assert!((sa.pose.y_m + sb.pose.y_m).abs() < tol);
            assert!((sa.pose.phi_rad + sb.pose.phi_rad).abs() < tol);
        }
        assert!(
            a.pose().phi_rad > 0.3,
            "{kind:?} turned {}",
            a.pose().phi_rad
        );
    }
}

#[test]
fn casters_realign_to_trailing_after_turn() {
    let mut m = WscModel::new(geom(), dynamics());
    // Turn (right harder), then straight pushes.
    run(&mut m, pushes(30.0, 5.0), 5e-4, 1.2);
    let a = m.caster_angles();
    assert!(
        a[0].abs() > 0.05 && a[1].abs() > 0.05,
        "casters swivelled in the turn: {a:?}"
    );
    // Straighten up: equal wheel speeds (the user stops the turn), then equal pushes.
    let mut s = *m.state();
    let mean = 0.5 * (s.wheel_speed[0] + s.wheel_speed[1]);
    s.wheel_speed = [mean, mean];
    m.set_state(s);
    let mut max_yaw: f64 = 0.0;
    let dt = 5e-4;
    // The yaw rate left by the casters decays with a time constant of
    // I0y·v / (Froll·dL·(dL − dC)) ≈ 7 s at 2 m/s: give it 40 s of straight pushing.
    for k in 0..(40.0 / dt) as usize {
        let (r, l) = pushes(14.0, 14.0)(k as f64 * dt);
        m.step(r, l, dt);
        max_yaw = max_yaw.max(body_speeds(m.geometry(), m.wheel_speeds()).1.abs());
    }
    println!(
        "yaw rate induced while the casters realign: {max_yaw} rad/s; v = {}",
        body_speeds(m.geometry(), m.wheel_speeds()).0
    );
    let a = m.caster_angles();
    assert!(
        a[0].abs() < 1e-3 && a[1].abs() < 1e-3,
        "casters trail again: {a:?}"
    );
}

#[test]
fn at_rest_below_froll_stays_exactly_at_rest_for_any_dt() {
    // Propulsive force (M_r + M_l)/rR just below Froll = 14 N: 2.09 N·m per wheel.
    let m_wheel = 0.5 * 0.30 * 14.0 * 0.999;
    for kind in [ModelKind::Ire, ModelKind::Wsc] {
        for dt in [1e-5, 5e-4, 1e-3, 1e-2, 0.1] {
            let mut m = AnyModel::new(kind, geom(), dynamics());
            for _ in 0..1000 {
                m.step(m_wheel, m_wheel, dt);
                assert_eq!(*m.state(), ChairState::REST, "{kind:?} dt={dt}");
            }
            // Pivot moment below the static limit: |τ|/dF ≤ Froll/2 ⇒ M ≤ rR·dF·Froll/(2dR).
            let pivot = 0.30 * 0.45 * 14.0 / (2.0 * 0.55) * 0.999;
            let mut m = AnyModel::new(kind, geom(), dynamics());
            for _ in 0..1000 {
                m.step(pivot, -pivot, dt);
                assert_eq!(*m.state(), ChairState::REST, "{kind:?} pivot dt={dt}");
            }
        }
    }
}

#[test]
fn above_froll_starts_moving() {
    let m_wheel = 0.5 * 0.30 * 14.0 * 1.01;
    for kind in [ModelKind::Ire, ModelKind::Wsc] {
        let mut m = AnyModel::new(kind, geom(), dynamics());
        m.step(m_wheel, m_wheel, 1e-3);
        assert!(
            m.wheel_speeds()[0] > 0.0 && m.wheel_speeds()[1] > 0.0,
            "{kind:?}"
        );
    }
}

#[test]
fn coast_down_stops_at_m_v0_over_froll_and_never_reverses() {
    let (m, froll, v0) = (99.0, 14.0, 1.5);
    let t_stop = m * v0 / froll;
    for kind in [ModelKind::Ire, ModelKind::Wsc] {
        for dt in [1.0 / 2000.0, 1.0 / 1000.0, 0.0123] {
            let mut model = AnyModel::new(kind, geom(), dynamics());
            model.set_state(ChairState::rolling_straight(v0, 0.30));
            let mut t = 0.0;
            let mut stopped_at = None;
            while t < t_stop + 2.0 {
                model.step(0.0, 0.0, dt);
                t += dt;
                let w = model.wheel_speeds();
                assert!(
                    w[0] >= 0.0 && w[1] >= 0.0,
                    "{kind:?} reversed at t={t}: {w:?}"
                );
                if w == [0.0, 0.0] && stopped_at.is_none() {
                    stopped_at = Some(t);
                }
                if stopped_at.is_some() {
                    assert_eq!(w, [0.0, 0.0], "{kind:?} restarted at {t}");
                }
            }
            let ts = stopped_at.expect("stopped");
            assert!(
                ts >= t_stop && ts - t_stop <= dt + 1e-9,
                "{kind:?} dt={dt}: stopped in the step ending {ts}, expected {t_stop}"
            );
            // Distance m v0²/(2 Froll), exact for constant deceleration.
            let d = m * v0 * v0 / (2.0 * froll);
            assert!(
                (model.pose().x_m - d).abs() < 1e-9,
                "{kind:?} distance {} vs {d}",
                model.pose().x_m
            );
        }
    }
}

#[test]
fn pivot_turn_starts_and_stops_cleanly() {
    let mut m = WscModel::new(geom(), dynamics());
    let dt = 5e-4;
    // 0.8 s of equal and opposite moments, then nothing.
    let mut was_moving = false;
    let mut stop_step = None;
    for k in 0..(6.0 / dt) as usize {
        let t = k as f64 * dt;
        let mm = if t < 0.8 { 12.0 } else { 0.0 };
        m.step(mm, -mm, dt);
        let (_, w) = body_speeds(m.geometry(), m.wheel_speeds());
        if t < 0.8 {
            assert!(w >= 0.0, "turning the right way");
        }
        if w > 0.1 {
            was_moving = true;
        }
        if was_moving && m.wheel_speeds() == [0.0, 0.0] && stop_step.is_none() {
            stop_step = Some(k);
        }
        if let Some(ks) = stop_step {
            assert_eq!(
                m.wheel_speeds(),
                [0.0, 0.0],
                "no restart after stop ({ks} → {k})"
            );
        }
    }
    assert!(was_moving);
    assert!(stop_step.is_some(), "stops: {:?}", m.wheel_speeds());
    assert!(m.pose().phi_rad > 0.3, "turned left {}", m.pose().phi_rad);
}

#[test]
fn caster_can_roll_backward_in_tight_turn_while_chair_goes_forward() {
    // Slow forward speed with a fast left turn: the right caster pivot (at y = −dF/2)
    // moves forward fast, the left one (y = +dF/2) can move backward.
    let g = geom();
    let (v, w) = (0.05, 1.5);
    let u_left = caster_rolling_speed(&g, 1, 0.0, v, w);
    let u_right = caster_rolling_speed(&g, 0, 0.0, v, w);
    assert!(
        v > 0.0 && u_left < 0.0 && u_right > 0.0,
        "{u_left} {u_right}"
    );
    // In the model: a tight left turn with a small forward component.
    let mut m = WscModel::new(g, dynamics());
    let mut saw_backward_left = false;
    let dt = 5e-4;
    for k in 0..(0.6 / dt) as usize {
        let _ = k;
        m.step(20.0, -14.0, dt);
        let (v, w) = body_speeds(m.geometry(), m.wheel_speeds());
        let a = m.caster_angles();
        let ul = caster_rolling_speed(&g, 1, a[1], v, w);
        let ur = caster_rolling_speed(&g, 0, a[0], v, w);
        if v > 0.0 && ul < 0.0 && ur > 0.0 {
            saw_backward_left = true;
        }
    }
    assert!(
        saw_backward_left,
        "left caster rolled backward while the chair moved forward"
    );
}

#[test]
fn creeping_chair_with_both_casters_not_rolling_comes_to_rest() {
    // Found by the property test: after these pushes the coast-down reaches a pose where
    // the chair creeps at ~3e-8 m/s with both casters' rolling speeds below 1e-9 m/s.
    // With no friction felt there, the chair crept for ever; it must come to rest.
    let g = ergo_model::ChairGeometry::new(
        0.33157230836182977,
        0.5573829998066021,
        0.39452573091461485,
        0.37065257208650887,
        0.07944035109396805,
    )
    .unwrap();
    let d =
        ergo_model::ChairDynamics::new(63.41391488735189, 8.630690047559648, 15.471358156144026)
            .unwrap();
    let mut m = WscModel::new(g, d);
    let dt = 1.0 / 2000.0;
    let pushes = [
        (26.957288550359333, 26.850843134665194, 0.5858178014563018),
        (51.02710850427102, -34.132729953452134, 0.3475762174749585),
        (-31.26760179996669, 2.7559098210227835, 0.14986520877882736),
        (45.84760918948686, -34.49571768466797, 0.24171720361323687),
        (-29.6718069094034, 10.262112546869647, 0.36749016299517323),
    ];
    for (r, l, dur) in pushes {
        for _ in 0..(dur / dt) as usize {
            m.step(r, l, dt);
        }
    }
    let mut steps = 0;
    while m.wheel_speeds() != [0.0, 0.0] && steps < 120 * 2000 {
        m.step(0.0, 0.0, dt);
        steps += 1;
    }
    assert_eq!(m.wheel_speeds(), [0.0, 0.0], "still moving after 120 s");
    // Once at rest it stays exactly at rest.
    let before = *m.state();
    for _ in 0..2000 {
        m.step(0.0, 0.0, dt);
    }
    assert_eq!(m.state().wheel_speed, before.wheel_speed);
    assert_eq!(m.state().pose.x_m, before.pose.x_m);
}

#[test]
fn kinetic_energy_never_increases_without_moment() {
    for kind in [ModelKind::Ire, ModelKind::Wsc] {
        for (wr, wl, a0, a1) in [
            (4.0, 1.0, 0.3, -0.4),
            (-1.0, 3.0, 2.5, 1.0),
            (3.0, -3.0, 0.0, 0.0),
            (2.0, 2.2, 3.1, -3.0),
        ] {
            let mut m = AnyModel::new(kind, geom(), dynamics());
            let mut s = ChairState::REST;
            s.wheel_speed = [wr, wl];
            s.caster_angle = [a0, a1];
            m.set_state(s);
            let mut e = energy(&m);
            for _ in 0..20000 {
                m.step(0.0, 0.0, 5e-4);
                let e2 = energy(&m);
                assert!(
                    e2 <= e * (1.0 + 1e-12) + 1e-15,
                    "{kind:?} energy rose {e} → {e2}"
                );
                e = e2;
            }
            assert_eq!(m.wheel_speeds(), [0.0, 0.0], "{kind:?} came to rest");
        }
    }
}

/// Error at dt against a 20 kHz reference, on moments piecewise constant over 10 ms
/// blocks (every dt resolves them exactly, so only the integrator errs).
fn error_vs_reference(kind: ModelKind, dt: f64) -> f64 {
    let block = |t: f64| {
        let k = (t / 0.01 + 1e-9).floor() as i64;
        let x = (k as f64 * 0.37).sin();
        (20.0 + 15.0 * x, 10.0 + 12.0 * (k as f64 * 0.21).cos())
    };
    let sim = |dt: f64| {
        let mut m = AnyModel::new(kind, geom(), dynamics());
        m.set_state(ChairState::rolling_straight(1.0, 0.30));
        run(&mut m, block, dt, 2.0);
        *m.state()
    };
    let r = sim(1.0 / 20000.0);
    let s = sim(dt);
    let mut e: f64 = 0.0;
    for i in 0..2 {
        e = e.max((r.wheel_speed[i] - s.wheel_speed[i]).abs());
        e = e.max((r.caster_angle[i] - s.caster_angle[i]).abs());
    }
    e.max((r.pose.x_m - s.pose.x_m).abs())
        .max((r.pose.y_m - s.pose.y_m).abs())
}

#[test]
fn dt_convergence_is_fourth_order() {
    // Every dt here divides the 10 ms moment blocks, so only the integrator errs.
    let e_500 = error_vs_reference(ModelKind::Wsc, 1.0 / 500.0);
    let e1 = error_vs_reference(ModelKind::Wsc, 1.0 / 1000.0);
    let e2 = error_vs_reference(ModelKind::Wsc, 1.0 / 2000.0);
    println!("WSC max state error vs 20 kHz: 500 Hz {e_500:.3e}, 1 kHz {e1:.3e}, 2 kHz {e2:.3e}");
    for (coarse, fine) in [(e_500, e1), (e1, e2)] {
        let order = (coarse / fine).log2();
        assert!(
            (3.5..4.6).contains(&order),
            "observed order {order} ({coarse:e} → {fine:e})"
        );
    }
    assert!(e1 < 1e-8 && e2 < 1e-9, "1 kHz {e1:e}, 2 kHz {e2:e}");
}

#[test]
fn hand_computed_wsc_derivatives() {
    // State: v = 1 m/s (both wheels 1/0.3 rad/s), casters at α1 = 0.3, α2 = −0.2 rolling
    // forward. Moments 10 and 5 N·m. Worked by hand from (11)–(14):
    let g = geom();
    let d = dynamics();
    let (a1, a2) = (0.3f64, -0.2f64);
    let (m1, m2) = (10.0, 5.0);
    let (r, dr, df, dl, dc) = (0.30, 0.55, 0.45, 0.40, 0.05);
    let (m, i0, fr) = (99.0, 7.05, 14.0);
    let c1 = a1.cos();
    let c2 = a2.cos();
    let s1 = a1.sin();
    let s2 = a2.sin();
    let xdd = ((m1 + m2) / r - fr / 2.0 * (c1 + c2)) / m;
    let pdd =
        (dr / (2.0 * r) * (m1 - m2) + df * fr / 4.0 * (c2 - c1) - dl * fr / 2.0 * (s1 + s2)) / i0;
    let th1 = xdd / r + pdd * dr / (2.0 * r);
    let th2 = xdd / r - pdd * dr / (2.0 * r);
    // Numbers: ẍ = (50 − 7·(0.955336 + 0.980067))/99 = 0.368204…, and so on.
    assert!((xdd - 0.368_203_8).abs() < 1e-6, "{xdd}");
    let mut model = WscModel::new(g, d);
    let mut s = ChairState::REST;
    s.wheel_speed = [1.0 / r, 1.0 / r];
    s.caster_angle = [a1, a2];
    model.set_state(s);
    let h = 1e-6;
    model.step(m1, m2, h);
    let got = model.state();
    assert!(
        ((got.wheel_speed[0] - 1.0 / r) / h - th1).abs() < 1e-5,
        "{} vs {th1}",
        (got.wheel_speed[0] - 1.0 / r) / h
    );
    assert!(((got.wheel_speed[1] - 1.0 / r) / h - th2).abs() < 1e-5);
    // Eq. (14) at ω = 0: α̇ᵢ = −v sin αᵢ / dC.
    let ad1 = -s1 / dc; // v = 1 m/s
    assert!(((got.caster_angle[0] - a1) / h - ad1).abs() < 1e-4);
    assert!((caster_swivel_rate(&g, 0, a1, 1.0, 0.0) - ad1).abs() < 1e-12);
    // Eq. (14) pivot term: v = 0, ω = 1, α = 0 → α̇ = (dL − dC)/dC for both casters.
    assert!((caster_swivel_rate(&g, 0, 0.0, 0.0, 1.0) - (dl - dc) / dc).abs() < 1e-12);
    // Eq. (15): v = 0, ω = 1, α = 0: right pivot moves forward at dF/2, left backward.
    assert!((caster_rolling_speed(&g, 0, 0.0, 0.0, 1.0) - df / 2.0).abs() < 1e-12);
    assert!((caster_rolling_speed(&g, 1, 0.0, 0.0, 1.0) + df / 2.0).abs() < 1e-12);
    // IRE, eq. (5): θ̈ = 2M/(m rR²) − Froll/(m rR).
    let mut ire = IreModel::new(g, d);
    ire.set_state(ChairState::rolling_straight(1.0, r));
    ire.step(m1, m2, 0.01);
    let expect = 1.0 / r + 0.01 * (2.0 * m1 / (m * r * r) - fr / (m * r));
    assert!((ire.wheel_speeds()[0] - expect).abs() < 1e-12);
}

#[test]
fn dynamics_can_change_between_steps() {
    let mut m = WscModel::new(geom(), dynamics());
    m.set_state(ChairState::rolling_straight(1.0, 0.3));
    m.set_dynamics(ergo_model::ChairDynamics::new(50.0, 3.0, 28.0).unwrap());
    m.step(0.0, 0.0, 0.01);
    let expect = 1.0 / 0.3 - 0.01 * 28.0 / (50.0 * 0.3);
    assert!((m.wheel_speeds()[0] - expect).abs() < 1e-12);
}

#[test]
fn params_reject_bad_values_naming_the_field() {
    use ergo_model::{ChairDynamics, ChairGeometry, ParamError, ParamField};
    assert_eq!(
        ChairGeometry::new(0.3, 0.55, 0.45, 0.0, 0.05).unwrap_err(),
        ParamError::NotPositive {
            field: ParamField::CasterBase,
            value: 0.0
        }
    );
    assert!(matches!(
        ChairDynamics::new(f64::NAN, 1.0, 1.0).unwrap_err(),
        ParamError::NotFinite {
            field: ParamField::Mass,
            ..
        }
    ));
    let e = ChairDynamics::new(90.0, -1.0, 1.0).unwrap_err();
    assert_eq!(
        e.to_string(),
        "dynamics.yaw_inertia = -1 must be greater than zero"
    );
    assert!(ChairDynamics::new(90.0, 7.0, f64::INFINITY).is_err());
}
