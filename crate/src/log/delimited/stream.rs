//! Reading delimited text from a stream (a file, standard input) in chunks, so that the text is
//! never whole in memory: only one chunk of text and its parsed columns are held besides the
//! samples of the log being built.
//!
//! The first chunk is read until it holds the lines the dialect sniffer and the mapping guess
//! look at (200 data rows), so the layout is the one [`super::read`] finds on the whole file.
//! Each chunk ends at a line end (the rest of its last line starts the next chunk) and is parsed
//! by the parallel row parser with the physical line number it starts on, so the log, the
//! warnings and their line numbers are those of [`super::read`] on the same bytes.

use std::io::Read;

use super::gather::Gathered;
use super::plan::Plan;
use super::rows::Split;
use super::{assemble, converter, layout, sample_rows};
use crate::error::{Error, ErrorKind, Parsed, Result};
use crate::log::units::ChosenUnits;
use crate::log::{Log, ReadOptions};

/// The data rows the layout is guessed from ([`super::layout`] samples this many).
const LAYOUT_ROWS: usize = 200;

/// Append up to `want` more bytes from `reader` to `buffer`; `false` at the end of the stream.
fn fill(
    reader: &mut impl Read,
    buffer: &mut Vec<u8>,
    want: usize,
    file_name: &str,
) -> Result<bool> {
    if want == 0 {
        return Ok(true);
    }
    let old = buffer.len();
    let n = reader.take(want as u64).read_to_end(buffer).map_err(|e| {
        Error::new(
            ErrorKind::Io,
            format!("{file_name}: reading failed after {old} bytes: {e}"),
        )
    })?;
    Ok(n == want)
}

/// The index after the last line end of `bytes`, if there is one.
fn after_last_newline(bytes: &[u8]) -> Option<usize> {
    memchr::memrchr(b'\n', bytes).map(|k| k + 1)
}

/// Read a delimited file from `reader`, `head` being its first bytes already read, in chunks
/// of about `chunk_bytes`. The same log and warnings as [`super::read`] on the whole text.
pub fn read_from(
    reader: impl Read,
    head: Vec<u8>,
    file_name: &str,
    options: &ReadOptions,
    chunk_bytes: usize,
) -> Result<Parsed<Log>> {
    read_from_units(reader, head, file_name, options, chunk_bytes).map(|p| Parsed {
        value: p.value.0,
        warnings: p.warnings,
    })
}

/// [`read_from`], also returning the units it used.
pub fn read_from_units(
    mut reader: impl Read,
    mut buffer: Vec<u8>,
    file_name: &str,
    options: &ReadOptions,
    chunk_bytes: usize,
) -> Result<Parsed<(Log, ChosenUnits)>> {
    let chunk_bytes = chunk_bytes.max(1);
    // The first chunk: at least chunk_bytes, and the rows the layout is guessed from.
    let first = chunk_bytes.saturating_sub(buffer.len());
    let mut more = fill(&mut reader, &mut buffer, first, file_name)?;
    let mut want = chunk_bytes;
    let mut end = if more {
        after_last_newline(&buffer)
    } else {
        Some(buffer.len())
    };
    while more {
        if let Some(cut) = end {
            if let Ok(p) = super::sniff(&buffer[..cut], options) {
                if sample_rows(&buffer[..cut], &p.value, LAYOUT_ROWS).len() >= LAYOUT_ROWS {
                    break;
                }
            }
        }
        more = fill(&mut reader, &mut buffer, want, file_name)?;
        want = want.saturating_mul(2);
        end = if more {
            after_last_newline(&buffer)
        } else {
            Some(buffer.len())
        };
    }
    let cut = end.unwrap_or(buffer.len());
    let Parsed {
        value: layout,
        mut warnings,
    } = layout(&buffer[..cut], options)?;
    let plan = Plan::new(&layout, file_name)?;
    let converter = converter(&layout, &plan, options)?;
    let spec = plan.row_spec(&layout.dialect);
    let split = Split::from_env();
    let mut gathered = Gathered::empty(plan.kinds.len(), converter.to_rad.is_none());
    gathered.parse_and_append(
        &buffer[..cut],
        layout.dialect.first_data_offset,
        layout.dialect.first_data_line,
        &spec,
        &converter,
        split,
    )?;
    // The rest, chunk by chunk; the unfinished last line moves to the front of the buffer.
    buffer.drain(..cut);
    while more {
        more = fill(&mut reader, &mut buffer, chunk_bytes, file_name)?;
        let cut = if more {
            match after_last_newline(&buffer) {
                Some(cut) => cut,
                // A line longer than the chunk: read on until it ends.
                None => continue,
            }
        } else {
            buffer.len()
        };
        let line = gathered.columns.end_line;
        gathered.parse_and_append(&buffer[..cut], 0, line, &spec, &converter, split)?;
        buffer.drain(..cut);
    }
    drop(buffer);
    gathered.release_room();
    let read = assemble::assemble(gathered, &plan, &layout, file_name, options, &mut warnings)?;
    Ok(Parsed {
        value: read,
        warnings,
    })
}
