//! The file's mapping onto [`DaemonConfig`](super::DaemonConfig): [`ConfigSource::daemon`]
//! and its helper `V` (the source, the defaults assumed, keyed errors).

use std::fmt;
use std::ops::Range;

use ergo_can_codec::busload::{self, MAX_BUS_LOAD};
use ergo_model::ModelKind;

use super::sections::{can, hardware, telemetry};
use super::{CanMode, DaemonConfig, HardwareConfig, ThreadConfig, S};
use crate::{ConfigError, ConfigSource, Stability};

pub(crate) struct V<'a> {
    pub(crate) src: &'a ConfigSource,
    pub(crate) defaults: Vec<String>,
}

impl<'a> V<'a> {
    pub(crate) fn err(
        &self,
        key: &str,
        span: Range<usize>,
        value: impl fmt::Display,
        why: &str,
    ) -> ConfigError {
        self.src.invalid(key, span, value, why)
    }

    pub(super) fn section<'b, T>(
        &self,
        s: &'b Option<S<T>>,
        name: &str,
    ) -> Result<&'b T, ConfigError> {
        s.as_ref()
            .map(|s| s.get_ref())
            .ok_or_else(|| ConfigError::Syntax {
                path: self.src.path.clone(),
                line: self.src.text.lines().count().max(1),
                message: format!(
                    "missing section [{name}]: ergod needs it (see docs/configuration.md and \
                 config/demo.toml for a complete file)"
                ),
            })
    }

    pub(super) fn int_in(
        &self,
        key: &str,
        v: &S<i64>,
        lo: i64,
        hi: i64,
        why: &str,
    ) -> Result<i64, ConfigError> {
        let x = *v.get_ref();
        if x < lo || x > hi {
            return Err(self.err(key, v.span(), x, why));
        }
        Ok(x)
    }

    pub(crate) fn default_note(&mut self, key: &str, value: impl fmt::Display) {
        self.defaults.push(format!("{key} = {value}"));
    }

    pub(crate) fn name(&self, key: &str, v: &S<String>) -> Result<String, ConfigError> {
        let s = v.get_ref();
        let ok = !s.is_empty()
            && s.len() <= 200
            && s.chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '/' | '_' | '-' | '.'));
        if !ok {
            return Err(self.err(
                key,
                v.span(),
                format!("{s:?}"),
                "must be 1..=200 characters of A-Z a-z 0-9 / _ - .",
            ));
        }
        Ok(s.clone())
    }
}

impl ConfigSource {
    /// Validates the whole file for the daemon: model sections with the stability
    /// limits enforced, then `[loop]`, `[hardware]`, `[can]`, `[safety]` (mapped onto
    /// the loop's configuration and checked by its rules), `[telemetry]`, then the
    /// worst-case bus load of the frame schedule (refused above 85 %).
    pub fn daemon(&self) -> Result<DaemonConfig, ConfigError> {
        let model = self.model(Stability::Enforce)?;
        let d = &self.raw;
        let mut v = V {
            src: self,
            defaults: Vec::new(),
        };

        // [loop]: the thread; the timing goes to the loop's configuration below.
        let l = v.section(&d.loop_, "loop")?;
        let priority = match &l.priority {
            Some(p) => v.int_in(
                "loop.priority",
                p,
                1,
                99,
                "SCHED_FIFO priority must be 1..=99",
            )? as u8,
            None => {
                let p = ergo_rt_loop::RtConfig::default().priority;
                v.default_note("loop.priority", p);
                p
            }
        };
        let core = match &l.core {
            Some(c) => {
                Some(v.int_in("loop.core", c, 0, 1023, "CPU number must be 0..=1023")? as usize)
            }
            None => None,
        };
        let allow_non_rt = l
            .allow_non_rt
            .as_ref()
            .map(|b| *b.get_ref())
            .unwrap_or(false);
        let model_kind = match &l.model {
            None => ModelKind::Wsc,
            Some(m) => match m.get_ref().as_str() {
                "wsc" => ModelKind::Wsc,
                "ire" => ModelKind::Ire,
                other => {
                    return Err(v.err(
                        "loop.model",
                        m.span(),
                        format!("{other:?}"),
                        "must be \"wsc\" (curvilinear paths, the default) or \"ire\" (independent rollers)",
                    ))
                }
            },
        };
        let thread = ThreadConfig {
            priority,
            core,
            allow_non_rt,
        };

        let (hardware, scenario_span, faults_span) =
            hardware(&v, v.section(&d.hardware, "hardware")?)?;

        // [can]
        let c = v.section(&d.can, "can")?;
        let can = can(&v, c, &hardware)?;

        // [safety] with [loop] and [can] timing: the loop's configuration.
        let s = v.section(&d.safety, "safety")?;
        let spans = [
            d.loop_.as_ref().map(|x| x.span()).unwrap_or(0..0),
            d.can.as_ref().map(|x| x.span()).unwrap_or(0..0),
            d.safety.as_ref().map(|x| x.span()).unwrap_or(0..0),
            d.inputs.as_ref().map(|x| x.span()).unwrap_or(0..0),
        ];
        let raw_inputs = d.inputs.as_ref().map(|x| x.get_ref());
        let control = crate::control::control(&mut v, l, c, s, raw_inputs, spans)?;

        let telemetry = telemetry(&v, &d.telemetry)?;
        let inputs = crate::inputs::input_services(&v, raw_inputs, &telemetry)?;
        let world = self.world()?;

        let is_sim = matches!(hardware, HardwareConfig::Sim { .. });
        let drives = crate::drives::drives(&v, &d.drives, is_sim)?;
        let drives_span = d.drives.as_ref().map(|x| x.span()).unwrap_or(0..0);

        // Bus budget of the configured schedule, per profile (the busiest bus).
        let (schedule, what) = match &drives {
            crate::DrivesConfig::Project => (
                can.schedule(control.heartbeat_hz).to_vec(),
                "the project protocol".to_string(),
            ),
            crate::DrivesConfig::Cia402 { cfg, .. } => {
                crate::drives::check_cia402(&v, &d.drives, cfg, &control, drives_span)?;
                let buses = match cfg.buses {
                    ergo_rt_loop::BusLayout::One => "one bus",
                    ergo_rt_loop::BusLayout::PerSide => "each of the two buses",
                };
                (
                    cfg.bus_plan(can.frame_format(), &control)
                        .schedule()
                        .as_slice()
                        .to_vec(),
                    format!("CiA 402 on {buses}"),
                )
            }
        };
        let bus_load = busload::check_bus_load(
            &schedule,
            control.rate_hz as f64,
            &can.timing(),
            MAX_BUS_LOAD,
        )
        .map_err(|e| {
            v.err(
                "loop.rate_hz",
                l.rate_hz.span(),
                control.rate_hz,
                &format!(
                    "{what} with can.mode = \"{}\" at {} bit/s{}: {e}; lower the rate, raise the bit \
                     rate, use CAN FD{}",
                    c.mode.get_ref(),
                    can.bitrate,
                    if can.mode == CanMode::Fd {
                        format!(" / {} bit/s data", can.data_bitrate)
                    } else {
                        String::new()
                    },
                    if matches!(drives, crate::DrivesConfig::Cia402 { .. }) {
                        " or one bus per side (drives.buses = \"per-side\")"
                    } else {
                        ""
                    }
                ),
            )
        })?;

        Ok(DaemonConfig {
            model,
            model_kind,
            control,
            thread,
            can,
            hardware,
            drives,
            telemetry,
            inputs,
            world,
            bus_load,
            defaults_used: v.defaults,
            scenario_span,
            faults_span,
        })
    }
}

/// Loads a file and validates it for the daemon.
pub fn load_daemon_config(path: impl AsRef<std::path::Path>) -> Result<DaemonConfig, ConfigError> {
    ConfigSource::load(path)?.daemon()
}
