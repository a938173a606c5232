//! The reference field `H_n`: turning the user's choice into a per-sample NED field for a log.
//!
//! The estimator needs, for every magnetometer sample `k`, the undisturbed earth field `H_n,k` in
//! the earth frame (NED, nT, see the crate conventions). A user has five ways to supply it, the
//! variants of [`ReferenceChoice`]:
//!
//! - a constant vector, written in NED or in the paper's ENU (`ENU = [E, N, −D]`);
//! - per-sample reference columns already in the log ([`Log::reference_ned_nt`]);
//! - IGRF-14 ([`crate::igrf`]) at one site and time, the paper's choice for a calibration done in
//!   one place;
//! - IGRF-14 along the track, per sample from [`Log::position`] and [`Log::utc_unix_s`] (the
//!   readers have already aligned both to the magnetometer timestamps);
//! - [`ReferenceChoice::Auto`]: the columns when the log has them, else IGRF along the track when
//!   the log has position and UTC time, else an error that lists the choices.
//!
//! Any of them can be combined with a measured total field `F` ([`ReferenceSpec::total_field_nt`],
//! from a proton or Overhauser magnetometer on site): each vector keeps its direction and takes
//! the magnitude `F`, `H_n,k ← F · H_n,k / |H_n,k|`. This is worth doing because an error of the
//! reference *along* `H_n` is absorbed by the fit as a scale and passes 1:1 into the compensated
//! magnitude without showing in the residual, while IGRF's own error is of the order of 100 nT
//! (see DOMAIN §5).
//!
//! [`resolve`] returns the field ([`ReferenceField`]) and a [`ReferenceRecord`] for the report,
//! which holds the requested spec, what was used, the model and its inputs, so a result can be
//! reproduced.
//!
//! Samples whose reference cannot be computed (a non-finite position or time, a time outside the
//! model's range, a non-finite reference column) get a non-finite vector and a warning naming the
//! samples; the caller excludes samples whose [`ReferenceField::at`] is not finite (see
//! [`ReferenceField::is_finite_at`]). When no sample has a usable reference, [`resolve`] fails.

use std::borrow::Cow;

use crate::error::{Error, ErrorKind, Parsed, Result, Warning};
use crate::igrf;
use crate::log::Log;
use nalgebra::Vector3;

/// How the user chose the reference field. Serialised with a `kind` tag, for example
/// `{"kind": "igrf_site", "lat_deg": 28.2, "lon_deg": 112.9, "height_m": 50, "time": "2026-05-01"}`.
#[derive(Debug, Clone, PartialEq, Default, serde::Deserialize, serde::Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ReferenceChoice {
    /// The log's reference columns if it has them, else IGRF along the track if it has position
    /// and UTC time, else an error saying which choices exist.
    #[default]
    Auto,
    /// One vector for every sample, North-East-Down, nT.
    ConstantNed { ned_nt: [f64; 3] },
    /// One vector for every sample, East-North-Up (the paper's frame), nT.
    ConstantEnu { enu_nt: [f64; 3] },
    /// The log's own per-sample reference ([`Log::reference_ned_nt`]).
    Columns,
    /// IGRF-14 at one site and time. Degrees and metres because this is user input; `time` is any
    /// form [`igrf::parse_utc`] accepts.
    IgrfSite {
        lat_deg: f64,
        lon_deg: f64,
        height_m: f64,
        time: String,
    },
    /// IGRF-14 per sample from the log's position and UTC time.
    IgrfTrack,
}

/// A [`ReferenceChoice`] plus an optional measured total field.
#[derive(Debug, Clone, PartialEq, Default, serde::Deserialize, serde::Serialize)]
pub struct ReferenceSpec {
    #[serde(flatten)]
    pub choice: ReferenceChoice,
    /// A measured total field `F`, nT: every reference vector keeps its direction and takes this
    /// magnitude.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub total_field_nt: Option<f64>,
}

/// The reference field for a log: NED, nT.
#[derive(Debug, Clone, PartialEq)]
pub enum ReferenceField {
    /// The same vector for every sample.
    Constant(Vector3<f64>),
    /// One vector per sample; a non-finite vector marks a sample without a reference.
    PerSample(Vec<Vector3<f64>>),
}

impl ReferenceField {
    /// The reference at sample `k`. For [`ReferenceField::PerSample`], `k` must be below the
    /// log's length (an index past the end is a programming error and panics, like a slice).
    pub fn at(&self, k: usize) -> Vector3<f64> {
        match self {
            ReferenceField::Constant(v) => *v,
            ReferenceField::PerSample(values) => values[k],
        }
    }

    /// True when sample `k` has a usable (finite) reference.
    pub fn is_finite_at(&self, k: usize) -> bool {
        let v = self.at(k);
        v.iter().all(|c| c.is_finite())
    }
}

/// A site as recorded in a report, in the user's units.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SiteRecord {
    pub lat_deg: f64,
    pub lon_deg: f64,
    /// Height above the WGS84 ellipsoid.
    pub height_m: f64,
}

/// Which reference was used and how, for the report.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ReferenceRecord {
    /// The spec as the user gave it (it may say `auto`); feeding it back reproduces the field.
    pub requested: ReferenceSpec,
    /// What was used: `constant_ned`, `constant_enu`, `columns`, `igrf_site` or `igrf_track`.
    pub kind: String,
    /// The field model, `"IGRF-14"`, for the IGRF kinds.
    pub model: Option<String>,
    /// The site, for `igrf_site`.
    pub site: Option<SiteRecord>,
    /// The time as the user wrote it, for `igrf_site`.
    pub time: Option<String>,
    /// The time as ISO 8601 UTC, for `igrf_site`; the first and last usable sample for
    /// `igrf_track`.
    pub utc: Option<String>,
    pub utc_last: Option<String>,
    /// The decimal year the model was evaluated at (`igrf_site`), or of the first usable sample
    /// (`igrf_track`).
    pub decimal_year: Option<f64>,
    /// The decimal year of the last usable sample (`igrf_track`).
    pub decimal_year_last: Option<f64>,
    /// The measured total field that replaced the magnitude, nT.
    pub total_field_nt: Option<f64>,
    /// The mean magnitude before that replacement, nT (for IGRF: the model's own F).
    pub unscaled_mean_f_nt: Option<f64>,
    /// Number of samples in the log.
    pub samples: usize,
    /// Samples that got no usable reference (and are left out of the fit).
    pub samples_without_reference: usize,
    /// Mean reference vector over the usable samples, NED, nT.
    pub mean_ned_nt: [f64; 3],
    /// Mean magnitude over the usable samples, nT.
    pub mean_f_nt: f64,
    /// One sentence saying what was used.
    pub description: String,
}

/// The choices, quoted when a choice cannot be used.
const CHOICES: &str = "IGRF at one site and time (kind igrf_site; on the command line \
    --site LAT,LON,HEIGHT_M --time 2026-05-01T12:00Z), IGRF along the track from the log's \
    position and UTC time (igrf_track, --igrf-track), a constant vector (constant_ned / \
    constant_enu, --reference-ned N,E,D / --reference-enu E,N,U), or per-sample reference columns \
    in the log (columns, --reference-columns)";

/// Resolves the user's reference choice for a log: the field per sample, NED, nT, and the record
/// of what was used. Warnings name samples left without a reference, IGRF extrapolation past
/// 2030, and a measured `F` that is far from the model's.
pub fn resolve(
    log: &Log,
    spec: &ReferenceSpec,
) -> Result<Parsed<(ReferenceField, ReferenceRecord)>> {
    resolve_with(
        log,
        log.reference_ned_nt.as_deref().map(Cow::Borrowed),
        spec,
    )
}

/// [`resolve`] for a log the caller owns and keeps only for the fit: when the log's reference
/// columns are the reference, they become the field without a copy (24 bytes a sample, which in
/// WebAssembly is fresh memory that costs a page fault per 64 KiB page first written).
/// `log.reference_ned_nt` is `None` afterwards, whatever the choice.
pub fn resolve_owned(
    log: &mut Log,
    spec: &ReferenceSpec,
) -> Result<Parsed<(ReferenceField, ReferenceRecord)>> {
    let columns = log.reference_ned_nt.take();
    resolve_with(log, columns.map(Cow::Owned), spec)
}

/// [`resolve`] with the log's reference columns given apart (borrowed from it, or taken out).
fn resolve_with(
    log: &Log,
    reference_ned_nt: Option<Cow<'_, [Vector3<f64>]>>,
    spec: &ReferenceSpec,
) -> Result<Parsed<(ReferenceField, ReferenceRecord)>> {
    let n = log.len();
    let mut warnings = Vec::new();
    let mut record = ReferenceRecord {
        requested: spec.clone(),
        kind: String::new(),
        model: None,
        site: None,
        time: None,
        utc: None,
        utc_last: None,
        decimal_year: None,
        decimal_year_last: None,
        total_field_nt: spec.total_field_nt,
        unscaled_mean_f_nt: None,
        samples: n,
        samples_without_reference: 0,
        mean_ned_nt: [0.0; 3],
        mean_f_nt: 0.0,
        description: String::new(),
    };
    let choice = match &spec.choice {
        ReferenceChoice::Auto => {
            if reference_ned_nt.is_some() {
                ReferenceChoice::Columns
            } else if log.position.is_some() && log.utc_unix_s.is_some() {
                ReferenceChoice::IgrfTrack
            } else {
                let has = match (log.position.is_some(), log.utc_unix_s.is_some()) {
                    (true, false) => "a position but no UTC time",
                    (false, true) => "UTC time but no position",
                    _ => "neither a position nor UTC time",
                };
                return Err(Error::invalid(format!(
                    "no reference field was chosen and the log cannot supply one: it has no \
                     reference columns and {has}. Choose {CHOICES}."
                )));
            }
        }
        other => other.clone(),
    };
    let mut description;
    let mut field = match &choice {
        ReferenceChoice::Auto => unreachable!("auto was replaced above"),
        ReferenceChoice::ConstantNed { ned_nt } => {
            record.kind = "constant_ned".into();
            let v = constant(ned_nt, "ned_nt", "North, East, Down")?;
            description = format!(
                "a constant reference vector given in NED: [{:.1}, {:.1}, {:.1}] nT",
                v.x, v.y, v.z
            );
            ReferenceField::Constant(v)
        }
        ReferenceChoice::ConstantEnu { enu_nt } => {
            record.kind = "constant_enu".into();
            let enu = constant(enu_nt, "enu_nt", "East, North, Up")?;
            description = format!(
                "a constant reference vector given in ENU: [{:.1}, {:.1}, {:.1}] nT",
                enu.x, enu.y, enu.z
            );
            ReferenceField::Constant(crate::attitude::ned_from_enu(&enu))
        }
        ReferenceChoice::Columns => {
            record.kind = "columns".into();
            let Some(columns) = reference_ned_nt else {
                return Err(Error::invalid(format!(
                    "the reference columns were chosen but the log has none. Add reference \
                     columns to the file, or choose {CHOICES}."
                )));
            };
            if columns.len() != n {
                return Err(Error::invalid(format!(
                    "the log's reference columns have {} rows but the log has {n} magnetometer \
                     samples; the reader must align them to the magnetometer timestamps",
                    columns.len()
                )));
            }
            let bad: Vec<usize> = (0..n)
                .filter(|&k| !columns[k].iter().all(|c| c.is_finite()))
                .collect();
            if !bad.is_empty() {
                warnings.push(
                    Warning::caution(
                        "reference_not_finite",
                        format!(
                        "{} of {n} samples have a non-finite reference column value and are left \
                         out of the fit",
                        bad.len()
                    ),
                    )
                    .at(sample_list(&bad))
                    .with("samples_bad", bad.len())
                    .with("samples", n),
                );
            }
            description = "the per-sample reference columns of the log".into();
            ReferenceField::PerSample(columns.into_owned())
        }
        ReferenceChoice::IgrfSite {
            lat_deg,
            lon_deg,
            height_m,
            time,
        } => {
            record.kind = "igrf_site".into();
            record.model = Some(igrf::MODEL_NAME.into());
            let position = igrf::geodetic_from_deg(*lat_deg, *lon_deg, *height_m)?;
            let unix_s = igrf::parse_utc(time)?;
            let year = igrf::decimal_year_from_unix_s(unix_s);
            let evaluated = igrf::igrf(&position, year)?;
            warnings.extend(evaluated.warnings);
            let b = evaluated.value.b_ned_nt;
            record.site = Some(SiteRecord {
                lat_deg: *lat_deg,
                lon_deg: *lon_deg,
                height_m: *height_m,
            });
            record.time = Some(time.clone());
            record.utc = Some(igrf::format_utc(unix_s));
            record.decimal_year = Some(year);
            description = format!(
                "{} at {lat_deg}° N, {lon_deg}° E, {height_m} m above the WGS84 ellipsoid, {} \
                 (decimal year {year:.4})",
                igrf::MODEL_NAME,
                igrf::format_utc(unix_s)
            );
            ReferenceField::Constant(b)
        }
        ReferenceChoice::IgrfTrack => {
            record.kind = "igrf_track".into();
            record.model = Some(igrf::MODEL_NAME.into());
            let (values, first_last) = igrf_track(log, &mut warnings)?;
            let ((t0, y0), (t1, y1)) = first_last;
            record.utc = Some(igrf::format_utc(t0));
            record.utc_last = Some(igrf::format_utc(t1));
            record.decimal_year = Some(y0);
            record.decimal_year_last = Some(y1);
            description = format!(
                "{} per sample along the log's track, {} to {}",
                igrf::MODEL_NAME,
                igrf::format_utc(t0),
                igrf::format_utc(t1)
            );
            ReferenceField::PerSample(values)
        }
    };

    let unscaled = mean_over_finite(&field);
    let (_, unscaled_f, usable) = unscaled;
    if usable == 0 {
        return Err(Error::new(
            ErrorKind::TooFewSamples,
            format!(
                "none of the log's {n} samples has a usable reference field ({description}); \
                 see the warnings for why, or choose {CHOICES}"
            ),
        ));
    }
    if let Some(f_nt) = spec.total_field_nt {
        if !f_nt.is_finite() || f_nt <= 0.0 {
            return Err(Error::invalid(format!(
                "the measured total field must be a positive number of nT, not {f_nt}"
            )));
        }
        if (f_nt / unscaled_f - 1.0).abs() > 0.1 {
            warnings.push(
                Warning::caution(
                    "reference_magnitude_mismatch",
                    format!(
                "the measured total field {f_nt:.1} nT differs by {:.0} % from the reference's \
                 own magnitude {unscaled_f:.1} nT; check that it is in nT (1 µT = 1000 nT, \
                 1 G = 100000 nT) and measured at the same place",
                (f_nt / unscaled_f - 1.0) * 100.0
            ),
                )
                .with("measured_f_nt", f_nt)
                .with("reference_f_nt", unscaled_f),
            );
        }
        let scale = |v: &Vector3<f64>| -> Vector3<f64> {
            let norm = v.norm();
            if norm > 0.0 {
                v * (f_nt / norm)
            } else {
                Vector3::repeat(f64::NAN)
            }
        };
        field = match field {
            ReferenceField::Constant(v) => ReferenceField::Constant(scale(&v)),
            ReferenceField::PerSample(values) => {
                ReferenceField::PerSample(values.iter().map(scale).collect())
            }
        };
        record.unscaled_mean_f_nt = Some(unscaled_f);
        description.push_str(&format!(
            ", with its magnitude replaced by the measured total field {f_nt:.1} nT"
        ));
    }
    // Only a measured total field changes the field after its first mean.
    let (mean, mean_f, usable) = if spec.total_field_nt.is_some() {
        mean_over_finite(&field)
    } else {
        unscaled
    };
    record.samples_without_reference = match field {
        ReferenceField::Constant(_) => 0,
        ReferenceField::PerSample(_) => n - usable,
    };
    record.mean_ned_nt = [mean.x, mean.y, mean.z];
    record.mean_f_nt = mean_f;
    record.description = description;
    Ok(Parsed {
        value: (field, record),
        warnings,
    })
}

/// A constant vector from the user, checked.
fn constant(v: &[f64; 3], name: &str, axes: &str) -> Result<Vector3<f64>> {
    let v = Vector3::new(v[0], v[1], v[2]);
    if !v.iter().all(|c| c.is_finite()) {
        return Err(Error::invalid(format!(
            "the constant reference {name} must be three finite numbers ({axes}, nT), not \
             [{}, {}, {}]",
            v.x, v.y, v.z
        )));
    }
    if v.norm() < 1.0 {
        return Err(Error::invalid(format!(
            "the constant reference {name} [{}, {}, {}] is (nearly) zero; give the earth field \
             in nT ({axes}), typically 25000 to 65000 nT in magnitude",
            v.x, v.y, v.z
        )));
    }
    Ok(v)
}

/// IGRF per sample along the log's track. Returns the field (non-finite where no reference could
/// be computed) and the (Unix time, decimal year) of the first and last usable samples.
#[allow(clippy::type_complexity)]
fn igrf_track(
    log: &Log,
    warnings: &mut Vec<Warning>,
) -> Result<(Vec<Vector3<f64>>, ((f64, f64), (f64, f64)))> {
    let n = log.len();
    let (Some(positions), Some(times)) = (&log.position, &log.utc_unix_s) else {
        let missing = match (log.position.is_some(), log.utc_unix_s.is_some()) {
            (false, false) => "a position and UTC time",
            (false, true) => "a position",
            _ => "UTC time",
        };
        return Err(Error::invalid(format!(
            "IGRF along the track needs a position and UTC time per sample, but the log has no \
             {missing}. Choose {CHOICES}."
        )));
    };
    if positions.len() != n || times.len() != n {
        return Err(Error::invalid(format!(
            "the log has {n} magnetometer samples but {} positions and {} UTC times; the reader \
             must align them to the magnetometer timestamps",
            positions.len(),
            times.len()
        )));
    }
    let years: Vec<f64> = times
        .iter()
        .map(|&t| igrf::decimal_year_from_unix_s(t))
        .collect();
    // A receiver without a fix logs 1970-01-01 or the GPS epoch 1980-01-06, which IGRF would
    // happily evaluate (hundreds of nT off). When some samples carry a later time, the earlier
    // ones are taken as a clock that was not set yet and left out.
    let some_clock_set = times.iter().any(|&t| t >= CLOCK_SET_AFTER_UNIX_S);
    let mut bad_position = Vec::new();
    let mut bad_time = Vec::new();
    let mut clock_unset = Vec::new();
    let mut out_of_range = Vec::new();
    let usable: Vec<bool> = (0..n)
        .map(|k| {
            let p = &positions[k];
            let position_ok = igrf::check_position(p).is_ok();
            let time_ok = years[k].is_finite();
            let clock_ok = !(some_clock_set && times[k] < CLOCK_SET_AFTER_UNIX_S);
            let in_range = time_ok && igrf::check_date(years[k]).is_ok();
            if !position_ok {
                bad_position.push(k);
            } else if !time_ok {
                bad_time.push(k);
            } else if !clock_ok {
                clock_unset.push(k);
            } else if !in_range {
                out_of_range.push(k);
            }
            position_ok && clock_ok && in_range
        })
        .collect();
    if !bad_position.is_empty() {
        warnings.push(
            Warning::caution(
                "position_invalid",
                format!(
                "{} of {n} samples have no valid position (not finite, latitude beyond ±90°, or \
                 deep below the surface) and are left out of the fit",
                bad_position.len()
            ),
            )
            .at(sample_list(&bad_position))
            .with("samples_bad", bad_position.len())
            .with("samples", n),
        );
    }
    if !bad_time.is_empty() {
        warnings.push(
            Warning::caution(
                "utc_invalid",
                format!(
                    "{} of {n} samples have no valid UTC time and are left out of the fit",
                    bad_time.len()
                ),
            )
            .at(sample_list(&bad_time))
            .with("samples_bad", bad_time.len())
            .with("samples", n),
        );
    }
    if !clock_unset.is_empty() {
        warnings.push(
            Warning::caution(
                "utc_clock_unset",
                format!(
                    "{} of {n} samples have a UTC time before 1980-01-07 (the first is {}) while \
                 later samples have a real date: the receiver's clock was not set yet, so these \
                 samples are left out of the fit",
                    clock_unset.len(),
                    igrf::format_utc(times[clock_unset[0]])
                ),
            )
            .at(sample_list(&clock_unset))
            .with("samples_bad", clock_unset.len())
            .with("samples", n),
        );
    } else if !some_clock_set && n > 0 {
        warnings.push(Warning::fault(
            "utc_before_gps",
            format!(
            "every UTC time in the log is before 1980-01-07 (the first is {}): if the receiver \
             had no fix, the IGRF field of that date is wrong by hundreds of nT; give the survey \
             date with --site LAT,LON,HEIGHT_M --time T instead",
            igrf::format_utc(times[0])
        ),
        ));
    }
    if !out_of_range.is_empty() {
        let k = out_of_range[0];
        warnings.push(
            Warning::caution(
                "utc_out_of_range",
                format!(
                    "{} of {n} samples have a UTC time outside {} (the first is {}, decimal year \
                 {:.3}; a receiver without a fix often logs 1970 or 1980) and are left out of \
                 the fit",
                    out_of_range.len(),
                    igrf::VALIDITY,
                    igrf::format_utc(times[k]),
                    years[k]
                ),
            )
            .at(sample_list(&out_of_range))
            .with("samples_bad", out_of_range.len())
            .with("samples", n),
        );
    }
    let mut values = vec![Vector3::repeat(f64::NAN); n];
    let mut k = 0;
    while k < n {
        if !usable[k] {
            k += 1;
            continue;
        }
        let start = k;
        while k < n && usable[k] {
            k += 1;
        }
        let run = igrf::b_ned_track(&positions[start..k], &years[start..k])?;
        for w in run.warnings {
            if !warnings.contains(&w) {
                warnings.push(w);
            }
        }
        values[start..k].copy_from_slice(&run.value);
    }
    let first = usable.iter().position(|&u| u);
    let last = usable.iter().rposition(|&u| u);
    let first_last = match (first, last) {
        (Some(a), Some(b)) => ((times[a], years[a]), (times[b], years[b])),
        _ => ((f64::NAN, f64::NAN), (f64::NAN, f64::NAN)),
    };
    Ok((values, first_last))
}

/// One day after the GPS epoch (1980-01-06T00:00Z), Unix seconds: earlier log times are taken as
/// a receiver clock that was not set.
const CLOCK_SET_AFTER_UNIX_S: f64 = 315_964_800.0 + 86_400.0;

/// The mean vector and mean magnitude over the usable samples, and how many distinct usable
/// vectors there are (a finite constant counts once).
fn mean_over_finite(field: &ReferenceField) -> (Vector3<f64>, f64, usize) {
    let (sum, sum_f, count) = match field {
        ReferenceField::Constant(v) => {
            if v.iter().all(|c| c.is_finite()) {
                (*v, v.norm(), 1)
            } else {
                (Vector3::zeros(), 0.0, 0)
            }
        }
        ReferenceField::PerSample(values) => values
            .iter()
            .filter(|v| v.iter().all(|c| c.is_finite()))
            .fold((Vector3::zeros(), 0.0, 0), |(s, f, c), v| {
                (s + v, f + v.norm(), c + 1)
            }),
    };
    if count == 0 {
        return (Vector3::repeat(f64::NAN), f64::NAN, 0);
    }
    (sum / count as f64, sum_f / count as f64, count)
}

/// A compact list of sample indices for a warning's location: `samples 3, 10..20, 35 (and 4
/// more ranges)`.
fn sample_list(indices: &[usize]) -> String {
    let mut ranges: Vec<(usize, usize)> = Vec::new();
    for &k in indices {
        match ranges.last_mut() {
            Some((_, end)) if *end + 1 == k => *end = k,
            _ => ranges.push((k, k)),
        }
    }
    let shown: Vec<String> = ranges
        .iter()
        .take(5)
        .map(|&(a, b)| {
            if a == b {
                a.to_string()
            } else {
                format!("{a}..={b}")
            }
        })
        .collect();
    let mut text = format!("samples {}", shown.join(", "));
    if ranges.len() > 5 {
        text.push_str(&format!(" (and {} more ranges)", ranges.len() - 5));
    }
    text
}

/// The field as the estimator takes it.
pub fn fit_reference(field: &ReferenceField) -> crate::fit::Reference<'_> {
    match field {
        ReferenceField::Constant(v) => crate::fit::Reference::Constant(*v),
        ReferenceField::PerSample(v) => crate::fit::Reference::PerSample(v),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::Geodetic;
    use nalgebra::UnitQuaternion;

    fn log_of(n: usize) -> Log {
        Log {
            time_s: (0..n).map(|k| k as f64 * 0.01).collect(),
            mag_body_nt: vec![Vector3::new(20_000.0, 1000.0, 40_000.0); n],
            q_ned_from_body: vec![UnitQuaternion::identity(); n],
            ..Log::default()
        }
    }

    fn spec(choice: ReferenceChoice) -> ReferenceSpec {
        ReferenceSpec {
            choice,
            total_field_nt: None,
        }
    }

    #[test]
    fn constant_enu_is_swapped_to_ned() {
        let log = log_of(3);
        let enu = [-2515.9, 35088.5, -34021.3];
        let r = resolve(&log, &spec(ReferenceChoice::ConstantEnu { enu_nt: enu })).unwrap();
        let (field, record) = r.value;
        assert_eq!(field.at(2), Vector3::new(35088.5, -2515.9, 34021.3));
        assert_eq!(record.kind, "constant_enu");
        assert_eq!(record.mean_ned_nt, [35088.5, -2515.9, 34021.3]);
        assert!(record.model.is_none());
        let ned = resolve(
            &log,
            &spec(ReferenceChoice::ConstantNed {
                ned_nt: [35088.5, -2515.9, 34021.3],
            }),
        )
        .unwrap();
        assert_eq!(ned.value.0, field);
    }

    #[test]
    fn bad_constants_are_refused() {
        let log = log_of(3);
        for v in [[0.0, 0.0, 0.0], [f64::NAN, 1.0, 2.0]] {
            let e = resolve(&log, &spec(ReferenceChoice::ConstantNed { ned_nt: v })).unwrap_err();
            assert!(e.message.contains("ned_nt"), "{}", e.message);
        }
    }

    #[test]
    fn columns_are_used_and_flagged() {
        let mut log = log_of(4);
        let mut cols = vec![Vector3::new(30_000.0, 0.0, 40_000.0); 4];
        cols[2] = Vector3::new(f64::NAN, 0.0, 0.0);
        log.reference_ned_nt = Some(cols.clone());
        let r = resolve(&log, &spec(ReferenceChoice::Auto)).unwrap();
        let (field, record) = &r.value;
        assert_eq!(record.kind, "columns");
        assert_eq!(record.requested.choice, ReferenceChoice::Auto);
        assert!(!field.is_finite_at(2));
        assert!(field.is_finite_at(3));
        assert_eq!(record.samples_without_reference, 1);
        assert_eq!(record.mean_f_nt, 50_000.0);
        assert_eq!(r.warnings.len(), 1);
        assert_eq!(r.warnings[0].location.as_deref(), Some("samples 2"));

        log.reference_ned_nt = Some(cols[..3].to_vec());
        let e = resolve(&log, &spec(ReferenceChoice::Columns)).unwrap_err();
        assert!(e.message.contains("3 rows"), "{}", e.message);
        log.reference_ned_nt = None;
        let e = resolve(&log, &spec(ReferenceChoice::Columns)).unwrap_err();
        assert!(e.message.contains("--site"), "{}", e.message);
    }

    #[test]
    fn an_owned_log_gives_its_columns_to_the_field() {
        let mut log = log_of(4);
        let cols: Vec<_> = (0..4)
            .map(|k| Vector3::new(30_000.0 + k as f64, 0.0, 40_000.0))
            .collect();
        log.reference_ned_nt = Some(cols.clone());
        let borrowed = resolve(&log, &spec(ReferenceChoice::Auto)).unwrap();
        let owned = resolve_owned(&mut log, &spec(ReferenceChoice::Auto)).unwrap();
        assert!(log.reference_ned_nt.is_none(), "the columns were moved");
        assert_eq!(owned.value.1.kind, "columns");
        assert_eq!(owned.value.1.mean_f_nt, borrowed.value.1.mean_f_nt);
        for k in 0..4 {
            assert_eq!(owned.value.0.at(k), cols[k]);
            assert_eq!(borrowed.value.0.at(k), cols[k]);
        }
        // With the columns taken, the automatic choice no longer sees them.
        assert!(resolve_owned(&mut log, &spec(ReferenceChoice::Auto)).is_err());
    }

    #[test]
    fn auto_without_anything_lists_the_choices() {
        let mut log = log_of(2);
        log.position = Some(vec![
            Geodetic {
                lat_rad: 0.5,
                lon_rad: 2.0,
                height_m: 0.0
            };
            2
        ]);
        let e = resolve(&log, &ReferenceSpec::default()).unwrap_err();
        assert!(
            e.message.contains("a position but no UTC time"),
            "{}",
            e.message
        );
        assert!(e.message.contains("--reference-enu"), "{}", e.message);
        assert!(e.message.contains("igrf_site"), "{}", e.message);
    }

    #[test]
    fn total_field_keeps_the_direction() {
        let log = log_of(2);
        let s = ReferenceSpec {
            choice: ReferenceChoice::ConstantNed {
                ned_nt: [30_000.0, 0.0, 40_000.0],
            },
            total_field_nt: Some(51_000.0),
        };
        let r = resolve(&log, &s).unwrap();
        let (field, record) = r.value;
        assert!((field.at(0) - Vector3::new(30_600.0, 0.0, 40_800.0)).norm() < 1e-9);
        assert_eq!(record.unscaled_mean_f_nt, Some(50_000.0));
        assert!((record.mean_f_nt - 51_000.0).abs() < 1e-9);
        assert!(r.warnings.is_empty());
        let s = ReferenceSpec {
            total_field_nt: Some(0.51),
            ..s
        };
        let r = resolve(&log, &s).unwrap();
        assert!(r.warnings[0].message.contains("in nT"), "{:?}", r.warnings);
        let s = ReferenceSpec {
            total_field_nt: Some(-1.0),
            ..s
        };
        assert!(resolve(&log, &s).is_err());
    }

    #[test]
    fn spec_round_trips_through_json() {
        let s = ReferenceSpec {
            choice: ReferenceChoice::IgrfSite {
                lat_deg: 28.2,
                lon_deg: 112.9,
                height_m: 50.0,
                time: "2026-05-01T12:00Z".into(),
            },
            total_field_nt: Some(48_000.0),
        };
        let json = serde_json::to_string(&s).unwrap();
        assert!(json.contains("\"kind\":\"igrf_site\""), "{json}");
        let back: ReferenceSpec = serde_json::from_str(&json).unwrap();
        assert_eq!(back, s);
        let auto: ReferenceSpec = serde_json::from_str(r#"{"kind":"auto"}"#).unwrap();
        assert_eq!(auto, ReferenceSpec::default());
        let enu: ReferenceSpec =
            serde_json::from_str(r#"{"kind":"constant_enu","enu_nt":[1,2,3]}"#).unwrap();
        assert_eq!(
            enu.choice,
            ReferenceChoice::ConstantEnu {
                enu_nt: [1.0, 2.0, 3.0]
            }
        );
    }

    #[test]
    fn sample_lists_are_compact() {
        assert_eq!(sample_list(&[1, 2, 3, 7]), "samples 1..=3, 7");
        let many: Vec<usize> = (0..20).map(|k| 3 * k).collect();
        assert_eq!(
            sample_list(&many),
            "samples 0, 3, 6, 9, 12 (and 15 more ranges)"
        );
    }
}
