//! Errors and warnings shared by every part of the crate.
//!
//! The core never panics on user data. Every refusal is an [`Error`] whose message says what is
//! wrong, where (a line, column, message name or sample index when there is one), and what the user
//! can do about it. Problems that do not stop the work are [`Warning`]s, returned beside the value
//! they qualify (see [`Parsed`]).

use std::collections::BTreeMap;
use std::fmt;

/// What kind of failure an [`Error`] is, for callers that branch on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ErrorKind {
    /// Input that cannot be used as given: wrong shape, missing column, non-numeric cell.
    InvalidInput,
    /// A file format that is not recognised or is damaged beyond use.
    Format,
    /// Fewer usable samples than the estimator needs.
    TooFewSamples,
    /// The motion does not make all twelve parameters observable.
    InsufficientExcitation,
    /// A matrix that must be inverted is singular or nearly so.
    Singular,
    /// A value outside the range a model is valid for (for example an IGRF date).
    OutOfRange,
    /// Reading or writing a file failed (CLI only).
    Io,
}

/// A refusal with a message meant for the person who supplied the input.
#[derive(Debug, Clone, PartialEq)]
pub struct Error {
    pub kind: ErrorKind,
    pub message: String,
}

impl Error {
    pub fn new(kind: ErrorKind, message: impl Into<String>) -> Self {
        Error {
            kind,
            message: message.into(),
        }
    }

    /// Shorthand for [`ErrorKind::InvalidInput`].
    pub fn invalid(message: impl Into<String>) -> Self {
        Error::new(ErrorKind::InvalidInput, message)
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Error {}

/// How much a [`Warning`] matters, for callers that choose how to show it.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum WarningKind {
    /// Worth knowing, nothing to do: the firmware version, a unit taken from the names, a few
    /// samples left out as expected.
    Info,
    /// The result stands, but a guess or a loss behind it should be checked: an ambiguous unit,
    /// damaged regions skipped, weak excitation.
    Caution,
    /// Something is probably wrong with the setup and the result should not be trusted as it is:
    /// the orientation does not match the attitude, the axes are left-handed.
    Fault,
}

impl WarningKind {
    /// The serialised name: `"info"`, `"caution"` or `"fault"`.
    pub fn as_str(self) -> &'static str {
        match self {
            WarningKind::Info => "info",
            WarningKind::Caution => "caution",
            WarningKind::Fault => "fault",
        }
    }
}

/// A problem that does not stop the work, with the place it refers to when there is one.
///
/// `code` is stable (snake_case) and is what callers branch on, never the text; `values` holds
/// the numbers and names the message cites, so a caller can word it again. Built tersely:
/// `Warning::caution("mag_unit_ambiguous", msg).at("column mag_x").with("assumed", "mG")`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Warning {
    /// Stable snake_case identifier of the kind of problem, e.g. `mag_unit_ambiguous`.
    pub code: &'static str,
    pub kind: WarningKind,
    pub message: String,
    /// Where the problem is: "line 17", "column mag_x", "message MAG2", "samples 10..20".
    pub location: Option<String>,
    /// The numbers and names the message cites, by name.
    pub values: BTreeMap<String, serde_json::Value>,
}

impl Warning {
    pub fn new(kind: WarningKind, code: &'static str, message: impl Into<String>) -> Self {
        Warning {
            code,
            kind,
            message: message.into(),
            location: None,
            values: BTreeMap::new(),
        }
    }

    /// A [`WarningKind::Info`] warning.
    pub fn info(code: &'static str, message: impl Into<String>) -> Self {
        Warning::new(WarningKind::Info, code, message)
    }

    /// A [`WarningKind::Caution`] warning.
    pub fn caution(code: &'static str, message: impl Into<String>) -> Self {
        Warning::new(WarningKind::Caution, code, message)
    }

    /// A [`WarningKind::Fault`] warning.
    pub fn fault(code: &'static str, message: impl Into<String>) -> Self {
        Warning::new(WarningKind::Fault, code, message)
    }

    /// The same warning located at `location`.
    pub fn at(mut self, location: impl Into<String>) -> Self {
        self.location = Some(location.into());
        self
    }

    /// The same warning with one more cited value.
    pub fn with(mut self, name: &str, value: impl serde::Serialize) -> Self {
        // Serialising numbers, strings and lists of them cannot fail; a value that could not be
        // written is left out rather than failing the warning.
        if let Ok(v) = serde_json::to_value(value) {
            self.values.insert(name.to_string(), v);
        }
        self
    }
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.location {
            Some(location) => write!(f, "{location}: {}", self.message),
            None => f.write_str(&self.message),
        }
    }
}

/// A reader's or resolver's result: the value plus the warnings collected while producing it.
#[derive(Debug, Clone)]
pub struct Parsed<T> {
    pub value: T,
    pub warnings: Vec<Warning>,
}

/// The crate-wide result type.
pub type Result<T> = std::result::Result<T, Error>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_warning_serialises_its_code_kind_location_and_values() {
        let w = Warning::caution("mag_unit_ambiguous", "the unit is ambiguous")
            .at("column mag_x")
            .with("assumed", "mG")
            .with("samples", 3usize)
            .with("f_nt", f64::NAN);
        assert_eq!(
            serde_json::to_value(&w).unwrap(),
            serde_json::json!({
                "code": "mag_unit_ambiguous",
                "kind": "caution",
                "message": "the unit is ambiguous",
                "location": "column mag_x",
                "values": {"assumed": "mG", "samples": 3, "f_nt": null},
            })
        );
        assert_eq!(w.to_string(), "column mag_x: the unit is ambiguous");
        for (kind, name) in [
            (WarningKind::Info, "info"),
            (WarningKind::Caution, "caution"),
            (WarningKind::Fault, "fault"),
        ] {
            assert_eq!(serde_json::to_value(kind).unwrap(), name);
            assert_eq!(kind.as_str(), name);
        }
    }
}
