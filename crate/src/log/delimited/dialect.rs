//! Dialect sniffing: the delimiter, the header line, column names and decimal commas of a
//! delimited file, from its first lines.
//!
//! Comment lines (`#`, `%`, `/`, `//`) are skipped; the last comment line before the data serves
//! as the header when it has as many fields as the data (as `numpy.savetxt` writes it, and as the
//! Geosoft XYZ exports of airborne surveys name their columns on a `/` line). Geosoft line markers
//! (`Line 1003.01`, `Tie 20`) are skipped too, and `*` (Geosoft's missing value) counts as a
//! number when deciding whether the first line is a header. The
//! delimiter is the candidate (`,`, tab, `;`, `|`, whitespace) that splits the first lines into
//! the same number (≥ 2) of fields most consistently, with `;` and tab preferred on ties (they
//! go with decimal commas) and whitespace last. The first line is a header when some column is
//! text there and numeric below. Decimal commas are recognised when the delimiter is `;` or a tab
//! and the numbers use them. Duplicate header names become `NAME.2`, … so that `--map` is
//! unambiguous.

use std::collections::BTreeMap;

use super::number::parse_cell;
use super::tokenize::{
    count_fields, is_comment, is_line_marker, is_missing, lines, split_fields, strip_bom,
    trim_ascii, Delimiter,
};
use crate::error::{Error, ErrorKind, Parsed, Result, Warning};
use crate::log::{units, ReadOptions};

/// The sniffed dialect of a delimited file.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Dialect {
    pub delimiter: Delimiter,
    /// The 0-based physical line index of the header, when there is one.
    pub header_line: Option<usize>,
    /// Column names (from the header, or `column_1`, … without one).
    pub names: Vec<String>,
    /// The 0-based physical line index of the first data line.
    pub first_data_line: usize,
    /// Byte offset of the first data line.
    pub first_data_offset: usize,
    /// Numbers written with a decimal comma.
    pub decimal_comma: bool,
}

/// The longest line the sniffer examines, bytes (1 MiB). Real logs have lines of a few hundred
/// bytes (a 98-column airborne survey export: about 1.2 kB); a longer line among the first data
/// lines means the file is not line-oriented text, and splitting it would only cost memory.
pub const MAX_LINE_BYTES: usize = 1 << 20;

/// The most columns a delimited file may have. Logs have tens to a few hundred; the limit keeps
/// the per-column work of sniffing and mapping (a few hundred bytes per column and sampled row)
/// far below the 4 GiB of a WebAssembly memory.
pub const MAX_COLUMNS: usize = 4096;

/// Sniff the dialect from the first lines.
///
/// Refuses, with an error naming the line, a line longer than [`MAX_LINE_BYTES`] among the lines
/// examined (the comments and up to 200 data lines at the start) and a line with more than
/// [`MAX_COLUMNS`] fields.
pub fn sniff(bytes: &[u8], options: &ReadOptions) -> Result<Parsed<Dialect>> {
    let mut warnings = Vec::new();
    let bom = bytes.len() - strip_bom(bytes).len();
    if std::str::from_utf8(&bytes[..bytes.len().min(4096)]).is_err()
        && bytes.iter().take(4096).filter(|&&b| b == 0).count() > 0
    {
        return Err(Error::new(
            ErrorKind::Format,
            "the file is binary, not text, and not a ULog or DataFlash log either (its first \
             bytes are not 'ULog' nor A3 95); give --format if you know what it is",
        ));
    }
    // The first lines: (index, offset, bytes), comments kept aside.
    let mut sample: Vec<(usize, usize, &[u8])> = Vec::new();
    let mut last_comment: Option<(usize, &[u8])> = None;
    let mut comment_before_data: Option<(usize, &[u8])> = None;
    let base = bytes.as_ptr() as usize;
    let _ = bom;
    for (index, line) in lines(bytes).enumerate() {
        let this_offset = line.as_ptr() as usize - base;
        if line.len() > MAX_LINE_BYTES {
            return Err(Error::new(
                ErrorKind::Format,
                format!(
                    "line {} is {} bytes long; delimited text may have lines of at most {} bytes \
                     (1 MiB). Is this a text log? Give --format ulg or --format bin for a \
                     binary log",
                    index + 1,
                    line.len(),
                    MAX_LINE_BYTES
                ),
            ));
        }
        if trim_ascii(line).is_empty() {
            continue;
        }
        if is_comment(line) {
            last_comment = Some((index, line));
            continue;
        }
        if is_line_marker(line) {
            continue;
        }
        if sample.is_empty() {
            comment_before_data = last_comment;
        }
        sample.push((index, this_offset, line));
        if sample.len() >= 200 || this_offset > (1 << 20) {
            break;
        }
    }
    if sample.is_empty() {
        return Err(Error::new(
            ErrorKind::Format,
            "the file has no data lines (it is empty, or every line is blank or a comment)",
        ));
    }
    // Delimiter.
    let delimiter = match options.delimiter {
        Some(' ') => Delimiter::Whitespace,
        Some(c) if c.is_ascii() => Delimiter::Byte(c as u8),
        Some(c) => {
            return Err(Error::invalid(format!(
                "the delimiter '{c}' is not a single ASCII character; use ',', ';', '|', '\\t' or \
                 ' ' (whitespace)"
            )))
        }
        None => {
            let candidates = [
                Delimiter::Byte(b','),
                Delimiter::Byte(b'\t'),
                Delimiter::Byte(b';'),
                Delimiter::Byte(b'|'),
                Delimiter::Whitespace,
            ];
            let mut best = (Delimiter::Whitespace, -1.0f64, 0usize);
            for d in candidates {
                let counts: Vec<usize> = sample
                    .iter()
                    .take(50)
                    .map(|(_, _, l)| count_fields(l, d))
                    .collect();
                let mode = mode_of(&counts);
                if mode < 2 {
                    continue;
                }
                let share =
                    counts.iter().filter(|&&c| c == mode).count() as f64 / counts.len() as f64;
                // Prefer ';' over ',' when both split consistently (decimal commas).
                let bonus = match d {
                    Delimiter::Byte(b';') | Delimiter::Byte(b'\t') => 0.02,
                    Delimiter::Whitespace => -0.05,
                    _ => 0.0,
                };
                let score = share + bonus;
                if score > best.1 {
                    best = (d, score, mode);
                }
            }
            if best.1 < 0.0 {
                // A single column: whitespace splitting gives 1 field; report it as such.
                Delimiter::Whitespace
            } else {
                if best.1 < 0.9 {
                    warnings.push(
                        Warning::caution(
                            "delimiter_uncertain",
                            format!(
                        "the delimiter guess ({}) splits only {:.0} % of the first lines into {} \
                         fields; give --delimiter if this is wrong",
                        best.0.describe(),
                        best.1.min(1.0) * 100.0,
                        best.2
                    ),
                        )
                        .with("delimiter", best.0.describe())
                        .with("fraction", best.1.min(1.0))
                        .with("fields", best.2),
                    );
                }
                best.0
            }
        }
    };
    for (index, _, line) in &sample {
        check_columns(count_fields(line, delimiter), *index)?;
    }
    let rows: Vec<Vec<String>> = sample
        .iter()
        .map(|(_, _, l)| split_fields(l, delimiter))
        .collect();
    let width = mode_of(&rows.iter().map(|r| r.len()).collect::<Vec<_>>());
    let decimal_comma = matches!(delimiter, Delimiter::Byte(b';') | Delimiter::Byte(b'\t'))
        && rows.iter().skip(1).take(20).any(|r| {
            r.iter()
                .any(|c| c.contains(',') && !c.contains('.') && parse_cell(c, true).is_some())
        });
    // A missing value (`*`) counts as numeric: it stands for a number.
    let numeric = |c: &str| {
        parse_cell(c, decimal_comma).is_some() || units::parse_iso8601(c).is_some() || is_missing(c)
    };
    // Header: a column that is text in the first line and numeric below.
    let first = &rows[0];
    let below = &rows[1.min(rows.len() - 1)..];
    let header_votes = (0..first.len())
        .filter(|&j| {
            !numeric(&first[j])
                && below
                    .iter()
                    .filter(|r| r.get(j).map(|c| numeric(c)).unwrap_or(false))
                    .count()
                    * 2
                    > below.len()
        })
        .count();
    let all_text_first = first.iter().all(|c| !numeric(c));
    let has_header = options
        .header
        .unwrap_or(header_votes > 0 || (rows.len() == 1 && all_text_first));
    let (header_line, names, first_data) = if has_header {
        let names: Vec<String> = first.iter().map(|s| s.trim().to_string()).collect();
        (Some(sample[0].0), names, 1)
    } else {
        // A commented header: "# time_s,mag_x,..." right before the data.
        let mut names: Vec<String> = (1..=width).map(|k| format!("column_{k}")).collect();
        let mut header_line = None;
        if options.header.is_none() {
            if let Some((index, line)) = comment_before_data {
                let t = trim_ascii(line);
                let t = t
                    .strip_prefix(b"//")
                    .or_else(|| t.strip_prefix(b"/"))
                    .or_else(|| t.strip_prefix(b"#"))
                    .or_else(|| t.strip_prefix(b"%"))
                    .unwrap_or(t);
                if count_fields(t, delimiter) == width {
                    let fields = split_fields(t, delimiter);
                    if fields.iter().all(|c| !numeric(c)) {
                        names = fields;
                        header_line = Some(index);
                    }
                }
            }
        }
        (header_line, names, 0)
    };
    if sample.len() <= first_data {
        return Err(Error::new(
            ErrorKind::TooFewSamples,
            format!(
                "the file has a header ({}) but no data lines below it",
                names.join(", ")
            ),
        ));
    }
    // Duplicate names make --map ambiguous; make them unique.
    let mut names = names;
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    for n in names.iter_mut() {
        if n.is_empty() {
            *n = "unnamed".to_string();
        }
        let count = seen.entry(n.clone()).or_insert(0);
        *count += 1;
        if *count > 1 {
            warnings.push(Warning::info("duplicate_column_name", "the header names this column more than once; later copies are called NAME.2, …").at(format!("column {n}")));
            *n = format!("{n}.{count}");
        }
    }
    let (first_data_line, first_data_offset, _) = sample[first_data];
    Ok(Parsed {
        value: Dialect {
            delimiter,
            header_line,
            names,
            first_data_line,
            first_data_offset,
            decimal_comma,
        },
        warnings,
    })
}

/// Refuse a line of more than [`MAX_COLUMNS`] fields (`index` 0-based).
fn check_columns(fields: usize, index: usize) -> Result<()> {
    if fields > MAX_COLUMNS {
        return Err(Error::new(
            ErrorKind::Format,
            format!(
                "line {} has {fields} fields; delimited text may have at most {MAX_COLUMNS} \
                 columns. If the delimiter guess is wrong, give --delimiter",
                index + 1
            ),
        ));
    }
    Ok(())
}

fn mode_of(counts: &[usize]) -> usize {
    let mut freq: BTreeMap<usize, usize> = BTreeMap::new();
    for &c in counts {
        *freq.entry(c).or_insert(0) += 1;
    }
    freq.into_iter()
        .max_by_key(|&(c, f)| (f, c))
        .map(|(c, _)| c)
        .unwrap_or(0)
}
