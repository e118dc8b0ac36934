//! `ergo-sim --profile cia402`: the simulated CiA 402 rig (two drives, the moment
//! sensor) on one SocketCAN interface, or one per side with `--iface-left`.

use crate::{fail, Args};
use ergo_can_codec::busload::BusTiming;
use ergo_can_codec::Side;
use ergo_canopen::NodeId;
use ergo_drivers::{CanTransport, SocketCanConfig, SocketCanTransport};
use ergo_sim_hw::cia402::{Cia402Rig, Cia402RigConfig, SensorLayout};
use ergo_sim_hw::realtime::{self, PacingStats};
use ergo_sim_hw::Scenario;
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;

fn status_line<T: CanTransport>(rig: &Cia402Rig<T>, p: &PacingStats, tag: &str) -> String {
    let c = rig.counters();
    let mut s = format!(
        "ergo-sim: {tag} profile=cia402 t={:.3} rx={} tx={} tx_bus_overrun={} tx_errors={}",
        rig.time_s(),
        c.rx_frames,
        c.tx_frames,
        c.tx_bus_overrun,
        c.tx_errors
    );
    for k in 0..rig.bus_count() {
        let b = rig.bus_stats(k).unwrap_or_default();
        s += &format!(" bus{k}_load={:.1}%", b.load_last_window * 100.0);
    }
    for (name, side) in [("right", Side::Right), ("left", Side::Left)] {
        let v = rig.side(side);
        let d = rig.drive(side);
        let nc = d.core().counters;
        s += &format!(
            " {name}_state={} {name}_nmt={} {name}_speed={:.4} {name}_sdo={} {name}_syncs={} \
             {name}_emcy={} {name}_refused={} {name}_hb_events={} {name}_abort_connection={}",
            v.state.name(),
            v.nmt.name(),
            v.speed_rad_s,
            nc.sdo_requests,
            nc.syncs,
            nc.emcys,
            d.counters().refused_commands,
            nc.heartbeat_events,
            d.counters().abort_connection_reactions,
        );
    }
    s + &format!(
        " periods={} late={} resyncs={}",
        p.periods, p.late_periods, p.resyncs
    )
}

fn node(v: u8, what: &str) -> Result<NodeId, ExitCode> {
    NodeId::new(v).map_err(|e| fail(format!("{what}: {e}")))
}

/// Runs the rig until a signal or the end of `--duration`.
pub fn run(args: &Args, scenario: Scenario, stop: &AtomicBool) -> ExitCode {
    let events = match parse_events(&args.faults) {
        Ok(e) => e,
        Err(e) => return fail(e),
    };
    if !(args.rate.is_finite() && args.rate > 0.0 && args.rate <= args.physics_rate as f64) {
        return fail(format!(
            "--rate {}: the pacing period must be > 0 Hz and at most the physics rate ({} Hz)",
            args.rate, args.physics_rate
        ));
    }
    let mut cfg = Cia402RigConfig {
        physics_rate_hz: args.physics_rate,
        fd: args.fd,
        bus_timing: if args.fd {
            BusTiming::FD_1M_5M
        } else {
            BusTiming::CLASSIC_1M
        },
        rx_poll_interval_ns: args.rx_poll_us as u64 * 1000,
        min_consumer_ms: args.min_watchdog_ms,
        ..Cia402RigConfig::default()
    };
    cfg.rollers[0].seed = args.seed.wrapping_mul(2);
    cfg.rollers[1].seed = args.seed.wrapping_mul(2).wrapping_add(1);
    let ids = (|| -> Result<_, ExitCode> {
        Ok((
            node(args.node_right, "--node-right")?,
            node(args.node_left, "--node-left")?,
            node(args.sensor_node, "--sensor-node")?,
        ))
    })();
    let (right, left, sensor) = match ids {
        Ok(v) => v,
        Err(code) => return code,
    };
    cfg.drive_nodes = [right, left];
    let per_side = args.iface_left.is_some();
    cfg.sensors = if per_side {
        let Some(second) = args
            .sensor_node
            .checked_add(1)
            .and_then(|v| NodeId::new(v).ok())
        else {
            return fail("--sensor-node: with --iface-left the left sensor is --sensor-node + 1, which must be at most 127");
        };
        SensorLayout::PerSide([sensor, second])
    } else {
        SensorLayout::TwoChannel(sensor)
    };
    if let Err(e) = cfg.validate(per_side) {
        return fail(e);
    }
    let open = |iface: &str| {
        SocketCanTransport::open(&SocketCanConfig::new(iface.to_string()).with_fd(args.fd))
    };
    let rig = match &args.iface_left {
        None => {
            let bus = match open(&args.iface) {
                Ok(t) => t,
                Err(e) => return fail(e),
            };
            Cia402Rig::new(cfg, scenario, bus)
        }
        Some(left_iface) => {
            let Some(second) = args
                .sensor_node
                .checked_add(1)
                .and_then(|v| NodeId::new(v).ok())
            else {
                return fail("--sensor-node: with --iface-left the left sensor is --sensor-node + 1, which must be ≤ 127");
            };
            cfg.sensors = SensorLayout::PerSide([sensor, second]);
            let (a, b) = match (open(&args.iface), open(left_iface)) {
                (Ok(a), Ok(b)) => (a, b),
                (Err(e), _) | (_, Err(e)) => return fail(e),
            };
            Cia402Rig::new_per_side(cfg, scenario, [a, b])
        }
    };
    let rig = match rig {
        Ok(r) => r,
        Err(e) => return fail(e),
    };
    let mut rig = Scripted {
        rig,
        events,
        next: 0,
    };
    eprintln!(
        "ergo-sim: running profile=cia402 on {}{} drives={},{} sensor={} scenario={} physics={} Hz fd={} time_scale={}",
        args.iface,
        args.iface_left.as_deref().map(|l| format!(",{l}")).unwrap_or_default(),
        right,
        left,
        sensor,
        args.scenario,
        args.physics_rate,
        args.fd,
        args.time_scale
    );

    let opts = args.pacing();
    let stats = realtime::run(&mut rig, &opts, stop, |r, p| {
        eprintln!("{}", status_line(&r.rig, p, "status"))
    });
    eprintln!("{}", status_line(&rig.rig, &stats, "final"));
    ExitCode::SUCCESS
}

/// A CiA 402 fault injection (`--fault "at=6s emcy=left:2310"`,
/// `--fault "at=4s mute-heartbeat=right"`), in simulated time.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Event {
    /// The drive of a side faults with this EMCY code.
    Emcy(Side, u16),
    /// The drive of a side stops sending heartbeats.
    MuteHeartbeat(Side),
}

fn side_of(s: &str) -> Result<Side, String> {
    match s {
        "right" => Ok(Side::Right),
        "left" => Ok(Side::Left),
        _ => Err(format!("{s:?}: side must be right or left")),
    }
}

fn parse_events(specs: &[String]) -> Result<Vec<(u64, Event)>, String> {
    let mut out = Vec::new();
    for spec in specs
        .iter()
        .flat_map(|s| s.split(';'))
        .map(str::trim)
        .filter(|s| !s.is_empty())
    {
        let bad = |why: &str| {
            format!("--fault {spec:?}: {why} (CiA 402: \"at=6s emcy=left:2310\" or \"at=4s mute-heartbeat=right\")")
        };
        let mut at = None;
        let mut ev = None;
        for tok in spec.split_whitespace() {
            let (k, v) = tok
                .split_once('=')
                .ok_or_else(|| bad("key=value expected"))?;
            match k {
                "at" => {
                    let t: f64 = v
                        .strip_suffix('s')
                        .unwrap_or(v)
                        .parse()
                        .map_err(|_| bad("at=SECONDS"))?;
                    if !(t.is_finite() && t >= 0.0) {
                        return Err(bad("at must be >= 0"));
                    }
                    at = Some((t * 1e9) as u64);
                }
                "emcy" => {
                    let (side, code) = v.split_once(':').ok_or_else(|| bad("emcy=SIDE:HEXCODE"))?;
                    let code = u16::from_str_radix(code.trim_start_matches("0x"), 16)
                        .map_err(|_| bad("EMCY code in hex"))?;
                    if code == 0 {
                        return Err(bad("EMCY code 0 is the error reset"));
                    }
                    ev = Some(Event::Emcy(side_of(side).map_err(|e| bad(&e))?, code));
                }
                "mute-heartbeat" => {
                    ev = Some(Event::MuteHeartbeat(side_of(v).map_err(|e| bad(&e))?))
                }
                _ => return Err(bad("unknown key")),
            }
        }
        match (at, ev) {
            (Some(t), Some(e)) => out.push((t, e)),
            _ => return Err(bad("needs at= and one event")),
        }
    }
    out.sort_by_key(|e| e.0);
    Ok(out)
}

/// The rig with its scheduled injections.
struct Scripted<T: CanTransport> {
    rig: Cia402Rig<T>,
    events: Vec<(u64, Event)>,
    next: usize,
}

impl<T: CanTransport> realtime::SimulatedTime for Scripted<T> {
    fn time_ns(&self) -> u64 {
        self.rig.time_ns()
    }
    fn step_ns(&mut self, dt_ns: u64) {
        self.rig.step_ns(dt_ns);
        while let Some(&(t, e)) = self.events.get(self.next) {
            if t > self.rig.time_ns() {
                break;
            }
            self.next += 1;
            match e {
                Event::Emcy(side, code) => self
                    .rig
                    .inject_drive_fault(side, ergo_canopen::EmcyCode(code)),
                Event::MuteHeartbeat(side) => {
                    let n = self.rig.drive(side).node();
                    self.rig.set_heartbeat_suppressed(n, true);
                }
            }
            eprintln!("ergo-sim: injected {e:?} at t={:.3}", self.rig.time_s());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cia402_fault_specs_parse_in_simulated_time_order_and_bad_ones_are_refused() {
        let e = parse_events(&["at=6s emcy=left:2310; at=4s mute-heartbeat=right".into()]).unwrap();
        assert_eq!(
            e,
            vec![
                (4_000_000_000, Event::MuteHeartbeat(Side::Right)),
                (6_000_000_000, Event::Emcy(Side::Left, 0x2310)),
            ]
        );
        for bad in [
            "emcy=left:2310",
            "at=1s",
            "at=1s emcy=middle:2310",
            "at=1s emcy=left:0",
            "at=-1s mute-heartbeat=left",
            "at=1s freeze=1s",
        ] {
            assert!(parse_events(&[bad.into()]).is_err(), "{bad}");
        }
    }
}
