//! Numbers that are checked while they are parsed, so that a bad value is reported with the
//! location of the value itself (toml attaches the span of the value to the error).

use serde::{Deserialize, Deserializer, Serialize};
use std::fmt;

macro_rules! checked_f64 {
    ($(#[$doc:meta])* $name:ident, $ok:expr, $expect:literal) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Serialize)]
        #[serde(transparent)]
        pub struct $name(pub f64);

        impl $name {
            /// The number, as checked when it was made.
            pub fn get(self) -> f64 {
                self.0
            }
            /// Checks `v`; the error text says what was expected.
            pub fn new(v: f64) -> Result<Self, String> {
                let ok: fn(f64) -> bool = $ok;
                if ok(v) {
                    Ok($name(v))
                } else {
                    Err(format!("expected {}, got {}", $expect, v))
                }
            }
        }

        impl<'de> Deserialize<'de> for $name {
            fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                let v = f64::deserialize(d)?;
                $name::new(v).map_err(serde::de::Error::custom)
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                self.0.fmt(f)
            }
        }
    };
}

checked_f64!(
    /// Any finite number.
    Finite, |v| v.is_finite(), "a finite number"
);
checked_f64!(
    /// A finite number > 0.
    Positive, |v| v.is_finite() && v > 0.0, "a finite number > 0"
);
checked_f64!(
    /// A finite number >= 0.
    NonNegative, |v| v.is_finite() && v >= 0.0, "a finite number >= 0"
);
checked_f64!(
    /// A finite number in [0, 1].
    Fraction, |v| v.is_finite() && (0.0..=1.0).contains(&v), "a number from 0 to 1"
);

/// A point given as `[x, y]` or `[x, y, z]` whose coordinates are finite.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point<const N: usize>(pub [f64; N]);

impl<const N: usize> Serialize for Point<N> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.0.as_slice().serialize(s)
    }
}

impl<'de, const N: usize> Deserialize<'de> for Point<N> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v: Vec<f64> = Vec::deserialize(d)?;
        if v.len() != N {
            return Err(serde::de::Error::custom(format!(
                "expected {N} coordinates, got {}",
                v.len()
            )));
        }
        if let Some(bad) = v.iter().find(|x| !x.is_finite()) {
            return Err(serde::de::Error::custom(format!(
                "expected finite coordinates, got {bad}"
            )));
        }
        let mut a = [0.0; N];
        a.copy_from_slice(&v);
        Ok(Point(a))
    }
}

/// A size given as `[sx, sy]` whose entries are finite and > 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(transparent)]
pub struct Size2(pub [f64; 2]);

impl<'de> Deserialize<'de> for Size2 {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let Point(p) = Point::<2>::deserialize(d)?;
        if let Some(bad) = p.iter().find(|x| **x <= 0.0) {
            return Err(serde::de::Error::custom(format!(
                "expected sizes > 0, got {bad}"
            )));
        }
        Ok(Size2(p))
    }
}
