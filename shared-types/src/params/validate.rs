//! Range checks that name the field and the limit.

use crate::ConfigError;

/// A parameter struct that can check its own ranges. `path` is the dotted TOML path of
/// the struct (e.g. `vehicle`), used to name the offending field.
pub trait Validate {
    fn validate(&self, path: &str) -> Result<(), ConfigError>;
}

/// Building blocks for [`Validate`] impls.
pub mod check {
    use crate::ConfigError;

    fn fail(path: &str, field: &str, value: impl std::fmt::Debug, limit: &str) -> ConfigError {
        ConfigError::OutOfRange {
            field: if path.is_empty() {
                field.to_string()
            } else {
                format!("{path}.{field}")
            },
            value: format!("{value:?}"),
            limit: limit.to_string(),
        }
    }

    /// The member of `all` that `name` calls `s`, or an error naming `field` and every name.
    pub fn named<T: Copy, const N: usize>(
        field: &str,
        all: [T; N],
        name: fn(T) -> &'static str,
        s: &str,
    ) -> Result<T, ConfigError> {
        all.into_iter().find(|&t| name(t) == s).ok_or_else(|| {
            fail(
                "",
                field,
                s,
                &format!("one of {}", all.map(name).join(", ")),
            )
        })
    }

    pub fn finite(path: &str, field: &str, v: f64) -> Result<(), ConfigError> {
        if v.is_finite() {
            Ok(())
        } else {
            Err(fail(path, field, v, "a finite number"))
        }
    }

    pub fn positive(path: &str, field: &str, v: f64) -> Result<(), ConfigError> {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(fail(path, field, v, "finite and > 0"))
        }
    }

    pub fn non_negative(path: &str, field: &str, v: f64) -> Result<(), ConfigError> {
        if v.is_finite() && v >= 0.0 {
            Ok(())
        } else {
            Err(fail(path, field, v, "finite and >= 0"))
        }
    }

    pub fn in_range(path: &str, field: &str, v: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
        if v.is_finite() && (lo..=hi).contains(&v) {
            Ok(())
        } else {
            Err(fail(path, field, v, &format!("finite and in [{lo}, {hi}]")))
        }
    }

    pub fn all_finite<const N: usize>(
        path: &str,
        field: &str,
        v: &[f64; N],
    ) -> Result<(), ConfigError> {
        if v.iter().all(|x| x.is_finite()) {
            Ok(())
        } else {
            Err(fail(path, field, v, "finite in every component"))
        }
    }

    pub fn all_positive<const N: usize>(
        path: &str,
        field: &str,
        v: &[f64; N],
    ) -> Result<(), ConfigError> {
        if v.iter().all(|x| x.is_finite() && *x > 0.0) {
            Ok(())
        } else {
            Err(fail(path, field, v, "finite and > 0 in every component"))
        }
    }

    pub fn all_non_negative<const N: usize>(
        path: &str,
        field: &str,
        v: &[f64; N],
    ) -> Result<(), ConfigError> {
        if v.iter().all(|x| x.is_finite() && *x >= 0.0) {
            Ok(())
        } else {
            Err(fail(path, field, v, "finite and >= 0 in every component"))
        }
    }

    /// A rate in Hz that is > 0 and divides the physics rate `1/dt` exactly.
    pub fn rate_dividing(
        path: &str,
        field: &str,
        rate_hz: f64,
        dt_s: f64,
    ) -> Result<(), ConfigError> {
        positive(path, field, rate_hz)?;
        let ticks = 1.0 / (rate_hz * dt_s);
        if ticks < 1.0 - 1e-9 || (ticks - ticks.round()).abs() > 1e-6 {
            return Err(fail(
                path,
                field,
                rate_hz,
                &format!(
                    "> 0, at most 1/dt_s = {} Hz, and dividing it exactly",
                    1.0 / dt_s
                ),
            ));
        }
        Ok(())
    }
}
