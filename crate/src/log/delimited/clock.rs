//! The log clock and UTC of delimited text, from the time column and the day columns.
//!
//! A numeric time column is read in the unit given, named (`time_ms`) or guessed from its
//! magnitude (Unix seconds, milliseconds or microseconds since 1970 are absolute; PX4's
//! `timestamp` is µs; anything else seconds). ISO 8601 text is UTC itself. With the day of each
//! row from `YEAR` + `DOY` or a `DATE` column, the time column is the time of day (seconds past
//! midnight, or `hh:mm:ss` text): UTC = the row's midnight + the time of day, and the log clock
//! counts seconds from 00:00 UTC of the first row's day, so it stays monotonic across midnight.
//! Rows whose day is invalid (a year outside 1900–2199, a day that does not exist) are dropped.

use super::rows::SlotKind;
use super::{hint, Layout};
use crate::error::Warning;
use crate::log::mapping::{self, Role};
use crate::log::units::{self, AnyUnit, TimeUnit, UnitChoice, UnitSource};
use crate::log::ReadOptions;

/// What the clock is computed from: the parsed slot values of the mapped columns.
pub(crate) struct ClockInput<'a> {
    pub layout: &'a Layout,
    pub options: &'a ReadOptions,
    /// One vector per slot, `count` values each.
    pub values: &'a [Vec<f64>],
    pub kinds: &'a [SlotKind],
    /// The role of each slot.
    pub roles: &'a [Role],
    pub count: usize,
}

/// The log clock, seconds.
pub(crate) struct Clock {
    /// Empty when [`Self::time_column`] says where it is.
    pub time_s: Vec<f64>,
    /// When the log clock is the time column itself times a factor (a relative time in any
    /// unit, the common case): its slot and the factor. The caller takes the column instead of
    /// this copying it (8 bytes a row of fresh memory).
    pub time_column: Option<(usize, f64)>,
    /// UTC as Unix seconds, when the file gives absolute time.
    pub utc_unix_s: Option<Vec<f64>>,
    /// The unit the time column was read in.
    pub unit: Option<UnitChoice>,
}

/// Compute the log clock and UTC; rows without a valid day get `keep[i] = false`.
pub(crate) fn log_clock(
    input: &ClockInput,
    keep: &mut [bool],
    warnings: &mut Vec<Warning>,
    provenance: &mut Vec<String>,
) -> Clock {
    let ClockInput {
        layout,
        options,
        values: v,
        kinds,
        roles,
        count,
    } = *input;
    let m = &layout.mapping;
    let names = mapping::list_names(&layout.columns);
    let slot = |role: Role| roles.iter().position(|r| *r == role);
    let mut time_unit: Option<UnitChoice> = None;
    let mut time_column = None;
    // Time: the log clock in seconds, and UTC when the file gives absolute time.
    let mut utc: Option<Vec<f64>> = None;
    // The Unix seconds of each row's midnight, from YEAR + DOY or a DATE column.
    let day_start: Option<(Vec<f64>, String)> =
        match (slot(Role::Year), slot(Role::Doy), slot(Role::Date)) {
            (Some(y), Some(d), _) => Some((
                (0..count)
                    .map(|i| units::year_doy_to_unix_s(v[y][i], v[d][i]).unwrap_or(f64::NAN))
                    .collect(),
                format!(
                    "{} + {}",
                    layout.columns[m.column(Role::Year).unwrap_or(0)].name,
                    layout.columns[m.column(Role::Doy).unwrap_or(0)].name
                ),
            )),
            (_, _, Some(s)) => Some((
                v[s].clone(),
                layout.columns[m.column(Role::Date).unwrap_or(0)]
                    .name
                    .clone(),
            )),
            _ => None,
        };
    let time_s: Vec<f64> = match slot(Role::Time) {
        None => {
            warnings.push(Warning::caution(
                "no_time_column",
                format!(
                "no time column was found (columns are: {names}); samples are numbered 0, 1, 2, … \
                 as seconds; map one with --map time=NAME"
            ),
            ));
            if let Some((days, from)) = &day_start {
                warnings.push(Warning::caution(
                    "date_without_time",
                    format!(
                    "the rows have a date ({from}) but no time of day; UTC is taken as midnight \
                     of each row's date"
                ),
                ));
                utc = Some(days.clone());
            }
            (0..count).map(|i| i as f64).collect()
        }
        Some(s) if kinds[s] == SlotKind::IsoTime => {
            let t0 = v[s][0];
            utc = Some(v[s].clone());
            time_unit = Some(UnitChoice::certain(
                "iso8601",
                "ISO 8601 date-time",
                UnitSource::Fixed,
                "date-time text".into(),
            ));
            provenance.push(
                "time from ISO 8601 date-times; the log clock starts at the first row".into(),
            );
            v[s].iter().map(|t| t - t0).collect()
        }
        Some(s) => {
            let col = m.column(Role::Time).unwrap_or(0);
            let col_name = layout.columns[col].name.clone();
            let named = match hint(layout, Role::Time) {
                Some(AnyUnit::Time(u)) => Some(u),
                _ => None,
            };
            // The median of a subsample is as good for telling units apart, and needs no copy
            // of the whole column.
            let step = (count / 20_000).max(1);
            let sampled: Vec<f64> = v[s].iter().step_by(step).copied().collect();
            let med = units::median(&sampled);
            let clock = kinds[s] == SlotKind::Clock;
            let (unit, choice) = if clock {
                (
                    TimeUnit::S,
                    UnitChoice::certain(
                        "s",
                        "hh:mm:ss",
                        UnitSource::Fixed,
                        format!("{col_name}: time of day text"),
                    ),
                )
            } else if let Some(u) = options.time_unit {
                let c = UnitChoice::certain(
                    u.names().0,
                    u.names().1,
                    UnitSource::Given,
                    "given".into(),
                );
                (u, c)
            } else if let Some(u) = named {
                let c = UnitChoice::certain(
                    u.names().0,
                    u.names().1,
                    UnitSource::Named,
                    col_name.clone(),
                );
                (u, c)
            } else if day_start.is_some() {
                // With a date, a numeric time is the time of day: seconds past midnight.
                let c = UnitChoice {
                    unit: "s".into(),
                    symbol: "s".into(),
                    source: UnitSource::Guessed,
                    confidence: 0.9,
                    evidence: "seconds past midnight".into(),
                    reason: format!(
                        "{col_name} is the time of day beside a date: seconds past midnight \
                         (median {})",
                        units::short_number(med)
                    ),
                };
                (TimeUnit::S, c)
            } else {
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
                warnings.push(
                    Warning::caution(
                        "time_unit_guessed",
                        format!(
                            "the time unit is not in the name; read as {guessed:?} (median value \
                         {med}); give --time-unit (s, ms, us, ns, unix) if that is wrong"
                        )
                        .to_lowercase(),
                    )
                    .at(format!("column {col_name}"))
                    .with("unit", format!("{guessed:?}").to_lowercase())
                    .with("median", med),
                );
                let c = UnitChoice {
                    unit: guessed.names().0.into(),
                    symbol: guessed.names().1.into(),
                    source: UnitSource::Guessed,
                    confidence: if abs_unit.is_some() { 0.8 } else { 0.5 },
                    evidence: format!("median {}", units::short_number(med)),
                    reason: format!("the median time value is {med}"),
                };
                (guessed, c)
            };
            time_unit = Some(choice);
            let k = unit.to_s();
            let scaled = || -> Vec<f64> { v[s].iter().map(|x| x * k).collect() };
            let absolute = unit == TimeUnit::UnixS || (med * k > 9e8 && med * k < 4e9);
            if let Some((days, from)) = &day_start {
                let t = scaled();
                // UTC = the row's midnight + the time of day; the log clock counts from the
                // midnight of the first row's day, so it stays monotonic across midnight.
                let mut bad = 0usize;
                let u: Vec<f64> = (0..count)
                    .map(|i| {
                        let x = days[i] + t[i];
                        if !x.is_finite() {
                            bad += 1;
                            keep[i] = false;
                        }
                        x
                    })
                    .collect();
                if bad > 0 {
                    warnings.push(
                        Warning::caution(
                            "invalid_dates_dropped",
                            format!(
                                "{bad} rows have no valid date (a year outside 1900–2199 or a day \
                             that does not exist) and were dropped"
                            ),
                        )
                        .at(format!("columns {from}"))
                        .with("rows", bad),
                    );
                }
                let day0 = days.iter().copied().find(|d| d.is_finite()).unwrap_or(0.0);
                provenance.push(format!(
                    "UTC from {from} (the date) + {col_name} (the time of day); the log clock \
                     counts seconds from 00:00 UTC of the first day"
                ));
                let clock: Vec<f64> = u.iter().map(|x| x - day0).collect();
                utc = Some(u);
                clock
            } else if absolute {
                let t = scaled();
                utc = Some(t.clone());
                let t0 = t[0];
                provenance.push(
                    "time is absolute (Unix epoch); the log clock starts at the first row".into(),
                );
                t.iter().map(|x| x - t0).collect()
            } else {
                time_column = Some((s, k));
                Vec::new()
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

    Clock {
        time_s,
        time_column,
        utc_unix_s: utc,
        unit: time_unit,
    }
}
