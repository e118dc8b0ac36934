//! The daemon's full check of its configuration (`--check-config` and start-up) and
//! the choice of the world it runs in.

use ergo_config::{ConfigError, ConfigSource, DaemonConfig, HardwareConfig, WorldConfig};

/// Full validation, as `--check-config` and the daemon do it: the file, the loop's
/// own check, the simulator's scenario and fault script (with key and line).
pub fn check(src: &ConfigSource) -> Result<DaemonConfig, ConfigError> {
    // The loop's own rules already ran inside (one home for each rule).
    let cfg = src.daemon()?;
    if let HardwareConfig::Sim {
        scenario, faults, ..
    } = &cfg.hardware
    {
        if let Err(e) = ergo_sim_hw::Scenario::parse(scenario, false) {
            return Err(src.invalid(
                "hardware.scenario",
                cfg.scenario_span.clone().unwrap_or(0..0),
                format!("{scenario:?}"),
                e.to_string(),
            ));
        }
        if !faults.trim().is_empty()
            && matches!(cfg.drives, ergo_config::DrivesConfig::Cia402 { .. })
        {
            return Err(src.invalid(
                "hardware.faults",
                cfg.faults_span.clone().unwrap_or(0..0),
                format!("{faults:?}"),
                "fault scripts drive the project protocol's simulator; the built-in CiA 402 \
                 simulator takes none (remove hardware.faults, or use ergo-sim --profile cia402 \
                 --fault over vcan)",
            ));
        }
        if !faults.trim().is_empty() {
            if let Err(e) = ergo_sim_hw::FaultScript::parse(faults) {
                return Err(src.invalid(
                    "hardware.faults",
                    cfg.faults_span.clone().unwrap_or(0..0),
                    format!("{faults:?}"),
                    e.to_string(),
                ));
            }
        }
    }
    Ok(cfg)
}

/// The world the daemon runs in: `--world FILE` or the config's `[world]` (both at
/// once is an error naming the section's line), else level ground.
pub fn world(
    src: &ConfigSource,
    cfg: &DaemonConfig,
    file: Option<&std::path::Path>,
) -> Result<Option<WorldConfig>, ConfigError> {
    match (file, &cfg.world) {
        (Some(path), Some(_)) => {
            let span = src.raw.world.as_ref().map(|w| w.span()).unwrap_or(0..0);
            Err(src.invalid(
                "world",
                span,
                "[world]",
                format!(
                    "--world {} gives the world too: remove the [world] section or the \
                     --world option (one world at a time)",
                    path.display()
                ),
            ))
        }
        (Some(path), None) => ergo_config::load_world_file(path).map(Some),
        (None, w) => Ok(w.clone()),
    }
}
