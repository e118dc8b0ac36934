//! Recorded sessions: the daemon's session CSV and SmartWheel exports.
//!
//! Session CSV (header required, column order free, extra columns ignored):
//! `time_s,theta_right_rad,theta_left_rad,torque_right_nm,torque_left_nm`, plus the
//! optional `accel_x_m_s2` (forward acceleration from an accelerometer, used by
//! eq. 16). Wheel angles are unwrapped radians, positive rolling forward; torques are
//! the propulsive moments (N·m), positive pushing forward.
//!
//! SmartWheel export (no header, `;` or `,` separated, empty lines and a trailing
//! empty field tolerated): column 3 = wheel angle in degrees wrapping at 360 (it is
//! unwrapped here), column 23 = Mz, the propulsive moment; time = row / 240 Hz. On the
//! real recording the angle increases and Mz is positive while the chair is pushed
//! forward, so both are used with their sign as exported.

use std::path::Path;

use crate::error::InputError;

/// Column names of the session CSV.
pub mod columns {
    /// Time (s), strictly increasing, uniformly sampled.
    pub const TIME: &str = "time_s";
    /// Right rear wheel angle (rad, unwrapped).
    pub const THETA_RIGHT: &str = "theta_right_rad";
    /// Left rear wheel angle (rad, unwrapped).
    pub const THETA_LEFT: &str = "theta_left_rad";
    /// Right propulsive moment (N·m).
    pub const TORQUE_RIGHT: &str = "torque_right_nm";
    /// Left propulsive moment (N·m).
    pub const TORQUE_LEFT: &str = "torque_left_nm";
    /// Optional forward acceleration of the chair (m/s²), for eq. (16).
    pub const ACCEL_X: &str = "accel_x_m_s2";
}

/// SmartWheel sample rate (Hz).
pub const SMARTWHEEL_RATE_HZ: f64 = 240.0;
/// SmartWheel column of the wheel angle (degrees, wrapping at 360).
pub const SMARTWHEEL_ANGLE_COL: usize = 3;
/// SmartWheel column of Mz, the propulsive moment (N·m).
pub const SMARTWHEEL_MZ_COL: usize = 23;

/// A recorded session, uniformly sampled. Arrays are `[right, left]`.
#[derive(Debug, Clone)]
pub struct Session {
    /// Sample times (s).
    pub time_s: Vec<f64>,
    /// Rear wheel angles (rad, unwrapped), `[right, left]`.
    pub wheel_angle: [Vec<f64>; 2],
    /// Propulsive moments (N·m), `[right, left]`.
    pub torque: [Vec<f64>; 2],
    /// Forward acceleration from an accelerometer (m/s²), when recorded.
    pub accel_x: Option<Vec<f64>>,
    /// True when one instrumented wheel was copied to both sides (straight-line use only).
    pub mirrored: bool,
    /// Where the data came from (for messages and the `[fit]` table).
    pub source: String,
}

impl Session {
    /// Builds a session and checks it: equal lengths, ≥ 3 samples, finite values,
    /// strictly increasing and uniformly sampled time.
    pub fn new(
        time_s: Vec<f64>,
        wheel_angle: [Vec<f64>; 2],
        torque: [Vec<f64>; 2],
        accel_x: Option<Vec<f64>>,
        source: impl Into<String>,
    ) -> Result<Self, InputError> {
        let s = Session {
            time_s,
            wheel_angle,
            torque,
            accel_x,
            mirrored: false,
            source: source.into(),
        };
        s.check()?;
        Ok(s)
    }

    fn check(&self) -> Result<(), InputError> {
        let n = self.time_s.len();
        let src = &self.source;
        let lens = [
            self.wheel_angle[0].len(),
            self.wheel_angle[1].len(),
            self.torque[0].len(),
            self.torque[1].len(),
        ];
        if lens.iter().any(|&l| l != n) || self.accel_x.as_ref().is_some_and(|a| a.len() != n) {
            return Err(InputError::new(src, "columns have different lengths"));
        }
        if n < 3 {
            return Err(InputError::new(
                src,
                format!("only {n} samples; a session needs many seconds of data"),
            ));
        }
        let named: [(&str, &Vec<f64>); 5] = [
            (columns::TIME, &self.time_s),
            (columns::THETA_RIGHT, &self.wheel_angle[0]),
            (columns::THETA_LEFT, &self.wheel_angle[1]),
            (columns::TORQUE_RIGHT, &self.torque[0]),
            (columns::TORQUE_LEFT, &self.torque[1]),
        ];
        for (name, v) in named
            .iter()
            .copied()
            .chain(self.accel_x.as_ref().map(|a| (columns::ACCEL_X, a)))
        {
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(InputError::new(
                    src,
                    format!("sample {}: {name} = {} is not a finite number", i + 1, v[i]),
                ));
            }
        }
        for i in 1..n {
            if self.time_s[i] <= self.time_s[i - 1] {
                return Err(InputError::new(
                    src,
                    format!(
                        "sample {}: time_s = {} does not increase (previous {}); time must be strictly increasing",
                        i + 1,
                        self.time_s[i],
                        self.time_s[i - 1]
                    ),
                ));
            }
        }
        let dt = self.dt();
        for i in 1..n {
            let d = self.time_s[i] - self.time_s[i - 1];
            if (d - dt).abs() > 0.25 * dt {
                return Err(InputError::new(
                    src,
                    format!(
                        "sample {}: time step {d:.6} s differs from the mean {dt:.6} s by more than 25 %; resample to a uniform rate",
                        i + 1
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.time_s.len()
    }
    /// True when empty (never for a checked session).
    pub fn is_empty(&self) -> bool {
        self.time_s.is_empty()
    }
    /// Mean sample period (s).
    pub fn dt(&self) -> f64 {
        let n = self.time_s.len();
        (self.time_s[n - 1] - self.time_s[0]) / (n - 1) as f64
    }
    /// Sample rate (Hz).
    pub fn sample_rate_hz(&self) -> f64 {
        1.0 / self.dt()
    }
    /// Duration (s).
    pub fn duration_s(&self) -> f64 {
        self.time_s[self.len() - 1] - self.time_s[0]
    }

    /// Reads a session CSV (see the module docs).
    pub fn read_csv(path: &Path) -> Result<Self, InputError> {
        let src = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| InputError::new(&src, format!("cannot read the file: {e}")))?;
        Self::parse_csv(&text, &src)
    }

    /// Parses session CSV text; `src` names it in errors.
    pub fn parse_csv(text: &str, src: &str) -> Result<Self, InputError> {
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(true)
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        let headers = rdr
            .headers()
            .map_err(|e| InputError::new(src, format!("cannot read the CSV header: {e}")))?
            .clone();
        let find = |name: &str| headers.iter().position(|h| h == name);
        let required = [
            columns::TIME,
            columns::THETA_RIGHT,
            columns::THETA_LEFT,
            columns::TORQUE_RIGHT,
            columns::TORQUE_LEFT,
        ];
        let mut idx = [0usize; 5];
        let missing: Vec<&str> = required
            .iter()
            .enumerate()
            .filter_map(|(k, name)| match find(name) {
                Some(i) => {
                    idx[k] = i;
                    None
                }
                None => Some(*name),
            })
            .collect();
        if !missing.is_empty() {
            return Err(InputError::new(
                src,
                format!(
                    "missing column(s) {} in the header (need {}; a SmartWheel export needs --right/--left or --mirror)",
                    missing.join(", "),
                    required.join(",")
                ),
            ));
        }
        let accel_idx = find(columns::ACCEL_X);
        let mut cols: [Vec<f64>; 5] = Default::default();
        let mut accel = accel_idx.map(|_| Vec::new());
        for (r, rec) in rdr.records().enumerate() {
            let line = r + 2;
            let rec = rec.map_err(|e| InputError::new(src, format!("line {line}: {e}")))?;
            if rec.iter().all(|f| f.is_empty()) {
                continue;
            }
            let field = |i: usize, name: &str| -> Result<f64, InputError> {
                let f = rec.get(i).unwrap_or("");
                let v: f64 = f.parse().map_err(|_| {
                    InputError::new(
                        src,
                        format!("line {line}: {name} = \"{f}\" is not a number"),
                    )
                })?;
                if !v.is_finite() {
                    return Err(InputError::new(
                        src,
                        format!("line {line}: {name} = {f} is not a finite number"),
                    ));
                }
                Ok(v)
            };
            for k in 0..5 {
                cols[k].push(field(idx[k], required[k])?);
            }
            if let (Some(i), Some(a)) = (accel_idx, accel.as_mut()) {
                a.push(field(i, columns::ACCEL_X)?);
            }
        }
        let [t, tr, tl, mr, ml] = cols;
        Session::new(t, [tr, tl], [mr, ml], accel, src)
    }

    /// Reads one SmartWheel export: `(unwrapped angle rad, Mz N·m)` per row.
    pub fn read_smartwheel(path: &Path) -> Result<(Vec<f64>, Vec<f64>), InputError> {
        let src = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| InputError::new(&src, format!("cannot read the file: {e}")))?;
        parse_smartwheel(&text, &src)
    }

    /// Two SmartWheel exports, one per wheel (truncated to the shorter one).
    pub fn from_smartwheel_pair(right: &Path, left: &Path) -> Result<Self, InputError> {
        let (ar, mr) = Self::read_smartwheel(right)?;
        let (al, ml) = Self::read_smartwheel(left)?;
        let n = ar.len().min(al.len());
        let time = (0..n).map(|i| i as f64 / SMARTWHEEL_RATE_HZ).collect();
        Session::new(
            time,
            [ar[..n].to_vec(), al[..n].to_vec()],
            [mr[..n].to_vec(), ml[..n].to_vec()],
            None,
            format!("{} + {}", right.display(), left.display()),
        )
    }

    /// One SmartWheel export copied to both wheels (straight-line use only).
    pub fn from_smartwheel_mirrored(path: &Path) -> Result<Self, InputError> {
        let (a, m) = Self::read_smartwheel(path)?;
        let time = (0..a.len())
            .map(|i| i as f64 / SMARTWHEEL_RATE_HZ)
            .collect();
        let mut s = Session::new(
            time,
            [a.clone(), a],
            [m.clone(), m],
            None,
            path.display().to_string(),
        )?;
        s.mirrored = true;
        Ok(s)
    }

    /// Writes the session CSV (the format [`Session::read_csv`] reads).
    pub fn to_csv(&self) -> String {
        let mut out = String::with_capacity(self.len() * 80);
        out.push_str("time_s,theta_right_rad,theta_left_rad,torque_right_nm,torque_left_nm");
        if self.accel_x.is_some() {
            out.push_str(",accel_x_m_s2");
        }
        out.push('\n');
        for i in 0..self.len() {
            use std::fmt::Write;
            let _ = write!(
                out,
                "{},{},{},{},{}",
                self.time_s[i],
                self.wheel_angle[0][i],
                self.wheel_angle[1][i],
                self.torque[0][i],
                self.torque[1][i]
            );
            if let Some(a) = &self.accel_x {
                let _ = write!(out, ",{}", a[i]);
            }
            out.push('\n');
        }
        out
    }
}

/// Parses SmartWheel export text: `(unwrapped angle rad, Mz N·m)`.
pub fn parse_smartwheel(text: &str, src: &str) -> Result<(Vec<f64>, Vec<f64>), InputError> {
    let first = text
        .lines()
        .find(|l| !l.trim().is_empty())
        .ok_or_else(|| InputError::new(src, "the file is empty"))?;
    let sep = if first.contains(';') { ';' } else { ',' };
    let mut angle = Vec::new();
    let mut mz = Vec::new();
    let mut prev_deg: Option<f64> = None;
    let mut turns = 0.0;
    for (ln, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(sep).map(str::trim).collect();
        let get = |c: usize, what: &str| -> Result<f64, InputError> {
            let f = fields.get(c).copied().unwrap_or("");
            if f.is_empty() {
                return Err(InputError::new(
                    src,
                    format!(
                        "line {}: column {c} ({what}) is missing; is this a SmartWheel export ({} fields found)?",
                        ln + 1,
                        fields.len()
                    ),
                ));
            }
            let v: f64 = f.parse().map_err(|_| {
                InputError::new(
                    src,
                    format!("line {}: column {c} ({what}) = \"{f}\" is not a number (a header line? SmartWheel exports have none)", ln + 1),
                )
            })?;
            if !v.is_finite() {
                return Err(InputError::new(
                    src,
                    format!(
                        "line {}: column {c} ({what}) = {f} is not a finite number",
                        ln + 1
                    ),
                ));
            }
            Ok(v)
        };
        let deg = get(SMARTWHEEL_ANGLE_COL, "wheel angle, degrees")?;
        let m = get(SMARTWHEEL_MZ_COL, "Mz, propulsive moment")?;
        if let Some(p) = prev_deg {
            // Unwrap: a jump of more than half a turn between samples is a wrap.
            let d = deg - p;
            if d < -180.0 {
                turns += 360.0;
            } else if d > 180.0 {
                turns -= 360.0;
            }
        }
        prev_deg = Some(deg);
        angle.push((deg + turns).to_radians());
        mz.push(m);
    }
    Ok((angle, mz))
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str =
        "time_s,theta_right_rad,theta_left_rad,torque_right_nm,torque_left_nm,extra\n\
        0.0,0,0,1,2,9\n0.1,0.1,0.2,1,2,9\n0.2,0.2,0.4,1,2,9\n";

    #[test]
    fn parses_and_ignores_extra_columns() {
        let s = Session::parse_csv(GOOD, "x.csv").unwrap();
        assert_eq!(s.len(), 3);
        assert_eq!(s.wheel_angle[1][2], 0.4);
        assert!((s.sample_rate_hz() - 10.0).abs() < 1e-9);
        assert!(s.accel_x.is_none());
    }

    #[test]
    fn column_order_is_free_and_accel_is_read() {
        let t =
            "torque_left_nm,accel_x_m_s2,time_s,theta_left_rad,theta_right_rad,torque_right_nm\n\
                 2,0.5,0,0,0,1\n2,0.5,1,0,0,1\n2,0.5,2,0,0,1\n";
        let s = Session::parse_csv(t, "x").unwrap();
        assert_eq!(s.torque, [vec![1.0; 3], vec![2.0; 3]]);
        assert_eq!(s.accel_x.unwrap(), vec![0.5; 3]);
    }

    #[test]
    fn missing_column_is_named() {
        let t = GOOD.replace("torque_left_nm", "tl");
        let e = Session::parse_csv(&t, "x.csv").unwrap_err().to_string();
        assert!(
            e.starts_with("x.csv: missing column(s) torque_left_nm"),
            "{e}"
        );
    }

    #[test]
    fn non_finite_and_non_numeric_are_refused() {
        let e = Session::parse_csv(&GOOD.replace("0.1,0.1", "0.1,NaN"), "x")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 3: theta_right_rad") && e.contains("finite"),
            "{e}"
        );
        let e = Session::parse_csv(&GOOD.replace("0.1,0.1", "0.1,abc"), "x")
            .unwrap_err()
            .to_string();
        assert!(e.contains("not a number"), "{e}");
    }

    #[test]
    fn non_monotonic_time_is_refused() {
        let e = Session::parse_csv(&GOOD.replace("0.2,0.2", "0.05,0.2"), "x")
            .unwrap_err()
            .to_string();
        assert!(e.contains("does not increase"), "{e}");
    }

    #[test]
    fn smartwheel_unwraps_and_skips_empty_lines() {
        let row = |deg: f64, mz: f64| {
            let mut f = vec!["0".to_string(); 25];
            f[3] = deg.to_string();
            f[23] = mz.to_string();
            f.join(";")
        };
        let t = format!(
            "\n{}\n{}\n{}\n",
            row(350.0, 1.0),
            row(5.0, 2.0),
            row(20.0, 3.0)
        );
        let (a, m) = parse_smartwheel(&t, "sw").unwrap();
        assert_eq!(m, vec![1.0, 2.0, 3.0]);
        assert!((a[1] - 365f64.to_radians()).abs() < 1e-12);
        assert!((a[2] - 380f64.to_radians()).abs() < 1e-12);
        // Comma separated with a trailing empty field.
        let t2 = format!("{},\n", row(10.0, 4.0).replace(';', ","));
        let (a, m) = parse_smartwheel(&t2, "sw").unwrap();
        assert_eq!(m, vec![4.0]);
        assert!((a[0] - 10f64.to_radians()).abs() < 1e-12);
    }

    #[test]
    fn csv_round_trip() {
        let s = Session::parse_csv(GOOD, "x").unwrap();
        let t = s.to_csv();
        let s2 = Session::parse_csv(&t, "y").unwrap();
        assert_eq!(s.wheel_angle, s2.wheel_angle);
        assert_eq!(s.torque, s2.torque);
    }
}
