//! The inspection of a file: which reader describes it, and the log a fit would get added to its
//! description. The description's types and the summary of a log are in
//! [`super::inspection`], which the readers fill without knowing this dispatcher.

use super::inspection::{summarize, Inspection, PositionSummary, Source, Stream};
use super::{delimited, units, Format, Log, ReadOptions};
use crate::error::{Error, Parsed, Result, Warning};

/// The magnetometer triples of a delimited file as sources (`mag_instance` takes the id).
fn delimited_magnetometers(layout: &delimited::Layout, rows: usize) -> Vec<Source> {
    layout
        .mapping
        .magnetometers
        .iter()
        .map(|g| Source {
            id: g.id.clone(),
            description: format!("columns {}", g.columns.join(", ")),
            samples: rows.saturating_sub(layout.dialect.first_data_line),
            rate_hz: None,
            selected: g.selected,
        })
        .collect()
}

/// The log a fit would get of delimited text, with the units the reader chose.
fn read_for_inspection(
    bytes: &[u8],
    file_name: &str,
    options: &ReadOptions,
) -> Result<(Parsed<Log>, Option<units::ChosenUnits>)> {
    let Parsed {
        value: (log, chosen),
        warnings,
    } = delimited::read_detailed(bytes, file_name, options)?;
    super::require_samples(&log, file_name, Format::Delimited)?;
    Ok((
        Parsed {
            value: log,
            warnings,
        },
        Some(chosen),
    ))
}

/// Inspect a file of any supported format. A binary log is read once for both its streams and
/// its log.
pub fn inspect(bytes: &[u8], file_name: &str, options: &ReadOptions) -> Result<Parsed<Inspection>> {
    let format = super::detect_format(bytes, file_name, options);
    let mut warnings: Vec<Warning> = Vec::new();
    let (mut ins, read) = match format {
        Format::Delimited => {
            let ins = describe_delimited_streams(bytes, file_name, options, &mut warnings)?;
            (ins, read_for_inspection(bytes, file_name, options))
        }
        Format::Ulog => {
            let (ins, read) =
                super::ulog::inspect_streams(bytes, file_name, options, &mut warnings)?;
            (ins, binary_read(read, file_name, format))
        }
        Format::Dataflash => {
            let (ins, read) =
                super::dataflash::inspect_streams(bytes, file_name, options, &mut warnings)?;
            (ins, binary_read(read, file_name, format))
        }
        Format::Hdf5 => return inspect_hdf5(bytes, file_name, options),
    };
    let read = match &read {
        Ok((parsed, chosen)) => Ok((&parsed.value, parsed.warnings.as_slice(), chosen.as_ref())),
        Err(e) => Err(e),
    };
    describe_log(
        &mut ins,
        &mut warnings,
        Some((bytes, options)),
        file_name,
        read,
    );
    Ok(finish(ins, warnings))
}

/// An HDF5 file described as the CSV table its datasets make ([`super::hdf5`]), under its own
/// format and size.
fn inspect_hdf5(
    bytes: &[u8],
    file_name: &str,
    options: &ReadOptions,
) -> Result<Parsed<Inspection>> {
    let Parsed {
        value: (table, csv),
        warnings: mut w,
    } = super::hdf5::delimited_text(bytes, file_name, options)?;
    let o = super::hdf5::csv_options(options);
    let Parsed {
        value: mut ins,
        warnings,
    } = inspect(csv.as_bytes(), file_name, &o)?;
    ins.format = Format::Hdf5;
    ins.size_bytes = bytes.len();
    ins.notes.insert(0, super::hdf5::provenance(&table));
    w.extend(warnings);
    Ok(Parsed {
        value: ins,
        warnings: w,
    })
}

/// [`inspect`] of delimited text that the caller has already read (as the page's fit reads a
/// file pushed chunk by chunk): the layout it was read with, the file's size and its number of
/// physical lines ([`delimited::count_lines`]), and the log, the reader's warnings and the units
/// it chose. The same inspection, without the file's bytes and without reading the rows again.
pub fn inspect_read(
    file_name: &str,
    layout: delimited::Layout,
    size_bytes: usize,
    lines: usize,
    log: &Log,
    read_warnings: &[Warning],
    chosen: &units::ChosenUnits,
) -> Parsed<Inspection> {
    let mut ins = describe_delimited(file_name, size_bytes, layout, lines);
    // The reader's warnings begin with the layout's, which `inspect` lists first.
    let mut warnings = Vec::new();
    let read = Ok((log, read_warnings, Some(chosen)));
    describe_log(&mut ins, &mut warnings, None, file_name, read);
    finish(ins, warnings)
}

/// What delimited text holds before its log is read: its layout and row count.
fn describe_delimited_streams(
    bytes: &[u8],
    file_name: &str,
    options: &ReadOptions,
    warnings: &mut Vec<Warning>,
) -> Result<Inspection> {
    let Parsed {
        value: layout,
        warnings: w,
    } = delimited::layout(bytes, options)?;
    warnings.extend(w);
    Ok(describe_delimited(
        file_name,
        bytes.len(),
        layout,
        delimited::count_lines(bytes),
    ))
}

/// A binary log read for its inspection, refused as [`super::read_log`] refuses one without
/// samples.
fn binary_read(
    read: Result<Parsed<Log>>,
    file_name: &str,
    format: Format,
) -> Result<(Parsed<Log>, Option<units::ChosenUnits>)> {
    let parsed = read?;
    super::require_samples(&parsed.value, file_name, format)?;
    Ok((parsed, None))
}

/// Delimited text of `size_bytes` bytes and `lines` physical lines, read with `layout`, before
/// its log is added.
fn describe_delimited(
    file_name: &str,
    size_bytes: usize,
    layout: delimited::Layout,
    lines: usize,
) -> Inspection {
    let mut ins = Inspection::empty(file_name, Format::Delimited, size_bytes);
    ins.streams.push(Stream {
        name: "rows".into(),
        count: lines.saturating_sub(layout.dialect.first_data_line),
        rate_hz: None,
        first_s: None,
        last_s: None,
        fields: layout.dialect.names.clone(),
    });
    ins.magnetometers = delimited_magnetometers(&layout, lines);
    ins.layout = Some(layout);
    ins
}

/// Adds the log a fit would get (or why there is none) to the inspection.
///
/// `file`, the bytes and the read options, are for a binary log recorded with an onboard
/// calibration: it is read once more with the calibration kept (delimited text has none).
fn describe_log(
    ins: &mut Inspection,
    warnings: &mut Vec<Warning>,
    file: Option<(&[u8], &ReadOptions)>,
    file_name: &str,
    read: std::result::Result<(&Log, &[Warning], Option<&units::ChosenUnits>), &Error>,
) {
    let format = ins.format;
    match read {
        Ok((log, read_warnings, chosen)) => {
            ins.units = chosen.cloned();
            let s = summarize(log);
            if format == Format::Delimited {
                if let Some(st) = ins.streams.first_mut() {
                    st.rate_hz = s.rate_hz;
                    st.first_s = s.time_span_s.map(|t| t[0]);
                    st.last_s = s.time_span_s.map(|t| t[1]);
                }
                if ins.time_span_s.is_none() {
                    ins.time_span_s = s.time_span_s;
                    ins.duration_s = s.time_span_s.map(|t| t[1] - t[0]);
                }
                if let Some(p) = log.position.as_ref().and_then(|p| p.first()) {
                    ins.position = Some(PositionSummary {
                        lat_deg: p.lat_rad.to_degrees(),
                        lon_deg: p.lon_rad.to_degrees(),
                        height_m: p.height_m,
                        samples: log.len(),
                    });
                }
                ins.utc_start = ins.utc_start.clone().or(s.utc_start.clone());
            }
            // The field as the firmware saw it, when a calibration was undone.
            let calibrated = match file {
                Some((bytes, options)) if log.onboard_calibration.is_some() => {
                    let mut o = options.clone();
                    o.keep_onboard_calibration = true;
                    super::read_log(bytes, file_name, &o)
                        .ok()
                        .map(|p| summarize(&p.value))
                }
                _ => None,
            };
            ins.onboard_calibrated_log = calibrated;
            warnings.extend(read_warnings.iter().cloned());
            ins.log = Some(s);
        }
        Err(e) => {
            ins.log_error = Some(e.message.clone());
        }
    }
}

/// The inspection with each warning once.
fn finish(ins: Inspection, mut warnings: Vec<Warning>) -> Parsed<Inspection> {
    // The readers run twice (streams, then the log): keep each warning once.
    let mut seen = std::collections::HashSet::new();
    warnings.retain(|w| seen.insert(w.to_string()));
    Parsed {
        value: ins,
        warnings,
    }
}
