//! The live push metrics (computed in the loop, shown in telemetry) against
//! `ergo report` on `ergo record`'s CSV of the same session: one definition of a push,
//! so the same pushes and the same figures. The loop runs a protocol against the
//! built-in simulator in simulated time; every sample goes through `record::row`.

#![allow(clippy::needless_range_loop)] // side 0 = right, 1 = left indexes several arrays

use ergo_can_codec::busload::BusTiming;
use ergo_metrics::{Force, PushThresholds, ResistanceSpec, StageSpec, StageSpecMode};
use ergo_model::{AnyModel, ChairDynamics, ChairGeometry, ModelKind};
use ergo_rt_loop::{
    command_queue, ControlLoop, LoopCommand, LoopConfig, LoopState, ProtocolSpecs, RingSink,
    PUSH_FLAG_ENDED_LEFT, PUSH_FLAG_ENDED_RIGHT, PUSH_FLAG_IN_PUSH_LEFT, PUSH_FLAG_IN_PUSH_RIGHT,
};
use ergo_sim_hw::{FaultScript, PushParams, Scenario};
use ergo_telemetry::TelemetrySample;

use super::input::{RecordingReader, SessionCsv};
use crate::record::{row, HEADER};

fn protocol() -> ProtocolSpecs {
    let st = |duration_s, mode| StageSpec { duration_s, mode };
    ProtocolSpecs::new(&[
        st(
            8.0,
            StageSpecMode::Free {
                rolling_resistance_scale: 1.0,
            },
        ),
        st(6.0, StageSpecMode::Isokinetic { speed_m_s: 1.0 }),
        st(
            6.0,
            StageSpecMode::Power {
                power_w: 30.0,
                min_speed_m_s: Some(0.5),
            },
        ),
        st(
            6.0,
            StageSpecMode::Resistance(ResistanceSpec::Constant(Force::Newtons(20.0))),
        ),
    ])
    .unwrap()
}

/// Runs the protocol; returns every sample from the Start cycle to the last one at
/// which neither wheel is inside a push (so the file's end truncates nothing), and
/// the loop (its live metrics as of that sample).
fn session() -> (Vec<TelemetrySample>, ergo_metrics::Metrics) {
    let cfg = LoopConfig::default();
    let geometry = ChairGeometry::new(0.30, 0.55, 0.45, 0.40, 0.05).unwrap();
    // The user starts at once after the rig's settling (ergo-rig delays the pushes).
    let scenario = Scenario::SyncPush(PushParams {
        start_s: 0.0,
        ..PushParams::default()
    });
    let (host, mut sim) = ergo_rig::project_simulator(
        &cfg,
        geometry,
        false,
        BusTiming::CLASSIC_1M,
        scenario,
        &FaultScript::default(),
    )
    .unwrap();
    let (mut tx, rx) = command_queue(4);
    let model = AnyModel::new(
        ModelKind::Wsc,
        geometry,
        ChairDynamics::new(80.0, 6.0, 15.0).unwrap(),
    );
    let mut ctl = ControlLoop::over_can(cfg, model, host, RingSink::new(4), rx).unwrap();
    let period = ctl.period_ns();
    let mut k = 0u64;
    let mut step = |ctl: &mut ControlLoop<_, _>| {
        ctl.cycle(k * period);
        sim.step_ns(period);
        k += 1;
    };
    for _ in 0..10_000 {
        if ctl.state() == LoopState::Ready {
            break;
        }
        step(&mut ctl);
    }
    assert_eq!(ctl.state(), LoopState::Ready);
    tx.send(1, LoopCommand::LoadProtocol(protocol())).unwrap();
    step(&mut ctl);
    tx.send(2, LoopCommand::Start).unwrap();
    let mut samples = Vec::new();
    let (mut cut, mut cut_metrics) = (0, None);
    let in_push = PUSH_FLAG_IN_PUSH_RIGHT | PUSH_FLAG_IN_PUSH_LEFT;
    loop {
        step(&mut ctl);
        let s = *ctl.last_sample();
        if s.state == LoopState::Running.code() || !samples.is_empty() {
            samples.push(s);
            if s.push_flags & in_push == 0 && s.state == LoopState::Running.code() {
                cut = samples.len();
                cut_metrics = Some(ctl.push_metrics().clone());
            }
        }
        if ctl.state() == LoopState::Ready && !samples.is_empty() {
            break;
        }
    }
    samples.truncate(cut);
    (samples, cut_metrics.unwrap())
}

#[test]
fn live_push_metrics_agree_with_the_report_of_the_recording_push_for_push() {
    let (samples, live) = session();
    let first = samples[0].cycle;
    let mut csv = String::from(HEADER);
    csv.push('\n');
    for s in &samples {
        csv.push_str(&row(s, first));
        csv.push('\n');
    }
    let rec = SessionCsv.parse(&csv, "session.csv").unwrap();
    let an = super::analyse(&rec, PushThresholds::DEFAULT).unwrap();
    // The live per-push figures, read off the telemetry at each push event.
    let mut live_pushes: [Vec<[f64; 5]>; 2] = [Vec::new(), Vec::new()];
    for s in &samples {
        for (side, bit) in [PUSH_FLAG_ENDED_RIGHT, PUSH_FLAG_ENDED_LEFT]
            .into_iter()
            .enumerate()
        {
            if s.push_flags & bit != 0 {
                live_pushes[side].push([
                    s.push_time_s[side],
                    s.contact_angle_deg[side],
                    s.peak_moment_nm[side],
                    s.mean_power_w[side],
                    s.push_count[side] as f64,
                ]);
            }
        }
    }
    let mut worst = [0.0f64; 4];
    for side in 0..2 {
        let offline = &an.pushes[side];
        assert_eq!(
            live_pushes[side].len(),
            offline.len(),
            "side {side}: pushes"
        );
        for (l, o) in live_pushes[side].iter().zip(offline) {
            let p = &o.push;
            let d = [
                (l[0] - p.push_time_s).abs(),
                (l[1] - p.contact_angle_deg).abs(),
                (l[2] - p.peak_moment_nm).abs(),
                (l[3] - p.mean_power_w).abs(),
            ];
            for (w, x) in worst.iter_mut().zip(d) {
                *w = w.max(x);
            }
            assert_eq!(l[4] as u32, p.number);
        }
    }
    // The session and per-stage summaries.
    let (ls, os) = (live.session(), an.metrics.session());
    let mut summary = 0.0f64;
    for side in 0..2 {
        let (l, o) = (ls[side].unwrap(), os[side].unwrap());
        assert_eq!(l.pushes(), o.pushes());
        assert_eq!(l.recovery_time_s.count(), o.recovery_time_s.count());
        for (a, b) in [
            (l.push_time_s.mean(), o.push_time_s.mean()),
            (l.recovery_time_s.mean(), o.recovery_time_s.mean()),
            (l.work_j.mean(), o.work_j.mean()),
            (l.cadence_per_min(), o.cadence_per_min()),
        ] {
            summary = summary.max((a.unwrap() - b.unwrap()).abs());
        }
    }
    let cadence = (live.session_cadence_per_min().unwrap()
        - an.metrics.session_cadence_per_min().unwrap())
    .abs();
    let asym = (live.session_asymmetry().peak_moment_nm.unwrap()
        - an.metrics.session_asymmetry().peak_moment_nm.unwrap())
    .abs();
    let mut stage_pushes = Vec::new();
    for n in 1..=4u16 {
        let (l, o) = (live.stage(n), an.metrics.stage(n));
        let counts = [l[0].unwrap().pushes(), l[1].unwrap().pushes()];
        assert_eq!(
            counts,
            [o[0].unwrap().pushes(), o[1].unwrap().pushes()],
            "stage {n}"
        );
        stage_pushes.push(counts);
    }
    assert_eq!(an.stages.len(), 4, "the recording's stage column");
    let n = live_pushes[0].len() + live_pushes[1].len();
    println!(
        "{} samples, {n} pushes (per stage {stage_pushes:?}), all matched: largest \
         difference push time {:.1e} s, contact angle {:.1e}°, peak {:.1e} N·m, mean power \
         {:.1e} W; session means {summary:.1e}, cadence {cadence:.1e} /min, asymmetry \
         {asym:.1e} %",
        samples.len(),
        worst[0],
        worst[1],
        worst[2],
        worst[3]
    );
    assert!(n > 30);
    assert!(worst[0] < 1e-9 && worst[1] < 1e-9 && worst[2] == 0.0 && worst[3] < 1e-9);
    assert!(summary < 1e-9 && cadence < 1e-9 && asym < 1e-9);
}

#[test]
fn stage_targets_in_labels_have_at_most_3_decimals() {
    use super::target_text;
    assert_eq!(target_text(10.006768653333337), "10.007");
    assert_eq!(target_text(39.85), "39.85");
    assert_eq!(target_text(30.0), "30");
    assert_eq!(target_text(0.6), "0.6");
    assert_eq!(target_text(-0.0001), "0");
}
