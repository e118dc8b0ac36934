//! One function per daemon section: `[hardware]`, `[can]` and `[telemetry]`.

use std::fmt;
use std::ops::Range;

use super::{
    CanConfig, CanMode, HardwareConfig, RawCan, RawHardware, RawTelemetry, TelemetryConfig,
    DEFAULT_CONTROL_SERVICE, DEFAULT_TELEMETRY_SERVICE, S, V,
};
use crate::ConfigError;

pub(super) type HardwareParts = (HardwareConfig, Option<Range<usize>>, Option<Range<usize>>);

pub(super) fn hardware(v: &V, h: &RawHardware) -> Result<HardwareParts, ConfigError> {
    let sim_only = |key: &str, span: Range<usize>, val: &dyn fmt::Display| {
        v.err(
            key,
            span,
            val,
            "only meaningful with hardware.kind = \"sim\"; remove it",
        )
    };
    match h.kind.get_ref().as_str() {
        "sim" => {
            let sc = h.scenario.as_ref().ok_or_else(|| {
                v.err(
                    "hardware.scenario",
                    h.kind.span(),
                    "(missing)",
                    "the simulator needs a scripted-user scenario, e.g. scenario = \"sync-push\"",
                )
            })?;
            let scenario = v.name("hardware.scenario", sc)?;
            Ok((
                HardwareConfig::Sim {
                    scenario,
                    autostart: h.autostart.as_ref().map(|b| *b.get_ref()).unwrap_or(false),
                    faults: h
                        .faults
                        .as_ref()
                        .map(|f| f.get_ref().clone())
                        .unwrap_or_default(),
                },
                Some(sc.span()),
                h.faults.as_ref().map(|f| f.span()),
            ))
        }
        "socketcan" => {
            if let Some(s) = &h.scenario {
                return Err(sim_only("hardware.scenario", s.span(), s.get_ref()));
            }
            if let Some(s) = &h.autostart {
                return Err(sim_only("hardware.autostart", s.span(), s.get_ref()));
            }
            if let Some(s) = &h.faults {
                return Err(sim_only("hardware.faults", s.span(), s.get_ref()));
            }
            Ok((HardwareConfig::SocketCan, None, None))
        }
        other => Err(v.err(
            "hardware.kind",
            h.kind.span(),
            format!("{other:?}"),
            "must be \"sim\" (built-in roller simulator) or \"socketcan\"",
        )),
    }
}

pub(super) fn can(v: &V, c: &RawCan, hardware: &HardwareConfig) -> Result<CanConfig, ConfigError> {
    let interface = match &c.interface {
        Some(i) => Some(interface_name(v, "can.interface", i)?),
        None if *hardware == HardwareConfig::SocketCan => {
            return Err(v.err(
                "can.interface",
                c.mode.span(),
                "(missing)",
                "required with hardware.kind = \"socketcan\", e.g. interface = \"can0\"",
            ))
        }
        None => None,
    };
    let mode = match c.mode.get_ref().as_str() {
        "classic" => CanMode::Classic,
        "fd" => CanMode::Fd,
        other => {
            return Err(v.err(
                "can.mode",
                c.mode.span(),
                format!("{other:?}"),
                "must be \"classic\" or \"fd\"",
            ))
        }
    };
    let bitrate = v.int_in(
        "can.bitrate",
        &c.bitrate,
        10_000,
        1_000_000,
        "nominal bit rate must be 10000..=1000000 bit/s",
    )? as u32;
    let data_bitrate = match (mode, &c.data_bitrate) {
        (CanMode::Fd, Some(b)) => v.int_in(
            "can.data_bitrate",
            b,
            bitrate as i64,
            12_000_000,
            "CAN FD data bit rate must be at least can.bitrate and at most 12000000 bit/s",
        )? as u32,
        (CanMode::Fd, None) => {
            return Err(v.err(
                "can.data_bitrate",
                c.mode.span(),
                "(missing)",
                "required with mode = \"fd\", e.g. data_bitrate = 5000000",
            ))
        }
        (CanMode::Classic, Some(b)) => {
            return Err(v.err(
                "can.data_bitrate",
                b.span(),
                b.get_ref(),
                "only meaningful with mode = \"fd\"; remove it",
            ))
        }
        (CanMode::Classic, None) => bitrate,
    };
    Ok(CanConfig {
        interface,
        mode,
        bitrate,
        data_bitrate,
    })
}

/// A network interface name (IFNAMSIZ is 16 including the NUL).
pub(crate) fn interface_name(v: &V, key: &str, i: &S<String>) -> Result<String, ConfigError> {
    let s = i.get_ref();
    if s.is_empty() || s.len() > 15 || s.contains(['/', ' ', '\0']) {
        return Err(v.err(
            key,
            i.span(),
            format!("{s:?}"),
            "must be a network interface name of 1..=15 characters, e.g. \"can0\"",
        ));
    }
    Ok(s.clone())
}

pub(super) fn telemetry(
    v: &V,
    t: &Option<S<RawTelemetry>>,
) -> Result<TelemetryConfig, ConfigError> {
    let Some(t) = t else {
        return Ok(TelemetryConfig {
            enabled: true,
            service: DEFAULT_TELEMETRY_SERVICE.to_string(),
            control_service: DEFAULT_CONTROL_SERVICE.to_string(),
        });
    };
    let t = t.get_ref();
    let service = match &t.service {
        Some(n) => v.name("telemetry.service", n)?,
        None => DEFAULT_TELEMETRY_SERVICE.to_string(),
    };
    let control_service = match &t.control_service {
        Some(n) => v.name("telemetry.control_service", n)?,
        None => DEFAULT_CONTROL_SERVICE.to_string(),
    };
    if service == control_service {
        let span = t.control_service.as_ref().map(|c| c.span()).unwrap_or(0..0);
        return Err(v.err(
            "telemetry.control_service",
            span,
            format!("{control_service:?}"),
            "must differ from telemetry.service",
        ));
    }
    Ok(TelemetryConfig {
        enabled: t.enabled.as_ref().map(|b| *b.get_ref()).unwrap_or(true),
        service,
        control_service,
    })
}
