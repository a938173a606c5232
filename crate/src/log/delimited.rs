//! Delimited text: CSV, TSV, semicolon-, pipe- and whitespace-separated, with or without header.
//!
//! The dialect is sniffed from the first lines: comment lines (`#`, `%`, `//`) are skipped (the
//! last comment line before the data serves as the header when it has as many fields as the data,
//! as `numpy.savetxt` writes it), the delimiter is the candidate that splits the lines into the
//! same number (≥ 2) of fields most consistently, and the first line is a header when some column
//! is text there and numeric below. Quoted fields (`"mag x"`, doubled quotes inside) are
//! understood. Decimal commas are read when the delimiter is `;` or a tab and the numbers use them.
//!
//! The canonical CSV of the core issue is the case where every guess is certain:
//!
//! ```text
//! time_s,mag_x_nt,mag_y_nt,mag_z_nt,alpha_deg,beta_deg,gamma_deg[,ref_e_nt,ref_n_nt,ref_u_nt][,lat_deg,lon_deg,height_m][,time_utc]
//! ```
//!
//! with `roll_deg,pitch_deg,yaw_deg` (aerospace, NED) or `qw,qx,qy,qz` (body → NED) in place of
//! the paper's angles and `ref_n_nt,ref_e_nt,ref_d_nt` for a NED reference.
//!
//! Speed: rows are parsed in one pass over the bytes, only the mapped columns are converted, and
//! numbers go through the exact Clinger fast path (mantissa ≤ 2⁵³, |exponent| ≤ 22, one correctly
//! rounded multiplication or division) before falling back to the standard library's parser.
//!
//! Rows with an empty, non-numeric or NaN cell in a mapped column are dropped with a warning that
//! gives the first lines and columns affected and the count.

use std::collections::BTreeMap;

use nalgebra::{UnitQuaternion, Vector3};

use super::mapping::{self, ColumnInfo, Mapping, Role};
use super::units::{self, parse_any_unit, AngleUnit, AnyUnit, TimeUnit};
use super::{frames, Convention, Geodetic, Log, ReadOptions, Regressor};
use crate::error::{Error, ErrorKind, Parsed, Result, Warning};

/// How fields are separated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Delimiter {
    /// One byte: `,`, `\t`, `;`, `|`.
    Byte(u8),
    /// Runs of spaces and tabs.
    Whitespace,
}

impl Delimiter {
    pub fn describe(self) -> String {
        match self {
            Delimiter::Byte(b'\t') => "tab".to_string(),
            Delimiter::Byte(b) => format!("'{}'", b as char),
            Delimiter::Whitespace => "whitespace".to_string(),
        }
    }
}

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

/// Iterate the physical lines of a file (split at `\n`, a trailing `\r` removed). Line `k` of
/// this iterator is line index `k` in [`Log::source_rows`] and [`Dialect::header_line`].
pub fn lines(bytes: &[u8]) -> impl Iterator<Item = &[u8]> {
    let bytes = strip_bom(bytes);
    let ends_with_newline = bytes.last() == Some(&b'\n');
    let mut it = bytes.split(|&b| b == b'\n').peekable();
    std::iter::from_fn(move || {
        let line = it.next()?;
        if ends_with_newline && it.peek().is_none() {
            return None;
        }
        Some(line.strip_suffix(b"\r").unwrap_or(line))
    })
}

/// For writers that keep every input column (`magcomp apply`): the sniffed dialect and all
/// physical lines of the file. The header, when there is one, is `lines[dialect.header_line]`;
/// sample `i` of the [`Log`] came from `lines[log.source_rows[i]]`. Lines keep their original
/// bytes (without the `\n` and a trailing `\r`).
pub fn source_lines<'a>(
    bytes: &'a [u8],
    options: &ReadOptions,
) -> Result<(Dialect, Vec<&'a [u8]>)> {
    let dialect = sniff(bytes, options)?.value;
    Ok((dialect, lines(bytes).collect()))
}

fn strip_bom(bytes: &[u8]) -> &[u8] {
    bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes)
}

fn is_comment(line: &[u8]) -> bool {
    let t = trim_ascii(line);
    t.starts_with(b"#") || t.starts_with(b"%") || t.starts_with(b"//")
}

fn trim_ascii(s: &[u8]) -> &[u8] {
    let mut a = 0;
    let mut b = s.len();
    while a < b && (s[a] == b' ' || s[a] == b'\t' || s[a] == b'\r') {
        a += 1;
    }
    while b > a && (s[b - 1] == b' ' || s[b - 1] == b'\t' || s[b - 1] == b'\r') {
        b -= 1;
    }
    &s[a..b]
}

/// Split one line into fields, honouring double quotes. Used for sniffing and for the slow path.
pub fn split_fields(line: &[u8], delimiter: Delimiter) -> Vec<String> {
    let mut out = Vec::new();
    let mut field: Vec<u8> = Vec::new();
    let mut i = 0;
    let n = line.len();
    if delimiter == Delimiter::Whitespace {
        while i < n && (line[i] == b' ' || line[i] == b'\t') {
            i += 1;
        }
        if i >= n {
            return out;
        }
    }
    let is_delim = |b: u8| match delimiter {
        Delimiter::Byte(d) => b == d,
        Delimiter::Whitespace => b == b' ' || b == b'\t',
    };
    loop {
        // One field.
        field.clear();
        let mut quoted = false;
        // Leading spaces before a quote.
        let mut j = i;
        while j < n && line[j] == b' ' && delimiter != Delimiter::Whitespace {
            j += 1;
        }
        if j < n && line[j] == b'"' {
            quoted = true;
            i = j + 1;
            while i < n {
                if line[i] == b'"' {
                    if i + 1 < n && line[i + 1] == b'"' {
                        field.push(b'"');
                        i += 2;
                        continue;
                    }
                    i += 1;
                    break;
                }
                field.push(line[i]);
                i += 1;
            }
        }
        while i < n && !is_delim(line[i]) {
            if !quoted {
                field.push(line[i]);
            }
            i += 1;
        }
        let text = String::from_utf8_lossy(&field);
        out.push(if quoted {
            text.to_string()
        } else {
            text.trim().to_string()
        });
        if i >= n {
            break;
        }
        // Skip the delimiter (a run of them for whitespace).
        i += 1;
        if delimiter == Delimiter::Whitespace {
            while i < n && is_delim(line[i]) {
                i += 1;
            }
            if i >= n {
                break;
            }
        }
    }
    out
}

/// Parse a cell as a number the slow way: trimmed, unquoted, decimal comma allowed.
pub fn parse_cell(text: &str, decimal_comma: bool) -> Option<f64> {
    let t = text.trim().trim_matches('"').trim();
    if t.is_empty() {
        return None;
    }
    if let Ok(v) = t.parse::<f64>() {
        return Some(v);
    }
    if decimal_comma && t.contains(',') {
        return t.replace(',', ".").parse::<f64>().ok();
    }
    None
}

const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// Parse a decimal number at `bytes[i..]`, returning the value and the index after it.
///
/// Exact: the Clinger fast path is taken only when the decimal mantissa is at most 2⁵³ and the
/// power of ten at most 22 in magnitude (both exactly representable, so one IEEE operation gives
/// the correctly rounded result); everything else goes to `str::parse::<f64>`. Returns `None` when
/// no number starts at `i`.
#[inline]
pub fn parse_number(bytes: &[u8], i: usize) -> Option<(f64, usize)> {
    if i + 24 <= bytes.len() {
        if let Some(r) = parse_number_swar(bytes, i) {
            return Some(r);
        }
    }
    parse_number_scalar(bytes, i)
}

/// Up to eight ASCII digits at `bytes[i..i + 8]`: their value and count (SWAR, no loop).
#[inline(always)]
fn eight_digits(bytes: &[u8], i: usize) -> (u64, usize) {
    let mut a = [0u8; 8];
    a.copy_from_slice(&bytes[i..i + 8]);
    let chunk = u64::from_le_bytes(a);
    let sub = chunk.wrapping_sub(0x3030_3030_3030_3030);
    // A byte is a digit when (b − '0') < 10; borrows and carries only move towards later bytes,
    // which lie after the first non-digit and are masked off.
    let nondigit = (sub | sub.wrapping_add(0x7676_7676_7676_7676)) & 0x8080_8080_8080_8080;
    let count = (nondigit.trailing_zeros() / 8) as usize;
    if count == 0 {
        return (0, 0);
    }
    // Keep the digits and move them to the high bytes, so leading bytes are zeros.
    let v = sub << (8 * (8 - count));
    let v = v.wrapping_mul(10).wrapping_add(v >> 8);
    let v = ((v & 0x0000_00FF_0000_00FF)
        .wrapping_mul(100 + (1_000_000 << 32))
        .wrapping_add(((v >> 16) & 0x0000_00FF_0000_00FF).wrapping_mul(1 + (10_000 << 32))))
        >> 32;
    (v, count)
}

const POW10_U64: [u64; 9] = [
    1,
    10,
    100,
    1000,
    10_000,
    100_000,
    1_000_000,
    10_000_000,
    100_000_000,
];

/// The fast path for short decimals (at most 16 integer and 8 fraction digits, no exponent):
/// `None` hands the number to the scalar parser.
#[inline(always)]
fn parse_number_swar(bytes: &[u8], mut i: usize) -> Option<(f64, usize)> {
    while bytes[i] == b' ' {
        i += 1;
        if i + 24 > bytes.len() {
            return None;
        }
    }
    let neg = bytes[i] == b'-';
    if neg || bytes[i] == b'+' {
        i += 1;
    }
    let (mut mant, n1) = eight_digits(bytes, i);
    i += n1;
    let mut digits = n1;
    if n1 == 8 {
        let (m2, n2) = eight_digits(bytes, i);
        if n2 == 8 {
            return None;
        }
        mant = mant.checked_mul(POW10_U64[n2])?.checked_add(m2)?;
        i += n2;
        digits += n2;
    }
    let mut exp = 0i32;
    if bytes[i] == b'.' {
        let (f, nf) = eight_digits(bytes, i + 1);
        if nf == 8 {
            return None;
        }
        mant = mant.checked_mul(POW10_U64[nf])?.checked_add(f)?;
        digits += nf;
        exp = -(nf as i32);
        i += 1 + nf;
    }
    if digits == 0 || bytes[i] == b'e' || bytes[i] == b'E' || mant > (1u64 << 53) {
        return None;
    }
    // exp is 0 or −(fraction digits); 10^0 = 1 keeps the path branch-free, and the sign is
    // applied by a multiplication with ±1.
    let v = mant as f64 / POW10[(-exp) as usize];
    let sign = f64::from_bits(((neg as u64) << 63) | 1.0f64.to_bits());
    Some((v * sign, i))
}

/// The general scalar parser (any length, exponents), exact like [`parse_number`].
#[inline]
fn parse_number_scalar(bytes: &[u8], mut i: usize) -> Option<(f64, usize)> {
    let n = bytes.len();
    while i < n && bytes[i] == b' ' {
        i += 1;
    }
    let start = i;
    let mut neg = false;
    if i < n && (bytes[i] == b'-' || bytes[i] == b'+') {
        neg = bytes[i] == b'-';
        i += 1;
    }
    let mut mant: u64 = 0;
    let mut digits = 0u32;
    let mut exp: i32 = 0;
    while i < n {
        let d = bytes[i].wrapping_sub(b'0');
        if d > 9 {
            break;
        }
        mant = mant.wrapping_mul(10).wrapping_add(d as u64);
        digits += 1;
        i += 1;
    }
    let int_digits = digits;
    if i < n && bytes[i] == b'.' {
        i += 1;
        while i < n {
            let d = bytes[i].wrapping_sub(b'0');
            if d > 9 {
                break;
            }
            mant = mant.wrapping_mul(10).wrapping_add(d as u64);
            digits += 1;
            exp -= 1;
            i += 1;
        }
    }
    if digits == 0 {
        return None;
    }
    let _ = int_digits;
    if i < n && (bytes[i] == b'e' || bytes[i] == b'E') {
        let mut j = i + 1;
        let mut eneg = false;
        if j < n && (bytes[j] == b'-' || bytes[j] == b'+') {
            eneg = bytes[j] == b'-';
            j += 1;
        }
        let mut e: i32 = 0;
        let estart = j;
        while j < n && bytes[j].is_ascii_digit() {
            if e < 100_000 {
                e = e * 10 + (bytes[j] - b'0') as i32;
            }
            j += 1;
        }
        if j == estart {
            return None;
        }
        exp += if eneg { -e } else { e };
        i = j;
    }
    if digits <= 19 && mant <= (1u64 << 53) && (-22..=22).contains(&exp) {
        let m = mant as f64;
        let v = if exp < 0 {
            m / POW10[(-exp) as usize]
        } else {
            m * POW10[exp as usize]
        };
        return Some((if neg { -v } else { v }, i));
    }
    let text = std::str::from_utf8(&bytes[start..i]).ok()?;
    text.parse::<f64>().ok().map(|v| (v, i))
}

/// Sniff the dialect from the first lines.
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
        if trim_ascii(line).is_empty() {
            continue;
        }
        if is_comment(line) {
            last_comment = Some((index, line));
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
                    .map(|(_, _, l)| split_fields(l, d).len())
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
                    warnings.push(Warning::new(format!(
                        "the delimiter guess ({}) splits only {:.0} % of the first lines into {} \
                         fields; give --delimiter if this is wrong",
                        best.0.describe(),
                        best.1.min(1.0) * 100.0,
                        best.2
                    )));
                }
                best.0
            }
        }
    };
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
    let numeric =
        |c: &str| parse_cell(c, decimal_comma).is_some() || units::parse_iso8601(c).is_some();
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
                    .or_else(|| t.strip_prefix(b"#"))
                    .or_else(|| t.strip_prefix(b"%"))
                    .unwrap_or(t);
                let fields = split_fields(t, delimiter);
                if fields.len() == width && fields.iter().all(|c| !numeric(c)) {
                    names = fields;
                    header_line = Some(index);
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
            warnings.push(Warning::at(
                format!("column {n}"),
                "the header names this column more than once; later copies are called NAME.2, …",
            ));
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

/// The first data rows split into fields, for mapping guesses and inspection.
pub fn sample_rows(bytes: &[u8], dialect: &Dialect, max_rows: usize) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    for (index, line) in lines(bytes).enumerate() {
        if index < dialect.first_data_line || trim_ascii(line).is_empty() || is_comment(line) {
            continue;
        }
        out.push(split_fields(line, dialect.delimiter));
        if out.len() >= max_rows {
            break;
        }
    }
    out
}

/// Column facts from the sampled rows.
pub fn column_infos(dialect: &Dialect, rows: &[Vec<String>]) -> (Vec<ColumnInfo>, Vec<Vec<f64>>) {
    let mut infos = Vec::new();
    let mut values = Vec::new();
    for (j, name) in dialect.names.iter().enumerate() {
        let (tokens, unit_hint) = mapping::tokenize(name);
        let cells: Vec<&str> = rows
            .iter()
            .filter_map(|r| r.get(j).map(|s| s.as_str()))
            .collect();
        let nums: Vec<f64> = cells
            .iter()
            .map(|c| parse_cell(c, dialect.decimal_comma).unwrap_or(f64::NAN))
            .collect();
        let total = cells.len().max(1) as f64;
        let numeric_share = nums.iter().filter(|v| !v.is_nan()).count() as f64 / total;
        let iso_share = cells
            .iter()
            .filter(|c| c.len() >= 10 && units::parse_iso8601(c).is_some())
            .count() as f64
            / total;
        let finite: Vec<f64> = nums.iter().copied().filter(|v| v.is_finite()).collect();
        let non_decreasing = finite.len() >= 2 && finite.windows(2).all(|w| w[1] >= w[0]);
        infos.push(ColumnInfo {
            index: j,
            name: name.clone(),
            tokens,
            unit_hint,
            numeric_share,
            iso_share,
            non_decreasing,
        });
        values.push(nums);
    }
    (infos, values)
}

/// The dialect, columns and mapping of a delimited file, all guesses resolved.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Layout {
    pub dialect: Dialect,
    pub columns: Vec<ColumnInfo>,
    pub mapping: Mapping,
}

/// Sniff the dialect and guess the mapping.
pub fn layout(bytes: &[u8], options: &ReadOptions) -> Result<Parsed<Layout>> {
    let Parsed {
        value: dialect,
        mut warnings,
    } = sniff(bytes, options)?;
    let rows = sample_rows(bytes, &dialect, 200);
    let (columns, values) = column_infos(&dialect, &rows);
    let mapping = mapping::guess(
        &columns,
        &values,
        dialect.header_line.is_some(),
        &options.columns,
        options.convention,
        options.quat_order,
        &mut warnings,
    )?;
    Ok(Parsed {
        value: Layout {
            dialect,
            columns,
            mapping,
        },
        warnings,
    })
}

/// How one slot of the row parser converts its cell.
#[derive(Debug, Clone, Copy, PartialEq)]
enum SlotKind {
    Number,
    /// ISO 8601 text, converted to Unix seconds.
    IsoTime,
}

/// Parsed mapped columns: one vector per slot, plus the physical line of each row.
struct Columns {
    values: Vec<Vec<f64>>,
    lines: Vec<usize>,
    bad_rows: usize,
    bad_examples: Vec<String>,
    nan_rows: usize,
    short_rows: usize,
    rows_seen: usize,
    unzoned_iso: bool,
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
fn par_map<T: Send, F: Fn(usize) -> T + Sync>(count: usize, f: &F) -> Vec<T> {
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
fn parse_all(
    bytes: &[u8],
    dialect: &Dialect,
    col_slot: &[usize],
    kinds: &[SlotKind],
    slot_names: &[String],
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
) -> Vec<Columns> {
    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..cuts.len() - 1)
            .map(|t| {
                let (a, b, line) = (cuts[t], cuts[t + 1], first_lines[t]);
                scope.spawn(move || {
                    parse_rows(&bytes[..b], a, line, dialect, col_slot, kinds, slot_names)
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
            )
        })
        .collect()
}

/// Parse the data lines from byte `start` (a line start, physical line `first_line`) to the end
/// of `bytes`, converting the cells of the mapped columns.
fn parse_rows(
    bytes: &[u8],
    start: usize,
    first_line: usize,
    dialect: &Dialect,
    col_slot: &[usize],
    kinds: &[SlotKind],
    slot_names: &[String],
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
    };
    let delim = match dialect.delimiter {
        Delimiter::Byte(b) => b,
        Delimiter::Whitespace => b' ',
    };
    let ws = dialect.delimiter == Delimiter::Whitespace;
    let is_sep = |b: u8| b == delim || (ws && b == b'\t');
    let max_col = col_slot.len();
    let mut row = vec![f64::NAN; k];
    // Bit s is set when slot s of the current row has a value (there are at most 24 slots).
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
            || (b0 == b'/' && bytes.get(pos + 1) == Some(&b'/'))
            || (ws && (b0 == b' ' || b0 == b'\t'))
            || b0 == b' '
        {
            // Skip leading blanks to see whether the line is blank or a comment.
            let mut p = pos;
            while p < n && (bytes[p] == b' ' || bytes[p] == b'\t' || bytes[p] == b'\r') {
                p += 1;
            }
            if p >= n
                || bytes[p] == b'\n'
                || bytes[p] == b'#'
                || bytes[p] == b'%'
                || (bytes[p] == b'/' && bytes.get(p + 1) == Some(&b'/'))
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
                        SlotKind::Number => parse_cell(&text, dialect.decimal_comma),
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
        if row.iter().any(|v| !v.is_finite()) {
            cols.nan_rows += 1;
            if cols.bad_examples.len() < 5 {
                let which: Vec<&str> = (0..k)
                    .filter(|&s| !row[s].is_finite())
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

/// The text of the field starting at `pos` (quotes removed) and the index after it.
fn field_text(bytes: &[u8], mut pos: usize, delim: u8, ws: bool) -> (String, usize) {
    let n = bytes.len();
    let mut out: Vec<u8> = Vec::new();
    while pos < n && bytes[pos] == b' ' && !ws {
        pos += 1;
    }
    if pos < n && bytes[pos] == b'"' {
        pos += 1;
        while pos < n && bytes[pos] != b'\n' {
            if bytes[pos] == b'"' {
                if pos + 1 < n && bytes[pos + 1] == b'"' {
                    out.push(b'"');
                    pos += 2;
                    continue;
                }
                pos += 1;
                break;
            }
            out.push(bytes[pos]);
            pos += 1;
        }
    }
    while pos < n {
        let b = bytes[pos];
        if b == b'\n' || b == delim || (ws && b == b'\t') {
            break;
        }
        if b != b'\r' {
            out.push(b);
        }
        pos += 1;
    }
    (String::from_utf8_lossy(&out).trim().to_string(), pos)
}

/// The unit hint of a mapped column, if its name carries one.
fn hint(layout: &Layout, role: Role) -> Option<AnyUnit> {
    let col = layout.mapping.column(role)?;
    layout.columns[col]
        .unit_hint
        .as_deref()
        .and_then(parse_any_unit)
}

/// Read a delimited file into a [`Log`].
pub fn read(bytes: &[u8], file_name: &str, options: &ReadOptions) -> Result<Parsed<Log>> {
    let Parsed {
        value: layout,
        mut warnings,
    } = layout(bytes, options)?;
    let log = read_with_layout(bytes, file_name, options, &layout, &mut warnings)?;
    Ok(Parsed {
        value: log,
        warnings,
    })
}

/// Read the rows of a delimited file whose layout is known.
pub fn read_with_layout(
    bytes: &[u8],
    file_name: &str,
    options: &ReadOptions,
    layout: &Layout,
    warnings: &mut Vec<Warning>,
) -> Result<Log> {
    let m = &layout.mapping;
    let names = mapping::list_names(&layout.columns);
    // Required roles.
    for (role, flag) in [
        (Role::MagX, "mag_x"),
        (Role::MagY, "mag_y"),
        (Role::MagZ, "mag_z"),
    ] {
        if m.column(role).is_none() {
            return Err(Error::invalid(format!(
                "{file_name}: no column looks like magnetometer {}; columns are: {names}; map one \
                 with --map {flag}=NAME",
                &flag[4..].to_uppercase()
            )));
        }
    }
    let convention = m.convention.ok_or_else(|| {
        Error::invalid(format!(
            "{file_name}: no attitude columns were found (looked for roll/pitch/yaw or heading, \
             alpha/beta/gamma, qw/qx/qy/qz or q0..q3); columns are: {names}; map them with --map \
             roll=NAME --map pitch=NAME --map yaw=NAME (or alpha/beta/gamma, qw/qx/qy/qz)"
        ))
    })?;
    let attitude_roles: Vec<Role> = match convention {
        Convention::Paper => vec![Role::Alpha, Role::Beta, Role::Gamma],
        Convention::Aerospace => vec![Role::Roll, Role::Pitch, Role::Yaw],
        Convention::Quaternion => vec![Role::Qw, Role::Qx, Role::Qy, Role::Qz],
    };
    for r in &attitude_roles {
        if m.column(*r).is_none() {
            return Err(Error::invalid(format!(
                "{file_name}: the {} convention needs a column for {}, and none was found; \
                 columns are: {names}; map it with --map {}=NAME",
                format!("{convention:?}").to_lowercase(),
                r.name(),
                r.name()
            )));
        }
    }
    // Slots in a fixed order.
    let mut slots: Vec<(Role, usize, SlotKind)> = Vec::new();
    let time_is_iso = m
        .get(Role::Time)
        .map(|a| layout.columns[a.column].numeric_share < 0.5)
        .unwrap_or(false);
    let mut add = |role: Role, kind: SlotKind| {
        if let Some(c) = m.column(role) {
            slots.push((role, c, kind));
        }
    };
    add(
        Role::Time,
        if time_is_iso {
            SlotKind::IsoTime
        } else {
            SlotKind::Number
        },
    );
    for r in [Role::MagX, Role::MagY, Role::MagZ] {
        add(r, SlotKind::Number);
    }
    for r in &attitude_roles {
        add(*r, SlotKind::Number);
    }
    let ref_ned = [Role::RefN, Role::RefE, Role::RefD]
        .iter()
        .all(|r| m.column(*r).is_some());
    let ref_enu = [Role::RefE, Role::RefN, Role::RefU]
        .iter()
        .all(|r| m.column(*r).is_some());
    if ref_ned {
        for r in [Role::RefN, Role::RefE, Role::RefD] {
            add(r, SlotKind::Number);
        }
    } else if ref_enu {
        for r in [Role::RefE, Role::RefN, Role::RefU] {
            add(r, SlotKind::Number);
        }
    }
    let has_pos = m.column(Role::Lat).is_some() && m.column(Role::Lon).is_some();
    if has_pos {
        add(Role::Lat, SlotKind::Number);
        add(Role::Lon, SlotKind::Number);
        add(Role::Height, SlotKind::Number);
    }
    if let Some(a) = m.get(Role::TimeUtc) {
        let iso = layout.columns[a.column].numeric_share < 0.5;
        add(
            Role::TimeUtc,
            if iso {
                SlotKind::IsoTime
            } else {
                SlotKind::Number
            },
        );
    }
    add(Role::Current, SlotKind::Number);
    add(Role::Throttle, SlotKind::Number);

    let mut col_slot = vec![usize::MAX; layout.columns.len()];
    for (s, (_, c, _)) in slots.iter().enumerate() {
        col_slot[*c] = s;
    }
    let kinds: Vec<SlotKind> = slots.iter().map(|s| s.2).collect();
    let slot_names: Vec<String> = slots
        .iter()
        .map(|(r, c, _)| format!("{} = {}", layout.columns[*c].name, r.name()))
        .collect();
    let parsed = parse_all(bytes, &layout.dialect, &col_slot, &kinds, &slot_names);
    let slot = |role: Role| slots.iter().position(|s| s.0 == role);
    let dropped = parsed.bad_rows + parsed.short_rows + parsed.nan_rows;
    if dropped > 0 {
        warnings.push(Warning::at(
            parsed.bad_examples.first().cloned().unwrap_or_default(),
            format!(
                "{dropped} of {} rows were dropped ({} with a non-numeric or empty cell, {} too \
                 short, {} with NaN/inf) in the columns used; first cases: {}",
                parsed.rows_seen,
                parsed.bad_rows,
                parsed.short_rows,
                parsed.nan_rows,
                parsed.bad_examples.join("; ")
            ),
        ));
    }
    let count = parsed.lines.len();
    if count == 0 {
        return Err(Error::new(
            ErrorKind::TooFewSamples,
            format!(
                "{file_name}: none of the {} data rows could be read; first problems: {}",
                parsed.rows_seen,
                parsed.bad_examples.join("; ")
            ),
        ));
    }
    if parsed.unzoned_iso {
        warnings.push(Warning::new(
            "date-times without a time zone were read as UTC",
        ));
    }
    let mut provenance = vec![format!(
        "{file_name}: delimited text, {} delimiter, {}; {count} rows read of {}",
        layout.dialect.delimiter.describe(),
        match layout.dialect.header_line {
            Some(l) => format!("header on line {}", l + 1),
            None => "no header".to_string(),
        },
        parsed.rows_seen
    )];
    for a in &m.assignments {
        if slots.iter().any(|s| s.0 == a.role) {
            provenance.push(format!(
                "column '{}' → {} (confidence {:.2}: {})",
                a.column_name,
                a.role.name(),
                a.confidence,
                a.reason
            ));
        }
    }

    // Magnetometer unit.
    let v = &parsed.values;
    let (sx, sy, sz) = (
        slot(Role::MagX).unwrap(),
        slot(Role::MagY).unwrap(),
        slot(Role::MagZ).unwrap(),
    );
    let mag_unit = match options.mag_unit {
        Some(u) => {
            provenance.push(format!("magnetometer unit {} (given)", u.symbol()));
            u
        }
        None => {
            let named =
                [Role::MagX, Role::MagY, Role::MagZ]
                    .iter()
                    .find_map(|r| match hint(layout, *r) {
                        Some(AnyUnit::Mag(u)) => Some(u),
                        _ => None,
                    });
            let step = (count / 5000).max(1);
            let norms: Vec<f64> = (0..count)
                .step_by(step)
                .map(|i| (v[sx][i].powi(2) + v[sy][i].powi(2) + v[sz][i].powi(2)).sqrt())
                .collect();
            let med = units::median(&norms);
            let (g, w) = units::guess_mag_unit(med, options.reference_intensity_nt);
            match named {
                Some(u) => {
                    if g.unit != u && g.confidence >= 0.7 {
                        warnings.push(Warning::at(
                            "magnetometer columns",
                            format!(
                                "the names say {}, but the values look like {} ({}); using {} as \
                                 named; give --mag-unit to choose",
                                u.symbol(),
                                g.unit.symbol(),
                                g.reason,
                                u.symbol()
                            ),
                        ));
                    }
                    provenance.push(format!(
                        "magnetometer unit {} (from the column names)",
                        u.symbol()
                    ));
                    u
                }
                None => {
                    if let Some(w) = w {
                        warnings.push(w);
                    }
                    provenance.push(format!(
                        "magnetometer unit {} guessed (confidence {:.2}): {}",
                        g.unit.symbol(),
                        g.confidence,
                        g.reason
                    ));
                    g.unit
                }
            }
        }
    };
    let to_nt = mag_unit.to_nt();

    // Angle unit.
    let angle_unit = if convention == Convention::Quaternion {
        AngleUnit::Rad
    } else {
        match options.angle_unit {
            Some(u) => u,
            None => {
                let named = attitude_roles.iter().find_map(|r| match hint(layout, *r) {
                    Some(AnyUnit::Angle(u)) => Some(u),
                    _ => None,
                });
                match named {
                    Some(u) => u,
                    None => {
                        let max_abs = attitude_roles
                            .iter()
                            .filter_map(|r| slot(*r))
                            .flat_map(|s| v[s].iter())
                            .fold(0.0f64, |a, x| a.max(x.abs()));
                        let (u, conf, reason) = units::guess_angle_unit(max_abs);
                        if conf < 0.9 {
                            warnings.push(Warning::at("attitude columns", reason.clone()));
                        }
                        provenance
                            .push(format!("angle unit {u:?} guessed: {reason}").to_lowercase());
                        u
                    }
                }
            }
        }
    };
    let k_ang = angle_unit.to_rad();

    // Time.
    let mut utc: Option<Vec<f64>> = None;
    let time_s: Vec<f64> = match slot(Role::Time) {
        None => {
            warnings.push(Warning::new(format!(
                "no time column was found (columns are: {names}); samples are numbered 0, 1, 2, … \
                 as seconds; map one with --map time=NAME"
            )));
            (0..count).map(|i| i as f64).collect()
        }
        Some(s) if kinds[s] == SlotKind::IsoTime => {
            let t0 = v[s][0];
            utc = Some(v[s].clone());
            provenance.push(
                "time from ISO 8601 date-times; the log clock starts at the first row".into(),
            );
            v[s].iter().map(|t| t - t0).collect()
        }
        Some(s) => {
            let col = m.column(Role::Time).unwrap();
            let named = match hint(layout, Role::Time) {
                Some(AnyUnit::Time(u)) => Some(u),
                _ => None,
            };
            let med = units::median(&v[s]);
            let unit = options.time_unit.or(named).unwrap_or_else(|| {
                // Absolute times by magnitude, else seconds (PX4's "timestamp" is µs).
                let abs_unit = if (1e9..4e9).contains(&med) {
                    Some(TimeUnit::UnixS)
                } else if (1e12..4e12).contains(&med) {
                    Some(TimeUnit::Ms)
                } else if (1e15..4e15).contains(&med) {
                    Some(TimeUnit::Us)
                } else {
                    None
                };
                let tokens = &layout.columns[col].tokens;
                let guessed =
                    abs_unit.unwrap_or(if tokens.iter().any(|t| t == "timestamp") && med > 1e4 {
                        TimeUnit::Us
                    } else {
                        TimeUnit::S
                    });
                warnings.push(Warning::at(
                    format!("column {}", layout.columns[col].name),
                    format!(
                        "the time unit is not in the name; read as {guessed:?} (median value \
                         {med}); give --time-unit (s, ms, us, ns, unix) if that is wrong"
                    )
                    .to_lowercase(),
                ));
                guessed
            });
            let k = unit.to_s();
            let absolute = unit == TimeUnit::UnixS || (med * k > 9e8 && med * k < 4e9);
            let t: Vec<f64> = v[s].iter().map(|x| x * k).collect();
            if absolute {
                utc = Some(t.clone());
                let t0 = t[0];
                provenance.push(
                    "time is absolute (Unix epoch); the log clock starts at the first row".into(),
                );
                t.iter().map(|x| x - t0).collect()
            } else {
                t
            }
        }
    };
    if let Some(s) = slot(Role::TimeUtc) {
        let vals: Vec<f64> = if kinds[s] == SlotKind::IsoTime {
            v[s].clone()
        } else {
            v[s].to_vec()
        };
        utc = Some(vals);
    }

    // Samples.
    let att: Vec<usize> = attitude_roles.iter().map(|r| slot(*r).unwrap()).collect();
    let to_q = |i: usize| -> Option<UnitQuaternion<f64>> {
        match convention {
            Convention::Paper => Some(frames::q_from_paper_fast(
                v[att[0]][i] * k_ang,
                v[att[1]][i] * k_ang,
                v[att[2]][i] * k_ang,
            )),
            Convention::Aerospace => Some(frames::q_from_aerospace_fast(
                v[att[0]][i] * k_ang,
                v[att[1]][i] * k_ang,
                v[att[2]][i] * k_ang,
            )),
            Convention::Quaternion => {
                frames::q_from_components(v[att[0]][i], v[att[1]][i], v[att[2]][i], v[att[3]][i])
            }
        }
    };
    let mag: Vec<Vector3<f64>> = (0..count)
        .map(|i| Vector3::new(v[sx][i], v[sy][i], v[sz][i]) * to_nt)
        .collect();
    let mut keep = vec![true; count];
    let mut bad_quat = 0usize;
    let mut first_bad_quat = None;
    let quats: Vec<UnitQuaternion<f64>> = if convention == Convention::Quaternion {
        par_map(count, &to_q)
            .into_iter()
            .enumerate()
            .map(|(i, q)| match q {
                Some(q) => q,
                None => {
                    bad_quat += 1;
                    first_bad_quat.get_or_insert(parsed.lines[i]);
                    keep[i] = false;
                    UnitQuaternion::identity()
                }
            })
            .collect()
    } else {
        // Euler angles always give a rotation.
        par_map(count, &|i| to_q(i).unwrap_or_else(UnitQuaternion::identity))
    };
    if bad_quat > 0 {
        warnings.push(Warning::at(
            format!("line {}", first_bad_quat.unwrap_or(0) + 1),
            format!(
                "{bad_quat} rows have a quaternion whose norm is not near 1 and were dropped; check \
                 the quaternion columns and --quat-order"
            ),
        ));
    }
    provenance.push(match convention {
        Convention::Paper => format!(
            "attitude: paper eq. 1 angles alpha, beta, gamma ({angle_unit:?}), ENU reference, \
             body = the paper's g frame"
        )
        .to_lowercase(),
        Convention::Aerospace => {
            format!("attitude: roll, pitch, yaw ({angle_unit:?}), z-y-x, NED earth frame, FRD body")
                .to_lowercase()
        }
        Convention::Quaternion => format!(
            "attitude: Hamilton quaternion ({:?} order) rotating body vectors into NED",
            m.quat_order
        )
        .to_lowercase(),
    });

    let reference = if ref_ned || ref_enu {
        let (a, b, c) = if ref_ned {
            (
                slot(Role::RefN).unwrap(),
                slot(Role::RefE).unwrap(),
                slot(Role::RefD).unwrap(),
            )
        } else {
            (
                slot(Role::RefE).unwrap(),
                slot(Role::RefN).unwrap(),
                slot(Role::RefU).unwrap(),
            )
        };
        let ref_unit = match hint(layout, Role::RefN).or_else(|| hint(layout, Role::RefE)) {
            Some(AnyUnit::Mag(u)) => u,
            _ => mag_unit,
        };
        let k = ref_unit.to_nt();
        provenance.push(format!(
            "reference field per sample from columns ({}, {}), {}",
            if ref_ned { "NED" } else { "ENU" },
            ref_unit.symbol(),
            "converted to NED nT"
        ));
        Some(
            (0..count)
                .map(|i| {
                    let x = Vector3::new(v[a][i], v[b][i], v[c][i]) * k;
                    if ref_ned {
                        x
                    } else {
                        frames::ned_from_enu(&x)
                    }
                })
                .collect::<Vec<_>>(),
        )
    } else {
        None
    };
    let position = if has_pos {
        let (a, b) = (slot(Role::Lat).unwrap(), slot(Role::Lon).unwrap());
        let h = slot(Role::Height);
        let ku = match hint(layout, Role::Lat) {
            Some(AnyUnit::Angle(AngleUnit::Rad)) => 1.0,
            _ => std::f64::consts::PI / 180.0,
        };
        if h.is_none() {
            warnings.push(Warning::new(
                "latitude and longitude but no height column; height 0 m is assumed (1 km of \
                 height changes the field by about 25 nT)",
            ));
        }
        let mut out = Vec::with_capacity(count);
        let mut bad = 0usize;
        for i in 0..count {
            let lat = v[a][i] * ku;
            let lon = v[b][i] * ku;
            if lat.abs() > std::f64::consts::FRAC_PI_2 + 1e-9
                || lon.abs() > 2.0 * std::f64::consts::PI
            {
                bad += 1;
                keep[i] = false;
            }
            out.push(Geodetic {
                lat_rad: lat,
                lon_rad: lon,
                height_m: h.map(|h| v[h][i]).unwrap_or(0.0),
            });
        }
        if bad > 0 {
            warnings.push(Warning::at(
                "columns lat/lon",
                format!("{bad} rows have a latitude beyond ±90° or longitude beyond ±360° and were dropped"),
            ));
        }
        Some(out)
    } else {
        None
    };
    let mut regressors = Vec::new();
    if let Some(s) = slot(Role::Current) {
        regressors.push(Regressor {
            name: "battery_current_a".into(),
            values: v[s].clone(),
        });
    }
    if let Some(s) = slot(Role::Throttle) {
        regressors.push(Regressor {
            name: "throttle".into(),
            values: v[s].clone(),
        });
    }
    let mut log = Log {
        time_s,
        mag_body_nt: mag,
        q_ned_from_body: quats,
        reference_ned_nt: reference,
        position,
        utc_unix_s: utc,
        regressors,
        provenance,
        source_rows: Some(parsed.lines),
        onboard_calibration: None,
    };
    if keep.iter().any(|k| !k) {
        super::align::retain(&mut log, &keep);
    }
    super::align::order_in_time(&mut log, warnings, "line");
    super::align::apply_window(&mut log, options.window_s, warnings)?;
    Ok(log)
}

/// The role→column mapping text for messages: `time_s → time, mag_x_nt → mag_x, …`.
pub fn describe_mapping(layout: &Layout) -> String {
    layout
        .mapping
        .assignments
        .iter()
        .map(|a| format!("{} → {}", a.column_name, a.role.name()))
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_exact() {
        let cases = [
            "0",
            "1",
            "-1",
            "3.14159",
            "-0.000123",
            "1e10",
            "1.5E-7",
            "123456789012345678",
            "1234567890123456789012",
            "0.1",
            "2.2250738585072014e-308",
            "1.7976931348623157e308",
            "+5.",
            ".5",
            "48469.4",
            "-33265.9",
            "9007199254740993",
        ];
        for c in cases {
            let (v, end) = parse_number(c.as_bytes(), 0).unwrap();
            assert_eq!(end, c.len(), "{c}");
            assert_eq!(v, c.parse::<f64>().unwrap(), "{c}");
        }
        assert!(parse_number(b"-", 0).is_none());
        assert!(parse_number(b"abc", 0).is_none());
        assert!(parse_number(b"1e", 0).is_none());
    }

    #[test]
    fn swar_matches_scalar() {
        let mut x: u64 = 12345;
        for _ in 0..20000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let int_digits = (x % 22) as usize;
            let frac_digits = ((x >> 8) % 10) as usize;
            let mut t = String::new();
            if x & (1 << 20) != 0 {
                t.push('-');
            }
            for k in 0..int_digits {
                t.push((b'0' + ((x >> (k * 3 % 60)) % 10) as u8) as char);
            }
            if frac_digits > 0 || int_digits == 0 {
                t.push('.');
                for k in 0..frac_digits.max(1) {
                    t.push((b'0' + ((x >> (k * 5 % 59)) % 10) as u8) as char);
                }
            }
            let padded = format!("{t},1.5,2.25,3,4,5,6,7,8,9,10");
            let got = parse_number(padded.as_bytes(), 0);
            let want = parse_number_scalar(padded.as_bytes(), 0);
            assert_eq!(got, want, "{t}");
            if let Some((v, end)) = got {
                assert_eq!(end, t.len(), "{t}");
                assert_eq!(v, t.parse::<f64>().unwrap(), "{t}");
            }
        }
    }

    #[test]
    fn split_quotes() {
        assert_eq!(
            split_fields(br#"a,"b,c","d""e""#, Delimiter::Byte(b',')),
            vec!["a", "b,c", "d\"e"]
        );
        assert_eq!(
            split_fields(b"  1  2\t3 ", Delimiter::Whitespace),
            vec!["1", "2", "3"]
        );
    }
}
