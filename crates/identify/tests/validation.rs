//! Validation (eq. 24–25) on synthetic continuous propulsion from the WSC model.

use ergo_identify::synth::{continuous_session, random_chair, Rng, SynthOptions};
use ergo_identify::validate::{replay, sensitivity, ValidateOptions, SENSITIVITY_STEPS};
use ergo_identify::Param;
use ergo_model::ChairDynamics;

#[test]
fn wsc_beats_ire_on_curves_and_matches_it_on_straight_pushes() {
    let (g, d) = random_chair(&mut Rng::new(5));
    let s = continuous_session(g, d, 32, &SynthOptions::exact(5));
    let r = replay(&s, &g, &d, &ValidateOptions::default()).unwrap();
    assert!(r.straight_cycles() >= 8, "{}", r.straight_cycles());
    assert!(r.curvilinear_cycles() >= 4, "{}", r.curvilinear_cycles());
    // The data came from WSC with these parameters: WSC replays it almost exactly.
    for v in [
        r.wsc.straight_left,
        r.wsc.straight_right,
        r.wsc.outward,
        r.wsc.inward,
    ] {
        let v = v.unwrap();
        assert!(v < 1.0, "WSC error {v} %");
    }
    // IRE ignores the casters: on curves it is clearly worse, worst on the inward wheel.
    let (io, ii) = (r.ire.outward.unwrap(), r.ire.inward.unwrap());
    assert!(
        io > 2.0 * r.wsc.outward.unwrap() && ii > 2.0 * r.wsc.inward.unwrap(),
        "{:?} {:?}",
        r.ire,
        r.wsc
    );
    // Drift reset: every cycle starts exactly at the measured speeds.
    let c = &r.cycles[3];
    assert_eq!(
        r.wsc_speed[0][c.range.start],
        r.measured.wheel_speed[0][c.range.start]
    );
    // Outward wheel: right when turning left.
    for c in &r.cycles {
        if c.curvilinear {
            assert_eq!(c.outward(), Some(if c.mean_yaw_rate > 0.0 { 0 } else { 1 }));
        }
    }
}

#[test]
fn sensitivity_varies_each_parameter_and_is_minimal_at_the_truth_for_inertia() {
    let (g, d) = random_chair(&mut Rng::new(6));
    let s = continuous_session(g, d, 24, &SynthOptions::exact(6));
    let rows = sensitivity(&s, &g, &d, &ValidateOptions::default()).unwrap();
    assert_eq!(rows.len(), 15);
    for p in Param::ALL {
        let mine: Vec<_> = rows.iter().filter(|r| r.param == p).collect();
        assert_eq!(
            mine.iter().map(|r| r.change).collect::<Vec<_>>(),
            SENSITIVITY_STEPS.to_vec()
        );
        // The true parameters (0 %) give the smallest outward-wheel error.
        let at = |c: f64| {
            mine.iter()
                .find(|r| r.change == c)
                .unwrap()
                .wsc
                .outward
                .unwrap()
        };
        assert!(
            at(0.0) <= at(-0.2) && at(0.0) <= at(0.2),
            "{p:?}: {} {} {}",
            at(-0.2),
            at(0.0),
            at(0.2)
        );
    }
    let _ = ChairDynamics::new(1.0, 1.0, 1.0);
}
