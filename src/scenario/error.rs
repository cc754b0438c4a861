//! Scenario errors, and the checks of single values that name the key they belong to.

use crate::math::num;

/// What went wrong with a scenario, with the file and the key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    /// The file cannot be read.
    #[error("{file}: cannot read: {message}")]
    Io {
        /// The scenario file.
        file: String,
        /// The system's reason.
        message: String,
    },
    /// Not TOML, or not the scenario's structure (toml's message with line and column).
    #[error("{file}: {message}")]
    Parse {
        /// The scenario file.
        file: String,
        /// What is wrong, and where.
        message: String,
    },
    /// A value outside its range, or references that do not fit together.
    #[error("{file}: {key}: {message}")]
    Invalid {
        /// The scenario file.
        file: String,
        /// The key path, e.g. `bodies[bar].mass`.
        key: String,
        /// What was expected and what was found.
        message: String,
    },
    /// A `--set` argument that cannot be applied.
    #[error("--set {arg}: {message}")]
    Override {
        /// The argument as given.
        arg: String,
        /// Why it cannot be applied.
        message: String,
    },
}

/// Validation helper carrying the file name.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Check<'a> {
    pub file: &'a str,
}

impl Check<'_> {
    pub fn err(&self, key: impl Into<String>, message: impl Into<String>) -> ScenarioError {
        ScenarioError::Invalid {
            file: self.file.to_string(),
            key: key.into(),
            message: message.into(),
        }
    }

    pub fn finite(&self, key: &str, x: f64) -> Result<f64, ScenarioError> {
        if x.is_finite() {
            Ok(x)
        } else {
            Err(self.err(key, format!("expected a finite number, got {}", num(x))))
        }
    }

    pub fn positive(&self, key: &str, x: f64) -> Result<f64, ScenarioError> {
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            Err(self.err(key, format!("expected a positive number, got {}", num(x))))
        }
    }

    pub fn non_negative(&self, key: &str, x: f64) -> Result<f64, ScenarioError> {
        if x.is_finite() && x >= 0.0 {
            Ok(x)
        } else {
            Err(self.err(key, format!("expected a number ≥ 0, got {}", num(x))))
        }
    }

    pub fn finite_all(&self, key: &str, xs: &[f64]) -> Result<(), ScenarioError> {
        for x in xs {
            self.finite(key, *x)?;
        }
        Ok(())
    }

    /// An angle given in radians (`key`) or degrees (`key_deg`), at most one of them.
    pub fn angle(
        &self,
        key: &str,
        rad: Option<f64>,
        deg: Option<f64>,
    ) -> Result<Option<f64>, ScenarioError> {
        match (rad, deg) {
            (Some(_), Some(_)) => Err(self.err(
                format!("{key}, {key}_deg"),
                "give the angle once, in radians or in degrees",
            )),
            (Some(r), None) => Ok(Some(self.finite(key, r)?)),
            (None, Some(d)) => Ok(Some(self.finite(&format!("{key}_deg"), d)?.to_radians())),
            (None, None) => Ok(None),
        }
    }

    /// Keys that only a joint with its relative coordinate uses, refused with
    /// `augmented = false`.
    pub fn needs_coordinate(
        &self,
        key: &dyn Fn(&str) -> String,
        present: &[(&str, bool)],
    ) -> Result<(), ScenarioError> {
        self.refuse_given(
            key,
            present,
            "needs the joint's augmented coordinate: remove `augmented = false`",
        )
    }

    /// The first key of `present` that is given, refused with `message` (keys that the
    /// chosen variant does not use).
    pub fn refuse_given(
        &self,
        key: &dyn Fn(&str) -> String,
        present: &[(&str, bool)],
        message: &str,
    ) -> Result<(), ScenarioError> {
        match present.iter().find(|(_, p)| *p) {
            Some((k, _)) => Err(self.err(key(k), message)),
            None => Ok(()),
        }
    }
}
