//! `ergo simulate`: offline replay of recorded moments through a model.
//!
//! Moments are held from each input sample to the next (zero-order hold); between
//! two samples the model takes n = round(Δt·rate) equal substeps (at least one).

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use ergo_model::{AnyModel, ChairModel, ChairState, ModelKind};

use crate::cli_error::CliError;

/// Which model to replay through.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum ModelArg {
    /// Wheelchair on straight and curvilinear paths (couples both wheels).
    Wsc,
    /// Independent-rollers ergometer (each wheel on its own).
    Ire,
}

impl From<ModelArg> for ModelKind {
    fn from(m: ModelArg) -> Self {
        match m {
            ModelArg::Wsc => ModelKind::Wsc,
            ModelArg::Ire => ModelKind::Ire,
        }
    }
}

/// Arguments of `ergo simulate`.
#[derive(clap::Args)]
pub struct Args {
    /// user.toml with `[chair]` and `[dynamics]` (the file ergod reads).
    #[arg(long)]
    pub config: PathBuf,
    /// CSV with header `time_s,torque_right_nm,torque_left_nm` (extra columns ignored).
    #[arg(long)]
    pub input: PathBuf,
    /// Output CSV, one row per input row (row 0 = initial state).
    #[arg(long)]
    pub output: PathBuf,
    /// Model to run.
    #[arg(long, value_enum, default_value = "wsc")]
    pub model: ModelArg,
    /// Integration rate (Hz): substeps per second of input.
    #[arg(long, default_value_t = 2000.0)]
    pub rate: f64,
    /// Initial forward speed (m/s): both wheels at v/rR, casters trailing.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub initial_speed: f64,
}

/// One input sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MomentSample {
    /// Time (s).
    pub time_s: f64,
    /// Propulsive moment on the right wheel (N·m).
    pub torque_right_nm: f64,
    /// Propulsive moment on the left wheel (N·m).
    pub torque_left_nm: f64,
}

/// Reads a moments CSV, checking columns, numbers and time order.
pub fn read_moments(path: &Path) -> Result<Vec<MomentSample>, CliError> {
    let name = path.display();
    let mut rd = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .flexible(true)
        .from_path(path)
        .map_err(|e| CliError::usage(format!("{name}: cannot read: {}", csv_cause(&e))))?;
    let header = rd
        .headers()
        .map_err(|e| CliError::usage(format!("{name}: cannot read the header: {}", csv_cause(&e))))?
        .clone();
    let col = |want: &str| {
        header.iter().position(|h| h == want).ok_or_else(|| {
            CliError::usage(format!(
                "{name}: missing column `{want}` (the header has: {}); expected time_s,torque_right_nm,torque_left_nm",
                header.iter().collect::<Vec<_>>().join(",")
            ))
        })
    };
    let (ct, cr, cl) = (
        col("time_s")?,
        col("torque_right_nm")?,
        col("torque_left_nm")?,
    );
    let mut out = Vec::new();
    for rec in rd.records() {
        let rec = rec.map_err(|e| CliError::usage(format!("{name}: {}", csv_cause(&e))))?;
        let line = rec.position().map(|p| p.line()).unwrap_or(0);
        let field = |c: usize, what: &str| -> Result<f64, CliError> {
            let raw = rec.get(c).ok_or_else(|| {
                CliError::usage(format!("{name}:{line}: row has no `{what}` value"))
            })?;
            let v: f64 = raw.parse().map_err(|_| {
                CliError::usage(format!(
                    "{name}:{line}: `{what}` = \"{raw}\" is not a number"
                ))
            })?;
            if !v.is_finite() {
                return Err(CliError::usage(format!(
                    "{name}:{line}: `{what}` = {raw} is not finite"
                )));
            }
            Ok(v)
        };
        let s = MomentSample {
            time_s: field(ct, "time_s")?,
            torque_right_nm: field(cr, "torque_right_nm")?,
            torque_left_nm: field(cl, "torque_left_nm")?,
        };
        if let Some(prev) = out.last() {
            let prev: &MomentSample = prev;
            if s.time_s <= prev.time_s {
                return Err(CliError::usage(format!(
                    "{name}:{line}: time_s = {} is not after the previous row's {} (time must strictly increase)",
                    s.time_s, prev.time_s
                )));
            }
        }
        out.push(s);
    }
    if out.is_empty() {
        return Err(CliError::usage(format!(
            "{name}: no data rows after the header"
        )));
    }
    Ok(out)
}

fn csv_cause(e: &csv::Error) -> String {
    match e.kind() {
        csv::ErrorKind::Io(io) => io.to_string(),
        _ => e.to_string(),
    }
}

/// Replays `input` through `model`, calling `emit(time, state)` for row 0 (the initial
/// state) and after each following row.
pub fn replay(
    model: &mut impl ChairModel,
    input: &[MomentSample],
    rate_hz: f64,
    mut emit: impl FnMut(f64, &ChairState) -> std::io::Result<()>,
) -> std::io::Result<()> {
    emit(input[0].time_s, model.state())?;
    for w in input.windows(2) {
        let (a, b) = (w[0], w[1]);
        let span = b.time_s - a.time_s;
        let n = ((span * rate_hz).round() as u64).max(1);
        let h = span / n as f64;
        for _ in 0..n {
            model.step(a.torque_right_nm, a.torque_left_nm, h);
        }
        emit(b.time_s, model.state())?;
    }
    Ok(())
}

/// Output header.
pub const OUTPUT_HEADER: &str =
    "time_s,omega_right_rad_s,omega_left_rad_s,caster_right_rad,caster_left_rad,x_m,y_m,phi_rad";

/// Runs the subcommand.
pub fn run(a: Args) -> Result<(), CliError> {
    if !(a.rate.is_finite() && a.rate > 0.0) {
        return Err(CliError::usage(format!(
            "--rate {} must be a positive number of Hz",
            a.rate
        )));
    }
    if !a.initial_speed.is_finite() {
        return Err(CliError::usage(
            "--initial-speed must be a finite number of m/s",
        ));
    }
    let cfg = ergo_config::load_model_config(&a.config)?;
    for w in &cfg.warnings {
        eprintln!("ergo: warning: {w}");
    }
    let input = read_moments(&a.input)?;
    let mut model = AnyModel::new(a.model.into(), cfg.geometry, cfg.dynamics);
    model.set_state(ChairState::rolling_straight(
        a.initial_speed,
        cfg.geometry.rear_wheel_radius(),
    ));
    let out_name = a.output.display().to_string();
    let file = std::fs::File::create(&a.output)
        .map_err(|e| CliError::usage(format!("{out_name}: cannot create the output file: {e}")))?;
    let mut w = BufWriter::new(file);
    let io = |e: std::io::Error| CliError::failure(format!("{out_name}: write failed: {e}"));
    writeln!(w, "{OUTPUT_HEADER}").map_err(io)?;
    replay(&mut model, &input, a.rate, |t, s| {
        writeln!(
            w,
            "{t},{},{},{},{},{},{},{}",
            s.wheel_speed[0],
            s.wheel_speed[1],
            s.caster_angle[0],
            s.caster_angle[1],
            s.pose.x_m,
            s.pose.y_m,
            s.pose.phi_rad
        )
    })
    .map_err(io)?;
    w.flush().map_err(io)?;
    Ok(())
}
