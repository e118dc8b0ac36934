//! `user.toml`, the file both `ergod --config` and the offline `ergo` tools read.
//!
//! Two stages: serde (`deny_unknown_fields`, every number kept with its span) into
//! raw structs, then validation into the model's checked types. Every error names
//! the file, the line and the key, and says how to fix it.

mod control;
mod daemon;
mod drives;
mod inputs;
pub mod protocol;
mod summary;
mod world;

pub use daemon::*;
pub use drives::{DrivesConfig, RawDrives};
pub use inputs::{InputServices, RawInputs, DEFAULT_MOMENT_SERVICE, DEFAULT_WORLD_SERVICE};
pub use protocol::{load_protocol, Protocol, ProtocolSource};
pub use world::*;

use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};

use ergo_model::{ChairDynamics, ChairGeometry, ParamError, ParamField};
use serde::{Deserialize, Serialize};
use toml::Spanned;

/// Any problem with a configuration file. Displayed as one line.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{path}: cannot read the configuration file: {source}")]
    Read {
        /// File.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// TOML syntax error, unknown key, wrong type or missing key.
    #[error("{path}:{line}: {message}")]
    Syntax {
        /// File.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// What serde/toml said, on one line.
        message: String,
    },
    /// A value parsed but is not acceptable.
    #[error("{path}:{line}: {key} = {value}: {reason}")]
    Invalid {
        /// File.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// Dotted key, e.g. `dynamics.mass`.
        key: String,
        /// The value as written.
        value: String,
        /// Why it is refused and what to do.
        reason: String,
    },
}

/// A number with the byte span it came from.
pub type SpannedF64 = Spanned<f64>;

/// `[chair]`: geometry in metres.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawChair {
    /// rR (m).
    pub rear_wheel_radius: SpannedF64,
    /// dR (m).
    pub rear_track: SpannedF64,
    /// dF (m).
    pub caster_track: SpannedF64,
    /// dL (m).
    pub caster_base: SpannedF64,
    /// dC (m).
    pub caster_trail: SpannedF64,
}

/// `[dynamics]`.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawDynamics {
    /// m (kg).
    pub mass: SpannedF64,
    /// I0y (kg·m²).
    pub yaw_inertia: SpannedF64,
    /// Froll (N).
    pub rolling_resistance: SpannedF64,
    /// d_G (m), the centre of mass ahead of the rear axle (default: 30 % of the
    /// wheelbase; only gravity on a cross-slope uses it).
    pub centre_of_mass_ahead_of_axle: Option<SpannedF64>,
}

/// `[fit]`: written by `ergo identify` next to the `[dynamics]` it produced; read
/// back only to be kept, never used by the loop.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FitReport {
    /// `wsc` or `ire`.
    pub method: String,
    /// Session file the parameters were identified from.
    pub source: String,
    /// Coefficient of determination of the least-squares fit (paper's goodness of fit).
    pub r_squared: f64,
    /// Standard error of the mass (kg).
    pub mass_std_error: Option<f64>,
    /// Standard error of the yaw inertia (kg·m²).
    pub yaw_inertia_std_error: Option<f64>,
    /// Standard error of the rolling resistance (N).
    pub rolling_resistance_std_error: Option<f64>,
    /// Condition number of the (filtered) regressor matrix.
    pub condition_number: Option<f64>,
    /// Samples used in the fit.
    pub samples_used: u64,
    /// Filter window (s).
    pub window_s: Option<f64>,
}

/// The whole `user.toml` as written. `[loop]`, `[can]`, `[safety]`, `[hardware]` and
/// `[telemetry]` belong to the daemon: optional here so offline tools read a file
/// that has only `[chair]`/`[dynamics]`, required by [`ConfigSource::daemon`].
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawUserConfig {
    /// `[chair]`.
    pub chair: RawChair,
    /// `[dynamics]`: optional so that a chair-only file (geometry only) can be the
    /// input of `ergo identify`; [`ConfigSource::model`] requires it.
    pub dynamics: Option<RawDynamics>,
    /// `[fit]`, when the file came out of `ergo identify`.
    pub fit: Option<FitReport>,
    /// `[loop]`.
    #[serde(rename = "loop")]
    pub loop_: Option<Spanned<RawLoop>>,
    /// `[can]`.
    pub can: Option<Spanned<RawCan>>,
    /// `[safety]`.
    pub safety: Option<Spanned<RawSafety>>,
    /// `[hardware]`.
    pub hardware: Option<Spanned<RawHardware>>,
    /// `[drives]`: the roller profile (the project protocol when absent).
    pub drives: Option<Spanned<RawDrives>>,
    /// `[telemetry]`.
    pub telemetry: Option<Spanned<RawTelemetry>>,
    /// `[world]`: the ground the chair rolls on (level with the user's Froll when absent).
    pub world: Option<Spanned<RawWorld>>,
    /// `[inputs]`: limits and services of the runtime world and moment inputs.
    pub inputs: Option<Spanned<RawInputs>>,
}

/// A parsed file: its text (for line numbers) and the raw structs.
#[derive(Debug, Clone)]
pub struct ConfigSource {
    /// Where it came from.
    pub path: PathBuf,
    /// The text.
    pub text: String,
    /// Parsed, not yet validated.
    pub raw: RawUserConfig,
}

/// 1-based line of byte offset `at` in `text`.
pub fn line_of(text: &str, at: usize) -> usize {
    text.as_bytes()[..at.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

impl ConfigSource {
    /// Reads and parses a file (no validation yet).
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let (path, text) = read_file(path.as_ref())?;
        Self::parse(path, text)
    }

    /// Parses text that came from `path`.
    pub fn parse(path: PathBuf, text: String) -> Result<Self, ConfigError> {
        let raw: RawUserConfig =
            toml::from_str(&text).map_err(|e| syntax_error(&path, &text, &e))?;
        Ok(ConfigSource { path, text, raw })
    }

    /// An [`ConfigError::Invalid`] for the value at `span`.
    pub fn invalid(
        &self,
        key: &str,
        span: Range<usize>,
        value: impl fmt::Display,
        reason: impl Into<String>,
    ) -> ConfigError {
        ConfigError::Invalid {
            path: self.path.clone(),
            line: line_of(&self.text, span.start),
            key: key.to_string(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }

    fn model_error(&self, e: ParamError) -> ConfigError {
        let field = e.field();
        let reason = match e {
            ParamError::NotFinite { .. } => "must be a finite number",
            ParamError::NotPositive { .. } => "must be greater than zero",
            ParamError::Negative { .. } => "must not be negative",
        };
        match self.spanned(field) {
            Some(v) => self.invalid(field.key(), v.span(), v.get_ref(), reason),
            None if self.raw.dynamics.is_none() => self.missing_dynamics(),
            None => self.invalid(field.key(), 0..0, "(absent)", reason),
        }
    }

    fn spanned(&self, field: ParamField) -> Option<&SpannedF64> {
        let c = &self.raw.chair;
        let d = self.raw.dynamics.as_ref();
        match field {
            ParamField::RearWheelRadius => Some(&c.rear_wheel_radius),
            ParamField::RearTrack => Some(&c.rear_track),
            ParamField::CasterTrack => Some(&c.caster_track),
            ParamField::CasterBase => Some(&c.caster_base),
            ParamField::CasterTrail => Some(&c.caster_trail),
            ParamField::Mass => d.map(|d| &d.mass),
            ParamField::YawInertia => d.map(|d| &d.yaw_inertia),
            ParamField::RollingResistance => d.map(|d| &d.rolling_resistance),
            ParamField::CentreOfMassAhead => {
                d.and_then(|d| d.centre_of_mass_ahead_of_axle.as_ref())
            }
        }
    }

    fn span(&self, field: ParamField) -> Range<usize> {
        self.spanned(field).map(|v| v.span()).unwrap_or(0..0)
    }

    /// d_G as given, checked against the chair: on the chair between its rear axle and
    /// its caster contacts, and consistent with the yaw inertia about the axle.
    fn centre_of_mass(
        &self,
        geometry: &ChairGeometry,
        dynamics: ChairDynamics,
    ) -> Result<ChairDynamics, ConfigError> {
        let Some(v) = self
            .raw
            .dynamics
            .as_ref()
            .and_then(|d| d.centre_of_mass_ahead_of_axle.as_ref())
        else {
            return Ok(dynamics);
        };
        let key = ParamField::CentreOfMassAhead.key();
        let checked = dynamics
            .with_centre_of_mass_ahead(*v.get_ref())
            .map_err(|e| self.model_error(e))?;
        let d_g = *v.get_ref();
        let wheelbase = geometry.wheelbase();
        if d_g >= wheelbase {
            return Err(self.invalid(
                key,
                v.span(),
                d_g,
                format!(
                    "must be less than the wheelbase dL − dC = {wheelbase} m: a centre of mass \
                     at or beyond the caster contacts tips the chair forward"
                ),
            ));
        }
        let own = dynamics.mass() * d_g * d_g;
        if own > dynamics.yaw_inertia() {
            return Err(self.invalid(
                key,
                v.span(),
                d_g,
                format!(
                    "m·d_G² = {own:.3} kg·m² exceeds dynamics.yaw_inertia = {} kg·m², which is \
                     about the rear axle and includes it: one of the two is wrong",
                    dynamics.yaw_inertia()
                ),
            ));
        }
        Ok(checked)
    }

    /// Validates `[world]`, if the file has one.
    pub fn world(&self) -> Result<Option<WorldConfig>, ConfigError> {
        match &self.raw.world {
            Some(w) => world::world_section(&self.path, &self.text, w.get_ref()).map(Some),
            None => Ok(None),
        }
    }

    fn missing_dynamics(&self) -> ConfigError {
        ConfigError::Syntax {
            path: self.path.clone(),
            line: 1,
            message: "missing table [dynamics] (mass, yaw_inertia, rolling_resistance); `ergo identify` writes it".into(),
        }
    }

    /// Validates `[chair]` into the model's geometry (all a chair-only file has).
    pub fn geometry(&self) -> Result<ChairGeometry, ConfigError> {
        let c = &self.raw.chair;
        ChairGeometry::new(
            *c.rear_wheel_radius.get_ref(),
            *c.rear_track.get_ref(),
            *c.caster_track.get_ref(),
            *c.caster_base.get_ref(),
            *c.caster_trail.get_ref(),
        )
        .map_err(|e| self.model_error(e))
    }

    /// Validates `[chair]` and `[dynamics]` into the model's types.
    ///
    /// `Stability::Enforce` (the daemon) refuses a mass or yaw inertia below the
    /// haptic stability limit; `Stability::Warn` (offline tools) returns warnings.
    pub fn model(&self, stability: Stability) -> Result<ModelConfig, ConfigError> {
        let geometry = self.geometry()?;
        let d = self
            .raw
            .dynamics
            .as_ref()
            .ok_or_else(|| self.missing_dynamics())?;
        let dynamics = ChairDynamics::new(
            *d.mass.get_ref(),
            *d.yaw_inertia.get_ref(),
            *d.rolling_resistance.get_ref(),
        )
        .map_err(|e| self.model_error(e))?;
        let dynamics = self.centre_of_mass(&geometry, dynamics)?;
        let mut warnings = Vec::new();
        if let Some((field, min, unit)) = dynamics.stability_shortfall() {
            let value = match field {
                ParamField::Mass => dynamics.mass(),
                _ => dynamics.yaw_inertia(),
            };
            let reason = format!(
                "below the haptic stability limit of {min} {unit} for a roller ergometer; \
                 the rollers can oscillate with a person on them"
            );
            match stability {
                Stability::Enforce => {
                    return Err(self.invalid(field.key(), self.span(field), value, reason))
                }
                Stability::Warn => warnings.push(format!(
                    "{}:{}: {} = {value}: {reason}",
                    self.path.display(),
                    line_of(&self.text, self.span(field).start),
                    field.key()
                )),
            }
        }
        Ok(ModelConfig {
            geometry,
            dynamics,
            warnings,
        })
    }
}

/// Whether the haptic stability limits are enforced or only warned about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stability {
    /// Refuse (the daemon, a person on the rig).
    Enforce,
    /// Warn (offline tools).
    Warn,
}

/// Validated model sections.
#[derive(Debug, Clone)]
pub struct ModelConfig {
    /// `[chair]`.
    pub geometry: ChairGeometry,
    /// `[dynamics]`.
    pub dynamics: ChairDynamics,
    /// Stability-limit warnings (only with [`Stability::Warn`]).
    pub warnings: Vec<String>,
}

/// Loads a file and validates its model sections (offline tools: stability warns).
pub fn load_model_config(path: impl AsRef<Path>) -> Result<ModelConfig, ConfigError> {
    ConfigSource::load(path)?.model(Stability::Warn)
}

/// The text of a configuration file, or the error that names it.
fn read_file(path: &Path) -> Result<(PathBuf, String), ConfigError> {
    match std::fs::read_to_string(path) {
        Ok(text) => Ok((path.to_path_buf(), text)),
        Err(source) => Err(ConfigError::Read {
            path: path.to_path_buf(),
            source,
        }),
    }
}

fn syntax_error(path: &Path, text: &str, e: &toml::de::Error) -> ConfigError {
    let line = e.span().map(|s| line_of(text, s.start)).unwrap_or(1);
    // toml's message is multi-line with a source excerpt; keep its first sentence.
    let message = e
        .message()
        .lines()
        .next()
        .unwrap_or("invalid TOML")
        .trim()
        .to_string();
    // Name the key the error points at (a type error's span is the value), so the
    // message says `chair.rear_wheel_radius: invalid type …`, not just a line.
    let message = match e.span().and_then(|s| key_at(text, s.start)) {
        Some(key) if !message.contains(&key) => format!("{key}: {message}"),
        _ => message,
    };
    ConfigError::Syntax {
        path: path.to_path_buf(),
        line,
        message,
    }
}

/// The dotted key (`table.key`) of the `key = value` line holding byte `at`, if any.
fn key_at(text: &str, at: usize) -> Option<String> {
    let at = at.min(text.len());
    let start = text[..at].rfind('\n').map_or(0, |i| i + 1);
    let line = text[start..].lines().next().unwrap_or("");
    let (key, _) = line.split_once('=')?;
    let key = key.trim();
    let bare = |k: &str| {
        !k.is_empty()
            && k.chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '.')
    };
    if !bare(key) {
        return None;
    }
    let table = text[..start].lines().rev().find_map(|l| {
        let l = l.trim();
        let inner = l.strip_prefix("[[").and_then(|r| r.strip_suffix("]]"));
        let inner = inner.or_else(|| l.strip_prefix('[').and_then(|r| r.strip_suffix(']')));
        inner.map(str::trim)
    });
    Some(match table {
        Some(t) if bare(t) => format!("{t}.{key}"),
        _ => key.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_type_error_names_its_table_and_key() {
        let text = GOOD.replace("rear_wheel_radius = 0.30", "rear_wheel_radius = \"big\"");
        let Err(e) = ConfigSource::parse("user.toml".into(), text) else {
            panic!("a string radius was accepted");
        };
        let msg = e.to_string();
        assert!(
            msg.starts_with("user.toml:2: chair.rear_wheel_radius: invalid type"),
            "{msg}"
        );
    }

    const GOOD: &str =
        "[chair]\nrear_wheel_radius = 0.30\nrear_track = 0.55\ncaster_track = 0.45\n\
        caster_base = 0.40\ncaster_trail = 0.05\n[dynamics]\nmass = 99.0\nyaw_inertia = 7.05\n\
        rolling_resistance = 14.0\n";

    fn parse(t: &str) -> Result<ConfigSource, ConfigError> {
        ConfigSource::parse(PathBuf::from("user.toml"), t.to_string())
    }

    #[test]
    fn good_file_validates() {
        let m = parse(GOOD).unwrap().model(Stability::Enforce).unwrap();
        assert_eq!(m.geometry.rear_wheel_radius(), 0.30);
        assert_eq!(m.dynamics.yaw_inertia(), 7.05);
        assert!(m.warnings.is_empty());
    }

    #[test]
    fn unknown_key_names_key_and_line() {
        let t = GOOD.replace("mass = 99.0", "mass = 99.0\nmas = 3.0");
        let e = parse(&t).unwrap_err().to_string();
        assert!(e.contains("user.toml:9:") && e.contains("mas"), "{e}");
    }

    #[test]
    fn missing_key_is_reported() {
        let t = GOOD.replace("caster_trail = 0.05\n", "");
        let e = parse(&t).unwrap_err().to_string();
        assert!(e.contains("caster_trail"), "{e}");
    }

    #[test]
    fn negative_value_names_key_and_line() {
        let t = GOOD.replace("caster_base = 0.40", "caster_base = -0.40");
        let e = parse(&t)
            .unwrap()
            .model(Stability::Warn)
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "user.toml:5: chair.caster_base = -0.4: must be greater than zero"
        );
    }

    #[test]
    fn nan_is_refused() {
        let t = GOOD.replace("rolling_resistance = 14.0", "rolling_resistance = nan");
        let e = parse(&t)
            .unwrap()
            .model(Stability::Warn)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("user.toml:10: dynamics.rolling_resistance") && e.contains("finite"),
            "{e}"
        );
    }

    #[test]
    fn stability_limit_enforced_or_warned() {
        let t = GOOD.replace("mass = 99.0", "mass = 12.0");
        let src = parse(&t).unwrap();
        let e = src.model(Stability::Enforce).unwrap_err().to_string();
        assert!(
            e.contains("user.toml:8: dynamics.mass = 12") && e.contains("18 kg"),
            "{e}"
        );
        let m = src.model(Stability::Warn).unwrap();
        assert_eq!(m.warnings.len(), 1);
        let t = GOOD.replace("yaw_inertia = 7.05", "yaw_inertia = 0.5");
        let e = parse(&t)
            .unwrap()
            .model(Stability::Enforce)
            .unwrap_err()
            .to_string();
        assert!(e.contains("dynamics.yaw_inertia"), "{e}");
    }

    #[test]
    fn a_chair_only_file_gives_its_geometry_and_no_model() {
        let t = GOOD[..GOOD.find("[dynamics]").unwrap()].to_string();
        let src = parse(&t).unwrap();
        assert_eq!(src.geometry().unwrap().rear_track(), 0.55);
        let e = src.model(Stability::Warn).unwrap_err().to_string();
        assert!(
            e.starts_with("user.toml:1: missing table [dynamics]"),
            "{e}"
        );
    }
}
