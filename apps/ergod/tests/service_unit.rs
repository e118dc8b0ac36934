//! `config/ergod.service`: the settings the daemon relies on are there, and systemd
//! itself accepts the file (`systemd-analyze verify`, where installed).

use std::collections::HashMap;
use std::path::Path;
use std::process::Command;

fn unit_text() -> String {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/ergod.service");
    std::fs::read_to_string(&p).unwrap()
}

/// `section -> key -> values` (a key may repeat).
fn parse(text: &str) -> HashMap<String, HashMap<String, Vec<String>>> {
    let mut out: HashMap<String, HashMap<String, Vec<String>>> = HashMap::new();
    let mut section = String::new();
    for line in text.lines().map(str::trim) {
        if line.is_empty() || line.starts_with('#') || line.starts_with(';') {
            continue;
        }
        if let Some(s) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            section = s.to_string();
            continue;
        }
        let (k, v) = line.split_once('=').expect("key=value");
        out.entry(section.clone())
            .or_default()
            .entry(k.trim().to_string())
            .or_default()
            .push(v.trim().to_string());
    }
    out
}

#[test]
fn unit_has_what_the_daemon_needs() {
    let u = parse(&unit_text());
    let svc = &u["Service"];
    let one = |k: &str| -> &str {
        let v = svc
            .get(k)
            .unwrap_or_else(|| panic!("[Service] {k} missing"));
        assert_eq!(v.len(), 1, "{k} given {} times", v.len());
        &v[0]
    };
    // READY=1 / WATCHDOG=1 / STATUS= from ergod's supervisor thread.
    assert_eq!(one("Type"), "notify");
    assert_eq!(one("NotifyAccess"), "main");
    assert!(one("WatchdogSec").ends_with("ms") || one("WatchdogSec").ends_with('s'));
    assert_eq!(one("Restart"), "on-failure");
    // SIGTERM is the safe-stop ramp.
    assert_eq!(one("KillSignal"), "SIGTERM");
    // SCHED_FIFO at the default priority 80 and mlockall need these.
    let rtprio: u32 = one("LimitRTPRIO").parse().unwrap();
    assert!(
        rtprio >= 80,
        "LimitRTPRIO {rtprio} < the default loop priority 80"
    );
    assert_eq!(one("LimitMEMLOCK"), "infinity");
    let caps: Vec<&str> = one("AmbientCapabilities").split_whitespace().collect();
    for c in ["CAP_SYS_NICE", "CAP_IPC_LOCK"] {
        assert!(caps.contains(&c), "AmbientCapabilities lacks {c}");
    }
    // iceoryx2's shared memory must survive the service user's logout/restart.
    assert_eq!(one("RemoveIPC"), "no");
    assert!(one("RestrictAddressFamilies").contains("AF_CAN"));
    assert!(one("ExecStart").ends_with("ergod --config /etc/ergod/user.toml"));
    assert!(one("ExecStartPre").contains("ergod --check-config"));
}

#[test]
fn systemd_accepts_the_unit() {
    if Command::new("systemd-analyze")
        .arg("--version")
        .output()
        .is_err()
    {
        eprintln!("systemd-analyze not installed: only the key checks ran");
        return;
    }
    // The unit names the installed path; point it at the binary cargo just built.
    let dir = std::env::temp_dir().join(format!("ergod-unit-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let unit = dir.join("ergod.service");
    let text = unit_text().replace("/usr/local/bin/ergod", env!("CARGO_BIN_EXE_ergod"));
    std::fs::write(&unit, text).unwrap();
    let out = Command::new("systemd-analyze")
        .args(["verify", "--man=no"])
        .arg(&unit)
        .output()
        .unwrap();
    let said =
        String::from_utf8_lossy(&out.stderr).to_string() + &String::from_utf8_lossy(&out.stdout);
    // systemd-analyze exits 0 on unknown keys or bad values and only warns, naming the
    // file and line: any line about our file is a defect.
    let about_unit: Vec<&str> = said
        .lines()
        .filter(|l| l.contains("ergod.service"))
        .collect();
    assert!(
        out.status.success() && about_unit.is_empty(),
        "systemd-analyze verify: {said}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
