//! Reading delimited text as it arrives, so that the text need not be whole in memory before
//! parsing starts: from a stream (a file, standard input) in chunks, holding only one chunk of
//! text and its parsed columns besides the samples of the log being built
//! ([`read_from`]), or pushed chunk by chunk by a caller that reads them ([`Stream::push`], the
//! page's worker, which parses each read while the next ones are under way). Both push: the
//! stream parses every complete line where the chunk lies and keeps only the line it cuts.
//!
//! Nothing is parsed until the text holds the lines the dialect sniffer and the mapping guess
//! look at (200 data rows), so the layout is the one [`super::read`] finds on the whole file.
//! Each piece ends at a line end (the rest of its last line starts the next) and is parsed by
//! the parallel row parser with the physical line number it starts on, so the log, the warnings
//! and their line numbers are those of [`super::read`] on the same bytes.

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

/// [`read_from`], also returning the units it used: each chunk read is pushed into a [`Stream`],
/// which keeps only the line the chunk cuts.
pub fn read_from_units(
    mut reader: impl Read,
    mut buffer: Vec<u8>,
    file_name: &str,
    options: &ReadOptions,
    chunk_bytes: usize,
) -> Result<Parsed<(Log, ChosenUnits)>> {
    let chunk_bytes = chunk_bytes.max(1);
    let mut stream = Stream::new(file_name, options);
    // The first chunk: at least chunk_bytes; while the layout cannot be guessed yet, twice as
    // much more each time.
    let first = chunk_bytes.saturating_sub(buffer.len());
    let mut more = fill(&mut reader, &mut buffer, first, file_name)?;
    let mut want = chunk_bytes;
    loop {
        stream.push(&buffer)?;
        if !more {
            break;
        }
        let grow = if stream.started() {
            chunk_bytes
        } else {
            let w = want;
            want = want.saturating_mul(2);
            w
        };
        buffer.clear();
        more = fill(&mut reader, &mut buffer, grow, file_name)?;
    }
    stream.finish_pushed().map(|f| f.read)
}

/// What a finished stream gives: the log with its warnings and units, the layout the text was
/// read with (what [`super::layout`] finds on the whole file), and the text's physical lines as
/// [`super::count_lines`] counts them. The row parser counts every line end as it goes (the line
/// numbers of its warnings), so the count costs no pass of its own.
pub struct Finished {
    pub read: Parsed<(Log, ChosenUnits)>,
    pub layout: super::Layout,
    pub lines: usize,
}

/// A delimited file parsed as its bytes arrive: pushed chunk by chunk ([`Stream::push`], then
/// [`Stream::finish_pushed`]; the page's worker and [`read_from_units`]), or fed by a caller that
/// holds the whole text.
///
/// [`Stream::feed`] takes the text from the first byte not yet consumed: until it holds the
/// rows the layout is guessed from ([`LAYOUT_ROWS`] data rows, so that the layout is the one
/// [`super::read`] finds on the whole file) it consumes nothing; then it parses every complete
/// line and says how many bytes that was. [`Stream::finish`] parses the rest and builds the
/// log: the same log and warnings as [`super::read`] on the same bytes, line numbers included.
pub struct Stream {
    file_name: String,
    options: ReadOptions,
    reading: Option<Reading>,
    /// The size of the whole text, when known: room for its rows is reserved at once, so the
    /// samples never move (in WebAssembly a grown vector is copied, and the old space stays).
    total_bytes: Option<usize>,
    /// The text pushed ([`Stream::push`]) and not parsed yet: the start of the line the last
    /// chunk cut, or all of it until the layout is known.
    pending: Vec<u8>,
    /// The bytes pushed so far.
    pushed_bytes: usize,
}

/// What a stream knows once the layout is guessed.
struct Reading {
    layout: super::Layout,
    plan: Plan,
    converter: super::gather::Converter,
    gathered: Gathered,
    warnings: Vec<crate::error::Warning>,
    split: Split,
}

impl Stream {
    pub fn new(file_name: &str, options: &ReadOptions) -> Stream {
        Stream {
            file_name: file_name.to_string(),
            options: options.clone(),
            reading: None,
            total_bytes: None,
            pending: Vec::new(),
            pushed_bytes: 0,
        }
    }

    /// [`Stream::new`] for a text of `total_bytes` bytes.
    pub fn with_total_bytes(file_name: &str, options: &ReadOptions, total_bytes: usize) -> Stream {
        Stream {
            total_bytes: Some(total_bytes),
            ..Stream::new(file_name, options)
        }
    }

    /// Whether the layout is known (and the rows are being parsed).
    pub fn started(&self) -> bool {
        self.reading.is_some()
    }

    /// Parse what can be parsed of `bytes`, the text from the first byte not consumed yet, and
    /// return how many bytes were consumed: every complete line once the layout is known, none
    /// before.
    pub fn feed(&mut self, bytes: &[u8]) -> Result<usize> {
        let Some(cut) = after_last_newline(bytes) else {
            return Ok(0);
        };
        match &mut self.reading {
            Some(r) => {
                r.parse(&bytes[..cut])?;
                Ok(cut)
            }
            None => {
                let enough = super::sniff(&bytes[..cut], &self.options).is_ok_and(|p| {
                    sample_rows(&bytes[..cut], &p.value, LAYOUT_ROWS).len() >= LAYOUT_ROWS
                });
                if !enough {
                    return Ok(0);
                }
                self.reading = Some(self.start(&bytes[..cut])?);
                Ok(cut)
            }
        }
    }

    /// The next bytes of the text, in order (the other way to give a stream its text, for a
    /// caller that does not keep it): parses every complete line once the layout is known, where
    /// the chunk lies, and keeps only the line the chunk cuts (before the layout is known, all of
    /// it: the rows the layout is guessed from must lie together). [`Stream::finish_pushed`]
    /// parses the rest.
    pub fn push(&mut self, chunk: &[u8]) -> Result<()> {
        self.pushed_bytes += chunk.len();
        match memchr::memchr(b'\n', chunk) {
            Some(end) if self.started() => {
                // The line the last chunk cut, completed and parsed; then the chunk in place.
                self.pending.extend_from_slice(&chunk[..=end]);
                self.feed_pending()?;
                let rest = &chunk[end + 1..];
                if self.pending.is_empty() {
                    let consumed = self.feed(rest)?;
                    self.pending.extend_from_slice(&rest[consumed..]);
                } else {
                    self.pending.extend_from_slice(rest);
                    self.feed_pending()?;
                }
            }
            _ => {
                self.pending.extend_from_slice(chunk);
                self.feed_pending()?;
            }
        }
        Ok(())
    }

    /// Parses what can be parsed of the pending text and keeps the rest.
    fn feed_pending(&mut self) -> Result<()> {
        let pending = std::mem::take(&mut self.pending);
        let consumed = self.feed(&pending);
        self.pending = pending;
        self.pending.drain(..consumed?);
        Ok(())
    }

    /// The bytes pushed so far.
    pub fn pushed_bytes(&self) -> usize {
        self.pushed_bytes
    }

    /// [`Stream::finish_with_layout`] of a stream given its text by [`Stream::push`].
    pub fn finish_pushed(mut self) -> Result<Finished> {
        let rest = std::mem::take(&mut self.pending);
        self.finish_with_layout(&rest)
    }

    /// Parse the rest of the text, `bytes` (from the first byte not consumed to the end of the
    /// file), and build the log; also the units it used.
    pub fn finish(self, bytes: &[u8]) -> Result<Parsed<(Log, ChosenUnits)>> {
        self.finish_with_layout(bytes).map(|f| f.read)
    }

    /// [`Stream::finish`], with the layout and the line count ([`Finished`]).
    fn finish_with_layout(self, bytes: &[u8]) -> Result<Finished> {
        let Reading {
            layout,
            plan,
            mut gathered,
            mut warnings,
            ..
        } = match self.reading {
            Some(mut r) => {
                r.parse(bytes)?;
                r
            }
            None => self.start(bytes)?,
        };
        gathered.release_room();
        // The parser has passed every line end: the line after the last, counted from 0, is
        // the count of lines (a last line without a line end included).
        let lines = gathered.columns.end_line;
        let read = assemble::assemble(
            gathered,
            &plan,
            &layout,
            &self.file_name,
            &self.options,
            &mut warnings,
        )?;
        Ok(Finished {
            read: Parsed {
                value: read,
                warnings,
            },
            layout,
            lines,
        })
    }

    /// Guess the layout from `text` (the start of the file, whole lines) and parse its rows.
    fn start(&self, text: &[u8]) -> Result<Reading> {
        let Parsed {
            value: layout,
            warnings,
        } = layout(text, &self.options)?;
        let plan = Plan::new(&layout, &self.file_name)?;
        let converter = converter(&layout, &plan, &self.options)?;
        let mut gathered = Gathered::empty(plan.kinds.len(), converter.to_rad.is_none());
        if let Some(total) = self.total_bytes {
            let offset = layout.dialect.first_data_offset.min(text.len());
            let rows =
                super::rows::estimate_lines_from(&text[offset..], total.saturating_sub(offset));
            gathered.reserve(rows, &converter);
        }
        let mut reading = Reading {
            layout,
            plan,
            converter,
            gathered,
            warnings,
            split: Split::from_env(),
        };
        let dialect = &reading.layout.dialect;
        let (offset, line) = (dialect.first_data_offset, dialect.first_data_line);
        reading.parse_from(text, offset, line)?;
        Ok(reading)
    }
}

impl Reading {
    /// Parse the data lines of `text`, which follow the lines parsed so far.
    fn parse(&mut self, text: &[u8]) -> Result<()> {
        let line = self.gathered.columns.end_line;
        self.parse_from(text, 0, line)
    }

    /// Parse the data lines of `text[start..]`; `start` is on physical line `line`.
    fn parse_from(&mut self, text: &[u8], start: usize, line: usize) -> Result<()> {
        let spec = self.plan.row_spec(&self.layout.dialect);
        self.gathered
            .parse_and_append(text, start, line, &spec, &self.converter, self.split)
    }
}
