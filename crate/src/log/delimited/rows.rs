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

use super::dialect::{Delimiter, Dialect};
use super::number::{parse_cell, parse_number};
use super::tokenize::{field_text, is_line_marker, is_missing};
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

/// Parsed mapped columns: one vector per slot, plus the physical line of each row.
pub(crate) struct Columns {
    pub(crate) values: Vec<Vec<f64>>,
    pub(crate) lines: Vec<usize>,
    pub(crate) bad_rows: usize,
    pub(crate) bad_examples: Vec<String>,
    pub(crate) nan_rows: usize,
    pub(crate) short_rows: usize,
    pub(crate) rows_seen: usize,
    pub(crate) unzoned_iso: bool,
    /// Rows kept with NaN where a cell was the missing mark `*`.
    pub(crate) missing_rows: usize,
    /// The first such rows: `line 12: FLUXB_X = mag_x`.
    pub(crate) missing_examples: Vec<String>,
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

/// `f(0..count)` in order, on parallel chunks for large native inputs.
pub(crate) fn par_map<T: Send, F: Fn(usize) -> T + Sync>(count: usize, f: &F) -> Vec<T> {
    let threads = parse_threads();
    if threads < 2 || count < 200_000 {
        return (0..count).map(f).collect();
    }
    par_map_threads(count, threads, f)
}

#[cfg(not(target_arch = "wasm32"))]
fn par_map_threads<T: Send, F: Fn(usize) -> T + Sync>(
    count: usize,
    threads: usize,
    f: &F,
) -> Vec<T> {
    let chunk = count.div_ceil(threads);
    let parts: Vec<Vec<T>> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|t| {
                let (a, b) = (t * chunk, ((t + 1) * chunk).min(count));
                scope.spawn(move || (a..b).map(f).collect::<Vec<T>>())
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().ok())
            .collect::<Option<Vec<_>>>()
    })
    .unwrap_or_default();
    if parts.len() != threads {
        return (0..count).map(f).collect();
    }
    let mut out = Vec::with_capacity(count);
    for p in parts {
        out.extend(p);
    }
    out
}

#[cfg(target_arch = "wasm32")]
fn par_map_threads<T: Send, F: Fn(usize) -> T + Sync>(
    count: usize,
    _threads: usize,
    f: &F,
) -> Vec<T> {
    (0..count).map(f).collect()
}

/// Parse all data lines, in parallel chunks split at line starts for large native inputs.
pub(crate) fn parse_all(
    bytes: &[u8],
    dialect: &Dialect,
    col_slot: &[usize],
    kinds: &[SlotKind],
    slot_names: &[String],
    required: u64,
) -> Columns {
    let start = dialect.first_data_offset;
    let threads = parse_threads();
    if threads < 2 || bytes.len().saturating_sub(start) < (8 << 20) {
        return parse_rows(
            bytes,
            start,
            dialect.first_data_line,
            dialect,
            col_slot,
            kinds,
            slot_names,
            required,
        );
    }
    let mut cuts = vec![start];
    for t in 1..threads {
        let mut p = start + (bytes.len() - start) * t / threads;
        while p < bytes.len() && bytes[p - 1] != b'\n' {
            p += 1;
        }
        cuts.push(p.max(*cuts.last().unwrap_or(&start)));
    }
    cuts.push(bytes.len());
    // Absolute line numbers at each cut, so messages name the right lines.
    let mut first_lines = vec![dialect.first_data_line];
    for t in 1..threads {
        let newlines = bytes[cuts[t - 1]..cuts[t]]
            .iter()
            .filter(|&&b| b == b'\n')
            .count();
        first_lines.push(first_lines[t - 1] + newlines);
    }
    let parts: Vec<Columns> = parse_chunks(
        bytes,
        &cuts,
        &first_lines,
        dialect,
        col_slot,
        kinds,
        slot_names,
        required,
    );
    let mut parts = parts.into_iter();
    let mut all = parts.next().unwrap_or_else(|| {
        parse_rows(
            bytes,
            start,
            dialect.first_data_line,
            dialect,
            col_slot,
            kinds,
            slot_names,
            required,
        )
    });
    for p in parts {
        for (a, b) in all.values.iter_mut().zip(p.values) {
            a.extend_from_slice(&b);
        }
        all.lines.extend_from_slice(&p.lines);
        all.bad_rows += p.bad_rows;
        all.nan_rows += p.nan_rows;
        all.short_rows += p.short_rows;
        all.rows_seen += p.rows_seen;
        all.unzoned_iso |= p.unzoned_iso;
        all.missing_rows += p.missing_rows;
        for e in p.missing_examples {
            if all.missing_examples.len() < 5 {
                all.missing_examples.push(e);
            }
        }
        for e in p.bad_examples {
            if all.bad_examples.len() < 5 {
                all.bad_examples.push(e);
            }
        }
    }
    all
}

#[cfg(not(target_arch = "wasm32"))]
#[allow(clippy::too_many_arguments)]
fn parse_chunks(
    bytes: &[u8],
    cuts: &[usize],
    first_lines: &[usize],
    dialect: &Dialect,
    col_slot: &[usize],
    kinds: &[SlotKind],
    slot_names: &[String],
    required: u64,
) -> Vec<Columns> {
    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..cuts.len() - 1)
            .map(|t| {
                let (a, b, line) = (cuts[t], cuts[t + 1], first_lines[t]);
                scope.spawn(move || {
                    parse_rows(
                        &bytes[..b],
                        a,
                        line,
                        dialect,
                        col_slot,
                        kinds,
                        slot_names,
                        required,
                    )
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join().unwrap_or_else(|_| Columns {
                    values: vec![Vec::new(); kinds.len()],
                    lines: Vec::new(),
                    bad_rows: 0,
                    bad_examples: vec!["a parser thread failed".into()],
                    nan_rows: 0,
                    short_rows: 0,
                    rows_seen: 0,
                    unzoned_iso: false,
                    missing_rows: 0,
                    missing_examples: Vec::new(),
                })
            })
            .collect()
    })
}

#[cfg(target_arch = "wasm32")]
#[allow(clippy::too_many_arguments)]
fn parse_chunks(
    bytes: &[u8],
    cuts: &[usize],
    first_lines: &[usize],
    dialect: &Dialect,
    col_slot: &[usize],
    kinds: &[SlotKind],
    slot_names: &[String],
    required: u64,
) -> Vec<Columns> {
    (0..cuts.len() - 1)
        .map(|t| {
            parse_rows(
                &bytes[..cuts[t + 1]],
                cuts[t],
                first_lines[t],
                dialect,
                col_slot,
                kinds,
                slot_names,
                required,
            )
        })
        .collect()
}

/// Parse the data lines from byte `start` (a line start, physical line `first_line`) to the end
/// of `bytes`, converting the cells of the mapped columns.
#[allow(clippy::too_many_arguments)]
fn parse_rows(
    bytes: &[u8],
    start: usize,
    first_line: usize,
    dialect: &Dialect,
    col_slot: &[usize],
    kinds: &[SlotKind],
    slot_names: &[String],
    required: u64,
) -> Columns {
    let n = bytes.len();
    let k = kinds.len();
    let estimate = (n.saturating_sub(start)) / 40 + 1;
    let mut cols = Columns {
        values: (0..k)
            .map(|_| Vec::with_capacity(estimate.min(1 << 26)))
            .collect(),
        lines: Vec::with_capacity(estimate.min(1 << 26)),
        bad_rows: 0,
        bad_examples: Vec::new(),
        nan_rows: 0,
        short_rows: 0,
        rows_seen: 0,
        unzoned_iso: false,
        missing_rows: 0,
        missing_examples: Vec::new(),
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
                                cols.bad_examples.push(format!(
                                    "line {}, column {} ({}): '{}' is {}",
                                    line_no + 1,
                                    col + 1,
                                    slot_names[slot],
                                    truncate(&text, 40),
                                    bad.map(|b| b.1).unwrap_or("bad")
                                ));
                            }
                        }
                    }
                }
            } else {
                // Skip an unmapped field.
                if pos < n && bytes[pos] == b'"' {
                    let (_, end) = field_text(bytes, pos, delim, ws);
                    pos = end;
                } else {
                    while pos < n {
                        let b = bytes[pos];
                        if b == b'\n' || is_sep(b) {
                            break;
                        }
                        pos += 1;
                    }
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
                cols.bad_examples.push(format!(
                    "line {}: the row ends before column(s) {}",
                    this_line + 1,
                    missing.join(", ")
                ));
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
                cols.bad_examples.push(format!(
                    "line {}: NaN or infinite value in {}",
                    this_line + 1,
                    which.join(", ")
                ));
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
                cols.missing_examples
                    .push(format!("line {}: {}", this_line + 1, which.join(", ")));
            }
        }
        for s in 0..k {
            cols.values[s].push(row[s]);
        }
        cols.lines.push(this_line);
    }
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
