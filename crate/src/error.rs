//! Errors and warnings shared by every part of the crate.
//!
//! The core never panics on user data. Every refusal is an [`Error`] whose message says what is
//! wrong, where (a line, column, message name or sample index when there is one), and what the user
//! can do about it. Problems that do not stop the work are [`Warning`]s, returned beside the value
//! they qualify (see [`Parsed`]).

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

/// A problem that does not stop the work, with the place it refers to when there is one.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Warning {
    /// Where the problem is: "line 17", "column mag_x", "message MAG2", "samples 10..20".
    pub location: Option<String>,
    pub message: String,
}

impl Warning {
    pub fn new(message: impl Into<String>) -> Self {
        Warning {
            location: None,
            message: message.into(),
        }
    }

    pub fn at(location: impl Into<String>, message: impl Into<String>) -> Self {
        Warning {
            location: Some(location.into()),
            message: message.into(),
        }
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
