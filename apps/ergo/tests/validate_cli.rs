//! `ergo validate` end to end: JSON shape, Table 4 text, plots, sensitivity, real data.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use ergo_identify::synth::{continuous_session, SynthOptions};
use ergo_model::{ChairDynamics, ChairGeometry};
use serde_json::Value;

const USER: &str = "[chair]\nrear_wheel_radius = 0.30\nrear_track = 0.55\ncaster_track = 0.45\n\
caster_base = 0.40\ncaster_trail = 0.05\n[dynamics]\nmass = 90.0\nyaw_inertia = 6.5\nrolling_resistance = 13.0\n";

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ergo-validate-cli-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn ergo(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ergo"))
        .args(args)
        .output()
        .expect("run ergo")
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn setup(tag: &str, cycles: usize) -> (PathBuf, PathBuf) {
    let g = ChairGeometry::new(0.30, 0.55, 0.45, 0.40, 0.05).unwrap();
    let d = ChairDynamics::new(90.0, 6.5, 13.0).unwrap();
    let sess = continuous_session(g, d, cycles, &SynthOptions::default());
    let input = tmp(&format!("{tag}.csv"));
    std::fs::write(&input, sess.to_csv()).unwrap();
    let cfg = tmp(&format!("{tag}.toml"));
    std::fs::write(&cfg, USER).unwrap();
    (cfg, input)
}

#[test]
fn json_has_exactly_the_documented_shape() {
    let (cfg, input) = setup("json", 20);
    let o = ergo(&[
        "validate",
        "--config",
        s(&cfg),
        "--input",
        s(&input),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: Value = serde_json::from_slice(&o.stdout).expect("one JSON object");
    let obj = v.as_object().unwrap();
    let mut keys: Vec<_> = obj.keys().cloned().collect();
    keys.sort();
    assert_eq!(keys, ["cycles", "ire", "wsc"]);
    for m in ["ire", "wsc"] {
        let mut k: Vec<_> = v[m].as_object().unwrap().keys().cloned().collect();
        k.sort();
        assert_eq!(k, ["inward", "outward", "straight_left", "straight_right"]);
        for c in ["inward", "outward", "straight_left", "straight_right"] {
            assert!(v[m][c].as_f64().unwrap() >= 0.0, "{m}.{c}: {}", v[m][c]);
        }
    }
    let straight = v["cycles"]["straight"].as_u64().unwrap();
    let curved = v["cycles"]["curvilinear"].as_u64().unwrap();
    assert!(straight >= 5 && curved >= 3, "{v}");
    // The data came from WSC with these parameters: WSC is accurate; IRE is worse on curves.
    assert!(v["wsc"]["outward"].as_f64().unwrap() < 2.0, "{v}");
    assert!(
        v["ire"]["inward"].as_f64().unwrap() > v["wsc"]["inward"].as_f64().unwrap(),
        "{v}"
    );
    // A threshold above every yaw rate: every cycle is straight, curves are null.
    let o = ergo(&[
        "validate",
        "--config",
        s(&cfg),
        "--input",
        s(&input),
        "--json",
        "--yaw-rate-threshold",
        "100",
    ]);
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(
        v["wsc"]["outward"].is_null() && v["ire"]["inward"].is_null(),
        "{v}"
    );
    assert_eq!(v["cycles"]["curvilinear"], 0);
    assert_eq!(v["cycles"]["straight"].as_u64().unwrap(), straight + curved);
}

#[test]
fn table_plot_and_sensitivity() {
    let (cfg, input) = setup("table", 16);
    let png = tmp("fig.png");
    let svg = tmp("fig.svg");
    let o = ergo(&[
        "validate",
        "--config",
        s(&cfg),
        "--input",
        s(&input),
        "--plot",
        s(&png),
        "--sensitivity",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    for row in [
        "left wheel, straight",
        "right wheel, straight",
        "outward wheel, curves",
        "inward wheel, curves",
    ] {
        assert!(out.contains(row), "{out}");
    }
    // 15 sensitivity rows: 3 parameters × 5 changes.
    let rows = out
        .lines()
        .filter(|l| {
            l.contains(" %  ")
                && (l.starts_with("m ") || l.starts_with("I0y") || l.starts_with("Froll"))
        })
        .count();
    assert_eq!(rows, 15, "{out}");
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    let o = ergo(&[
        "validate",
        "--config",
        s(&cfg),
        "--input",
        s(&input),
        "--plot",
        s(&svg),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(
        text.contains("<svg") && text.contains("WSC model"),
        "svg content"
    );
}

#[test]
fn bad_arguments_are_usage_errors() {
    let (cfg, input) = setup("bad", 4);
    let o = ergo(&[
        "validate",
        "--config",
        s(&cfg),
        "--input",
        s(&input),
        "--plot",
        "fig.jpg",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(e.lines().count(), 1, "{e}");
    assert!(e.contains(".png or .svg"), "{e}");
    let quiet = tmp("quiet.csv");
    let mut t =
        String::from("time_s,theta_right_rad,theta_left_rad,torque_right_nm,torque_left_nm\n");
    for i in 0..1000 {
        t.push_str(&format!("{},0,0,0.1,0.1\n", i as f64 / 240.0));
    }
    std::fs::write(&quiet, t).unwrap();
    let o = ergo(&["validate", "--config", s(&cfg), "--input", s(&quiet)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no push found"));
}

#[test]
fn real_smartwheel_recording_validates_on_straight_cycles() {
    let data = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/kineticstoolkit/pushrimkinetics_propulsion.csv");
    if !data.exists() {
        eprintln!("SKIPPED: real SmartWheel data not found at {} (../shared/data is not part of the repository)", data.display());
        return;
    }
    let cfg = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/identification-chair.toml");
    let o = ergo(&[
        "validate",
        "--config",
        s(&cfg),
        "--input",
        s(&data),
        "--mirror",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["cycles"]["straight"].as_u64().unwrap() >= 10, "{v}");
    assert_eq!(v["cycles"]["curvilinear"], 0);
    assert!(v["wsc"]["outward"].is_null());
    // Mirrored: both wheels are the same data, and IRE = WSC on a straight line.
    assert_eq!(v["wsc"]["straight_left"], v["wsc"]["straight_right"]);
    let (i, w) = (
        v["ire"]["straight_left"].as_f64().unwrap(),
        v["wsc"]["straight_left"].as_f64().unwrap(),
    );
    assert!((i - w).abs() < 0.05 && w > 1.0 && w < 30.0, "{v}");
}

#[test]
fn json_keys_come_in_the_documented_order() {
    let (cfg, input) = setup("order", 8);
    let o = ergo(&[
        "validate",
        "--config",
        s(&cfg),
        "--input",
        s(&input),
        "--json",
        "--sensitivity",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    let pos = |k: &str| {
        text.find(k)
            .unwrap_or_else(|| panic!("{k} missing: {text}"))
    };
    assert!(
        pos("\"ire\"") < pos("\"wsc\"") && pos("\"wsc\"") < pos("\"cycles\""),
        "{text}"
    );
    assert!(
        pos("\"straight_left\"") < pos("\"straight_right\"")
            && pos("\"straight_right\"") < pos("\"outward\"")
    );
    let v: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["sensitivity"].as_array().unwrap().len(), 15);
    assert_eq!(v["sensitivity"][0]["parameter"], "mass");
    assert_eq!(v["sensitivity"][0]["change_percent"], -20.0);
}
