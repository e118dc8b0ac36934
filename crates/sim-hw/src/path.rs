//! Course geometry for the path-following user: straight and arc segments sampled
//! into a polyline, and a tracker with monotone progress (the Fig. 3 lap traverses the
//! first straight twice, so "nearest point" alone would be ambiguous).

use core::f64::consts::PI;

/// One course segment, driven from the end of the previous one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Segment {
    /// Straight ahead, m.
    Straight(f64),
    /// Circular arc of `radius_m`, turning by `angle_rad` (positive = left / CCW).
    Arc {
        /// Radius, m.
        radius_m: f64,
        /// Signed turn angle, rad.
        angle_rad: f64,
    },
}

/// A course as a polyline (points every [`Path::STEP_M`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Path {
    points: Vec<[f64; 2]>,
}

impl Path {
    /// Polyline spacing, m.
    pub const STEP_M: f64 = 0.02;

    /// The paper's controlled course (Fig. 3): three 6 m straight sections and four
    /// 1 m-radius U-turns, in both directions. Start at the origin heading +x on the
    /// middle straight; left U-turn onto the upper straight, left U-turn back onto the
    /// middle one, then right U-turn onto the lower straight and right U-turn back to
    /// the start: a figure-of-eight lap of 4·6 m + 4·π m ≈ 36.6 m. (The figure's exact
    /// cone layout is not recoverable from the text; this layout has exactly the
    /// stated sections.)
    pub fn fig3() -> Path {
        let u_left = Segment::Arc {
            radius_m: 1.0,
            angle_rad: PI,
        };
        let u_right = Segment::Arc {
            radius_m: 1.0,
            angle_rad: -PI,
        };
        let s = Segment::Straight(6.0);
        Path::from_segments(&[s, u_left, s, u_left, s, u_right, s, u_right])
    }

    /// Samples `segments` from the origin, heading +x.
    pub fn from_segments(segments: &[Segment]) -> Path {
        let mut pts = vec![[0.0, 0.0]];
        let (mut x, mut y, mut h) = (0.0f64, 0.0f64, 0.0f64);
        for seg in segments {
            match *seg {
                Segment::Straight(len) => {
                    let n = (len / Self::STEP_M).ceil().max(1.0) as usize;
                    let (x0, y0) = (x, y);
                    for k in 1..=n {
                        let d = len * k as f64 / n as f64;
                        x = x0 + d * h.cos();
                        y = y0 + d * h.sin();
                        pts.push([x, y]);
                    }
                }
                Segment::Arc {
                    radius_m,
                    angle_rad,
                } => {
                    let n = (radius_m * angle_rad.abs() / Self::STEP_M).ceil().max(1.0) as usize;
                    let side = angle_rad.signum();
                    // Centre to the left (+) or right (−) of the heading.
                    let cx = x - side * radius_m * h.sin();
                    let cy = y + side * radius_m * h.cos();
                    let h0 = h;
                    for k in 1..=n {
                        let a = h0 + angle_rad * k as f64 / n as f64;
                        x = cx + side * radius_m * a.sin();
                        y = cy - side * radius_m * a.cos();
                        pts.push([x, y]);
                    }
                    h = h0 + angle_rad;
                }
            }
        }
        Path { points: pts }
    }

    /// The polyline points.
    pub fn points(&self) -> &[[f64; 2]] {
        &self.points
    }

    /// Course length, m.
    pub fn length_m(&self) -> f64 {
        self.points
            .windows(2)
            .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
            .sum()
    }

    /// Distance (m) from `(x, y)` to the nearest polyline segment.
    pub fn distance_to(&self, x: f64, y: f64) -> f64 {
        self.points
            .windows(2)
            .map(|w| seg_dist(w[0], w[1], x, y))
            .fold(f64::INFINITY, f64::min)
    }
}

fn seg_dist(a: [f64; 2], b: [f64; 2], x: f64, y: f64) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 {
        (((x - a[0]) * dx + (y - a[1]) * dy) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (x - a[0] - t * dx).hypot(y - a[1] - t * dy)
}

/// Follows a [`Path`] for a number of laps: the progress index only moves forward,
/// searching a short window ahead of the last match.
#[derive(Debug, Clone)]
pub struct PathTracker {
    path: Path,
    laps: u32,
    /// Progress in polyline points over all laps.
    index: usize,
}

impl PathTracker {
    /// How far ahead (m) the nearest-point search looks each update.
    const WINDOW_M: f64 = 1.5;

    /// A tracker at the start of `path`, for `laps` laps (at least 1).
    pub fn new(path: Path, laps: u32) -> Self {
        PathTracker {
            path,
            laps: laps.max(1),
            index: 0,
        }
    }

    fn lap_len(&self) -> usize {
        self.path.points.len() - 1
    }

    fn point(&self, i: usize) -> [f64; 2] {
        self.path.points[i % self.lap_len()]
    }

    fn end_index(&self) -> usize {
        self.lap_len() * self.laps as usize
    }

    /// Distance travelled along the course, m.
    pub fn progress_m(&self) -> f64 {
        self.index as f64 * Path::STEP_M
    }

    /// Total course length over all laps, m (approximate: points × step).
    pub fn total_m(&self) -> f64 {
        self.end_index() as f64 * Path::STEP_M
    }

    /// The course.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Updates progress from the position and returns the look-ahead point, or `None`
    /// once the course is finished.
    pub fn update(&mut self, x: f64, y: f64, lookahead_m: f64) -> Option<(f64, f64)> {
        let end = self.end_index();
        let window = (Self::WINDOW_M / Path::STEP_M) as usize;
        let mut best = self.index;
        let mut best_d = f64::INFINITY;
        for i in self.index..(self.index + window).min(end + 1) {
            let p = self.point(i);
            let d = (p[0] - x).hypot(p[1] - y);
            if d < best_d {
                best_d = d;
                best = i;
            }
        }
        self.index = best;
        // Finished when within half a look-ahead of the end.
        let ahead = (lookahead_m / Path::STEP_M).round() as usize;
        if self.index + ahead / 2 >= end {
            return None;
        }
        let p = self.point((self.index + ahead).min(end));
        Some((p[0], p[1]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fig3_course_geometry() {
        let p = Path::fig3();
        let len = p.length_m();
        assert!((len - (24.0 + 4.0 * PI)).abs() < 0.01, "{len}");
        let pts = p.points();
        // Closed lap: ends where it starts.
        let last = pts[pts.len() - 1];
        assert!(last[0].abs() < 1e-9 && last[1].abs() < 1e-9, "{last:?}");
        // Extents: x in [-1, 7], y in [-2, 2] (three lanes 2 m apart).
        let (xmin, xmax, ymin, ymax) = pts.iter().fold(
            (
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
            ),
            |a, q| (a.0.min(q[0]), a.1.max(q[0]), a.2.min(q[1]), a.3.max(q[1])),
        );
        assert!((xmin + 1.0).abs() < 1e-3 && (xmax - 7.0).abs() < 1e-3);
        assert!((ymin + 2.0).abs() < 1e-9 && (ymax - 2.0).abs() < 1e-9);
        // The upper straight (y = 2) is driven toward −x.
        assert!(p.distance_to(3.0, 2.0) < 1e-9 && p.distance_to(3.0, -2.0) < 1e-9);
    }

    #[test]
    fn tracker_progresses_monotonically_over_a_repeated_straight() {
        let p = Path::fig3();
        let pts: Vec<_> = p.points().to_vec();
        let mut t = PathTracker::new(p, 1);
        let mut last = 0.0;
        for q in pts.iter().step_by(5) {
            if t.update(q[0], q[1], 0.8).is_none() {
                break;
            }
            assert!(t.progress_m() >= last);
            last = t.progress_m();
        }
        assert!(last > 36.0 - 1.0, "{last}");
        assert!(
            t.update(0.0, 0.0, 0.8).is_none(),
            "finished at the start point"
        );
    }
}
