//! Reading a log and resolving its reference field: the `LoadedLog` every fit starts from.

use super::FitRequest;
use crate::error::{Error, Parsed, Result};
use crate::log::{self, Log};
use crate::reference::{self, ReferenceField};

/// A log that has been read, with its resolved reference.
pub struct LoadedLog {
    pub file_name: String,
    pub log: Log,
    pub field: ReferenceField,
    /// The reference record (kind, model, inputs) as JSON.
    pub record: serde_json::Value,
    pub mean_f_nt: f64,
}
/// Reads one log and resolves its reference.
pub fn load_log(bytes: &[u8], file_name: &str, req: &FitRequest) -> Result<Parsed<LoadedLog>> {
    let log = log::read_log(bytes, file_name, &req.read)?;
    with_reference(log, file_name, req)
}

/// [`load_log`] from a stream (an open file): delimited text is parsed chunk by chunk and never
/// held whole (see [`log::read_log_from`]), which is what keeps the CLI's memory near the size of
/// the parsed log.
pub fn load_log_from(
    reader: impl std::io::Read,
    file_name: &str,
    req: &FitRequest,
) -> Result<Parsed<LoadedLog>> {
    let log = log::read_log_from(reader, file_name, &req.read)?;
    with_reference(log, file_name, req)
}

/// A log already read (by [`log::read_log`], or parsed while its bytes arrived) with its
/// reference resolved: what [`load_log`] does after reading.
pub fn with_reference(
    parsed: Parsed<Log>,
    file_name: &str,
    req: &FitRequest,
) -> Result<Parsed<LoadedLog>> {
    let Parsed {
        value: mut log,
        mut warnings,
    } = parsed;
    // The fit never reads the log's reference columns again: they become the field.
    let Parsed {
        value: (field, record),
        warnings: ref_warnings,
    } = reference::resolve_owned(&mut log, &req.reference)?;
    warnings.extend(ref_warnings);
    let mean_f_nt = record.mean_f_nt;
    let record = serde_json::to_value(&record)
        .map_err(|e| Error::invalid(format!("the reference record cannot be written: {e}")))?;
    Ok(Parsed {
        value: LoadedLog {
            file_name: file_name.to_string(),
            log,
            field,
            record,
            mean_f_nt,
        },
        warnings,
    })
}
