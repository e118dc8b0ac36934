//! `ergo-rig`: the one rig builder. [`Rig::build`] turns a validated
//! [`DaemonConfig`] into what the loop talks to: the roller I/O of the configured
//! profile ([`AnyIo`]: the project protocol or CANopen CiA 402) over SocketCAN (one bus,
//! or one per side) or over in-process links to the built-in simulator of that profile
//! ([`SimRig`]: the project's roller simulator or the simulated CiA 402 drives and
//! sensor). ergod, `ergo bench loop` and tests build rigs here, so the copies cannot
//! drift.
//!
//! Every type is a plain enum (static dispatch, no allocation per cycle). The built-in
//! simulators run in lock-step with the loop: the caller steps them by one period after
//! every cycle ([`SimRig::step_ns`]).

use ergo_can_codec::busload::BusTiming;
use ergo_config::{CanMode, DaemonConfig, DrivesConfig, HardwareConfig};
use ergo_drivers::{
    CanTransport, InProcEndpoint, Received, RecvError, SendError, SocketCanConfig,
    SocketCanTransport, TransportCounters,
};
use ergo_rt_loop::{
    BusLayout, Capture, Cia402Config, Cia402Io, Feedback, IoCommand, IoCounters, LoopConfig,
    MomentSensors, ProjectIo, RollerIo, StartupError, StartupReport, WriteReport,
};
use ergo_sim_hw::cia402::{Cia402Rig, Cia402RigConfig, SensorLayout};
use ergo_sim_hw::{Ergometer, ErgometerConfig, FaultScript, Scenario};

/// Capacity of each direction of the project simulator's in-process link, frames.
pub const INPROC_CAPACITY: usize = 256;
/// Capacity of each direction of a CiA 402 simulator link, frames (more frames per
/// cycle; the start-up's SDO bursts).
pub const CIA402_INPROC_CAPACITY: usize = 1024;
/// Simulated seconds the scripted user sits still after start-up, on top of the
/// calibration window: the rollers are configured, enabled and calibrated at rest
/// before the first push, as on the real rig.
pub const USER_SETTLE_S: f64 = 1.0;

/// Moves every push of `sc` later by `delay_s` (`ergo_sim_hw::Scenario::delay`).
pub fn delay_scenario(sc: &mut Scenario, delay_s: f64) {
    sc.delay(delay_s);
}

/// `sc` delayed so the scripted user sits still while the loop configures, enables
/// and calibrates ([`USER_SETTLE_S`] + the calibration window).
fn settled(mut sc: Scenario, lc: &LoopConfig) -> Scenario {
    delay_scenario(&mut sc, USER_SETTLE_S + lc.calibration_s);
    sc
}

/// The project protocol's built-in simulator for the loop configuration `lc` (status
/// at the loop rate, its heartbeat rate), with the user's `scenario` delayed until the
/// loop has calibrated; returns the loop's end of the link and the simulator. The one
/// place this simulator is assembled for a loop ([`Rig::build`] and `ergo bench loop`
/// without a configuration file).
pub fn project_simulator(
    lc: &LoopConfig,
    geometry: ergo_model::ChairGeometry,
    fd: bool,
    timing: BusTiming,
    scenario: Scenario,
    faults: &FaultScript,
) -> Result<(InProcEndpoint, Ergometer<InProcEndpoint>), RigError> {
    let (host, dev) = ergo_drivers::pair(INPROC_CAPACITY);
    let ecfg = ErgometerConfig {
        status_rate_hz: lc.rate_hz as f64,
        heartbeat_hz: lc.heartbeat_hz,
        fd,
        bus_timing: timing,
        geometry,
        ..ErgometerConfig::default()
    };
    let e = Ergometer::new(ecfg, settled(scenario, lc), faults, dev)
        .map_err(|e| RigError::Sim(e.to_string()))?;
    Ok((host, e))
}

/// One CAN link of the loop.
#[derive(Debug)]
pub enum Link {
    /// A SocketCAN interface.
    SocketCan(SocketCanTransport),
    /// The host end of an in-process link to a built-in simulator.
    InProc(InProcEndpoint),
}

impl CanTransport for Link {
    fn send(&mut self, frame: &ergo_drivers::CanFrame) -> Result<(), SendError> {
        match self {
            Link::SocketCan(t) => t.send(frame),
            Link::InProc(t) => t.send(frame),
        }
    }
    fn try_recv(&mut self) -> Result<Option<Received>, RecvError> {
        match self {
            Link::SocketCan(t) => t.try_recv(),
            Link::InProc(t) => t.try_recv(),
        }
    }
    fn counters(&self) -> TransportCounters {
        match self {
            Link::SocketCan(t) => t.counters(),
            Link::InProc(t) => t.counters(),
        }
    }
    fn supports_fd(&self) -> bool {
        match self {
            Link::SocketCan(t) => t.supports_fd(),
            Link::InProc(t) => t.supports_fd(),
        }
    }
    fn timestamp_now(&self) -> Option<core::time::Duration> {
        match self {
            Link::SocketCan(t) => t.timestamp_now(),
            Link::InProc(t) => t.timestamp_now(),
        }
    }
}

/// The roller I/O of either profile.
#[derive(Debug)]
pub enum AnyIo {
    /// The project's roller protocol.
    Project(ProjectIo<Link>),
    /// CANopen CiA 402.
    Cia402(Cia402Io<Link>),
}

impl RollerIo for AnyIo {
    fn read(&mut self, cycle: u64, fb: &mut Feedback) {
        match self {
            AnyIo::Project(io) => io.read(cycle, fb),
            AnyIo::Cia402(io) => io.read(cycle, fb),
        }
    }
    fn write(&mut self, cmd: &IoCommand) -> WriteReport {
        match self {
            AnyIo::Project(io) => io.write(cmd),
            AnyIo::Cia402(io) => io.write(cmd),
        }
    }
    fn restart_streams(&mut self, fault_reset: bool) {
        match self {
            AnyIo::Project(io) => io.restart_streams(fault_reset),
            AnyIo::Cia402(io) => io.restart_streams(fault_reset),
        }
    }
    fn counters(&self) -> IoCounters {
        match self {
            AnyIo::Project(io) => io.counters(),
            AnyIo::Cia402(io) => io.counters(),
        }
    }
}

impl AnyIo {
    /// Records every frame sent and received from now on (`--candump`).
    pub fn set_capture(&mut self, c: Capture) {
        match self {
            AnyIo::Project(io) => io.set_capture(c),
            AnyIo::Cia402(io) => io.set_capture(c),
        }
    }
}

/// A built-in simulator on the other end of the in-process links.
pub enum SimRig {
    /// The project protocol's roller simulator.
    Project(Box<Ergometer<InProcEndpoint>>),
    /// Simulated CiA 402 drives and moment sensor.
    Cia402(Box<Cia402Rig<InProcEndpoint>>),
}

impl core::fmt::Debug for SimRig {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            SimRig::Project(_) => f.write_str("SimRig::Project"),
            SimRig::Cia402(r) => write!(f, "SimRig::Cia402({r:?})"),
        }
    }
}

impl SimRig {
    /// Advances simulated time by `dt_ns`.
    pub fn step_ns(&mut self, dt_ns: u64) {
        match self {
            SimRig::Project(e) => e.step_ns(dt_ns),
            SimRig::Cia402(r) => r.step_ns(dt_ns),
        }
    }
}

/// A rig set-up failure (start-up only).
#[derive(Debug, thiserror::Error)]
pub enum RigError {
    /// `hardware.scenario` is not a simulator scenario (or its replay file is bad).
    #[error("hardware.scenario: {0}")]
    Scenario(String),
    /// `hardware.faults` does not parse or does not apply.
    #[error("hardware.faults: {0}")]
    Faults(String),
    /// A simulator refused its configuration.
    #[error("built-in simulator: {0}")]
    Sim(String),
    /// A SocketCAN interface could not be opened.
    #[error("CAN interface {iface}: {detail}")]
    Open {
        /// Interface.
        iface: String,
        /// What the driver said.
        detail: String,
    },
    /// The loop or the profile refused the configuration.
    #[error("the loop refuses its configuration: {0}")]
    Config(String),
    /// The CiA 402 start-up failed.
    #[error("CiA 402 start-up: {0}")]
    Startup(#[from] StartupError),
}

/// What the loop talks to, before the loop starts.
#[derive(Debug)]
pub struct Rig {
    /// The roller I/O.
    pub io: AnyIo,
    /// The built-in simulator, if any.
    pub sim: Option<SimRig>,
    /// Interface name of each bus (for captures); `sim0`/`sim1` for the simulator.
    pub interfaces: Vec<String>,
}

fn open(iface: &str, fd: bool) -> Result<Link, RigError> {
    let sc = SocketCanConfig::new(iface.to_string()).with_fd(fd);
    SocketCanTransport::open(&sc)
        .map(Link::SocketCan)
        .map_err(|e| RigError::Open {
            iface: iface.to_string(),
            detail: e.to_string(),
        })
}

/// The simulated CiA 402 drives and moment sensor for the profile `c` and the loop
/// configuration `lc`, on one in-process link per bus of `c`, with the user's `scenario`
/// delayed until the loop has calibrated; returns the loop's ends of the links (one per
/// bus, right side first) and the simulator. The one place this simulator is assembled
/// for a loop ([`Rig::build`] and the loop's lock-step tests).
pub fn cia402_simulator(
    c: &Cia402Config,
    lc: &LoopConfig,
    geometry: ergo_model::ChairGeometry,
    fd: bool,
    timing: BusTiming,
    scenario: Scenario,
) -> Result<(Vec<InProcEndpoint>, Cia402Rig<InProcEndpoint>), RigError> {
    let rc = Cia402RigConfig {
        drive_nodes: c.drive_nodes,
        sensors: match c.sensors {
            MomentSensors::TwoChannel(n) => SensorLayout::TwoChannel(n),
            MomentSensors::PerSide(ns) => SensorLayout::PerSide(ns),
        },
        fd,
        bus_timing: timing,
        geometry,
        ..Cia402RigConfig::default()
    };
    let sc = settled(scenario, lc);
    let (h0, d0) = ergo_drivers::pair(CIA402_INPROC_CAPACITY);
    let rig = match c.buses {
        BusLayout::PerSide => {
            let (h1, d1) = ergo_drivers::pair(CIA402_INPROC_CAPACITY);
            Cia402Rig::new_per_side(rc, sc, [d0, d1]).map(|r| (vec![h0, h1], r))
        }
        BusLayout::One => Cia402Rig::new(rc, sc, d0).map(|r| (vec![h0], r)),
    };
    rig.map_err(|e| RigError::Sim(e.to_string()))
}

fn bus_timing(cfg: &DaemonConfig) -> BusTiming {
    BusTiming {
        nominal_bps: cfg.can.bitrate as f64,
        data_bps: cfg.can.data_bitrate as f64,
    }
}

impl Rig {
    /// Builds the links, the profile's I/O and, for `hardware.kind = "sim"`, the
    /// simulator of that profile. Sends nothing yet (see [`Rig::start_up`]).
    pub fn build(cfg: &DaemonConfig) -> Result<Rig, RigError> {
        Self::build_with(cfg, &cfg.control)
    }

    /// As [`Rig::build`], with the loop configuration `lc` instead of `cfg.control`
    /// (the benchmark loosens a few limits).
    pub fn build_with(cfg: &DaemonConfig, lc: &LoopConfig) -> Result<Rig, RigError> {
        let fd = cfg.can.mode == CanMode::Fd;
        let sim = match &cfg.hardware {
            HardwareConfig::SocketCan => None,
            HardwareConfig::Sim {
                scenario, faults, ..
            } => {
                // Delayed once, where each simulator is assembled (`settled`).
                let sc = Scenario::parse(scenario, false)
                    .map_err(|e| RigError::Scenario(e.to_string()))?;
                Some((sc, faults.clone()))
            }
        };
        match &cfg.drives {
            DrivesConfig::Project => {
                let (link, sim) = match sim {
                    None => (open(cfg.can.interface.as_deref().unwrap_or(""), fd)?, None),
                    Some((sc, faults)) => {
                        let script = if faults.trim().is_empty() {
                            FaultScript::new()
                        } else {
                            FaultScript::parse(&faults)
                                .map_err(|e| RigError::Faults(e.to_string()))?
                        };
                        let (host, e) = project_simulator(
                            lc,
                            cfg.model.geometry,
                            fd,
                            bus_timing(cfg),
                            sc,
                            &script,
                        )?;
                        (Link::InProc(host), Some(SimRig::Project(Box::new(e))))
                    }
                };
                let interfaces = vec![cfg.can.interface.clone().unwrap_or_else(|| "sim0".into())];
                let io = ProjectIo::new(link, lc).map_err(|e| RigError::Config(e.to_string()))?;
                Ok(Rig {
                    io: AnyIo::Project(io),
                    sim,
                    interfaces,
                })
            }
            DrivesConfig::Cia402 {
                cfg: c,
                left_interface,
            } => {
                let n = c.buses.count();
                let (links, sim, interfaces) = match sim {
                    None => {
                        let mut names = vec![cfg.can.interface.clone().unwrap_or_default()];
                        if c.buses == BusLayout::PerSide {
                            names.push(left_interface.clone().unwrap_or_default());
                        }
                        let links = names
                            .iter()
                            .map(|i| open(i, fd))
                            .collect::<Result<Vec<_>, _>>()?;
                        (links, None, names)
                    }
                    Some((sc, faults)) => {
                        if !faults.trim().is_empty() {
                            return Err(RigError::Faults(
                                "fault scripts drive the project protocol's simulator; the CiA \
                                 402 simulator takes none (remove hardware.faults)"
                                    .into(),
                            ));
                        }
                        let (hosts, rig) =
                            cia402_simulator(c, lc, cfg.model.geometry, fd, bus_timing(cfg), sc)?;
                        let links = hosts.into_iter().map(Link::InProc).collect();
                        let names = (0..n).map(|k| format!("sim{k}")).collect();
                        (links, Some(SimRig::Cia402(Box::new(rig))), names)
                    }
                };
                let io = Cia402Io::new(links, *c, lc, fd)
                    .map_err(|e| RigError::Config(e.to_string()))?;
                Ok(Rig {
                    io: AnyIo::Cia402(io),
                    sim,
                    interfaces,
                })
            }
        }
    }

    /// The profile's start-up before the loop (CiA 402: NMT and SDO configuration; the
    /// project protocol configures its drives from the loop and needs none). With the
    /// built-in simulator, time passes by stepping it; on SocketCAN by sleeping.
    pub fn start_up(&mut self) -> Result<Option<StartupReport>, RigError> {
        let AnyIo::Cia402(io) = &mut self.io else {
            return Ok(None);
        };
        let rep = match &mut self.sim {
            Some(sim) => io.start_up(&mut |ns| sim.step_ns(ns))?,
            None => {
                io.start_up(&mut |ns| std::thread::sleep(core::time::Duration::from_nanos(ns)))?
            }
        };
        Ok(Some(rep))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scenarios_are_delayed() {
        let mut sc = Scenario::parse("coast-down", false).unwrap();
        delay_scenario(&mut sc, 2.0);
        assert!(matches!(sc, Scenario::CoastDown { start_s, .. } if start_s == 2.5));
    }
}
