//! `ergo validate`: replays a session's moments through IRE and WSC with the
//! paper's drift reset and reports eq. (24)–(25) per condition (Table 4), a Fig. 4
//! style plot, and the Fig. 5 sensitivity analysis.

use std::ops::RangeInclusive;
use std::path::PathBuf;

use ergo_config::{ConfigSource, Stability};
use ergo_identify::validate::{
    replay_trials, sensitivity_trials, Conditions, PooledReplay, SensitivityRow, ValidateOptions,
};
use ergo_identify::Session;
use serde_json::Value;

use crate::cli_error::CliError;
use crate::identify::check_range;
use crate::recording_args::{print_reports, sessions, RecordingArgs};

/// Accepted curvilinear thresholds (rad/s): a chair rarely turns faster than 3 rad/s,
/// so anything above makes every cycle straight (a use of its own); 1000 bounds it.
pub const YAW_RATE_THRESHOLD_RANGE: RangeInclusive<f64> = 0.0..=1000.0;

/// Arguments of `ergo validate`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// user.toml with `[chair]` and the `[dynamics]` to validate.
    #[arg(long, value_name = "FILE")]
    pub config: PathBuf,
    #[command(flatten)]
    pub recording: RecordingArgs,
    /// Print one JSON object instead of the table (what was read goes to stderr).
    #[arg(long)]
    pub json: bool,
    /// Write a Fig. 4 style plot (measured vs. IRE and WSC wheel speeds; .png or .svg):
    /// one panel per trial and wheel.
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    /// Also vary m, I0y and Froll by -20..+20 % (the paper's Fig. 5).
    #[arg(long)]
    pub sensitivity: bool,
    /// Also print the per-trial breakdown and every cycle (JSON: a "trials" array).
    #[arg(long)]
    pub cycles: bool,
    /// A cycle is curvilinear when its |mean yaw rate| exceeds this (rad/s).
    #[arg(long, value_name = "RAD_S", default_value_t = 0.2)]
    pub yaw_rate_threshold: f64,
}

/// Runs the subcommand.
pub fn run(a: Args) -> Result<(), CliError> {
    check_range(
        "--yaw-rate-threshold",
        a.yaw_rate_threshold,
        &YAW_RATE_THRESHOLD_RANGE,
        "rad/s",
    )?;
    if let Some(p) = &a.plot {
        plot_format(p)?;
    }
    a.recording.check()?;
    let src = ConfigSource::load(&a.config)?;
    let model = src.model(Stability::Warn)?;
    for w in &model.warnings {
        eprintln!("ergo: warning: {w}");
    }
    let recordings = a.recording.load(None)?;
    print_reports(&recordings, model.geometry.rear_wheel_radius(), a.json);
    let trials = sessions(&recordings);
    let opts = ValidateOptions {
        curvilinear_yaw_rate: a.yaw_rate_threshold,
        ..ValidateOptions::default()
    };
    let r = replay_trials(&trials, &model.geometry, &model.dynamics, &opts)?;
    let sens = if a.sensitivity {
        Some(sensitivity_trials(
            &trials,
            &model.geometry,
            &model.dynamics,
            &opts,
        )?)
    } else {
        None
    };
    if a.json {
        let mut text = report_json(&r);
        let mut extra = Vec::new();
        if a.cycles {
            extra.push(format!("\"trials\": {}", trials_json(&r, &trials)));
        }
        if let Some(rows) = &sens {
            let items: Vec<String> = rows
                .iter()
                .map(|row| {
                    format!(
                        "{{\"parameter\": \"{}\", \"change_percent\": {}, \"wsc\": {}}}",
                        row.param.key(),
                        (row.change * 100.0).round(),
                        conditions_json(&row.wsc)
                    )
                })
                .collect();
            extra.push(format!("\"sensitivity\": [{}]", items.join(", ")));
        }
        if !extra.is_empty() {
            text.pop(); // the closing brace
            text.push_str(&format!(", {}}}", extra.join(", ")));
        }
        println!("{text}");
    } else {
        print_table(&r, &trials);
        if a.cycles {
            print_cycles(&r, &trials);
        }
        if let Some(rows) = &sens {
            print_sensitivity(rows);
        }
    }
    if let Some(p) = &a.plot {
        crate::validate_plot::plot(p, &trials, &r)?;
        if !a.json {
            println!("wrote {}", p.display());
        }
    }
    Ok(())
}

fn num(x: Option<f64>) -> String {
    match x {
        Some(v) if v.is_finite() => Value::from((v * 1000.0).round() / 1000.0).to_string(),
        _ => "null".into(),
    }
}

/// Conditions in the documented key order.
fn conditions_json(c: &Conditions) -> String {
    format!(
        "{{\"straight_left\": {}, \"straight_right\": {}, \"outward\": {}, \"inward\": {}}}",
        num(c.straight_left),
        num(c.straight_right),
        num(c.outward),
        num(c.inward)
    )
}

/// `{"ire": {...}, "wsc": {...}, "cycles": {"straight": N, "curvilinear": N}}`, keys in
/// that order (serde_json's map would sort them).
pub fn report_json(r: &PooledReplay) -> String {
    format!(
        "{{\"ire\": {}, \"wsc\": {}, \"cycles\": {{\"straight\": {}, \"curvilinear\": {}}}}}",
        conditions_json(&r.ire),
        conditions_json(&r.wsc),
        r.straight_cycles(),
        r.curvilinear_cycles()
    )
}

/// Per trial: its source, its conditions and its cycles.
fn trials_json(r: &PooledReplay, trials: &[Session]) -> String {
    let items: Vec<String> = r
        .trials
        .iter()
        .zip(trials)
        .map(|(t, s)| {
            let cycles: Vec<String> = t
                .cycles
                .iter()
                .map(|c| {
                    format!(
                        "{{\"start_s\": {}, \"end_s\": {}, \"mean_yaw_rate_rad_s\": {}, \"curvilinear\": {}, \"ire\": [{}, {}], \"wsc\": [{}, {}]}}",
                        num(Some(s.time_s[c.range.start])),
                        num(Some(s.time_s[c.range.end - 1])),
                        num(Some(c.mean_yaw_rate)),
                        c.curvilinear,
                        num(c.error_ire[0]),
                        num(c.error_ire[1]),
                        num(c.error_wsc[0]),
                        num(c.error_wsc[1])
                    )
                })
                .collect();
            format!(
                "{{\"source\": {}, \"ire\": {}, \"wsc\": {}, \"cycles\": [{}]}}",
                Value::from(s.source.as_str()),
                conditions_json(&t.ire),
                conditions_json(&t.wsc),
                cycles.join(", ")
            )
        })
        .collect();
    format!("[{}]", items.join(", "))
}

fn cell(x: Option<f64>) -> String {
    x.map_or("     -".into(), |v| format!("{v:6.2}"))
}

fn table_rows(ire: &Conditions, wsc: &Conditions, ns: usize, nc: usize) {
    let rows = [
        (
            "left wheel, straight",
            ire.straight_left,
            wsc.straight_left,
            ns,
        ),
        (
            "right wheel, straight",
            ire.straight_right,
            wsc.straight_right,
            ns,
        ),
        ("outward wheel, curves", ire.outward, wsc.outward, nc),
        ("inward wheel, curves", ire.inward, wsc.inward, nc),
    ];
    for (name, i, w, n) in rows {
        println!("{name:<25}  {}   {}   {n:5}", cell(i), cell(w));
    }
}

fn print_table(r: &PooledReplay, trials: &[Session]) {
    let what = match trials {
        [s] => format!(
            "{} ({:.1} s, {} contacts{})",
            s.source,
            s.duration_s(),
            r.contacts(),
            if s.mirrored {
                ", one wheel mirrored"
            } else {
                ""
            }
        ),
        _ => format!(
            "{} trials ({:.1} s, {} contacts{})",
            trials.len(),
            trials.iter().map(Session::duration_s).sum::<f64>(),
            r.contacts(),
            if trials.iter().any(|s| s.mirrored) {
                ", mirrored wheels"
            } else {
                ""
            }
        ),
    };
    println!("Wheel speed error, eq. (24)-(25), {what}");
    println!("condition                  IRE (%)  WSC (%)  cycles");
    table_rows(&r.ire, &r.wsc, r.straight_cycles(), r.curvilinear_cycles());
}

fn print_cycles(r: &PooledReplay, trials: &[Session]) {
    for (k, (t, s)) in r.trials.iter().zip(trials).enumerate() {
        println!();
        println!(
            "trial {}: {} ({:.1} s, {} contacts, {} cycles)",
            k + 1,
            s.source,
            s.duration_s(),
            t.contacts.len(),
            t.cycles.len()
        );
        println!("condition                  IRE (%)  WSC (%)  cycles");
        table_rows(&t.ire, &t.wsc, t.straight_cycles(), t.curvilinear_cycles());
        println!("  cycle   start-end (s)    yaw (rad/s)  kind      IRE R/L (%)     WSC R/L (%)");
        for (i, c) in t.cycles.iter().enumerate() {
            println!(
                "  {:5}  {:6.2}-{:6.2}   {:+8.3}     {:<8}  {} {}   {} {}",
                i + 1,
                s.time_s[c.range.start],
                s.time_s[c.range.end - 1],
                c.mean_yaw_rate,
                if c.curvilinear { "curve" } else { "straight" },
                cell(c.error_ire[0]),
                cell(c.error_ire[1]),
                cell(c.error_wsc[0]),
                cell(c.error_wsc[1])
            );
        }
    }
}

fn print_sensitivity(rows: &[SensitivityRow]) {
    println!();
    println!("Sensitivity of the WSC error (%) to each parameter (paper's Fig. 5)");
    println!("parameter  change  straight L  straight R  outward  inward");
    for row in rows {
        println!(
            "{:<9}  {:+4.0} %     {}      {}   {}  {}",
            row.param.symbol(),
            row.change * 100.0,
            cell(row.wsc.straight_left),
            cell(row.wsc.straight_right),
            cell(row.wsc.outward),
            cell(row.wsc.inward)
        );
    }
}

// The plot code lives in validate_plot.rs; `ergo simulate --plot` shares its format
// and font handling through these paths.
pub(crate) use crate::validate_plot::{plot_format, register_font, Format};
