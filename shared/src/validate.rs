//! Rejecting samples that must never be used: non-finite floats and unknown codes.
//!
//! A reader calls [`Validate::validate`] on every sample before it touches it; the
//! subscriber counts rejections so that a misbehaving publisher shows in the heartbeat.

use std::fmt;

/// Why a sample was rejected: the first offending field and its value.
#[derive(Debug, Clone, PartialEq)]
pub struct Invalid {
    /// The first offending field, e.g. `uncertainty_m`.
    pub field: &'static str,
    /// Its value as text (`NaN`, `inf`, an unknown code).
    pub value: String,
}

impl fmt::Display for Invalid {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "field `{}` has invalid value {}", self.field, self.value)
    }
}

impl std::error::Error for Invalid {}

/// A sample that can check itself before use.
pub trait Validate {
    /// Checks the sample (floats finite, codes and counts in range); names the first bad field.
    fn validate(&self) -> Result<(), Invalid>;
}

/// Checks that every value is finite; names `field` in the error.
pub fn finite(field: &'static str, values: &[f64]) -> Result<(), Invalid> {
    match values.iter().find(|v| !v.is_finite()) {
        None => Ok(()),
        Some(v) => Err(Invalid {
            field,
            value: v.to_string(),
        }),
    }
}

/// Checks that a wire code is one of `0..count`.
pub fn code(field: &'static str, value: u32, count: u32) -> Result<(), Invalid> {
    if value < count {
        Ok(())
    } else {
        Err(Invalid {
            field,
            value: value.to_string(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finite_names_the_field_and_value() {
        assert!(finite("a", &[1.0, 2.0]).is_ok());
        let e = finite("velocity", &[1.0, f64::NAN]).unwrap_err();
        assert_eq!(e.field, "velocity");
        assert_eq!(e.value, "NaN");
        assert!(finite("v", &[f64::INFINITY]).is_err());
    }

    #[test]
    fn code_bounds() {
        assert!(code("mode", 2, 3).is_ok());
        assert!(code("mode", 3, 3).is_err());
    }
}
