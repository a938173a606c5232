//! Assembling a [`Log`] from the gathered rows of a delimited file: the units (given, named in
//! the columns or guessed from the values), the log clock, the attitude, the reference field,
//! the position and the regressors, with the provenance of each and warnings for what was
//! guessed or dropped.

use super::gather::Gathered;
use super::plan::Plan;
use super::rows::{par_for_each, Example};
use super::{clock, hint, Layout};
use crate::error::{Error, ErrorKind, Result, Warning};
use crate::log::mapping::{self, Role};
use crate::log::units::{self, AngleUnit, AnyUnit, ChosenUnits, UnitChoice, UnitSource};
use crate::log::{frames, Convention, Geodetic, Log, ReadOptions, Regressor};

/// The angle unit when it is known before reading the rows: given, or named in an attitude
/// column; radians for quaternions (no unit is recorded for them).
pub(crate) fn angle_unit_before(
    layout: &Layout,
    plan: &Plan,
    options: &ReadOptions,
) -> Option<(AngleUnit, Option<UnitChoice>)> {
    if plan.convention == Convention::Quaternion {
        return Some((AngleUnit::Rad, None));
    }
    if let Some(u) = options.angle_unit {
        return Some((
            u,
            Some(UnitChoice::certain(
                u.names().0,
                u.names().1,
                UnitSource::Given,
                "given".into(),
            )),
        ));
    }
    let (u, r) = plan
        .attitude_roles
        .iter()
        .find_map(|r| match hint(layout, *r) {
            Some(AnyUnit::Angle(u)) => Some((u, *r)),
            _ => None,
        })?;
    let col = &layout.columns[layout.mapping.column(r).unwrap_or(0)].name;
    Some((
        u,
        Some(UnitChoice::certain(
            u.names().0,
            u.names().1,
            UnitSource::Named,
            col.clone(),
        )),
    ))
}

/// Build the log from the rows gathered with `plan`.
pub(crate) fn assemble(
    gathered: Gathered,
    plan: &Plan,
    layout: &Layout,
    file_name: &str,
    options: &ReadOptions,
    warnings: &mut Vec<Warning>,
) -> Result<(Log, ChosenUnits)> {
    let mut chosen = ChosenUnits::default();
    let m = &layout.mapping;
    let Gathered {
        columns: mut parsed,
        mut mag_raw,
        ref_raw,
        mut quats,
        pending_angles,
        att_max_abs,
        bad_quat: bad_quat_rows,
        ..
    } = gathered;
    let slots = &plan.slots;
    let kinds = &plan.kinds;
    let convention = plan.convention;
    let (ref_ned, ref_enu, has_pos) = (plan.ref_ned, plan.ref_enu, plan.has_pos);
    let slot = |role: Role| slots.iter().position(|s| s.0 == role);
    let bad_examples = Example::texts(&parsed.bad_examples);
    let missing_examples = Example::texts(&parsed.missing_examples);
    let dropped = parsed.bad_rows + parsed.short_rows + parsed.nan_rows;
    if dropped > 0 {
        warnings.push(
            Warning::caution(
                "rows_dropped",
                format!(
                "{dropped} of {} rows were dropped ({} with a non-numeric, empty or missing (*) \
                 cell, {} too short, {} with NaN/inf) in the columns used; first cases: {}",
                parsed.rows_seen,
                parsed.bad_rows,
                parsed.short_rows,
                parsed.nan_rows,
                bad_examples.join("; ")
            ),
            )
            .at(bad_examples.first().cloned().unwrap_or_default())
            .with("dropped", dropped)
            .with("rows", parsed.rows_seen),
        );
    }
    let count = parsed.lines.len();
    if count == 0 {
        return Err(Error::new(
            ErrorKind::TooFewSamples,
            format!(
                "{file_name}: none of the {} data rows could be read; first problems: {}",
                parsed.rows_seen,
                bad_examples.join("; ")
            ),
        ));
    }
    if parsed.missing_rows > 0 {
        warnings.push(
            Warning::info(
                "missing_values",
                format!(
                "{} of {} rows have a missing value (*) in the magnetometer, attitude, reference \
                 or regressor columns; they are kept with NaN there and the fit skips them; \
                 first cases: {}",
                parsed.missing_rows,
                parsed.rows_seen,
                missing_examples.join("; ")
            ),
            )
            .at(missing_examples.first().cloned().unwrap_or_default())
            .with("rows_missing", parsed.missing_rows)
            .with("rows", parsed.rows_seen),
        );
    }
    if parsed.unzoned_iso {
        warnings.push(Warning::info(
            "naive_datetime_utc",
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
                .map(|i| {
                    let b = &mag_raw[i];
                    (b.x.powi(2) + b.y.powi(2) + b.z.powi(2)).sqrt()
                })
                .collect();
            let med = units::median(&norms);
            let (g, w) = units::guess_mag_unit(med, options.reference_intensity_nt);
            match named {
                Some(u) => {
                    if g.unit != u && g.confidence >= 0.7 {
                        warnings.push(
                            Warning::caution(
                                "mag_unit_names_disagree",
                                format!(
                                "the names say {}, but the values look like {} ({}); using {} as \
                                 named; give --mag-unit to choose",
                                u.symbol(),
                                g.unit.symbol(),
                                g.reason,
                                u.symbol()
                            ),
                            )
                            .at("magnetometer columns")
                            .with("named", u.symbol())
                            .with("looks_like", g.unit.symbol()),
                        );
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

    // Angle unit: known before reading, or guessed from the largest |angle|.
    let angle_unit = match angle_unit_before(layout, plan, options) {
        Some((u, choice)) => {
            chosen.angle_unit = choice;
            u
        }
        None => {
            let max_abs = att_max_abs;
            let (u, conf, reason) = units::guess_angle_unit(max_abs);
            if conf < 0.9 {
                warnings.push(
                    Warning::caution("angle_unit_guessed", reason.clone()).at("attitude columns"),
                );
            }
            chosen.angle_unit = Some(UnitChoice {
                unit: u.names().0.into(),
                symbol: u.names().1.into(),
                source: UnitSource::Guessed,
                confidence: conf,
                evidence: format!("largest |angle| {}", units::short_number(max_abs)),
                reason,
            });
            u
        }
    };
    let k_ang = angle_unit.to_rad();

    let mut keep = vec![true; count];
    let roles = plan.roles();
    let clock = clock::log_clock(
        &clock::ClockInput {
            layout,
            options,
            values: v,
            kinds,
            roles: &roles,
            count,
        },
        &mut keep,
        warnings,
        &mut provenance,
    );
    chosen.time_unit = clock.unit;
    let utc = clock.utc_unix_s;
    let time_s = match clock.time_column {
        // The time column becomes the log clock in place; nothing below reads it.
        Some((s, k)) => {
            let mut t = std::mem::take(&mut parsed.values[s]);
            if k != 1.0 {
                par_for_each(&mut t, &|x| *x *= k);
            }
            t
        }
        None => clock.time_s,
    };
    let v = &parsed.values;

    // Samples: the magnetometer in nT, the raw angles (if any) as rotations, bad quaternions
    // dropped.
    if to_nt != 1.0 {
        par_for_each(&mut mag_raw, &|b| *b *= to_nt);
    }
    let mag = mag_raw;
    if pending_angles {
        par_for_each(&mut quats, &|q| {
            let (a, b, c) = (q.i * k_ang, q.j * k_ang, q.k * k_ang);
            *q = match convention {
                Convention::Paper => frames::q_from_paper_fast(a, b, c),
                _ => frames::q_from_aerospace_fast(a, b, c),
            };
        });
    }
    let bad_quat = bad_quat_rows.len();
    let first_bad_quat = bad_quat_rows.first().map(|&i| parsed.lines[i]);
    for &i in &bad_quat_rows {
        keep[i] = false;
    }
    if bad_quat > 0 {
        warnings.push(Warning::caution("quaternion_not_unit", format!(
                "{bad_quat} rows have a quaternion whose norm is not near 1 and were dropped; check \
                 the quaternion columns and --quat-order"
            )).at(format!("line {}", first_bad_quat.unwrap_or(0) + 1)).with("rows", bad_quat));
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
        // Converted in place: the vectors were gathered from the columns as the rows were read.
        let mut reference = ref_raw;
        par_for_each(&mut reference, &|x| {
            *x *= k;
            if !ref_ned {
                *x = frames::ned_from_enu(x);
            }
        });
        Some(reference)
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
            warnings.push(Warning::info(
                "height_assumed_zero",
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
            warnings.push(Warning::caution("position_out_of_range", format!("{bad} rows have a latitude beyond ±90° or longitude beyond ±360° and were dropped")).at("columns lat/lon").with("rows", bad));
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
        crate::log::align::retain(&mut log, &keep);
    }
    crate::log::align::order_in_time(&mut log, warnings, "line");
    crate::log::align::apply_window(&mut log, options.window_s, warnings)?;
    crate::log::align::apply_ranges(&mut log, &options.ranges_s, warnings)?;
    Ok((log, chosen))
}
