//! A target track: samples `(t, x, y)` with strictly increasing t, and its CSV form.

use nalgebra::Point2;
use std::fmt::{self, Write};

/// One sample of a track.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time, s (strictly increasing along a track).
    pub t: f64,
    /// Position, world frame (x, y), m.
    pub position: Point2<f64>,
}

/// A track: samples in time order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Track {
    /// The samples, `t` strictly increasing.
    pub samples: Vec<Sample>,
}

/// A CSV line that is not a valid track sample.
#[derive(Debug, Clone, PartialEq)]
pub struct ParseError {
    /// 1-based line number.
    pub line: usize,
    /// Column name (`t`, `x`, `y`) or `header`/`line`.
    pub field: String,
    /// What is wrong with it.
    pub message: String,
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "line {}: field `{}`: {}",
            self.line, self.field, self.message
        )
    }
}

impl std::error::Error for ParseError {}

impl Track {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Whether the track has no samples.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// The samples' positions, in time order.
    pub fn positions(&self) -> impl Iterator<Item = Point2<f64>> + '_ {
        self.samples.iter().map(|s| s.position)
    }

    /// The CSV form: header `t,x,y`, one row per sample.
    pub fn to_csv(&self) -> String {
        let mut s = String::with_capacity(32 * self.samples.len() + 8);
        s.push_str("t,x,y\n");
        for p in &self.samples {
            let _ = writeln!(s, "{:.6},{:.6},{:.6}", p.t, p.position.x, p.position.y);
        }
        s
    }

    /// Parses the CSV form; the first line must be the header `t,x,y`. Blank lines are skipped.
    pub fn from_csv(text: &str) -> Result<Track, ParseError> {
        let mut lines = text.lines().enumerate();
        let err = |line: usize, field: &str, message: String| ParseError {
            line,
            field: field.to_string(),
            message,
        };
        match lines.next() {
            Some((_, h)) if h.trim().replace(' ', "") == "t,x,y" => {}
            Some((_, h)) => return Err(err(1, "header", format!("expected `t,x,y`, got {h:?}"))),
            None => return Err(err(1, "header", "the file is empty".into())),
        }
        let mut samples: Vec<Sample> = Vec::new();
        for (i, line) in lines {
            let n = i + 1;
            if line.trim().is_empty() {
                continue;
            }
            let cols: Vec<&str> = line.split(',').map(str::trim).collect();
            if cols.len() != 3 {
                return Err(err(
                    n,
                    "line",
                    format!("expected 3 columns t,x,y, got {}", cols.len()),
                ));
            }
            let mut v = [0.0; 3];
            for (k, name) in ["t", "x", "y"].iter().enumerate() {
                v[k] = cols[k]
                    .parse::<f64>()
                    .map_err(|_| err(n, name, format!("{:?} is not a number", cols[k])))?;
                if !v[k].is_finite() {
                    return Err(err(n, name, format!("{} is not finite", cols[k])));
                }
                // Beyond a thousand kilometres (or a year) a value is a typo, and squared in
                // the errors it would overflow to infinity.
                let limit = if k == 0 { 3.2e7 } else { 1e6 };
                if v[k].abs() > limit {
                    return Err(err(
                        n,
                        name,
                        format!("{} is beyond ±{limit:e}, not a plausible value", cols[k]),
                    ));
                }
            }
            if let Some(last) = samples.last() {
                if v[0] <= last.t {
                    return Err(err(
                        n,
                        "t",
                        format!("{} does not increase (previous {})", v[0], last.t),
                    ));
                }
            }
            samples.push(Sample {
                t: v[0],
                position: Point2::new(v[1], v[2]),
            });
        }
        Ok(Track { samples })
    }

    /// The time step, if the samples are (nearly) evenly spaced.
    pub fn dt(&self) -> Option<f64> {
        if self.samples.len() < 2 {
            return None;
        }
        let dt = (self.samples.last()?.t - self.samples[0].t) / (self.samples.len() - 1) as f64;
        let even = self
            .samples
            .windows(2)
            .all(|w| ((w[1].t - w[0].t) - dt).abs() <= 1e-3 * dt.abs().max(1e-9) + 1e-6);
        even.then_some(dt)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_round_trip() {
        let t = Track {
            samples: vec![
                Sample {
                    t: 0.0,
                    position: Point2::new(1.0, 2.0),
                },
                Sample {
                    t: 0.05,
                    position: Point2::new(1.5, -2.0),
                },
            ],
        };
        assert_eq!(Track::from_csv(&t.to_csv()).unwrap(), t);
        assert!((t.dt().unwrap() - 0.05).abs() < 1e-12);
    }

    #[test]
    fn bad_lines_are_located() {
        let e = Track::from_csv("t,x,y\n0,1,2\n0.1,abc,2\n").unwrap_err();
        assert_eq!((e.line, e.field.as_str()), (3, "x"));
        let e = Track::from_csv("t,x,y\n0,1,2\n0,1,2\n").unwrap_err();
        assert_eq!((e.line, e.field.as_str()), (3, "t"));
        let e = Track::from_csv("t,x,y\n0,nan,2\n").unwrap_err();
        assert_eq!((e.line, e.field.as_str()), (2, "x"));
        let e = Track::from_csv("time,x,y\n").unwrap_err();
        assert_eq!(e.field, "header");
        let e = Track::from_csv("t,x,y\n1,2\n").unwrap_err();
        assert_eq!((e.line, e.field.as_str()), (2, "line"));
    }
}
