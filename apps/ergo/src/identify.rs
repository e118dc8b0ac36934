//! `ergo identify`: m, I0y and Froll from a recorded session (eq. 16–23), written
//! into a copy of the input config as `[dynamics]` plus a `[fit]` table.
//!
//! The output is edited with `toml_edit` so every other section, key and comment
//! of the input config survives unchanged.

use std::ops::RangeInclusive;
use std::path::{Path, PathBuf};

use ergo_config::{ConfigSource, Stability};
use ergo_identify::{
    identify_ire_trials, identify_wsc_trials, IreFit, IreOptions, Session, WscFit, WscOptions,
    PAPER_WINDOW_S,
};
use ergo_model::ChairDynamics;

use crate::cli_error::CliError;
use crate::recording_args::{print_reports, sessions, RecordingArgs};

/// Which identification.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// m, I0y and Froll at once by least squares, eq. (19)–(23).
    Wsc,
    /// Froll from coast-downs, eq. (16)–(17); m from the config.
    Ire,
}

/// Arguments of `ergo identify`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// user.toml, or a chair-only file with just `[chair]` (geometry). `[dynamics]`
    /// is needed by --method ire (m) and --fixed-yaw-inertia (I0y); the output has it.
    #[arg(long, value_name = "FILE")]
    pub config: PathBuf,
    #[command(flatten)]
    pub recording: RecordingArgs,
    /// Write the config with the identified `[dynamics]` and a `[fit]` table here.
    #[arg(long, value_name = "FILE")]
    pub output: Option<PathBuf>,
    /// Identification method.
    #[arg(long, value_enum, default_value_t = Method::Wsc)]
    pub method: Method,
    /// Filter span (s); default the paper's 131 points at 240 Hz, scaled to the file's rate.
    #[arg(long, value_name = "S", default_value_t = PAPER_WINDOW_S)]
    pub window_s: f64,
    /// WSC: keep I0y from the config and fit only m and Froll (for one-wheel or
    /// straight-only sessions, where I0y is unobservable).
    #[arg(long)]
    pub fixed_yaw_inertia: bool,
}

/// Refuses a number outside `range` (NaN included), naming the option, through the
/// CLI's one home for option bounds ([`crate::bounds`]).
pub fn check_range(
    option: &str,
    value: f64,
    range: &RangeInclusive<f64>,
    unit: &str,
) -> Result<f64, CliError> {
    crate::bounds::f64_in(option, value, *range.start(), *range.end(), unit)
}

/// Runs the subcommand.
pub fn run(a: Args) -> Result<(), CliError> {
    check_range(
        "--window-s",
        a.window_s,
        &ergo_identify::filter::WINDOW_S_RANGE,
        "s",
    )?;
    a.recording.check()?;
    let src = ConfigSource::load(&a.config)?;
    let geometry = src.geometry()?;
    let dynamics: Option<ChairDynamics> = match src.raw.dynamics {
        Some(_) => {
            let model = src.model(Stability::Warn)?;
            for w in &model.warnings {
                eprintln!("ergo: warning: {w}");
            }
            Some(model.dynamics)
        }
        None => None,
    };
    let needs = |why: &str| -> Result<ChairDynamics, CliError> {
        dynamics.ok_or_else(|| {
            CliError::usage(format!(
                "{}: {why}, and this file has no [dynamics]; add it (mass from a scale, yaw_inertia and rolling_resistance as first guesses) or use --method wsc without --fixed-yaw-inertia, which identifies all three",
                a.config.display()
            ))
        })
    };
    let fixed_yaw_inertia = match (a.method, a.fixed_yaw_inertia) {
        (Method::Wsc, true) => {
            Some(needs("--fixed-yaw-inertia keeps I0y from [dynamics].yaw_inertia")?.yaw_inertia())
        }
        _ => None,
    };
    let ire_dynamics = match a.method {
        Method::Ire => Some(needs("--method ire takes m from [dynamics].mass")?),
        Method::Wsc => None,
    };
    let recordings = a.recording.load(Some(a.window_s))?;
    print_reports(&recordings, geometry.rear_wheel_radius(), false);
    let trials = sessions(&recordings);
    let outcome = match ire_dynamics {
        None => {
            let opts = WscOptions {
                window_s: a.window_s,
                fixed: [None, fixed_yaw_inertia, None],
                ..WscOptions::default()
            };
            let fit = identify_wsc_trials(&trials, &geometry, &opts)?;
            print_wsc(&fit, &trials);
            Outcome::from_wsc(&fit)
        }
        Some(d) => {
            let fit = identify_ire_trials(&trials, &geometry, d.mass(), &IreOptions::default())?;
            print_ire(&fit, &trials);
            Outcome::from_ire(&fit, d.yaw_inertia())
        }
    };
    if let Some(out) = &a.output {
        let source = ergo_identify::wsc::pooled_source(&trials);
        let text = updated_config(&src.text, &outcome, &source, a.method)
            .map_err(|e| CliError::usage(format!("{}: {e}", a.config.display())))?;
        // The file must go straight to `ergod --config`: check it parses back.
        let back = ConfigSource::parse(out.clone(), text.clone())
            .and_then(|c| c.model(Stability::Warn))
            .map_err(|e| CliError::failure(format!("identified config does not validate: {e}")))?;
        for w in &back.warnings {
            eprintln!("ergo: warning: {w}");
        }
        write_file(out, &text)?;
        println!("wrote {}", out.display());
    }
    Ok(())
}

fn write_file(path: &Path, text: &str) -> Result<(), CliError> {
    std::fs::write(path, text)
        .map_err(|e| CliError::failure(format!("{}: cannot write: {e}", path.display())))
}

/// What goes into `[dynamics]` and `[fit]`.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// m, I0y, Froll.
    pub values: [f64; 3],
    /// Standard errors (None: not fitted).
    pub std_errors: [Option<f64>; 3],
    /// R².
    pub r_squared: f64,
    /// Condition number.
    pub condition_number: Option<f64>,
    /// Samples used.
    pub samples_used: usize,
    /// Window (s).
    pub window_s: Option<f64>,
}

impl Outcome {
    fn from_wsc(f: &WscFit) -> Self {
        Outcome {
            values: [
                f.mass.value,
                f.yaw_inertia.value,
                f.rolling_resistance.value,
            ],
            std_errors: [
                f.mass.std_error,
                f.yaw_inertia.std_error,
                f.rolling_resistance.std_error,
            ],
            r_squared: f.r_squared,
            condition_number: Some(f.condition_number),
            samples_used: f.samples_used,
            window_s: Some(f.window_s),
        }
    }
    fn from_ire(f: &IreFit, yaw_inertia: f64) -> Self {
        Outcome {
            values: [f.mass, yaw_inertia, f.rolling_resistance],
            std_errors: [
                None,
                None,
                f.rolling_resistance_std_error
                    .is_finite()
                    .then_some(f.rolling_resistance_std_error),
            ],
            r_squared: f.r_squared,
            condition_number: None,
            samples_used: f.samples_used,
            window_s: None,
        }
    }
}

/// Rounds to 6 significant digits (the file stays readable; far below the fit's error).
fn sig6(x: f64) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let e = x.abs().log10().floor() as i32;
    let scale = 10f64.powi(5 - e);
    (x * scale).round() / scale
}

/// The input config text with `[dynamics]` replaced and a fresh `[fit]` table.
pub fn updated_config(
    input: &str,
    o: &Outcome,
    source: &str,
    method: Method,
) -> Result<String, String> {
    use toml_edit::{value, DocumentMut, Item, Table};
    let mut doc: DocumentMut = input.parse().map_err(|e| format!("{e}"))?;
    if !doc.contains_table("dynamics") {
        doc.insert("dynamics", Item::Table(Table::new()));
    }
    let dynamics = doc["dynamics"]
        .as_table_mut()
        .ok_or("[dynamics] is not a table")?;
    for (k, key) in ["mass", "yaw_inertia", "rolling_resistance"]
        .iter()
        .enumerate()
    {
        // Keep the comment that followed the old value.
        let mut v = toml_edit::Value::from(sig6(o.values[k]));
        if let Some(old) = dynamics.get(key).and_then(Item::as_value) {
            *v.decor_mut() = old.decor().clone();
        }
        dynamics[key] = Item::Value(v);
    }
    let mut fit = Table::new();
    fit["method"] = value(match method {
        Method::Wsc => "wsc",
        Method::Ire => "ire",
    });
    fit["source"] = value(source);
    fit["r_squared"] = value(sig6(o.r_squared));
    for (k, key) in [
        "mass_std_error",
        "yaw_inertia_std_error",
        "rolling_resistance_std_error",
    ]
    .iter()
    .enumerate()
    {
        if let Some(se) = o.std_errors[k] {
            fit[key] = value(sig6(se));
        }
    }
    if let Some(c) = o.condition_number {
        fit["condition_number"] = value(sig6(c));
    }
    fit["samples_used"] = value(o.samples_used as i64);
    if let Some(w) = o.window_s {
        fit["window_s"] = value(sig6(w));
    }
    fit.decor_mut()
        .set_prefix("\n# Written by `ergo identify`: goodness of fit of the [dynamics] above.\n");
    doc.insert("fit", Item::Table(fit));
    Ok(doc.to_string())
}

fn se(x: Option<f64>) -> String {
    x.map_or("fixed".into(), |v| format!("± {v:.3}"))
}

/// `of FILE (32.4 s at 240 Hz)`, or `of 5 trials (41.3 s in all at 240 Hz)`.
fn described(trials: &[Session]) -> String {
    match trials {
        [s] => format!(
            "{} ({:.1} s at {:.0} Hz)",
            s.source,
            s.duration_s(),
            s.sample_rate_hz()
        ),
        _ => format!(
            "{} trials ({:.1} s in all at {:.0} Hz)",
            trials.len(),
            trials.iter().map(Session::duration_s).sum::<f64>(),
            trials[0].sample_rate_hz()
        ),
    }
}

fn print_wsc(f: &WscFit, trials: &[Session]) {
    println!("WSC identification (eq. 19-23) of {}", described(trials));
    println!(
        "  m     = {:9.3} kg     {}",
        f.mass.value,
        se(f.mass.std_error)
    );
    println!(
        "  I0y   = {:9.3} kg·m²  {}",
        f.yaw_inertia.value,
        se(f.yaw_inertia.std_error)
    );
    println!(
        "  Froll = {:9.3} N      {}",
        f.rolling_resistance.value,
        se(f.rolling_resistance.std_error)
    );
    println!(
        "  R² = {:.4}, condition number = {:.2}, {} samples used, window {} points = {:.3} s",
        f.r_squared, f.condition_number, f.samples_used, f.window, f.window_s
    );
    if trials.len() > 1 {
        let per: Vec<String> = f
            .samples_per_trial
            .iter()
            .map(ToString::to_string)
            .collect();
        println!("  samples used per trial: {}", per.join(", "));
    }
}

fn print_ire(f: &IreFit, trials: &[Session]) {
    println!(
        "IRE identification (eq. 16-18) of {}, m = {:.3} kg from the config",
        described(trials),
        f.mass
    );
    for (k, c) in f.coasts.iter().enumerate() {
        let s = &trials[c.trial];
        let trial = if trials.len() > 1 {
            format!(" (trial {})", c.trial + 1)
        } else {
            String::new()
        };
        print!(
            "  coast {:2}{trial}: {:7.2}-{:7.2} s  Froll (eq. 17) = {:7.3} N  R² = {:.5}",
            k + 1,
            s.time_s[c.range.start],
            s.time_s[c.range.end - 1],
            c.froll_position,
            c.r_squared
        );
        match c.froll_accel {
            Some(a) => println!("  Froll (eq. 16) = {a:7.3} N"),
            None => println!(),
        }
    }
    let sd = if f.rolling_resistance_std_error.is_finite() {
        format!("± {:.3}", f.rolling_resistance_std_error)
    } else {
        "(one coast: no spread)".into()
    };
    println!(
        "  Froll = {:.3} N {sd} (eq. 17, mean of {} coast-downs; μ = {:.5})",
        f.rolling_resistance,
        f.coasts.len(),
        f.rolling_resistance / (f.mass * 9.81)
    );
    if let Some(a) = f.rolling_resistance_accel {
        println!("  Froll = {a:.3} N (eq. 16, accelerometer)");
    }
}
