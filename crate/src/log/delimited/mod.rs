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
//! Speed: rows are parsed in one pass over the bytes, only the mapped columns are converted, and
//! numbers go through the exact Clinger fast path (mantissa ≤ 2⁵³, |exponent| ≤ 22, one correctly
//! rounded multiplication or division) before falling back to the standard library's parser.
//!
//! Rows with an empty, non-numeric or NaN cell in a mapped column are dropped with a warning that
//! gives the first lines and columns affected and the count.
//!
//! Submodules, one responsibility each: [`dialect`] sniffs the delimiter, header and decimal
//! comma; [`tokenize`] splits lines and fields; [`number`] parses numbers exactly; [`rows`] is the
//! one-pass row parser over the mapped columns; `clock` computes the log clock and UTC from the
//! time and day columns. This module turns a sniffed dialect and the
//! mapping guess ([`super::mapping`]) into a [`Log`]: units, time, attitude, reference, position.

use nalgebra::{UnitQuaternion, Vector3};

use super::mapping::{self, ColumnInfo, Mapping, Role};
use super::units::{self, parse_any_unit, AngleUnit, AnyUnit, ChosenUnits, UnitChoice, UnitSource};
use super::{frames, Convention, Geodetic, Log, ReadOptions, Regressor};
use crate::error::{Error, ErrorKind, Parsed, Result, Warning};

mod clock;
pub mod dialect;
pub mod number;
pub mod rows;
pub mod tokenize;

pub use dialect::{sniff, Delimiter, Dialect};
pub use number::{parse_cell, parse_number};
pub use tokenize::{lines, split_fields};

use rows::{par_map, parse_all, SlotKind};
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

/// The first data rows split into fields, for mapping guesses and inspection.
pub fn sample_rows(bytes: &[u8], dialect: &Dialect, max_rows: usize) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    for (index, line) in lines(bytes).enumerate() {
        if index < dialect.first_data_line
            || trim_ascii(line).is_empty()
            || is_comment(line)
            || tokenize::is_line_marker(line)
        {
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
    let mut chosen = ChosenUnits::default();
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
    let time_kind = m
        .get(Role::Time)
        .map(|a| &layout.columns[a.column])
        .map(|c| {
            if c.numeric_share >= 0.5 {
                SlotKind::Number
            } else if c.clock_share >= 0.5 {
                SlotKind::Clock
            } else {
                SlotKind::IsoTime
            }
        })
        .unwrap_or(SlotKind::Number);
    let mut add = |role: Role, kind: SlotKind| {
        if let Some(c) = m.column(role) {
            slots.push((role, c, kind));
        }
    };
    add(Role::Time, time_kind);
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
    // The calendar day of each row: YEAR + DOY, or a DATE column.
    let day_roles = if m.column(Role::Year).is_some() && m.column(Role::Doy).is_some() {
        vec![Role::Year, Role::Doy]
    } else if m.column(Role::Date).is_some() {
        vec![Role::Date]
    } else {
        Vec::new()
    };
    if !day_roles.is_empty() && m.column(Role::TimeUtc).is_none() && time_kind != SlotKind::IsoTime
    {
        if day_roles[0] == Role::Date {
            add(Role::Date, SlotKind::Date);
        } else {
            add(Role::Year, SlotKind::Number);
            add(Role::Doy, SlotKind::Number);
        }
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
    // A missing value (`*`) in these drops the row; elsewhere it becomes NaN.
    let required: u64 = slots
        .iter()
        .enumerate()
        .filter(|(_, (r, _, _))| {
            matches!(
                r,
                Role::Time
                    | Role::TimeUtc
                    | Role::Lat
                    | Role::Lon
                    | Role::Height
                    | Role::Year
                    | Role::Doy
                    | Role::Date
            )
        })
        .fold(0, |acc, (s, _)| acc | (1u64 << s));
    let parsed = parse_all(
        bytes,
        &layout.dialect,
        &col_slot,
        &kinds,
        &slot_names,
        required,
    );
    let slot = |role: Role| slots.iter().position(|s| s.0 == role);
    let dropped = parsed.bad_rows + parsed.short_rows + parsed.nan_rows;
    if dropped > 0 {
        warnings.push(Warning::at(
            parsed.bad_examples.first().cloned().unwrap_or_default(),
            format!(
                "{dropped} of {} rows were dropped ({} with a non-numeric, empty or missing (*) \
                 cell, {} too short, {} with NaN/inf) in the columns used; first cases: {}",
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
    if parsed.missing_rows > 0 {
        warnings.push(Warning::at(
            parsed.missing_examples.first().cloned().unwrap_or_default(),
            format!(
                "{} of {} rows have a missing value (*) in the magnetometer, attitude, reference \
                 or regressor columns; they are kept with NaN there and the fit skips them; \
                 first cases: {}",
                parsed.missing_rows,
                parsed.rows_seen,
                parsed.missing_examples.join("; ")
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

    // Units: each given, named in the columns, or guessed from the values.
    let v = &parsed.values;
    let (sx, sy, sz) = (
        slot(Role::MagX).unwrap(),
        slot(Role::MagY).unwrap(),
        slot(Role::MagZ).unwrap(),
    );
    let mag_unit = match options.mag_unit {
        Some(u) => {
            chosen.mag_unit = Some(UnitChoice::certain(
                u.option_name(),
                u.symbol(),
                UnitSource::Given,
                "given".into(),
            ));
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
                    let x = &layout.columns[m.column(Role::MagX).unwrap_or(0)].name;
                    chosen.mag_unit = Some(UnitChoice::certain(
                        u.option_name(),
                        u.symbol(),
                        UnitSource::Named,
                        format!("{x}, median |B| {}", units::short_number(med)),
                    ));
                    u
                }
                None => {
                    if let Some(w) = w {
                        warnings.push(w);
                    }
                    chosen.mag_unit = Some(UnitChoice {
                        unit: g.unit.option_name().into(),
                        symbol: g.unit.symbol().into(),
                        source: UnitSource::Guessed,
                        confidence: g.confidence,
                        evidence: format!("median |B| {}", units::short_number(med)),
                        reason: g.reason.clone(),
                    });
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
        let (u, choice) = match options.angle_unit {
            Some(u) => (
                u,
                UnitChoice::certain(u.names().0, u.names().1, UnitSource::Given, "given".into()),
            ),
            None => {
                let named = attitude_roles.iter().find_map(|r| match hint(layout, *r) {
                    Some(AnyUnit::Angle(u)) => Some((u, *r)),
                    _ => None,
                });
                match named {
                    Some((u, r)) => {
                        let col = &layout.columns[m.column(r).unwrap_or(0)].name;
                        (
                            u,
                            UnitChoice::certain(
                                u.names().0,
                                u.names().1,
                                UnitSource::Named,
                                col.clone(),
                            ),
                        )
                    }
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
                        let choice = UnitChoice {
                            unit: u.names().0.into(),
                            symbol: u.names().1.into(),
                            source: UnitSource::Guessed,
                            confidence: conf,
                            evidence: format!("largest |angle| {}", units::short_number(max_abs)),
                            reason,
                        };
                        (u, choice)
                    }
                }
            }
        };
        chosen.angle_unit = Some(choice);
        u
    };
    let k_ang = angle_unit.to_rad();

    let mut keep = vec![true; count];
    let roles: Vec<Role> = slots.iter().map(|s| s.0).collect();
    let clock = clock::log_clock(
        &clock::ClockInput {
            layout,
            options,
            values: v,
            kinds: &kinds,
            roles: &roles,
            count,
        },
        &mut keep,
        warnings,
        &mut provenance,
    );
    chosen.time_unit = clock.unit;
    let (time_s, utc) = (clock.time_s, clock.utc_unix_s);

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
        let named = [Role::Lat, Role::Lon]
            .iter()
            .find_map(|r| match hint(layout, *r) {
                Some(AnyUnit::Angle(u)) => Some((u, *r)),
                _ => None,
            });
        let (unit, choice) = match (options.position_unit, named) {
            (Some(u), _) => (
                u,
                UnitChoice::certain(u.names().0, u.names().1, UnitSource::Given, "given".into()),
            ),
            (None, Some((u, r))) => {
                let col = &layout.columns[m.column(r).unwrap_or(0)].name;
                let c =
                    UnitChoice::certain(u.names().0, u.names().1, UnitSource::Named, col.clone());
                (u, c)
            }
            (None, None) => {
                // Radians by range: as degrees, every position would lie within 1.6° of 0° N 0° E.
                let max_lat = v[a].iter().fold(0.0f64, |x, y| x.max(y.abs()));
                let rad = mapping::radian_range(Role::Lat, &v[a])
                    && mapping::radian_range(Role::Lon, &v[b]);
                let u = if rad { AngleUnit::Rad } else { AngleUnit::Deg };
                let reason = if rad {
                    "every |latitude| ≤ π/2 and |longitude| ≤ π: radians (as degrees the whole \
                     track would lie within 1.6° of 0° N 0° E, at sea); give --position-unit deg \
                     if that is wrong"
                        .to_string()
                } else {
                    format!(
                        "|latitude| reaches {}, beyond π/2: degrees",
                        units::short_number(max_lat)
                    )
                };
                let c = UnitChoice {
                    unit: u.names().0.into(),
                    symbol: u.names().1.into(),
                    source: UnitSource::Guessed,
                    confidence: 0.9,
                    evidence: format!("largest |lat| {}", units::short_number(max_lat)),
                    reason,
                };
                (u, c)
            }
        };
        chosen.position_unit = Some(choice);
        let ku = unit.to_rad();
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
    provenance.extend(chosen.sentences());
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
    Ok((log, chosen))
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
