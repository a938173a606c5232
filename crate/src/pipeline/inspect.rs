//! Inspecting a file before a fit: what the readers see in it, compared with the site's IGRF-14.

use crate::error::{Parsed, Result};
use crate::log::{self, ReadOptions};

/// Describes what a file contains (the readers' inspection) and compares the measured field with
/// the one the site should have (IGRF-14, see [`crate::inspect_igrf`]).
pub fn inspect(
    bytes: &[u8],
    file_name: &str,
    read: &ReadOptions,
) -> Result<Parsed<log::Inspection>> {
    let mut parsed = log::inspect(bytes, file_name, read)?;
    crate::inspect_igrf::compare(&mut parsed.value);
    Ok(parsed)
}
