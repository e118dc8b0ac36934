//! Protocol files (`ergod --protocol FILE`, `ergo ctl start --protocol FILE`): a list of
//! `[[stage]]` tables run back to back.
//!
//! Same two stages as `user.toml`: serde (`deny_unknown_fields`, every value with its
//! span) into raw structs, then validation. The structure (a known mode, only that
//! mode's keys, one way of giving a resistance) is checked here; every number is
//! checked by `ergo_metrics::protocol` (the one home of those rules, shared with the
//! loop), and its refusals are mapped back to file, line and key here.

use std::path::{Path, PathBuf};

use ergo_metrics::protocol::{LimitError, ScheduleError};
use ergo_metrics::{
    Force, ModeKind, ResistanceSpec, RigLimits, Schedule, StageError, StageField, StageSpec,
    StageSpecMode, UserModel,
};
use serde::Deserialize;
use toml::Spanned;

use crate::{line_of, read_file, syntax_error, ConfigError, DaemonConfig, ModelConfig, SpannedF64};

/// The whole protocol file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawProtocol {
    /// Logged by ergod when the protocol is loaded.
    pub name: Option<Spanned<String>>,
    /// The stages, in order.
    #[serde(default)]
    pub stage: Vec<Spanned<RawStage>>,
}

/// One `[[stage]]` as written; which keys apply depends on `mode`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawStage {
    /// Label (optional).
    pub name: Option<Spanned<String>>,
    /// `free`, `isokinetic`, `isometric`, `power` or `resistance`.
    pub mode: Spanned<String>,
    /// Duration (s).
    pub duration_s: SpannedF64,
    /// isokinetic: linear speed ceiling at the rear wheels (m/s).
    pub speed_m_s: Option<SpannedF64>,
    /// power: target power (W).
    pub power_w: Option<SpannedF64>,
    /// power: low-speed bound v_min of P / v (m/s), required.
    pub min_speed_m_s: Option<SpannedF64>,
    /// resistance: constant rolling resistance (N).
    pub rolling_resistance_n: Option<SpannedF64>,
    /// resistance: constant rolling resistance as a fraction μ of m·g.
    pub rolling_resistance_mu: Option<SpannedF64>,
    /// resistance ramp: start (N).
    pub from_n: Option<SpannedF64>,
    /// resistance ramp: end (N).
    pub to_n: Option<SpannedF64>,
    /// resistance ramp: start (μ).
    pub from_mu: Option<SpannedF64>,
    /// resistance ramp: end (μ).
    pub to_mu: Option<SpannedF64>,
    /// free: multiplies the user's rolling resistance (default 1).
    pub rolling_resistance_scale: Option<SpannedF64>,
}

impl RawStage {
    /// Every mode-specific key, with its value.
    fn keys(&self) -> [(StageField, Option<&SpannedF64>); 10] {
        [
            (StageField::SpeedMS, self.speed_m_s.as_ref()),
            (StageField::PowerW, self.power_w.as_ref()),
            (StageField::MinSpeedMS, self.min_speed_m_s.as_ref()),
            (
                StageField::RollingResistanceN,
                self.rolling_resistance_n.as_ref(),
            ),
            (
                StageField::RollingResistanceMu,
                self.rolling_resistance_mu.as_ref(),
            ),
            (StageField::FromN, self.from_n.as_ref()),
            (StageField::ToN, self.to_n.as_ref()),
            (StageField::FromMu, self.from_mu.as_ref()),
            (StageField::ToMu, self.to_mu.as_ref()),
            (
                StageField::RollingResistanceScale,
                self.rolling_resistance_scale.as_ref(),
            ),
        ]
    }

    fn get(&self, field: StageField) -> Option<&SpannedF64> {
        match field {
            StageField::DurationS => Some(&self.duration_s),
            f => self
                .keys()
                .into_iter()
                .find(|(k, _)| *k == f)
                .and_then(|(_, v)| v),
        }
    }
}

/// The keys a mode uses (beyond `mode`, `duration_s`, `name`).
fn mode_keys(m: ModeKind) -> &'static [StageField] {
    use StageField::*;
    match m {
        ModeKind::Free => &[RollingResistanceScale],
        ModeKind::Isokinetic => &[SpeedMS],
        ModeKind::Isometric => &[],
        ModeKind::Power => &[PowerW, MinSpeedMS],
        ModeKind::Resistance => &[
            RollingResistanceN,
            RollingResistanceMu,
            FromN,
            ToN,
            FromMu,
            ToMu,
        ],
    }
}

/// A parsed protocol file: its text (for line numbers) and the raw structs.
#[derive(Debug, Clone)]
pub struct ProtocolSource {
    /// Where it came from.
    pub path: PathBuf,
    /// The text.
    pub text: String,
    /// Parsed, not yet validated.
    pub raw: RawProtocol,
}

/// A validated protocol, resolved for one user and rig.
#[derive(Debug, Clone)]
pub struct Protocol {
    /// The file.
    pub path: PathBuf,
    /// `name`, if given.
    pub name: Option<String>,
    /// Each stage's `name`, if given.
    pub stage_names: Vec<Option<String>>,
    /// What the loop runs.
    pub schedule: Schedule,
}

/// The rig limits a protocol is checked against, from a validated daemon config:
/// the overspeed limit, the wheel radius, the project's rolling-resistance limit, the
/// safe-stop deceleration (for a ceiling's handover) and the haptic stability limits.
pub fn rig_limits(d: &DaemonConfig) -> RigLimits {
    // The loop checks a loaded protocol with the same function (one home).
    ergo_rt_loop::protocol_limits(&d.control, d.model.geometry.rear_wheel_radius())
}

/// The user's model from validated `[dynamics]`.
pub fn user_model(m: &ModelConfig) -> UserModel {
    ergo_rt_loop::user_model_of(&m.dynamics)
}

/// Loads a protocol and validates it for the daemon configuration `d`.
pub fn load_protocol(path: impl AsRef<Path>, d: &DaemonConfig) -> Result<Protocol, ConfigError> {
    ProtocolSource::load(path)?.validate(&rig_limits(d), &user_model(&d.model))
}

impl ProtocolSource {
    /// Reads and parses a file (no validation yet).
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let (path, text) = read_file(path.as_ref())?;
        Self::parse(path, text)
    }

    /// Parses text that came from `path`.
    pub fn parse(path: PathBuf, text: String) -> Result<Self, ConfigError> {
        let raw: RawProtocol = toml::from_str(&text).map_err(|e| syntax_error(&path, &text, &e))?;
        Ok(ProtocolSource { path, text, raw })
    }

    fn line(&self, at: usize) -> usize {
        line_of(&self.text, at)
    }

    fn structure_error(&self, at: usize, message: String) -> ConfigError {
        ConfigError::Syntax {
            path: self.path.clone(),
            line: self.line(at),
            message,
        }
    }

    /// The stages as written: a known mode, only its keys, a complete resistance.
    /// Numbers are checked by [`ProtocolSource::validate`].
    pub fn specs(&self) -> Result<Vec<StageSpec>, ConfigError> {
        if self.raw.stage.is_empty() {
            return Err(self.structure_error(
                0,
                "no [[stage]]: a protocol needs at least one stage (see docs/protocols.md)".into(),
            ));
        }
        self.raw
            .stage
            .iter()
            .enumerate()
            .map(|(i, st)| self.spec(i, st))
            .collect()
    }

    fn spec(&self, i: usize, st: &Spanned<RawStage>) -> Result<StageSpec, ConfigError> {
        let n = i + 1;
        let s = st.get_ref();
        let names: Vec<&str> = ModeKind::ALL.iter().map(|m| m.name()).collect();
        let mode = ModeKind::from_name(s.mode.get_ref()).ok_or_else(|| {
            let hint = if s.mode.get_ref() == "isoinertial" {
                " (isoinertial is \"free\")"
            } else {
                ""
            };
            self.structure_error(
                s.mode.span().start,
                format!(
                    "stage[{n}].mode = {:?}: unknown mode{hint}; use one of {}",
                    s.mode.get_ref(),
                    names.join(", ")
                ),
            )
        })?;
        let allowed = mode_keys(mode);
        for (field, v) in s.keys() {
            if let (Some(v), false) = (v, allowed.contains(&field)) {
                return Err(self.structure_error(
                    v.span().start,
                    format!(
                        "stage[{n}].{}: not a key of {} {} stage (its keys: {}); remove it",
                        field.key(),
                        a_or_an(mode),
                        mode.name(),
                        key_list(allowed)
                    ),
                ));
            }
        }
        let val = |v: &SpannedF64| *v.get_ref();
        let need = |field: StageField, what: &str| {
            s.get(field).map(val).ok_or_else(|| {
                self.structure_error(
                    st.span().start,
                    format!(
                        "stage[{n}]: {} {} stage needs {} ({what})",
                        a_or_an(mode),
                        mode.name(),
                        field.key()
                    ),
                )
            })
        };
        let mode = match mode {
            ModeKind::Free => StageSpecMode::Free {
                rolling_resistance_scale: s.rolling_resistance_scale.as_ref().map_or(1.0, val),
            },
            ModeKind::Isokinetic => StageSpecMode::Isokinetic {
                speed_m_s: need(StageField::SpeedMS, "its speed ceiling, m/s")?,
            },
            ModeKind::Isometric => StageSpecMode::Isometric,
            ModeKind::Power => StageSpecMode::Power {
                power_w: need(StageField::PowerW, "its target power, W")?,
                min_speed_m_s: s.min_speed_m_s.as_ref().map(val),
            },
            ModeKind::Resistance => StageSpecMode::Resistance(self.resistance(n, st)?),
        };
        Ok(StageSpec {
            duration_s: val(&s.duration_s),
            mode,
        })
    }

    /// Exactly one of: `rolling_resistance_n`, `rolling_resistance_mu`, or a ramp with
    /// one start (`from_n` | `from_mu`) and one end (`to_n` | `to_mu`).
    fn resistance(&self, n: usize, st: &Spanned<RawStage>) -> Result<ResistanceSpec, ConfigError> {
        let s = st.get_ref();
        let one = |a: &Option<SpannedF64>, b: &Option<SpannedF64>, what: &str| match (a, b) {
            (Some(x), None) => Ok(Some(Force::Newtons(*x.get_ref()))),
            (None, Some(x)) => Ok(Some(Force::WeightFraction(*x.get_ref()))),
            (None, None) => Ok(None),
            (Some(_), Some(x)) => Err(self.structure_error(
                x.span().start,
                format!("stage[{n}]: give the {what} in N or as μ, not both"),
            )),
        };
        let constant = one(
            &s.rolling_resistance_n,
            &s.rolling_resistance_mu,
            "resistance",
        )?;
        let from = one(&s.from_n, &s.from_mu, "ramp start")?;
        let to = one(&s.to_n, &s.to_mu, "ramp end")?;
        let usage = "a resistance stage needs rolling_resistance_n (or _mu), or a ramp from_n \
                     and to_n (or from_mu, to_mu)";
        match (constant, from, to) {
            (Some(f), None, None) => Ok(ResistanceSpec::Constant(f)),
            (None, Some(from), Some(to)) => Ok(ResistanceSpec::Ramp { from, to }),
            (Some(_), _, _) => Err(self.structure_error(
                st.span().start,
                format!("stage[{n}]: a constant resistance and a ramp at once; {usage}"),
            )),
            _ => Err(self.structure_error(st.span().start, format!("stage[{n}]: {usage}"))),
        }
    }

    /// Checks every stage against the rig and resolves it for the user.
    pub fn validate(&self, rig: &RigLimits, user: &UserModel) -> Result<Protocol, ConfigError> {
        let specs = self.specs()?;
        let schedule = Schedule::new(&specs, rig, user).map_err(|e| match e {
            ScheduleError::Stage(e) => self.stage_error(&e),
            ScheduleError::Limits(e) => self.limit_error(e),
        })?;
        Ok(Protocol {
            path: self.path.clone(),
            name: self.raw.name.as_ref().map(|n| n.get_ref().clone()),
            stage_names: self
                .raw
                .stage
                .iter()
                .map(|s| s.get_ref().name.as_ref().map(|n| n.get_ref().clone()))
                .collect(),
            schedule,
        })
    }

    fn stage_error(&self, e: &StageError) -> ConfigError {
        let n = e.stage + 1;
        let Some(st) = self.raw.stage.get(e.stage) else {
            // Only "too many stages" names a stage past the end: the last one.
            let last = self.raw.stage.last().map_or(0, |s| s.span().start);
            return self.structure_error(last, format!("stage[{n}]: {e}"));
        };
        match st.get_ref().get(e.field) {
            Some(v) => ConfigError::Invalid {
                path: self.path.clone(),
                line: self.line(v.span().start),
                key: format!("stage[{n}].{}", e.field.key()),
                value: v.get_ref().to_string(),
                reason: e.to_string(),
            },
            None if e.field == StageField::Stage => {
                self.structure_error(st.span().start, format!("stage[{n}]: {e}"))
            }
            None => self.structure_error(
                st.span().start,
                format!("stage[{n}].{}: {e}", e.field.key()),
            ),
        }
    }

    fn limit_error(&self, e: LimitError) -> ConfigError {
        self.structure_error(0, format!("cannot run this protocol: {e}"))
    }
}

fn a_or_an(m: ModeKind) -> &'static str {
    match m {
        ModeKind::Isokinetic | ModeKind::Isometric => "an",
        _ => "a",
    }
}

fn key_list(keys: &[StageField]) -> String {
    if keys.is_empty() {
        return "none besides mode, duration_s and name".into();
    }
    keys.iter().map(|k| k.key()).collect::<Vec<_>>().join(", ")
}
