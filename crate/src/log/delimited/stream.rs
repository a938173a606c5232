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
//!
//! Whole lines further on can also be parsed apart ([`Stream::parse_piece`], here or by a stream
//! started on the same first bytes, [`Stream::start_bytes`], in another WebAssembly instance)
//! and put in their place once the lines before them are in ([`Stream::append_piece`]): the
//! page's parse helper (`web/parse-helper.js`) parses every other chunk of a long file this way.

use std::io::Read;

use super::gather::Gathered;
use super::piece::Piece;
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
    /// The bytes at the start of the text the layout was guessed from.
    start_bytes: usize,
    /// A hash of the layout ([`layout_key`]), which every piece parsed here carries.
    layout_key: u64,
}

/// FNV-1a of the layout's debug text: a piece whose key is a stream's own was parsed with that
/// stream's dialect, columns and mapping. Hashing the layout rather than the text it was guessed
/// from keeps the cost off every start (the CLI's first chunk is 8 MiB: 12 ms of hashing).
fn layout_key(layout: &super::Layout) -> u64 {
    format!("{layout:?}")
        .bytes()
        .fold(0xcbf2_9ce4_8422_2325, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
        })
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
                // Nothing is consumed before the layout is known: `bytes` starts the text.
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

    /// The bytes pushed so far (those of the pieces appended included).
    pub fn pushed_bytes(&self) -> usize {
        self.pushed_bytes
    }

    /// Once the layout is known, how many bytes at the start of the text it was guessed from: a
    /// stream pushed exactly those bytes guesses the same layout, and so parses pieces
    /// ([`Stream::parse_piece`]) this stream can append.
    pub fn start_bytes(&self) -> Option<usize> {
        self.reading.as_ref().map(|r| r.start_bytes)
    }

    /// Parses `text`, whole lines of the file from a line start, apart from the rows before
    /// them, for this stream or one started on the same first bytes to append
    /// ([`Stream::append_piece`]). The stream itself is unchanged.
    pub fn parse_piece(&self, text: &[u8]) -> Result<Piece> {
        let Some(r) = &self.reading else {
            return Err(Error::invalid(format!(
                "{}: a piece of text was given before the first rows fixed the layout; push the \
                 start of the file first",
                self.file_name
            )));
        };
        if text.last().is_some_and(|&b| b != b'\n') {
            return Err(Error::invalid(format!(
                "{}: a piece of text must end with a line end; keep the cut line for the next \
                 piece",
                self.file_name
            )));
        }
        let mut gathered = Gathered::empty(r.plan.kinds.len(), r.converter.to_rad.is_none());
        let spec = r.plan.row_spec(&r.layout.dialect);
        gathered.parse_and_append(text, 0, 0, &spec, &r.converter, r.split)?;
        gathered.release_room();
        // Counted from the piece's first line, which `append_piece` moves to its place.
        gathered.columns.relative_lines = true;
        Ok(Piece {
            gathered,
            text_bytes: text.len(),
            layout_key: r.layout_key,
        })
    }

    /// Appends the rows of `piece`, the lines that follow those pushed so far (which must end
    /// with a line end), as if its text had been pushed.
    pub fn append_piece(&mut self, mut piece: Piece) -> Result<()> {
        let name = &self.file_name;
        let Some(r) = &mut self.reading else {
            return Err(Error::invalid(format!(
                "{name}: a parsed piece was given before the first rows fixed the layout; push \
                 the start of the file first"
            )));
        };
        if !self.pending.is_empty() {
            return Err(Error::invalid(format!(
                "{name}: a parsed piece was given after a cut line; push the rest of that line \
                 first"
            )));
        }
        let g = &piece.gathered;
        if piece.layout_key != r.layout_key
            || g.columns.values.len() != r.gathered.columns.values.len()
            || g.pending_angles != r.gathered.pending_angles
            || !g.columns.relative_lines
        {
            return Err(Error::invalid(format!(
                "{name}: a parsed piece has another layout than the stream; parse it with a \
                 stream started on the same first bytes"
            )));
        }
        r.gathered.append(&mut piece.gathered);
        self.pushed_bytes += piece.text_bytes;
        Ok(())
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
            layout_key: layout_key(&layout),
            layout,
            plan,
            converter,
            gathered,
            warnings,
            split: Split::from_env(),
            start_bytes: text.len(),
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
