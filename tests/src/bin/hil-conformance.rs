//! HIL helper: runs the drivers crate's transport conformance suite
//! (`ergo_drivers::conformance`, the same cases `cargo test` runs against the
//! in-process transport) against two real SocketCAN sockets on a vcan interface,
//! once with classic sockets and once with CAN FD sockets.
//!
//! `hil-conformance [--iface vcan0] [--flood N]`: prints one line per case and a
//! `N passed, N failed` line per socket kind; exit 0 only if every case passed.

use std::process::ExitCode;
use std::time::Duration;

use ergo_drivers::{conformance, SocketCanConfig, SocketCanTransport};

fn main() -> ExitCode {
    let mut iface = String::from("vcan0");
    // Generous bounds: the VM emulates the CPU (TCG); these only stop a hang.
    let mut opts = conformance::Options {
        max_wait: Duration::from_secs(30),
        ..Default::default()
    };
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let value = |args: &mut dyn Iterator<Item = String>, what: &str| {
            args.next().ok_or_else(|| format!("{what} needs a value"))
        };
        let r: Result<(), String> = match a.as_str() {
            "--iface" => value(&mut args, "--iface").map(|v| iface = v),
            "--flood" => value(&mut args, "--flood").and_then(|v| {
                v.parse()
                    .map(|n| opts.flood_frames = n)
                    .map_err(|_| format!("--flood: '{v}' is not a frame count"))
            }),
            "-h" | "--help" => {
                println!("usage: hil-conformance [--iface IFACE] [--flood N]");
                return ExitCode::SUCCESS;
            }
            other => Err(format!("unknown argument '{other}'")),
        };
        if let Err(e) = r {
            eprintln!("hil-conformance: {e} (usage: hil-conformance [--iface IFACE] [--flood N])");
            return ExitCode::from(2);
        }
    }

    let mut failed = 0;
    for fd in [false, true] {
        let kind = if fd {
            "CAN FD sockets"
        } else {
            "classic sockets"
        };
        let cfg = SocketCanConfig::new(iface.as_str()).with_fd(fd);
        // Fail the case run cleanly if the interface cannot be opened at all.
        if let Err(e) = SocketCanTransport::open(&cfg) {
            eprintln!("hil-conformance: {kind}: {e}");
            return ExitCode::FAILURE;
        }
        let report = conformance::run_all(
            || {
                // Opening succeeded just above; a failure now is an environment error.
                let open = || SocketCanTransport::open(&cfg).expect("reopen the vcan socket");
                (open(), open())
            },
            &opts,
        );
        println!("== transport conformance on {iface}, {kind}");
        println!("{report}");
        failed += report.failed();
    }
    if failed == 0 {
        println!("hil-conformance: OK");
        ExitCode::SUCCESS
    } else {
        println!("hil-conformance: {failed} case(s) FAILED");
        ExitCode::FAILURE
    }
}
