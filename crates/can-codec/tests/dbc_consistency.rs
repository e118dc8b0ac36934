//! config/ergometer.dbc states the same IDs, DLCs and scales as the codec (checked
//! without python; the cantools test in ergo-drivers decodes real frames with it).
use ergo_can_codec::{ids, units};

fn dbc() -> String {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/ergometer.dbc");
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// `(id, name, dlc)` of every `BO_` line.
fn messages(text: &str) -> Vec<(u16, String, u8)> {
    text.lines()
        .filter_map(|l| l.strip_prefix("BO_ "))
        .map(|rest| {
            let mut it = rest.split_whitespace();
            let id = it.next().unwrap().parse().unwrap();
            let name = it.next().unwrap().trim_end_matches(':').to_string();
            let dlc = it.next().unwrap().parse().unwrap();
            (id, name, dlc)
        })
        .collect()
}

/// The `SG_` line of `signal` inside message `id`.
fn signal(text: &str, id: u16, signal: &str) -> String {
    let mut inside = false;
    for l in text.lines() {
        if let Some(rest) = l.strip_prefix("BO_ ") {
            inside = rest.split_whitespace().next() == Some(&id.to_string());
            continue;
        }
        if inside {
            if let Some(s) = l.trim().strip_prefix("SG_ ") {
                if s.split_whitespace().next() == Some(signal) {
                    return s.to_string();
                }
            }
        }
    }
    panic!("signal {signal} of 0x{id:03X} not in the DBC");
}

#[test]
fn dbc_ids_and_lengths_match_the_codec() {
    let text = dbc();
    let msgs = messages(&text);
    let mut want: Vec<(u16, u8)> = vec![
        (ids::DRIVE_CONTROL, ids::len::DRIVE_CONTROL),
        (ids::DRIVE_CONFIG, ids::len::DRIVE_CONFIG),
        (ids::FAULT_REPORT_RIGHT, ids::len::FAULT_REPORT),
        (ids::FAULT_REPORT_LEFT, ids::len::FAULT_REPORT),
        (ids::VELOCITY_COMMAND, ids::len::VELOCITY_COMMAND),
        (ids::ROLLER_STATUS_RIGHT, ids::len::ROLLER_STATUS),
        (ids::ROLLER_STATUS_LEFT, ids::len::ROLLER_STATUS),
        (ids::HOST_HEARTBEAT, ids::len::HOST_HEARTBEAT),
        (ids::DRIVE_HEARTBEAT_RIGHT, ids::len::DRIVE_HEARTBEAT),
        (ids::DRIVE_HEARTBEAT_LEFT, ids::len::DRIVE_HEARTBEAT),
    ];
    want.sort();
    let mut got: Vec<(u16, u8)> = msgs.iter().map(|(i, _, d)| (*i, *d)).collect();
    got.sort();
    assert_eq!(got, want);
    // Every message ends with its CRC byte and has an alive counter.
    for (id, name, dlc) in &msgs {
        let crc = signal(&text, *id, "Crc8");
        assert!(
            crc.contains(&format!(": {}|8@1+", (*dlc as u32 - 1) * 8)),
            "{name}: {crc}"
        );
        signal(&text, *id, "AliveCounter");
    }
}

#[test]
fn dbc_scales_match_the_codec_units() {
    let text = dbc();
    let v = signal(&text, ids::VELOCITY_COMMAND, "VelocityRight");
    assert!(
        v.contains(": 0|24@1- (0.0001,0) [-100|100] \"rad/s\""),
        "{v}"
    );
    assert_eq!(units::VELOCITY_RAD_S_PER_LSB, 0.0001);
    assert_eq!(units::VELOCITY_MAX_RAD_S, 100.0);
    let v = signal(&text, ids::VELOCITY_COMMAND, "VelocityLeft");
    assert!(v.contains(": 24|24@1- (0.0001,0)"), "{v}");
    for id in [ids::ROLLER_STATUS_RIGHT, ids::ROLLER_STATUS_LEFT] {
        let m = signal(&text, id, "Moment");
        assert!(m.contains(": 32|16@1- (0.01,0)"), "{m}");
        let e = signal(&text, id, "EncoderCount");
        assert!(e.contains(": 0|32@1- (1,0)"), "{e}");
        let s = signal(&text, id, "DriveState");
        assert!(s.contains(": 48|4@1+"), "{s}");
        let a = signal(&text, id, "AliveCounter");
        assert!(a.contains(": 52|4@1+"), "{a}");
    }
    assert_eq!(units::MOMENT_NM_PER_LSB, 0.01);
    let d = signal(&text, ids::DRIVE_CONFIG, "QuickStopDecel");
    assert!(d.contains("(0.01,0)"), "{d}");
    let l = signal(&text, ids::DRIVE_CONFIG, "VelocityLimit");
    assert!(l.contains("(0.01,0) [0.01|100]"), "{l}");
    let w = signal(&text, ids::DRIVE_CONFIG, "WatchdogTimeout");
    assert!(w.contains("[1|1000] \"ms\""), "{w}");
    assert!(text.contains("CRC-8/SAE-J1850 (poly 0x1D, init 0xFF, xorout 0xFF)"));
}
