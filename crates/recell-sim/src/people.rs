//! People who walk: standing, straight lines, waypoints, recorded tracks.

use std::path::Path;

use nalgebra::{Point2, Vector2};

use crate::scenario::{ScenarioError, WalkSpec, point};

/// A person's motion as a function of time.
#[derive(Debug, Clone, PartialEq)]
pub enum Walker {
    /// Standing at a point.
    Still(Point2<f64>),
    /// From `start` along `velocity` after `start_time_s`.
    Straight {
        /// Start position, m.
        start: Point2<f64>,
        /// Velocity, m/s.
        velocity: Vector2<f64>,
        /// Start time, s.
        start_time_s: f64,
    },
    /// Along a polyline at constant speed, then standing at its end.
    Waypoints {
        /// Points, m.
        points: Vec<Point2<f64>>,
        /// Speed, m/s.
        speed_m_s: f64,
        /// Start time, s.
        start_time_s: f64,
    },
    /// A recorded track `(t, position)`, sorted by time.
    Replay(Vec<(f64, Point2<f64>)>),
}

impl Walker {
    /// Builds a walker from its spec; replay files are read relative to `dir`.
    pub fn from_spec(spec: &WalkSpec, dir: Option<&Path>, field: &str) -> Result<Self, ScenarioError> {
        Ok(match spec {
            WalkSpec::Still { position } => Walker::Still(point(position)),
            WalkSpec::Straight { start, heading_deg, speed_m_s, start_time_s } => {
                let h = heading_deg.to_radians();
                Walker::Straight {
                    start: point(start),
                    velocity: Vector2::new(h.cos(), h.sin()) * *speed_m_s,
                    start_time_s: *start_time_s,
                }
            }
            WalkSpec::Waypoints { points, speed_m_s, start_time_s } => Walker::Waypoints {
                points: points.iter().map(point).collect(),
                speed_m_s: *speed_m_s,
                start_time_s: *start_time_s,
            },
            WalkSpec::Replay { file } => {
                let path = dir.map_or(file.clone(), |d| d.join(file));
                let text = crate::scenario::read_text(&path)?;
                Walker::Replay(parse_track(&text, &path.display().to_string(), field)?)
            }
        })
    }

    /// Position at time `t`, s.
    pub fn position(&self, t: f64) -> Point2<f64> {
        match self {
            Walker::Still(p) => *p,
            Walker::Straight { start, velocity, start_time_s } => start + velocity * (t - start_time_s).max(0.0),
            Walker::Waypoints { points, speed_m_s, start_time_s } => {
                let mut left = speed_m_s * (t - start_time_s).max(0.0);
                for w in points.windows(2) {
                    let seg = w[1] - w[0];
                    let len = seg.norm();
                    if left <= len {
                        return if len > 0.0 { w[0] + seg * (left / len) } else { w[0] };
                    }
                    left -= len;
                }
                *points.last().unwrap_or(&Point2::origin())
            }
            Walker::Replay(track) => {
                let i = track.partition_point(|(ti, _)| *ti <= t);
                match (i.checked_sub(1).and_then(|k| track.get(k)), track.get(i)) {
                    (Some(a), Some(b)) => {
                        let w = (t - a.0) / (b.0 - a.0);
                        a.1 + (b.1 - a.1) * w
                    }
                    (Some(a), None) => a.1,
                    (None, Some(b)) => b.1,
                    (None, None) => Point2::origin(),
                }
            }
        }
    }
}

/// Parses `t_s,x_m,y_m` lines after a header; times must increase.
pub fn parse_track(text: &str, file: &str, field: &str) -> Result<Vec<(f64, Point2<f64>)>, ScenarioError> {
    let bad = |line: usize, m: String| ScenarioError::Invalid {
        source_name: format!("{file}:{line}"),
        field: field.into(),
        message: m,
    };
    let mut track: Vec<(f64, Point2<f64>)> = Vec::new();
    for (n, line) in text.lines().enumerate().skip(1) {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let cols: Vec<&str> = line.split(',').map(str::trim).collect();
        if cols.len() < 3 {
            return Err(bad(n + 1, format!("expected t_s,x_m,y_m, got `{line}`")));
        }
        let mut v = [0.0f64; 3];
        for (k, (name, range)) in [
            ("t_s", recell_core::limits::Range::closed(-1e6, 1e6, "s")),
            ("x_m", recell_core::limits::POSITION_M),
            ("y_m", recell_core::limits::POSITION_M),
        ]
        .into_iter()
        .enumerate()
        {
            v[k] = cols[k].parse().map_err(|_| bad(n + 1, format!("{name}: `{}` is not a number", cols[k])))?;
            range.check(name, v[k]).map_err(|e| bad(n + 1, e.to_string()))?;
        }
        if track.last().is_some_and(|(t, _)| v[0] <= *t) {
            return Err(bad(n + 1, "times must increase".into()));
        }
        track.push((v[0], Point2::new(v[1], v[2])));
    }
    if track.is_empty() {
        return Err(bad(1, "no samples after the header".into()));
    }
    Ok(track)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn walkers_move_as_specified() {
        let w = Walker::Waypoints {
            points: vec![Point2::new(0.0, 0.0), Point2::new(1.0, 0.0), Point2::new(1.0, 1.0)],
            speed_m_s: 0.5,
            start_time_s: 1.0,
        };
        assert_eq!(w.position(0.5), Point2::new(0.0, 0.0));
        assert!((w.position(3.0) - Point2::new(1.0, 0.0)).norm() < 1e-12);
        assert!((w.position(4.0) - Point2::new(1.0, 0.5)).norm() < 1e-12);
        assert_eq!(w.position(100.0), Point2::new(1.0, 1.0));
        let track = parse_track("t_s,x_m,y_m\n0,0,0\n1,2,0\n", "a.csv", "people[0].walk").unwrap();
        let r = Walker::Replay(track);
        assert!((r.position(0.25) - Point2::new(0.5, 0.0)).norm() < 1e-12);
        assert_eq!(r.position(5.0), Point2::new(2.0, 0.0));
        let e = parse_track("t,x,y\n0,0,0\n0,1,x\n", "a.csv", "people[0].walk").unwrap_err().to_string();
        assert!(e.contains("a.csv:3") && e.contains("`x`"), "{e}");
    }
}
