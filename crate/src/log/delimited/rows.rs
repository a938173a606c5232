//! The row parser: one pass over the bytes of the data lines, converting only the mapped columns.
//!
//! Each mapped column has a slot; a row's cells go through the exact fast number parser
//! ([`super::number::parse_number`]) in place, and only cells it cannot take (quotes, decimal
//! commas, ISO 8601 date-times, times of day, dates) are copied out as text. Rows with an empty,
//! non-numeric or NaN cell in a mapped column, or that end before a mapped column, are dropped
//! and counted, with the first few cases located by line and column. The missing-value mark `*`
//! (Geosoft XYZ) is different: in a slot the caller marks as required (time, position) it drops
//! the row like a bad cell; elsewhere the row is kept with NaN there and counted, and the fit
//! skips its non-finite samples. Geosoft line markers (`Line 1003.01`) are skipped like comments. Large native inputs are cut at line starts into
//! up to four chunks parsed in parallel (`MAGCOMP_READ_THREADS` overrides the count); WebAssembly
//! parses in one thread.

use super::dialect::Dialect;
use super::number::{parse_cell, parse_number};
use super::tokenize::Delimiter;
use super::tokenize::{field_text, is_line_marker, is_missing};
use crate::error::Result;
use crate::log::units;

/// How one slot of the row parser converts its cell.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum SlotKind {
    Number,
    /// ISO 8601 text, converted to Unix seconds.
    IsoTime,
    /// A time of day `hh:mm:ss[.f]`, converted to seconds past midnight.
    Clock,
    /// A calendar date alone (`2020-06-29`, `2020/06/29`, `20200629`), converted to the Unix
    /// seconds of its midnight.
    Date,
}

/// One located case of a dropped or incomplete row: its physical line (0-based) and the text that
/// follows `line N` in the message. The line is kept apart so that a piece parsed with line
/// numbers relative to its start can be moved to its place in the file ([`Columns::append`]).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Example {
    pub line: usize,
    pub rest: String,
}

impl Example {
    /// `line 12, column 2 (mag_x): 'abc' is not a number`.
    pub(crate) fn text(&self) -> String {
        format!("line {}{}", self.line + 1, self.rest)
    }

    /// The texts of `examples`.
    pub(crate) fn texts(examples: &[Example]) -> Vec<String> {
        examples.iter().map(Example::text).collect()
    }
}

/// Parsed mapped columns: the row parser writes the values row by row (`rows`, one value per
/// slot and row, row-major); [`super::gather`] turns them into one vector per slot (`values`).
/// Plus the physical line of each row and the counts of dropped rows.
pub(crate) struct Columns {
    pub(crate) values: Vec<Vec<f64>>,
    pub(crate) rows: Vec<f64>,
    pub(crate) lines: Vec<usize>,
    pub(crate) bad_rows: usize,
    pub(crate) bad_examples: Vec<Example>,
    pub(crate) nan_rows: usize,
    pub(crate) short_rows: usize,
    pub(crate) rows_seen: usize,
    pub(crate) unzoned_iso: bool,
    /// Rows kept with NaN where a cell was the missing mark `*`.
    pub(crate) missing_rows: usize,
    /// The first such rows: `line 12: FLUXB_X = mag_x`.
    pub(crate) missing_examples: Vec<Example>,
    /// The physical line after the last one parsed (when the text ended with a line end).
    pub(crate) end_line: usize,
    /// Whether the line numbers (`lines`, the examples, `end_line`) count from the start of
    /// this piece rather than of the file: a piece after the first of a chunk is parsed before
    /// the lines above it are counted, and [`Columns::append`] moves it to its place.
    pub(crate) relative_lines: bool,
}

/// How many threads the row parser may use: one on WebAssembly, up to four natively, or the
/// number in the environment variable `MAGCOMP_READ_THREADS`.
fn parse_threads() -> usize {
    if cfg!(target_arch = "wasm32") {
        1
    } else if let Some(n) = std::env::var("MAGCOMP_READ_THREADS")
        .ok()
        .and_then(|v| v.parse::<usize>().ok())
    {
        n.clamp(1, 16)
    } else {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
            .min(4)
    }
}

/// What the row parser needs to know: the dialect and, per column and slot, what to convert.
pub(crate) struct RowSpec<'a> {
    pub dialect: &'a Dialect,
    /// Per column: its slot, or `usize::MAX` for a column that is skipped.
    pub col_slot: &'a [usize],
    pub kinds: &'a [SlotKind],
    /// Per slot, for messages.
    pub slot_names: &'a [String],
    /// Bit `s` is set when a missing value (`*`) in slot `s` drops the row.
    pub required: u64,
}

impl Columns {
    /// No rows yet, `slots` empty columns.
    pub(crate) fn empty(slots: usize) -> Columns {
        Columns {
            values: vec![Vec::new(); slots],
            rows: Vec::new(),
            lines: Vec::new(),
            bad_rows: 0,
            bad_examples: Vec::new(),
            nan_rows: 0,
            short_rows: 0,
            rows_seen: 0,
            unzoned_iso: false,
            missing_rows: 0,
            missing_examples: Vec::new(),
            end_line: 0,
            relative_lines: false,
        }
    }

    /// Append the rows and counts of the columns that follow these in the file (the first five
    /// examples of each kind are kept), and leave `p` empty with its room kept, for the next
    /// piece. A piece with relative line numbers starts on the line these end on (the result is
    /// relative when these are).
    pub(crate) fn append(&mut self, p: &mut Columns) {
        let offset = if p.relative_lines { self.end_line } else { 0 };
        for (a, b) in self.values.iter_mut().zip(p.values.iter_mut()) {
            a.extend_from_slice(b);
            b.clear();
        }
        self.rows.extend_from_slice(&p.rows);
        p.rows.clear();
        self.lines.extend(p.lines.drain(..).map(|l| l + offset));
        self.end_line = p.end_line + offset;
        self.bad_rows += p.bad_rows;
        self.nan_rows += p.nan_rows;
        self.short_rows += p.short_rows;
        self.rows_seen += p.rows_seen;
        self.unzoned_iso |= p.unzoned_iso;
        self.missing_rows += p.missing_rows;
        for (mine, theirs) in [
            (&mut self.missing_examples, &mut p.missing_examples),
            (&mut self.bad_examples, &mut p.bad_examples),
        ] {
            for mut e in theirs.drain(..) {
                if mine.len() < 5 {
                    e.line += offset;
                    mine.push(e);
                }
            }
        }
        let room = std::mem::take(&mut p.values);
        *p = Columns {
            values: room,
            rows: std::mem::take(&mut p.rows),
            lines: std::mem::take(&mut p.lines),
            ..Columns::empty(0)
        };
    }
}

/// How text is cut into pieces parsed in parallel.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Split {
    pub threads: usize,
    /// Below this many bytes per piece a chunk is parsed in fewer pieces.
    pub min_piece_bytes: usize,
}

impl Split {
    /// [`parse_threads`] threads, pieces of at least 1 MiB (a thread costs more than it saves on
    /// less).
    pub fn from_env() -> Split {
        Split {
            threads: parse_threads(),
            min_piece_bytes: 1 << 20,
        }
    }

    /// The number of pieces `len` bytes are cut into.
    pub fn pieces(&self, len: usize) -> usize {
        self.threads.min(len / self.min_piece_bytes.max(1)).max(1)
    }
}

/// Parse the data lines of `bytes[start..]` (`start` is a line start, on physical line
/// `first_line`), cut at line starts into up to `split.threads` pieces parsed in parallel.
/// `finish` runs on each piece's columns in the thread that parsed it, while they are in its
/// cache; the results are in file order. `room(t)` gives piece `t` the vector its rows are
/// written into (its allocation is reused: fresh memory costs a page fault per 4 KiB, and in
/// virtual machines a costly one). The pieces after the first number their lines from
/// their own start ([`Columns::relative_lines`]): counting the lines above a cut would be a
/// serial pass over the text. An error only when a parser thread stopped (a bug).
pub(crate) fn parse_pieces<T: Send>(
    bytes: &[u8],
    start: usize,
    first_line: usize,
    spec: &RowSpec,
    split: Split,
    room: &(dyn Fn(usize) -> Vec<f64> + Sync),
    finish: &(dyn Fn(usize, Columns) -> T + Sync),
) -> Result<Vec<T>> {
    let start = start.min(bytes.len());
    let len = bytes.len() - start;
    let pieces = split.pieces(len);
    let mut cuts = vec![start];
    for t in 1..pieces {
        let guess = start + len * t / pieces;
        let cut = memchr::memchr(b'\n', &bytes[guess..]).map_or(bytes.len(), |k| guess + k + 1);
        cuts.push(cut.max(cuts[t - 1]));
    }
    cuts.push(bytes.len());
    let piece = |t: usize| {
        let mut cols = parse_rows(
            &bytes[..cuts[t + 1]],
            cuts[t],
            if t == 0 { first_line } else { 0 },
            spec,
            room(t),
        );
        cols.relative_lines = t > 0;
        finish(t, cols)
    };
    run_pieces(pieces, &piece)
}

/// An upper estimate of the lines of `bytes[start..]`, for reserving room: exact when the text
/// is short; otherwise from the mean line length of its first 64 KiB, with 5 % to spare (a
/// vector that outgrows it still grows, at the cost of a copy). Counting every line end would be
/// a pass over the text of its own.
pub(crate) fn estimate_lines(bytes: &[u8], start: usize) -> usize {
    let rest = &bytes[start.min(bytes.len())..];
    estimate_lines_from(rest, rest.len())
}

/// [`estimate_lines`] of a text of `total_len` bytes that starts with `head` (exact when `head`
/// is short and the whole text).
pub(crate) fn estimate_lines_from(head: &[u8], total_len: usize) -> usize {
    const SAMPLE: usize = 64 << 10;
    if head.len() >= total_len && total_len <= 2 * SAMPLE {
        return memchr::memchr_iter(b'\n', head).count() + 1;
    }
    let sample = &head[..head.len().min(SAMPLE)];
    let lines = memchr::memchr_iter(b'\n', sample).count().max(1);
    let estimate = total_len as f64 / (sample.len().max(1) as f64 / lines as f64) * 1.05;
    estimate as usize + 64
}

/// `piece(0..count)` in order: the first in this thread, the others in their own.
#[cfg(not(target_arch = "wasm32"))]
fn run_pieces<T: Send>(count: usize, piece: &(dyn Fn(usize) -> T + Sync)) -> Result<Vec<T>> {
    if count < 2 {
        return Ok((0..count).map(piece).collect());
    }
    std::thread::scope(|scope| {
        let handles: Vec<_> = (1..count).map(|t| scope.spawn(move || piece(t))).collect();
        let mut out = vec![piece(0)];
        for h in handles {
            out.push(h.join().map_err(|_| {
                crate::error::Error::new(
                    crate::error::ErrorKind::Format,
                    "a row parser thread stopped; set MAGCOMP_READ_THREADS=1 to read in one \
                     thread, and please report this",
                )
            })?);
        }
        Ok(out)
    })
}

/// WebAssembly runs in one thread.
#[cfg(target_arch = "wasm32")]
fn run_pieces<T: Send>(count: usize, piece: &(dyn Fn(usize) -> T + Sync)) -> Result<Vec<T>> {
    Ok((0..count).map(piece).collect())
}

/// `f` on each of `items`, in up to [`parse_threads`] contiguous parallel runs for large native
/// inputs (in place, so nothing is copied).
#[cfg(not(target_arch = "wasm32"))]
pub(crate) fn par_for_each<T: Send>(items: &mut [T], f: &(dyn Fn(&mut T) + Sync)) {
    let threads = parse_threads();
    if threads < 2 || items.len() < 100_000 {
        items.iter_mut().for_each(f);
        return;
    }
    let run = items.len().div_ceil(threads);
    std::thread::scope(|scope| {
        for part in items.chunks_mut(run) {
            scope.spawn(move || part.iter_mut().for_each(f));
        }
    });
}

/// WebAssembly runs in one thread.
#[cfg(target_arch = "wasm32")]
pub(crate) fn par_for_each<T: Send>(items: &mut [T], f: &(dyn Fn(&mut T) + Sync)) {
    items.iter_mut().for_each(f);
}

/// Parse the data lines from byte `start` (a line start, physical line `first_line`) to the end
/// of `bytes`, converting the cells of the mapped columns; the rows are written into `room`.
#[allow(clippy::too_many_arguments)]
fn parse_rows(
    bytes: &[u8],
    start: usize,
    first_line: usize,
    spec: &RowSpec,
    mut room: Vec<f64>,
) -> Columns {
    let RowSpec {
        dialect,
        col_slot,
        kinds,
        slot_names,
        required,
    } = *spec;
    let n = bytes.len();
    let k = kinds.len();
    // At most one row per line.
    let estimate = estimate_lines(bytes, start);
    room.clear();
    room.reserve(estimate.min(1 << 26) * k);
    let mut cols = Columns {
        rows: room,
        lines: Vec::with_capacity(estimate.min(1 << 26)),
        end_line: first_line,
        ..Columns::empty(k)
    };
    let delim = match dialect.delimiter {
        Delimiter::Byte(b) => b,
        Delimiter::Whitespace => b' ',
    };
    let ws = dialect.delimiter == Delimiter::Whitespace;
    let is_sep = |b: u8| b == delim || (ws && b == b'\t');
    let max_col = col_slot.len();
    let mut row = vec![f64::NAN; k];
    // Bit s is set when slot s of the current row has a value (there are at most 27 slots).
    let full: u64 = if k >= 64 { u64::MAX } else { (1u64 << k) - 1 };
    let mut filled: u64;
    let mut pos = start;
    let mut line_no = first_line;
    while pos < n {
        // Blank and comment lines.
        let b0 = bytes[pos];
        if b0 == b'\n' {
            pos += 1;
            line_no += 1;
            continue;
        }
        let line_start = pos;
        if b0 == b'#'
            || b0 == b'%'
            || b0 == b'\r'
            || b0 == b'/'
            || matches!(b0, b'L' | b'l' | b'T' | b't')
            || (ws && (b0 == b' ' || b0 == b'\t'))
            || b0 == b' '
        {
            // Skip leading blanks to see whether the line is blank or a comment.
            let mut p = pos;
            while p < n && (bytes[p] == b' ' || bytes[p] == b'\t' || bytes[p] == b'\r') {
                p += 1;
            }
            let marker = p < n
                && matches!(bytes[p], b'L' | b'l' | b'T' | b't')
                && is_line_marker(&bytes[p..line_end(bytes, p)]);
            if p >= n
                || bytes[p] == b'\n'
                || bytes[p] == b'#'
                || bytes[p] == b'%'
                || bytes[p] == b'/'
                || marker
            {
                while p < n && bytes[p] != b'\n' {
                    p += 1;
                }
                pos = p + 1;
                line_no += 1;
                continue;
            }
            if ws {
                pos = p;
            }
        }
        cols.rows_seen += 1;
        filled = 0;
        let mut missing: u64 = 0;
        let mut col = 0usize;
        let mut bad: Option<(usize, &'static str)> = None;
        loop {
            let slot = if col < max_col {
                col_slot[col]
            } else {
                usize::MAX
            };
            if slot != usize::MAX {
                let kind = kinds[slot];
                let mut done = false;
                if kind == SlotKind::Number {
                    if let Some((v, end)) = parse_number(bytes, pos) {
                        // The common case, a number that runs up to the delimiter: what the
                        // general steps below would do, without them.
                        if !ws && delim != b' ' && end < n && bytes[end] == delim {
                            row[slot] = v;
                            filled |= 1u64 << slot;
                            pos = end + 1;
                            col += 1;
                            continue;
                        }
                        let mut e = end;
                        while e < n && bytes[e] == b' ' && !ws {
                            e += 1;
                        }
                        if e >= n || bytes[e] == b'\n' || bytes[e] == b'\r' || is_sep(bytes[e]) {
                            row[slot] = v;
                            filled |= 1u64 << slot;
                            pos = e;
                            done = true;
                        }
                    }
                }
                if !done {
                    // The slow path: the whole field as text.
                    let (text, end) = field_text(bytes, pos, delim, ws);
                    pos = end;
                    let value = match kind {
                        _ if is_missing(&text) && required & (1u64 << slot) == 0 => {
                            missing |= 1u64 << slot;
                            Some(f64::NAN)
                        }
                        _ if is_missing(&text) => None,
                        SlotKind::Number => parse_cell(&text, dialect.decimal_comma),
                        SlotKind::Clock => units::parse_clock(&text),
                        SlotKind::Date => units::parse_date(&text),
                        SlotKind::IsoTime => units::parse_iso8601(&text).map(|(t, zoned)| {
                            if !zoned {
                                cols.unzoned_iso = true;
                            }
                            t
                        }),
                    };
                    match value {
                        Some(v) => {
                            row[slot] = v;
                            filled |= 1u64 << slot;
                        }
                        None => {
                            if bad.is_none() {
                                bad = Some((
                                    slot,
                                    if text.trim().is_empty() {
                                        "empty"
                                    } else if is_missing(&text) {
                                        "missing"
                                    } else {
                                        "not a number"
                                    },
                                ));
                            }
                            if cols.bad_examples.len() < 5 && bad.map(|b| b.0) == Some(slot) {
                                cols.bad_examples.push(Example {
                                    line: line_no,
                                    rest: format!(
                                        ", column {} ({}): '{}' is {}",
                                        col + 1,
                                        slot_names[slot],
                                        truncate(&text, 40),
                                        bad.map(|b| b.1).unwrap_or("bad")
                                    ),
                                });
                            }
                        }
                    }
                }
            } else {
                // Skip an unmapped field.
                if pos < n && bytes[pos] == b'"' {
                    let (_, end) = field_text(bytes, pos, delim, ws);
                    pos = end;
                } else if ws {
                    while pos < n {
                        let b = bytes[pos];
                        if b == b'\n' || is_sep(b) {
                            break;
                        }
                        pos += 1;
                    }
                } else {
                    pos = memchr::memchr2(delim, b'\n', &bytes[pos..]).map_or(n, |k| pos + k);
                }
            }
            // At a separator, a line end or the end of the file.
            while pos < n && bytes[pos] == b'\r' {
                pos += 1;
            }
            if pos >= n || bytes[pos] == b'\n' {
                break;
            }
            pos += 1;
            if ws {
                while pos < n && (bytes[pos] == b' ' || bytes[pos] == b'\t' || bytes[pos] == b'\r')
                {
                    pos += 1;
                }
                if pos >= n || bytes[pos] == b'\n' {
                    break;
                }
            }
            col += 1;
        }
        let _ = line_start;
        pos += 1;
        let this_line = line_no;
        line_no += 1;
        if bad.is_some() {
            cols.bad_rows += 1;
            continue;
        }
        if filled != full {
            cols.short_rows += 1;
            if cols.bad_examples.len() < 5 {
                let missing: Vec<&str> = (0..k)
                    .filter(|&s| filled & (1u64 << s) == 0)
                    .map(|s| slot_names[s].as_str())
                    .collect();
                cols.bad_examples.push(Example {
                    line: this_line,
                    rest: format!(": the row ends before column(s) {}", missing.join(", ")),
                });
            }
            continue;
        }
        let non_finite = |s: usize| !row[s].is_finite() && missing & (1u64 << s) == 0;
        if (0..k).any(non_finite) {
            cols.nan_rows += 1;
            if cols.bad_examples.len() < 5 {
                let which: Vec<&str> = (0..k)
                    .filter(|&s| non_finite(s))
                    .map(|s| slot_names[s].as_str())
                    .collect();
                cols.bad_examples.push(Example {
                    line: this_line,
                    rest: format!(": NaN or infinite value in {}", which.join(", ")),
                });
            }
            continue;
        }
        if missing != 0 {
            cols.missing_rows += 1;
            if cols.missing_examples.len() < 5 {
                let which: Vec<&str> = (0..k)
                    .filter(|&s| missing & (1u64 << s) != 0)
                    .map(|s| slot_names[s].as_str())
                    .collect();
                cols.missing_examples.push(Example {
                    line: this_line,
                    rest: format!(": {}", which.join(", ")),
                });
            }
        }
        cols.rows.extend_from_slice(&row);
        cols.lines.push(this_line);
    }
    cols.end_line = line_no;
    cols
}

fn truncate(text: &str, max: usize) -> String {
    if text.chars().count() <= max {
        text.to_string()
    } else {
        text.chars().take(max).collect::<String>() + "…"
    }
}

/// The index of the `\n` that ends the line containing `pos`, or the end of `bytes`.
fn line_end(bytes: &[u8], pos: usize) -> usize {
    bytes[pos..]
        .iter()
        .position(|&b| b == b'\n')
        .map_or(bytes.len(), |k| pos + k)
}
