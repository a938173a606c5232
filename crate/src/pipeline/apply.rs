//! Applying a saved model to a file: the compensated CSV (the input's own columns, or a binary
//! log's canonical ones, followed by the compensated vectors), for Geosoft XYZ input also the
//! same in the input's own layout ([`input_layout_xyz`]), and the before/after scores.

use super::FitRequest;
use crate::compensate::{before_after, BeforeAfter};
use crate::error::{Parsed, Result, Warning};
use crate::log::{self, ReadOptions};
use crate::reference;
use crate::report;
use nalgebra::Vector3;
use serde::Serialize;
use std::fmt::Write as _;

/// The compensated data of a file under a saved model.
#[derive(Debug, Clone, Serialize)]
pub struct ApplyOutcome {
    /// CSV text: the input's columns (for delimited input) or the log's canonical columns,
    /// followed by the compensated body vector, the compensated NED vector and its magnitude.
    pub csv: String,
    pub file_name: String,
    /// For Geosoft XYZ input: the input file itself, every line kept, with the compensated
    /// columns appended ([`input_layout_xyz`]); `None` for any other input.
    pub xyz: Option<String>,
    /// The name to save [`ApplyOutcome::xyz`] under (`<stem>-compensated.xyz`).
    pub xyz_file_name: Option<String>,
    /// Before/after scores when a reference could be resolved for the file.
    pub metrics: Option<BeforeAfter>,
    pub warnings: Vec<Warning>,
}

/// The columns [`apply_bytes`] adds, in order.
pub const COMPENSATED_COLUMNS: [&str; 7] = [
    "comp_x_nt",
    "comp_y_nt",
    "comp_z_nt",
    "comp_n_nt",
    "comp_e_nt",
    "comp_d_nt",
    "comp_f_nt",
];

/// Applies a saved model (report JSON) to a file.
pub fn apply_bytes(
    bytes: &[u8],
    file_name: &str,
    model_json: &str,
    req: &FitRequest,
) -> Result<ApplyOutcome> {
    let model = report::model_from_json(model_json)?;
    let Parsed {
        value: log,
        mut warnings,
    } = log::read_log(bytes, file_name, &req.read)?;
    let bound = model.bind(&log)?;
    let field = match reference::resolve(&log, &req.reference) {
        Ok(Parsed {
            value: (field, _),
            warnings: w,
        }) => {
            warnings.extend(w);
            Some(field)
        }
        Err(e) => {
            warnings.push(Warning::info(
                "apply_no_scores",
                format!("no before/after scores: {}", e.message),
            ));
            None
        }
    };
    let metrics = field
        .as_ref()
        .map(|field| before_after(&bound, |k| field.at(k)));
    let csv = compensated_csv(bytes, &bound, &req.read, field.as_ref());
    let stem = file_name
        .rsplit_once('.')
        .map(|(s, _)| s)
        .unwrap_or(file_name);
    let xyz = log.source_rows.as_ref().and_then(|rows| {
        let mut values: Vec<Vec<f64>> = vec![Vec::with_capacity(log.len()); 7];
        let mut scratch = Vec::new();
        for k in 0..log.len() {
            for (column, v) in values
                .iter_mut()
                .zip(compensated_row(&bound, k, &mut scratch))
            {
                column.push(v);
            }
        }
        let columns: Vec<crate::survey::xyz::LineColumn<'_>> = COMPENSATED_COLUMNS
            .iter()
            .zip(&values)
            .map(|(name, values)| crate::survey::xyz::LineColumn {
                name,
                lines: rows,
                values,
            })
            .collect();
        input_layout_xyz(bytes, &req.read, &columns)
    });
    Ok(ApplyOutcome {
        csv,
        file_name: format!("{stem}-compensated.csv"),
        xyz_file_name: xyz.as_ref().map(|_| format!("{stem}-compensated.xyz")),
        xyz,
        metrics,
        warnings,
    })
}

/// For Geosoft XYZ input, the input with `columns` appended in its own layout (every line kept,
/// see [`crate::survey::xyz::append_to_input`]); `None` when the input is not Geosoft XYZ.
/// Each column's `lines` are the physical lines its values belong to (a log's `source_rows`).
pub fn input_layout_xyz(
    bytes: &[u8],
    read: &ReadOptions,
    columns: &[crate::survey::xyz::LineColumn<'_>],
) -> Option<String> {
    let (dialect, lines) = log::delimited::source_lines(bytes, read).ok()?;
    crate::survey::xyz::is_geosoft_xyz(&dialect, &lines).then(|| {
        crate::survey::xyz::append_to_input(
            &lines,
            dialect.header_line,
            dialect.first_data_line,
            columns,
        )
    })
}

/// Sample `k` compensated: the body vector, the NED vector and the magnitude, in the order of
/// [`COMPENSATED_COLUMNS`]. A sample whose lagged attitude falls outside the log keeps its
/// body-frame value and gets no NED value (NaN).
fn compensated_row(
    bound: &crate::model::BoundModel<'_>,
    k: usize,
    scratch: &mut Vec<f64>,
) -> [f64; 7] {
    let b = bound.body(k, scratch);
    let n = bound
        .attitude(k)
        .map(|q| q * b)
        .unwrap_or_else(|| Vector3::repeat(f64::NAN));
    [b.x, b.y, b.z, n.x, n.y, n.z, b.norm()]
}

/// Writes the compensated columns after the input's own columns. For delimited text the header
/// and separator are the reader's own (the same dialect sniffing, comment rules and line
/// numbering), so every output row is the input row it came from plus seven fields. A binary
/// log has no columns of its own: it gets the log's time, UTC, position, reference field and
/// regressors ([`log_columns`]) before the compensated ones.
fn compensated_csv(
    bytes: &[u8],
    bound: &crate::model::BoundModel<'_>,
    read: &ReadOptions,
    field: Option<&reference::ReferenceField>,
) -> String {
    let log = bound.log;
    let mut out = String::with_capacity(log.len() * 200);
    let mut scratch = Vec::new();
    let mut comp = |out: &mut String, k: usize, sep: char, decimal_comma: bool| {
        for v in compensated_row(bound, k, &mut scratch) {
            out.push(sep);
            if decimal_comma {
                out.push_str(&v.to_string().replace('.', ","));
            } else {
                let _ = write!(out, "{v}");
            }
        }
    };
    let dialect = log
        .source_rows
        .as_ref()
        .and_then(|_| log::delimited::sniff(bytes, read).ok())
        .map(|p| p.value);
    if let (Some(rows), Some(dialect)) = (&log.source_rows, dialect) {
        let sep = match dialect.delimiter {
            log::delimited::Delimiter::Byte(b) => b as char,
            log::delimited::Delimiter::Whitespace => ' ',
        };
        let lines: Vec<&[u8]> = log::delimited::lines(bytes).collect();
        let header = match dialect.header_line.and_then(|i| lines.get(i)) {
            Some(line) => String::from_utf8_lossy(line).into_owned(),
            None => dialect.names.join(&sep.to_string()),
        };
        out.push_str(&header);
        for name in COMPENSATED_COLUMNS {
            out.push(sep);
            out.push_str(name);
        }
        out.push('\n');
        for (k, &row) in rows.iter().enumerate() {
            if let Some(line) = lines.get(row) {
                out.push_str(&String::from_utf8_lossy(line));
            }
            comp(&mut out, k, sep, dialect.decimal_comma);
            out.push('\n');
        }
        return out;
    }
    let (names, values) = log_columns(log, field);
    out.push_str(&names.join(","));
    for name in COMPENSATED_COLUMNS {
        out.push(',');
        out.push_str(name);
    }
    out.push('\n');
    let mut row = Vec::with_capacity(names.len());
    for k in 0..log.len() {
        row.clear();
        values(k, &mut row);
        for (i, v) in row.iter().enumerate() {
            if i > 0 {
                out.push(',');
            }
            let _ = write!(out, "{v}");
        }
        comp(&mut out, k, ',', false);
        out.push('\n');
    }
    out
}

/// The columns of a log that has none of its own (a binary log), for the compensated CSV: time,
/// UTC (Unix seconds), position (degrees, metres), the raw field and attitude, the reference
/// field (NED, nT) when one was resolved, and each regressor under its own name. Returns the
/// names and a function that writes sample `k`'s values.
fn log_columns<'a>(
    log: &'a log::Log,
    field: Option<&'a reference::ReferenceField>,
) -> (Vec<String>, impl Fn(usize, &mut Vec<f64>) + 'a) {
    let mut names: Vec<String> = vec!["time_s".into()];
    if log.utc_unix_s.is_some() {
        names.push("utc_unix_s".into());
    }
    if log.position.is_some() {
        names.extend(["lat_deg", "lon_deg", "height_m"].map(String::from));
    }
    names.extend(["mag_x_nt", "mag_y_nt", "mag_z_nt", "qw", "qx", "qy", "qz"].map(String::from));
    if field.is_some() {
        names.extend(["ref_n_nt", "ref_e_nt", "ref_d_nt"].map(String::from));
    }
    names.extend(log.regressors.iter().map(|r| r.name.clone()));
    let values = move |k: usize, row: &mut Vec<f64>| {
        row.push(log.time_s[k]);
        if let Some(utc) = &log.utc_unix_s {
            row.push(utc[k]);
        }
        if let Some(position) = &log.position {
            let p = &position[k];
            row.extend([p.lat_rad.to_degrees(), p.lon_rad.to_degrees(), p.height_m]);
        }
        let m = &log.mag_body_nt[k];
        let q = &log.q_ned_from_body[k];
        row.extend([m.x, m.y, m.z, q.w, q.i, q.j, q.k]);
        if let Some(field) = field {
            let r = field.at(k);
            row.extend([r.x, r.y, r.z]);
        }
        row.extend(log.regressors.iter().map(|r| r.values[k]));
    };
    (names, values)
}
