//! The fault script parser (the syntax is documented on [`crate::fault`]).

use super::script::{FaultAction, FaultItem, FaultScript, FrameAction, FrameTarget};
use ergo_can_codec::Side;

/// A parse error of a fault script (startup, CLI).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid fault '{item}': {msg}")]
pub struct FaultParseError {
    /// The offending item.
    pub item: String,
    /// What is wrong and what is expected.
    pub msg: String,
}

/// Parses `2.0s`, `100ms`, `500us` or a bare number of seconds into ns.
pub fn parse_duration_ns(s: &str) -> Option<u64> {
    let (num, scale) = if let Some(v) = s.strip_suffix("ms") {
        (v, 1e6)
    } else if let Some(v) = s.strip_suffix("us") {
        (v, 1e3)
    } else if let Some(v) = s.strip_suffix('s') {
        (v, 1e9)
    } else {
        (s, 1e9)
    };
    let v: f64 = num.parse().ok()?;
    if !(0.0..=1e6).contains(&v) {
        return None;
    }
    Some((v * scale).round() as u64)
}

fn parse_side(s: &str) -> Result<Option<Side>, String> {
    match s {
        "" => Ok(None),
        "-right" => Ok(Some(Side::Right)),
        "-left" => Ok(Some(Side::Left)),
        _ => Err(format!(
            "unknown side '{}' (use -right, -left or nothing)",
            s.trim_start_matches('-')
        )),
    }
}

fn parse_target(s: &str) -> Result<FrameTarget, String> {
    Ok(match s {
        "status" => FrameTarget::Status(None),
        "status-right" => FrameTarget::Status(Some(Side::Right)),
        "status-left" => FrameTarget::Status(Some(Side::Left)),
        "heartbeat" => FrameTarget::Heartbeat,
        "fault-report" => FrameTarget::FaultReport,
        "tx" => FrameTarget::AllTx,
        "cmd" => FrameTarget::Command,
        "control" => FrameTarget::Control,
        "config" => FrameTarget::Config,
        "host-heartbeat" => FrameTarget::HostHeartbeat,
        "rx" => FrameTarget::AllRx,
        "all" => FrameTarget::All,
        _ => return Err(format!("unknown frame target '{s}' (status, status-right, status-left, heartbeat, fault-report, tx, cmd, control, config, host-heartbeat, rx, all)")),
    })
}

impl FaultScript {
    /// Parses a script (`;`-separated items, see the module docs) and appends it.
    pub fn parse_into(&mut self, text: &str) -> Result<(), FaultParseError> {
        for item in text.split(';').map(str::trim).filter(|s| !s.is_empty()) {
            let it = Self::parse_item(item).map_err(|msg| FaultParseError {
                item: item.to_string(),
                msg,
            })?;
            self.items.push(it);
        }
        Ok(())
    }

    /// Parses a whole script.
    pub fn parse(text: &str) -> Result<FaultScript, FaultParseError> {
        let mut s = FaultScript::new();
        s.parse_into(text)?;
        Ok(s)
    }

    fn parse_item(item: &str) -> Result<FaultItem, String> {
        let dur = |v: &str, what: &str| {
            parse_duration_ns(v)
                .ok_or_else(|| format!("'{v}' is not a valid {what} (e.g. 100ms, 2.5s, 500us)"))
        };
        let mut at = None;
        let mut for_ns = None;
        let mut by_ns = None;
        let mut action: Option<(String, Option<String>)> = None;
        for tok in item.split_whitespace() {
            let (k, v) = match tok.split_once('=') {
                Some((k, v)) => (k, Some(v)),
                None => (tok, None),
            };
            match (k, v) {
                ("at", Some(v)) => at = Some(dur(v, "start time")?),
                ("for", Some(v)) => for_ns = Some(dur(v, "duration")?),
                ("by", Some(v)) => by_ns = Some(dur(v, "delay")?),
                ("at" | "for" | "by", None) => {
                    return Err(format!("'{k}' needs a value ({k}=...)"))
                }
                _ => {
                    if action.is_some() {
                        return Err(format!(
                            "more than one action ('{tok}'); use ';' to separate faults"
                        ));
                    }
                    action = Some((k.to_string(), v.map(str::to_string)));
                }
            }
        }
        let at_ns = at.ok_or("missing start time 'at=TIME'")?;
        let (name, value) = action.ok_or("missing action (e.g. drop-status=100ms)")?;
        let need_dur = |value: &Option<String>| -> Result<u64, String> {
            match value {
                Some(v) => dur(v, "duration"),
                None => Err(format!("'{name}' needs a duration ({name}=100ms)")),
            }
        };
        const FRAME_ACTIONS: [(&str, u8); 7] = [
            ("drop-", 0),
            ("delay-", 1),
            ("duplicate-", 2),
            ("reorder-", 3),
            ("corrupt-", 4),
            ("out-of-range-", 5),
            ("replay-", 6),
        ];
        for (prefix, code) in FRAME_ACTIONS {
            if let Some(target) = name.strip_prefix(prefix) {
                let target = parse_target(target)?;
                let d = need_dur(&value)?;
                let fa = match code {
                    0 => FrameAction::Drop,
                    1 => FrameAction::Delay(by_ns.unwrap_or(5_000_000)),
                    2 => FrameAction::Duplicate,
                    3 => FrameAction::Reorder,
                    4 => FrameAction::Corrupt,
                    5 => FrameAction::OutOfRange,
                    _ => FrameAction::Replay,
                };
                return Ok(FaultItem {
                    at_ns,
                    duration_ns: Some(d),
                    action: FaultAction::Frame(fa, target),
                });
            }
        }
        if let Some(side) = name.strip_prefix("stuck-encoder") {
            return Ok(FaultItem {
                at_ns,
                duration_ns: Some(need_dur(&value)?),
                action: FaultAction::StuckEncoder(parse_side(side)?),
            });
        }
        if let Some(side) = name.strip_prefix("moment-saturate") {
            return Ok(FaultItem {
                at_ns,
                duration_ns: Some(need_dur(&value)?),
                action: FaultAction::MomentSaturate(parse_side(side)?),
            });
        }
        let moment = |key: &str, value: &Option<String>| -> Result<f64, String> {
            let v = value
                .as_deref()
                .ok_or_else(|| format!("'{key}' needs a moment in N·m ({key}=15)"))?;
            v.parse()
                .ok()
                .filter(|x: &f64| x.is_finite() && x.abs() <= 1000.0)
                .ok_or_else(|| format!("'{v}' is not a moment in N·m (finite, |x| ≤ 1000)"))
        };
        if let Some(side) = name.strip_prefix("moment-jump") {
            return Ok(FaultItem {
                at_ns,
                duration_ns: for_ns,
                action: FaultAction::MomentJump(parse_side(side)?, moment("moment-jump", &value)?),
            });
        }
        if let Some(side) = name.strip_prefix("hands-on") {
            return Ok(FaultItem {
                at_ns,
                duration_ns: Some(for_ns.ok_or("'hands-on' needs a duration (for=2s)")?),
                action: FaultAction::HandsOn(parse_side(side)?, moment("hands-on", &value)?),
            });
        }
        if let Some(side) = name.strip_prefix("stuck-moment") {
            return Ok(FaultItem {
                at_ns,
                duration_ns: Some(need_dur(&value)?),
                action: FaultAction::StuckMoment(parse_side(side)?),
            });
        }
        if let Some(side) = name.strip_prefix("ignore-commands") {
            return Ok(FaultItem {
                at_ns,
                duration_ns: Some(need_dur(&value)?),
                action: FaultAction::IgnoreCommands(parse_side(side)?),
            });
        }
        if let Some(side) = name.strip_prefix("drive-fault") {
            if value.is_some() {
                return Err(
                    "'drive-fault' takes no value (it is latched until a fault reset)".into(),
                );
            }
            return Ok(FaultItem {
                at_ns,
                duration_ns: None,
                action: FaultAction::DriveFault(parse_side(side)?),
            });
        }
        if name == "freeze" {
            return Ok(FaultItem {
                at_ns,
                duration_ns: Some(need_dur(&value)?),
                action: FaultAction::Freeze,
            });
        }
        Err(format!("unknown action '{name}' (drop-, delay-, duplicate-, reorder-, corrupt-, out-of-range-, replay-TARGET, stuck-encoder, moment-saturate, moment-jump, stuck-moment, ignore-commands, hands-on, drive-fault, freeze)"))
    }
}
