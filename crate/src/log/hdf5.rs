//! MagNav.jl's HDF5 survey files: every field a flat, one-dimensional dataset at the file's root.
//!
//! The public SGL 2020 flights as MagNav.jl distributes them hold one dataset per field, all of
//! the same length: `tt` (s), `lat`, `lon` (deg), `alt`/`ins_alt` (m), `mag_1_c`, `mag_1_uc` …
//! `mag_5_uc` (nT), `flux_a_x` … `flux_d_t` (nT), `ins_pitch`, `ins_roll`, `ins_yaw` (deg),
//! `diurnal`, `mag_1_igrf` (nT), `line`, beside a few scalar datasets (`N`, `dt`). MagNav.jl's
//! CSV export of the same flight carries the same names as column headers, so this reader turns
//! the datasets into exactly that CSV table ([`Table::to_csv`]: one column per dataset, the
//! dataset's name as header, each number in the shortest text that reads back to the same `f64`)
//! and hands it to the delimited reader ([`super::delimited`]). Column roles, units, heights,
//! lines and every survey column are therefore found by the same rules as for the CSV file, and
//! nothing downstream knows the difference except [`super::Log::provenance`].
//!
//! What becomes a column: a numeric dataset (any integer or floating-point type, either byte
//! order, converted to `f64`) of rank 1, or of rank 2 with one dimension 1 (a column or row
//! vector as HDF5.jl may write it), whose length is the file's row count. The row count is the
//! length of `tt` when there is one, else the most common length. Scalars (`N`, `dt`) are listed
//! in the provenance and not used. Datasets of another length, of a non-numeric type or of higher
//! rank are skipped with a coded warning (`hdf5_dataset_skipped`) naming each and why; when the
//! options name such a dataset as a column, the read is refused instead, saying why it cannot be
//! used. Contiguous, compact and chunked layouts, gzip (deflate), shuffle and Fletcher-32 filters
//! (what h5py and HDF5.jl write) are read by the `hdf5-pure` crate, pure Rust, natively and in
//! the page's WebAssembly; the README's "HDF5" section gives the measurements that chose it.
//!
//! Limits, so that hostile bytes cannot exhaust memory: a dataset declaring more than
//! [`MAX_ROWS`] values, or more than [`MAX_EXPANSION`] times the file's size in bytes (beyond
//! what deflate can expand to), is refused before it is read.
//!
//! Writing ([`write`]) is for the simulated survey (`magcomp simulate --trajectory survey
//! --survey-format hdf5`) and the tests: one `f64` dataset per column, chunked and compressed as
//! h5py's `compression="gzip"` does.
//!
//! References: The HDF Group, "HDF5 File Format Specification Version 3.0" (superblock
//! signature `\x89HDF\r\n\x1a\n` at offset 0, 512, 1024, 2048, …); MagNav.jl (Gnadt et al.),
//! `get_XYZ20` and the SGL 2020 data readme for the field names.

use std::collections::BTreeMap;

use super::{delimited, Format, Log, ReadOptions};
use crate::error::{Error, ErrorKind, Parsed, Result, Warning};

/// The HDF5 superblock signature.
pub const MAGIC: &[u8; 8] = b"\x89HDF\r\n\x1a\n";

/// The most values one dataset may declare (2²⁷, a gigabyte of `f64`: 370 hours at 100 Hz).
pub const MAX_ROWS: u64 = 1 << 27;

/// How many times the file's size in bytes a dataset's values may declare. Deflate expands at
/// most about 1032-fold, so a larger declaration cannot be backed by the file.
pub const MAX_EXPANSION: u64 = 1100;

/// Whether `bytes` (the start of a file) carry the HDF5 signature where the format allows it:
/// at offset 0 or at 512 · 2ᵏ (after a user block).
pub fn is_hdf5(bytes: &[u8]) -> bool {
    let mut offset = 0usize;
    loop {
        match bytes.get(offset..offset + MAGIC.len()) {
            Some(window) if window == MAGIC => return true,
            Some(_) => {}
            None => return false,
        }
        offset = if offset == 0 { 512 } else { offset * 2 };
    }
}

/// The datasets of a file as named columns of equal length.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Table {
    pub names: Vec<String>,
    pub columns: Vec<Vec<f64>>,
}

impl Table {
    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }

    /// The table as CSV: the names on one header line, then one line per row; a NaN or infinite
    /// value is an empty field (a missing value, as in MagNav.jl's CSV).
    pub fn to_csv(&self) -> String {
        let columns: Vec<crate::survey::xyz::Column<'_>> = self
            .names
            .iter()
            .zip(&self.columns)
            .map(|(name, values)| crate::survey::xyz::Column { name, values })
            .collect();
        crate::survey::xyz::to_csv(&columns)
    }
}

/// Why a dataset is not a column.
enum Skip {
    Scalar,
    Unusable(String),
}

fn format_error(file_name: &str, what: &str, e: impl std::fmt::Display) -> Error {
    Error::new(
        ErrorKind::Format,
        format!(
            "{file_name}: {what}: {e}; check that the file is a complete HDF5 file (`h5ls -r \
             {file_name}` lists what it holds), or export the flight as CSV"
        ),
    )
}

/// The names a reader option asks for as columns (roles mapped to a dataset by name).
fn requested(options: &ReadOptions) -> Vec<&str> {
    options
        .columns
        .values()
        .map(String::as_str)
        .filter(|c| !c.starts_with('#') && !c.eq_ignore_ascii_case("none"))
        .collect()
}

/// Reads every usable dataset at the root of an HDF5 file into a [`Table`], with warnings for
/// the datasets left out. Refused: bytes that are not HDF5, a file without a usable dataset, and
/// a dataset the options name as a column that cannot be one.
pub fn read_table(bytes: &[u8], file_name: &str, options: &ReadOptions) -> Result<Parsed<Table>> {
    let file = hdf5_pure::File::from_bytes(bytes.to_vec())
        .map_err(|e| format_error(file_name, "not a readable HDF5 file", e))?;
    let root = file.root();
    let names = root
        .datasets()
        .map_err(|e| format_error(file_name, "the root group cannot be listed", e))?;
    let limit = MAX_ROWS.min((bytes.len() as u64).saturating_mul(MAX_EXPANSION) / 8);
    let mut vectors: Vec<(String, u64)> = Vec::new();
    let mut skipped: BTreeMap<String, Skip> = BTreeMap::new();
    for name in &names {
        match vector_length(&file, name, limit) {
            Ok(len) => vectors.push((name.clone(), len)),
            Err(skip) => {
                skipped.insert(name.clone(), skip);
            }
        }
    }
    let Some(rows) = row_count(&vectors) else {
        let groups = root.groups().unwrap_or_default();
        return Err(Error::invalid(format!(
            "{file_name}: no one-dimensional numeric dataset at the root of the HDF5 file \
             (datasets: {}; groups: {}); magcomp reads MagNav.jl's layout, one flat dataset per \
             field (`tt`, `mag_1_uc`, `flux_a_x`, …): move the fields to the root (h5py: \
             `f.move('group/tt', 'tt')`) or export them as CSV",
            list(&names),
            list(&groups)
        )));
    };
    let mut warnings = Vec::new();
    let mut table = Table::default();
    for (name, len) in vectors {
        if len != rows {
            let why = format!(
                "has {len} values where the file's other columns have {rows} (`tt` or most \
                 datasets)"
            );
            skipped.insert(name, Skip::Unusable(why));
            continue;
        }
        let values = file
            .dataset(&name)
            .and_then(|d| d.read_f64())
            .map_err(|e| format_error(file_name, &format!("dataset `{name}` cannot be read"), e))?;
        if values.len() as u64 != rows {
            return Err(format_error(
                file_name,
                &format!("dataset `{name}`"),
                format!(
                    "{} values read where its shape declares {rows}",
                    values.len()
                ),
            ));
        }
        table.names.push(name);
        table.columns.push(values);
    }
    for name in requested(options) {
        if let Some(Skip::Unusable(why)) = skipped.get(name) {
            return Err(Error::invalid(format!(
                "{file_name}: dataset `{name}`, named as a column, cannot be one: it {why}; name \
                 a one-dimensional numeric dataset of {rows} values (`magcomp inspect \
                 {file_name}` lists the columns)"
            )));
        }
    }
    let unusable: Vec<String> = skipped
        .iter()
        .filter_map(|(name, skip)| match skip {
            Skip::Unusable(why) => Some(format!("`{name}` {why}")),
            Skip::Scalar => None,
        })
        .collect();
    if !unusable.is_empty() {
        warnings.push(
            Warning::info(
                "hdf5_dataset_skipped",
                format!(
                    "{} dataset(s) not used as columns: {}",
                    unusable.len(),
                    unusable.join("; ")
                ),
            )
            .at(file_name.to_string())
            .with(
                "datasets",
                skipped
                    .iter()
                    .filter(|(_, s)| matches!(s, Skip::Unusable(_)))
                    .map(|(n, _)| n.clone())
                    .collect::<Vec<_>>(),
            ),
        );
    }
    Ok(Parsed {
        value: table,
        warnings,
    })
}

/// The number of values of a dataset that can be a column, or why it cannot.
fn vector_length(file: &hdf5_pure::File, name: &str, limit: u64) -> std::result::Result<u64, Skip> {
    use hdf5_pure::DType;
    let unusable = |why: String| Skip::Unusable(why);
    let dataset = file
        .dataset(name)
        .map_err(|e| unusable(format!("cannot be opened ({e})")))?;
    let dtype = dataset
        .dtype()
        .map_err(|e| unusable(format!("has a datatype that cannot be read ({e})")))?;
    let numeric = matches!(
        dtype,
        DType::F32
            | DType::F64
            | DType::I8
            | DType::I16
            | DType::I32
            | DType::I64
            | DType::U8
            | DType::U16
            | DType::U32
            | DType::U64
    );
    if !numeric {
        return Err(unusable(format!(
            "is of type {dtype}, not a number (integer or floating point)"
        )));
    }
    let shape = dataset
        .shape()
        .map_err(|e| unusable(format!("has a dataspace that cannot be read ({e})")))?;
    let len = match shape.as_slice() {
        [] => return Err(Skip::Scalar),
        [n] => *n,
        [n, 1] | [1, n] => *n,
        other => {
            return Err(unusable(format!(
                "has shape {other:?}, not one column of values"
            )))
        }
    };
    if len > limit {
        return Err(unusable(format!(
            "declares {len} values, more than the file's size can hold or magcomp reads ({limit})"
        )));
    }
    Ok(len)
}

/// The file's row count: the length of `tt`, else the most common length (the longer one on a
/// tie), ignoring empty datasets.
fn row_count(vectors: &[(String, u64)]) -> Option<u64> {
    if let Some((_, len)) = vectors.iter().find(|(n, len)| n == "tt" && *len > 0) {
        return Some(*len);
    }
    let mut counts: BTreeMap<u64, usize> = BTreeMap::new();
    for (_, len) in vectors.iter().filter(|(_, len)| *len > 0) {
        *counts.entry(*len).or_default() += 1;
    }
    counts
        .into_iter()
        .max_by_key(|&(len, count)| (count, len))
        .map(|(len, _)| len)
}

fn list(names: &[String]) -> String {
    if names.is_empty() {
        return "none".into();
    }
    let shown: Vec<&str> = names.iter().take(12).map(String::as_str).collect();
    let more = names.len().saturating_sub(shown.len());
    if more > 0 {
        format!("{}, … ({more} more)", shown.join(", "))
    } else {
        shown.join(", ")
    }
}

/// The text the delimited reader reads for an HDF5 file (its [`Table::to_csv`]), with the
/// table's warnings. [`super::Log::source_rows`] of a log read from the file index this text's
/// lines, so a writer that keeps every input column (`magcomp apply`) works on it as on CSV.
pub fn delimited_text(
    bytes: &[u8],
    file_name: &str,
    options: &ReadOptions,
) -> Result<Parsed<(Table, String)>> {
    let Parsed { value, warnings } = read_table(bytes, file_name, options)?;
    let csv = value.to_csv();
    Ok(Parsed {
        value: (value, csv),
        warnings,
    })
}

/// The options for reading the table's CSV: the same, as delimited text with a header.
pub fn csv_options(options: &ReadOptions) -> ReadOptions {
    let mut o = options.clone();
    o.format = Some(Format::Delimited);
    o.delimiter = Some(',');
    o.header = Some(true);
    o
}

/// Reads a log from an HDF5 file: its datasets as the CSV table MagNav.jl would export, read by
/// the delimited reader.
pub fn read(bytes: &[u8], file_name: &str, options: &ReadOptions) -> Result<Parsed<Log>> {
    let Parsed {
        value: (table, csv),
        mut warnings,
    } = delimited_text(bytes, file_name, options)?;
    let Parsed {
        value: mut log,
        warnings: read,
    } = delimited::read(csv.as_bytes(), file_name, &csv_options(options))?;
    warnings.extend(read);
    // The delimited reader's first sentence describes the CSV's dialect, which is this reader's
    // own choice; the file's own description takes its place.
    if log
        .provenance
        .first()
        .is_some_and(|p| p.starts_with(&format!("{file_name}: delimited text")))
    {
        log.provenance.remove(0);
    }
    log.provenance.insert(0, provenance(&table));
    Ok(Parsed {
        value: log,
        warnings,
    })
}

/// One sentence on what was taken from the file.
pub fn provenance(table: &Table) -> String {
    format!(
        "HDF5 file: {} one-dimensional datasets of {} values read as columns, by name as in \
         MagNav.jl's CSV",
        table.names.len(),
        table.rows()
    )
}

/// Rows per chunk in [`write`] (h5py chooses chunks of this order for 1-D `f64` data).
const WRITE_CHUNK_ROWS: u64 = 4096;

/// An HDF5 file holding each column as a flat `f64` dataset at the root, chunked, shuffled and
/// deflated (level 4, h5py's `compression="gzip"` default). Columns must have equal lengths.
pub fn write(columns: &[crate::survey::xyz::Column<'_>]) -> Result<Vec<u8>> {
    let rows = columns.first().map_or(0, |c| c.values.len());
    if let Some(c) = columns.iter().find(|c| c.values.len() != rows) {
        return Err(Error::invalid(format!(
            "HDF5 writer: column `{}` has {} values where the first has {rows}; give every \
             column one value per row",
            c.name,
            c.values.len()
        )));
    }
    let mut builder = hdf5_pure::FileBuilder::new();
    for c in columns {
        let ds = builder.create_dataset(c.name);
        ds.with_f64_data(c.values);
        if rows > 0 {
            ds.with_chunks(&[WRITE_CHUNK_ROWS.min(rows as u64)])
                .with_shuffle()
                .with_deflate(4);
        }
    }
    builder
        .finish()
        .map_err(|e| Error::new(ErrorKind::Io, format!("HDF5 writer: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::survey::xyz::Column;

    #[test]
    fn the_signature_is_found_at_zero_and_after_a_user_block() {
        let mut bytes = vec![0u8; 1100];
        assert!(!is_hdf5(&bytes));
        bytes[512..520].copy_from_slice(MAGIC);
        assert!(is_hdf5(&bytes));
        assert!(is_hdf5(MAGIC));
        assert!(!is_hdf5(&MAGIC[..7]));
    }

    #[test]
    fn datasets_become_columns_and_the_odd_ones_are_named() {
        let t = [0.0, 0.1, 0.2];
        let m = [50_000.5, f64::NAN, 1e-300];
        let short = [1.0, 2.0];
        let mut b = hdf5_pure::FileBuilder::new();
        b.create_dataset("tt").with_f64_data(&t);
        b.create_dataset("mag_1_uc").with_f64_data(&m);
        b.create_dataset("line").with_i32_data(&[7, 7, 8]);
        b.create_dataset("short").with_f64_data(&short);
        b.create_dataset("N").with_i64_data(&[3]).with_shape(&[]);
        let bytes = b.finish().unwrap();
        let parsed = read_table(&bytes, "f.h5", &ReadOptions::default()).unwrap();
        let table = parsed.value;
        let mut names = table.names.clone();
        names.sort();
        assert_eq!(names, ["line", "mag_1_uc", "tt"]);
        let k = table.names.iter().position(|n| n == "mag_1_uc").unwrap();
        assert_eq!(table.columns[k][0].to_bits(), 50_000.5f64.to_bits());
        assert!(table.columns[k][1].is_nan());
        assert_eq!(table.columns[k][2], 1e-300);
        let w = &parsed.warnings[0];
        assert_eq!(w.code, "hdf5_dataset_skipped");
        assert!(w.message.contains("`short` has 2 values") && !w.message.contains("`N`"));
        // Named as a column, the short dataset is refused with the reason.
        let mut o = ReadOptions::default();
        o.columns.insert("current".into(), "short".into());
        let e = read_table(&bytes, "f.h5", &o).unwrap_err();
        assert!(
            e.message.contains("dataset `short`, named as a column"),
            "{e}"
        );
    }

    #[test]
    fn written_files_read_back_bit_for_bit() {
        let a: Vec<f64> = (0..10_000).map(|k| (k as f64 * 0.37).sin() * 1e4).collect();
        let b: Vec<f64> = (0..10_000).map(|k| k as f64 * 0.1).collect();
        let cols = [
            Column {
                name: "mag_4_uc",
                values: &a,
            },
            Column {
                name: "tt",
                values: &b,
            },
        ];
        let bytes = write(&cols).unwrap();
        assert!(is_hdf5(&bytes));
        let table = read_table(&bytes, "w.h5", &ReadOptions::default())
            .unwrap()
            .value;
        for c in &cols {
            let k = table.names.iter().position(|n| n == c.name).unwrap();
            assert!(table.columns[k]
                .iter()
                .zip(c.values)
                .all(|(x, y)| x.to_bits() == y.to_bits()));
        }
        let short = [1.0];
        let e = write(&[
            cols[0],
            Column {
                name: "x",
                values: &short,
            },
        ])
        .unwrap_err();
        assert!(e.message.contains("column `x` has 1 values"));
    }

    #[test]
    fn a_file_without_columns_says_what_it_holds() {
        let mut b = hdf5_pure::FileBuilder::new();
        b.create_dataset("N").with_i64_data(&[3]).with_shape(&[]);
        let e = read_table(&b.finish().unwrap(), "g.h5", &ReadOptions::default()).unwrap_err();
        assert!(
            e.message.contains("no one-dimensional numeric dataset") && e.message.contains("N")
        );
        let e =
            read_table(b"\x89HDF\r\n\x1a\nrubbish", "r.h5", &ReadOptions::default()).unwrap_err();
        assert!(e.message.contains("r.h5: not a readable HDF5 file"), "{e}");
    }
}
