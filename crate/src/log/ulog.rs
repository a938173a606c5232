//! (being written)

use super::inspect::Inspection;
use super::{Format, Log, ReadOptions};
use crate::error::{Error, ErrorKind, Parsed, Result, Warning};

pub fn read(_bytes: &[u8], file_name: &str, _options: &ReadOptions) -> Result<Parsed<Log>> {
    Err(Error::new(
        ErrorKind::Format,
        format!("{file_name}: this reader is not written yet"),
    ))
}

pub fn inspect_streams(
    bytes: &[u8],
    file_name: &str,
    _options: &ReadOptions,
    _w: &mut Vec<Warning>,
) -> Result<Inspection> {
    Ok(Inspection::empty(file_name, Format::Ulog, bytes.len()))
}
