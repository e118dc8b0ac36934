//! The world the chair rolls in: `user.toml`'s `[world]` section, or a world file of
//! the same keys at its top level (`ergo simulate --world FILE`). Format and rules in
//! `docs/world.md`. serde with `deny_unknown_fields` and spans, then validation into
//! the model's checked [`World`].
//!
//! ```toml
//! grade_pct = 2.0            # constant world (no [[segment]]): slopes along the course
//! cross_slope_pct = 1.0
//! [surface]                  # optional: coefficients instead of the user's Froll
//! rolling_resistance_coefficient = 0.013
//! backward_rolling_resistance_coefficient = 0.016   # optional, = forward
//! ```
//! or a course: `[[segment]] length_m = 5, grade_pct = 8.33, name = "ramp"`, each
//! segment with an optional `[segment.surface]`, and obstacles as segments with
//! `blocking_resistance_coefficient`.

use std::ops::Range;
use std::path::{Path, PathBuf};

use ergo_model::world::{Segment, SegmentError, Surface, WorldError};
use ergo_model::{Terrain, TerrainError, TerrainField, World, MAX_STEEPNESS};
use serde::Deserialize;
use toml::Spanned;

use crate::{line_of, syntax_error, ConfigError, SpannedF64};

/// Largest cross-slope a world file may give (%): the model's [`ergo_model::MAX_CROSS_SLOPE`]
/// (beyond it nothing is a walkway; the ADA limit is 2.08 %).
pub const MAX_CROSS_SLOPE_PCT: f64 = ergo_model::MAX_CROSS_SLOPE * 100.0;
/// Longest segment name (characters): it labels the plot.
pub const MAX_SEGMENT_NAME_CHARS: usize = 60;

/// A world as written (the `[world]` table or a world file's top level).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawWorld {
    /// Constant grade along the course (%), uphill positive. Only without segments.
    pub grade_pct: Option<SpannedF64>,
    /// Constant cross-slope (%), positive when the ground falls to the course's right.
    pub cross_slope_pct: Option<SpannedF64>,
    /// Surface of the whole world (a course's default surface).
    pub surface: Option<Spanned<RawSurface>>,
    /// `[[segment]]`: a course along the path.
    pub segment: Option<Spanned<Vec<Spanned<RawSegment>>>>,
}

/// `[surface]` as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSurface {
    /// μ rolling forward (and backward, unless that is given too).
    pub rolling_resistance_coefficient: SpannedF64,
    /// μ rolling backward.
    pub backward_rolling_resistance_coefficient: Option<SpannedF64>,
}

/// `[[segment]]` as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSegment {
    /// Length along the course (m).
    pub length_m: SpannedF64,
    /// Label for plots.
    pub name: Option<Spanned<String>>,
    /// Grade (%), uphill positive along the course; 0 when absent.
    pub grade_pct: Option<SpannedF64>,
    /// Cross-slope (%), positive when the ground falls to the course's right.
    pub cross_slope_pct: Option<SpannedF64>,
    /// This segment's surface (else the course's, else the user's Froll).
    pub surface: Option<Spanned<RawSurface>>,
    /// Makes the segment an obstacle: the coefficient rolling into it (WheelSims: 1).
    pub blocking_resistance_coefficient: Option<SpannedF64>,
}

/// A validated world and the segment names for plots.
#[derive(Debug, Clone)]
pub struct WorldConfig {
    /// The world, ready for [`World::terrain_at`].
    pub world: World,
    /// Each segment's `name`, if it has one.
    pub names: Vec<Option<String>>,
    /// Where it was read from (`FILE` or `FILE [world]`).
    pub origin: String,
}

impl WorldConfig {
    /// One line for logs and summaries: where it came from and what it is.
    pub fn describe(&self, geom: &ergo_model::ChairGeometry) -> String {
        if self.world.is_course() {
            return format!(
                "{}: a course of {} segments, {:.2} m",
                self.origin,
                self.world.segments().count(),
                self.world.length_m()
            );
        }
        let t = self
            .world
            .terrain_at(&ergo_model::ChairState::REST.pose, geom);
        format!(
            "{}: grade {:.2} %, cross-slope {:.2} %{}",
            self.origin,
            t.grade() * 100.0,
            t.cross_slope() * 100.0,
            match (t.forward(), t.backward()) {
                (
                    ergo_model::Resistance::Coefficient(f),
                    ergo_model::Resistance::Coefficient(b),
                ) => {
                    format!(", rolling resistance μ {f} forward, {b} backward")
                }
                _ => ", the user's rolling resistance".to_string(),
            }
        )
    }
}

/// Reads and validates a world file (keys at its top level).
pub fn load_world_file(path: impl AsRef<Path>) -> Result<WorldConfig, ConfigError> {
    let (path, text) = crate::read_file(path.as_ref())?;
    parse_world_file(path, &text)
}

/// Parses and validates the text of a world file that came from `path`.
pub fn parse_world_file(path: PathBuf, text: &str) -> Result<WorldConfig, ConfigError> {
    let raw: RawWorld = toml::from_str(text).map_err(|e| syntax_error(&path, text, &e))?;
    let origin = path.display().to_string();
    Checker {
        path: &path,
        text,
        prefix: "",
    }
    .world(&raw, origin)
}

/// Validates a `[world]` table of the file `path` whose text is `text`.
pub(crate) fn world_section(
    path: &Path,
    text: &str,
    raw: &RawWorld,
) -> Result<WorldConfig, ConfigError> {
    let origin = format!("{} [world]", path.display());
    Checker {
        path,
        text,
        prefix: "world.",
    }
    .world(raw, origin)
}

struct Checker<'a> {
    path: &'a Path,
    text: &'a str,
    prefix: &'static str,
}

impl Checker<'_> {
    fn invalid(
        &self,
        key: &str,
        span: Range<usize>,
        value: impl std::fmt::Display,
        reason: impl Into<String>,
    ) -> ConfigError {
        ConfigError::Invalid {
            path: self.path.to_path_buf(),
            line: line_of(self.text, span.start),
            key: format!("{}{key}", self.prefix),
            value: value.to_string(),
            reason: reason.into(),
        }
    }

    fn finite(&self, key: &str, v: &SpannedF64) -> Result<f64, ConfigError> {
        let x = *v.get_ref();
        if x.is_finite() {
            Ok(x)
        } else {
            Err(self.invalid(key, v.span(), x, "must be a finite number"))
        }
    }

    /// A grade and a cross-slope in % (each optional) as the model's terrain.
    fn slopes(
        &self,
        at: &str,
        grade: Option<&SpannedF64>,
        cross: Option<&SpannedF64>,
    ) -> Result<Terrain, ConfigError> {
        let max_pct = MAX_STEEPNESS * 100.0;
        let g = match grade {
            Some(v) => {
                let x = self.finite(&format!("{at}grade_pct"), v)?;
                if x.abs() > max_pct {
                    return Err(self.invalid(
                        &format!("{at}grade_pct"),
                        v.span(),
                        x,
                        format!(
                            "must be within ±{max_pct} % (the steepest ground the model takes)"
                        ),
                    ));
                }
                x
            }
            None => 0.0,
        };
        let c = match cross {
            Some(v) => {
                let x = self.finite(&format!("{at}cross_slope_pct"), v)?;
                if x.abs() > MAX_CROSS_SLOPE_PCT {
                    return Err(self.invalid(
                        &format!("{at}cross_slope_pct"),
                        v.span(),
                        x,
                        format!(
                            "must be within ±{MAX_CROSS_SLOPE_PCT} % (no walkway is steeper \
                             across; the ADA limit is 2.08 %)"
                        ),
                    ));
                }
                x
            }
            None => 0.0,
        };
        // Each value is within its range; together they may still be too steep.
        Terrain::new(g / 100.0, c / 100.0).map_err(|e| {
            let (key, span) = match (grade, cross) {
                (Some(v), _) => ("grade_pct", v.span()),
                (None, Some(v)) => ("cross_slope_pct", v.span()),
                (None, None) => ("grade_pct", 0..0),
            };
            let value = if key == "grade_pct" { g } else { c };
            self.invalid(&format!("{at}{key}"), span, value, e.to_string())
        })
    }

    fn surface(&self, at: &str, raw: &Spanned<RawSurface>) -> Result<Surface, ConfigError> {
        let s = raw.get_ref();
        let fwd_key = format!("{at}surface.rolling_resistance_coefficient");
        let bwd_key = format!("{at}surface.backward_rolling_resistance_coefficient");
        let forward = self.finite(&fwd_key, &s.rolling_resistance_coefficient)?;
        let backward = match &s.backward_rolling_resistance_coefficient {
            Some(v) => self.finite(&bwd_key, v)?,
            None => forward,
        };
        Surface::coefficients(forward, backward).map_err(|e| {
            let (key, v) = match (e, &s.backward_rolling_resistance_coefficient) {
                (
                    TerrainError::CoefficientOutOfRange {
                        field: TerrainField::BackwardCoefficient,
                        ..
                    },
                    Some(b),
                ) => (bwd_key.as_str(), b),
                _ => (fwd_key.as_str(), &s.rolling_resistance_coefficient),
            };
            self.invalid(
                key,
                v.span(),
                v.get_ref(),
                format!(
                    "must be within [0, {}] (μ = F_roll/(m·g): 0.005–0.02 on hard floors, \
                     1 blocks the chair)",
                    ergo_model::MAX_ROLLING_COEFFICIENT
                ),
            )
        })
    }

    fn world(&self, raw: &RawWorld, origin: String) -> Result<WorldConfig, ConfigError> {
        let default_surface = match &raw.surface {
            Some(s) => self.surface("", s)?,
            None => Surface::USER,
        };
        let Some(segments) = &raw.segment else {
            let ground = self.slopes("", raw.grade_pct.as_ref(), raw.cross_slope_pct.as_ref())?;
            let ground = with_surface(ground, default_surface);
            return Ok(WorldConfig {
                world: World::plane(ground),
                names: Vec::new(),
                origin,
            });
        };
        for (key, v) in [
            ("grade_pct", &raw.grade_pct),
            ("cross_slope_pct", &raw.cross_slope_pct),
        ] {
            if let Some(v) = v {
                return Err(self.invalid(
                    key,
                    v.span(),
                    v.get_ref(),
                    "a constant slope and [[segment]]s do not mix: give each segment its own",
                ));
            }
        }
        let list = segments.get_ref();
        if list.is_empty() {
            return Err(self.invalid(
                "segment",
                segments.span(),
                "[]",
                "a course needs at least one [[segment]] with length_m",
            ));
        }
        if list.len() > ergo_model::world::MAX_SEGMENTS {
            return Err(self.invalid(
                "segment",
                list[ergo_model::world::MAX_SEGMENTS].span(),
                list.len(),
                WorldError::TooManySegments { count: list.len() }.to_string(),
            ));
        }
        let mut built = Vec::with_capacity(list.len());
        let mut names = Vec::with_capacity(list.len());
        for (k, seg) in list.iter().enumerate() {
            let at = format!("segment[{}].", k + 1);
            let s = seg.get_ref();
            let ground = self.slopes(&at, s.grade_pct.as_ref(), s.cross_slope_pct.as_ref())?;
            let surface = match &s.surface {
                Some(x) => self.surface(&at, x)?,
                None => default_surface,
            };
            let length = *s.length_m.get_ref();
            let mut segment = Segment::new(length, with_surface(ground, surface))
                .map_err(|e| self.segment_error(&at, s, e))?;
            if let Some(b) = &s.blocking_resistance_coefficient {
                segment = segment
                    .with_obstacle(*b.get_ref())
                    .map_err(|e| self.segment_error(&at, s, e))?;
            }
            built.push(segment);
            names.push(match &s.name {
                Some(n) => Some(self.name(&at, n)?),
                None => None,
            });
        }
        let world = World::course(&built, default_surface)
            .map_err(|e| self.invalid("segment", segments.span(), list.len(), e.to_string()))?;
        Ok(WorldConfig {
            world,
            names,
            origin,
        })
    }

    fn segment_error(&self, at: &str, s: &RawSegment, e: SegmentError) -> ConfigError {
        match e {
            SegmentError::Length { value } => self.invalid(
                &format!("{at}length_m"),
                s.length_m.span(),
                value,
                format!(
                    "must be a length in (0, {}] m",
                    ergo_model::world::MAX_SEGMENT_LENGTH_M
                ),
            ),
            SegmentError::Blocking { value } => {
                let span = s
                    .blocking_resistance_coefficient
                    .as_ref()
                    .map(|b| b.span())
                    .unwrap_or_else(|| s.length_m.span());
                self.invalid(
                    &format!("{at}blocking_resistance_coefficient"),
                    span,
                    value,
                    "must be within (0, 1] (WheelSims blocks with 1)",
                )
            }
        }
    }

    fn name(&self, at: &str, n: &Spanned<String>) -> Result<String, ConfigError> {
        let s = n.get_ref().trim();
        if s.is_empty() || s.chars().count() > MAX_SEGMENT_NAME_CHARS || s.contains('\n') {
            return Err(self.invalid(
                &format!("{at}name"),
                n.span(),
                format!("{:?}", n.get_ref()),
                format!("must be one line of 1 to {MAX_SEGMENT_NAME_CHARS} characters"),
            ));
        }
        Ok(s.to_string())
    }
}

fn with_surface(ground: Terrain, surface: Surface) -> Terrain {
    // A `Surface` holds checked coefficients only, so this cannot fail.
    ground
        .with_resistance(surface.forward(), surface.backward())
        .unwrap_or(ground)
}
