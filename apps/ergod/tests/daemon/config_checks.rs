//! `ergod --check-config`, `--check-rt` and configurations refused with exit 2.

use super::*;

fn run_status(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(ERGOD).args(args).output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn bad_configurations_exit_2_naming_key_and_line() {
    let dir = tmpdir("bad");
    let base = demo();
    let line_of =
        |text: &str, needle: &str| text.lines().position(|l| l.starts_with(needle)).unwrap() + 1;
    let cases: Vec<(&str, String, &str, &str)> = vec![
        (
            "mass",
            base.replace("mass = 99.0", "mass = 12.0"),
            "dynamics.mass",
            "mass = 12.0",
        ),
        (
            "rate",
            base.replace("rate_hz = 1000", "rate_hz = 1500"),
            "loop.rate_hz",
            "rate_hz = 1500",
        ),
        (
            "unknown",
            base.replace(
                "max_accel_rad_s2 = 60.0",
                "max_accel_rad_s2 = 60.0\nmax_jerk = 3.0",
            ),
            "max_jerk",
            "max_jerk",
        ),
        (
            "scenario",
            base.replace("scenario = \"sync-push\"", "scenario = \"moonwalk\""),
            "hardware.scenario",
            "scenario = \"moonwalk\"",
        ),
        (
            "faults",
            base.replace(
                "autostart = true",
                "autostart = true\nfaults = \"at=1s explode\"",
            ),
            "hardware.faults",
            "faults = ",
        ),
        (
            "speed",
            base.replace(
                "max_wheel_speed_rad_s = 15.0",
                "max_wheel_speed_rad_s = -3.0",
            ),
            "safety.max_wheel_speed_rad_s",
            "max_wheel_speed_rad_s",
        ),
    ];
    for (tag, text, key, at) in cases {
        let p = dir.join(format!("{tag}.toml"));
        std::fs::write(&p, &text).unwrap();
        let want = format!("{}:{}:", p.display(), line_of(&text, at));
        for mode in ["--check-config", "--config"] {
            let (rc, _, err) = run_status(&[mode, p.to_str().unwrap()]);
            assert_eq!(rc, 2, "{tag} {mode}: {err}");
            assert!(
                err.contains(&want) && err.contains(key),
                "{tag} {mode}: {err}"
            );
            assert_eq!(err.lines().count(), 1, "one line on stderr: {err}");
        }
    }
    // A missing safety limit without a project default is named.
    let text: String = base
        .lines()
        .filter(|l| !l.starts_with("drive_watchdog_ms"))
        .map(|l| format!("{l}\n"))
        .collect();
    let p = dir.join("missing.toml");
    std::fs::write(&p, text).unwrap();
    let (rc, _, err) = run_status(&["--config", p.to_str().unwrap()]);
    assert_eq!(rc, 2);
    assert!(err.contains("drive_watchdog_ms"), "{err}");
    // A file that does not exist.
    let (rc, _, err) = run_status(&["--check-config", "/nonexistent/user.toml"]);
    assert_eq!(rc, 2, "{err}");
}

#[test]
fn over_budget_schedule_is_refused_with_its_computed_load() {
    let text = demo()
        .replace("rate_hz = 1000", "rate_hz = 2000")
        .replace("bitrate = 1000000", "bitrate = 500000");
    let p = tmpdir("budget").join("budget.toml");
    std::fs::write(&p, &text).unwrap();
    let (rc, _, err) = run_status(&["--config", p.to_str().unwrap()]);
    assert_eq!(rc, 2, "{err}");
    assert!(err.contains("loop.rate_hz = 2000"), "{err}");
    assert!(
        err.contains("bus load 162.") && err.contains("85 %"),
        "{err}"
    );
}

#[test]
fn check_config_prints_a_summary_of_every_file_in_config() {
    for name in ["demo.toml", "vcan.toml"] {
        let p = repo().join("config").join(name);
        let (rc, out, err) = run_status(&["--check-config", p.to_str().unwrap()]);
        assert_eq!(rc, 0, "{name}: {err}");
        assert!(
            out.contains("valid") && out.contains("worst-case bus load 40.9 %"),
            "{out}"
        );
        assert!(out.contains("safety: max speed 15 rad/s"), "{out}");
    }
}

#[test]
fn check_rt_reports_what_to_fix() {
    let (rc, out, _) = run_status(&["--check-rt"]);
    // Which items this machine fails depends on the machine; the report's shape does not.
    assert!(rc == 0 || rc == 1, "{rc}");
    for topic in ["kernel", "core", "memlock", "rtprio", "governor"] {
        assert!(out.contains(topic), "{topic} missing:\n{out}");
    }
    assert_eq!(rc == 0, !out.contains("[FIX ]"), "{out}");
}
