//! Delimited text: CSV, TSV, semicolon-, pipe- and whitespace-separated, with or without header,
//! and the Geosoft XYZ text that airborne geophysics exports.
//!
//! Geosoft XYZ: `/` comment lines, the column names on the last `/` line before the data,
//! `Line`/`Tie` markers between survey lines, whitespace-separated values, `*` for a missing
//! value. UTC comes from `YEAR` + `DOY` + `TIME` (seconds past midnight), or in CSV from a date
//! column and a time-of-day column; the log clock then counts seconds from 00:00 UTC of the first
//! row's day, so it runs on across midnight. A `*` in the magnetometer, attitude, reference or
//! regressor columns leaves NaN there (the fit skips non-finite samples); in time or position
//! columns it drops the row. Every unit used is recorded ([`super::units::ChosenUnits`]).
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
//! Speed: rows are parsed in one pass over the bytes, in chunks of [`CHUNK_BYTES`] each cut
//! into parallel pieces natively; only the mapped columns are converted, and numbers go through
//! the exact Clinger fast path (mantissa ≤ 2⁵³, |exponent| ≤ 22, one correctly rounded
//! multiplication or division) before falling back to the standard library's parser. Each
//! piece's magnetometer and attitude columns become vectors and quaternions in the thread that
//! parsed it (`gather`), so no second copy of the columns is made.
//!
//! Rows with an empty, non-numeric or NaN cell in a mapped column are dropped with a warning that
//! gives the first lines and columns affected and the count.
//!
//! Submodules, one responsibility each: [`dialect`] sniffs the delimiter, header and decimal
//! comma; [`tokenize`] splits lines and fields; [`number`] parses numbers exactly; [`rows`] is the
//! one-pass row parser over the mapped columns; `plan` chooses the slots of the row parser;
//! `gather` turns parsed pieces into samples; `assemble` chooses the units and builds the [`Log`]
//! (with `clock`, the log clock and UTC from the time and day columns); [`stream`] reads from a
//! stream in chunks, never holding the whole text; [`piece`] carries rows parsed apart (by another
//! parser instance) to their place in the stream; `bench` (feature `bench`) times the reader alike natively
//! and in WebAssembly. This module guesses the layout (dialect and mapping,
//! [`super::mapping`]) and ties them together.

use super::mapping::{self, ColumnInfo, Mapping, Role};
use super::units::{self, parse_any_unit, AnyUnit, ChosenUnits};
use super::{Log, ReadOptions};
use crate::error::{Error, Parsed, Result, Warning};

mod assemble;
#[cfg(feature = "bench")]
pub mod bench;
mod clock;
pub mod dialect;
mod eisel_lemire;
mod gather;
pub mod number;
pub mod piece;
mod plan;
pub mod rows;
pub mod stream;
pub mod survey;
pub mod tokenize;

pub use dialect::{sniff, Dialect};
pub use gather::CHUNK_BYTES;
pub use number::{parse_cell, parse_number};
pub use stream::read_from;
pub use tokenize::Delimiter;
pub use tokenize::{count_lines, lines, split_fields};

use gather::Converter;
use plan::Plan;
use tokenize::{is_comment, trim_ascii};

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

/// The data lines of the file with their physical line numbers: from the dialect's first data
/// line on, without blank lines, comments and Geosoft `Line`/`Tie` markers.
pub(crate) fn data_lines<'a>(
    bytes: &'a [u8],
    dialect: &Dialect,
) -> impl Iterator<Item = (usize, &'a [u8])> {
    let first = dialect.first_data_line;
    lines(bytes).enumerate().filter(move |&(index, line)| {
        index >= first
            && !trim_ascii(line).is_empty()
            && !is_comment(line)
            && !tokenize::is_line_marker(line)
    })
}

/// The first data rows split into fields, for mapping guesses and inspection.
pub fn sample_rows(bytes: &[u8], dialect: &Dialect, max_rows: usize) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    for (_, line) in data_lines(bytes, dialect) {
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
        // A missing value (`*`) stands for a number.
        let numeric_share = nums
            .iter()
            .zip(&cells)
            .filter(|(v, c)| !v.is_nan() || tokenize::is_missing(c))
            .count() as f64
            / total;
        let share = |f: &dyn Fn(&str) -> bool| cells.iter().filter(|c| f(c)).count() as f64 / total;
        let date_share = share(&|c| units::parse_date(c).is_some());
        let clock_share = share(&|c| units::parse_clock(c).is_some());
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
            date_share,
            clock_share,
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
        options.mag_instance.as_deref(),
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

/// Read a delimited file into a [`Log`] and say which units were used (for `inspect`).
pub fn read_detailed(
    bytes: &[u8],
    file_name: &str,
    options: &ReadOptions,
) -> Result<Parsed<(Log, ChosenUnits)>> {
    let Parsed {
        value: layout,
        mut warnings,
    } = layout(bytes, options)?;
    let read = read_with_layout_units(bytes, file_name, options, &layout, &mut warnings)?;
    Ok(Parsed {
        value: read,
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
    read_with_layout_units(bytes, file_name, options, layout, warnings).map(|(log, _)| log)
}

/// [`read_with_layout`], also returning the units it used.
pub fn read_with_layout_units(
    bytes: &[u8],
    file_name: &str,
    options: &ReadOptions,
    layout: &Layout,
    warnings: &mut Vec<Warning>,
) -> Result<(Log, ChosenUnits)> {
    let plan = Plan::new(layout, file_name)?;
    let spec = plan.row_spec(&layout.dialect);
    let converter = converter(layout, &plan, options)?;
    let gathered = gather::gather_bytes(
        bytes,
        &plan,
        &spec,
        &converter,
        gather::CHUNK_BYTES,
        rows::Split::from_env(),
    )?;
    assemble::assemble(gathered, &plan, layout, file_name, options, warnings)
}

/// The converter of the magnetometer and attitude columns of a plan.
fn converter(layout: &Layout, plan: &Plan, options: &ReadOptions) -> Result<Converter> {
    let to_rad = assemble::angle_unit_before(layout, plan, options).map(|(u, _)| u.to_rad());
    Converter::new(plan, to_rad).ok_or_else(|| {
        Error::invalid("the magnetometer or attitude columns have no slot in the row parser")
    })
}
