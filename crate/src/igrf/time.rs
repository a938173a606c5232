//! UTC times and decimal years, the two ways a user gives the date of a reference field.
//!
//! A *decimal year* is the year plus the elapsed fraction of that calendar year:
//! `Y + (t − t_Y) / (t_{Y+1} − t_Y)` with `t_Y` the instant 1 January of year `Y`, 00:00 UTC. A
//! leap year therefore has 366 days in its denominator. This is the time argument of the IGRF
//! coefficient tables. Unix seconds count SI seconds since 1970-01-01T00:00Z without leap seconds,
//! as every log format here does; a leap second changes a decimal year by 3e-8, far below anything
//! the model can resolve.
//!
//! Accepted text forms (see [`parse_utc`]): ISO 8601 calendar dates `2026-05-01`, date-times
//! `2026-05-01T12:00Z`, `2026-05-01T12:00:00.5+02:00` (a space may replace the `T`; a date-time
//! without a zone is taken as UTC), and decimal years `2026.33` or `2026`.

use crate::error::{Error, Result};

const SECONDS_PER_DAY: f64 = 86_400.0;

/// The time forms [`parse_utc`] accepts, quoted in its error messages.
pub const ACCEPTED_TIME_FORMS: &str = "an ISO 8601 UTC date or date-time such as 2026-05-01, \
    2026-05-01T12:00Z or 2026-05-01T12:00:00.5+02:00, or a decimal year such as 2026.33";

/// Days since 1970-01-01 of a proleptic Gregorian date (H. Hinnant's `days_from_civil`).
fn days_from_civil(year: i64, month: i64, day: i64) -> i64 {
    let y = if month <= 2 { year - 1 } else { year };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (month + 9) % 12;
    let doy = (153 * mp + 2) / 5 + day - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// The proleptic Gregorian year containing a day counted from 1970-01-01 (H. Hinnant's
/// `civil_from_days`, year only).
fn year_from_days(days: i64) -> i64 {
    let (year, _, _) = civil_from_days(days);
    year
}

/// The (year, month, day) of a day counted from 1970-01-01.
fn civil_from_days(days: i64) -> (i64, i64, i64) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    (year, month, day)
}

fn is_leap(year: i64) -> bool {
    (year % 4 == 0 && year % 100 != 0) || year % 400 == 0
}

fn days_in_month(year: i64, month: i64) -> i64 {
    match month {
        1 | 3 | 5 | 7 | 8 | 10 | 12 => 31,
        4 | 6 | 9 | 11 => 30,
        _ if is_leap(year) => 29,
        _ => 28,
    }
}

/// The Unix time of 1 January of `year`, 00:00 UTC.
fn unix_s_of_year_start(year: i64) -> f64 {
    days_from_civil(year, 1, 1) as f64 * SECONDS_PER_DAY
}

/// The decimal year of a Unix time (seconds since 1970-01-01T00:00Z). Not finite in, not finite
/// out.
pub fn decimal_year_from_unix_s(t: f64) -> f64 {
    if !t.is_finite() || t.abs() > 1e14 {
        return f64::NAN;
    }
    let year = year_from_days((t / SECONDS_PER_DAY).floor() as i64);
    let start = unix_s_of_year_start(year);
    let end = unix_s_of_year_start(year + 1);
    year as f64 + (t - start) / (end - start)
}

/// The Unix time of a decimal year, the inverse of [`decimal_year_from_unix_s`].
pub fn unix_s_from_decimal_year(decimal_year: f64) -> f64 {
    if !decimal_year.is_finite() || decimal_year.abs() > 1e9 {
        return f64::NAN;
    }
    let year = decimal_year.floor();
    let start = unix_s_of_year_start(year as i64);
    let end = unix_s_of_year_start(year as i64 + 1);
    start + (decimal_year - year) * (end - start)
}

/// Formats a Unix time as ISO 8601 UTC, `2026-05-01T12:00:00Z`, with milliseconds when the time
/// has a fractional second (`2026-05-01T12:00:00.500Z`).
pub fn format_utc(t: f64) -> String {
    if !t.is_finite() || t.abs() > 1e14 {
        return format!("{t}");
    }
    let ms_total = (t * 1000.0).round() as i64;
    let days = ms_total.div_euclid(86_400_000);
    let ms_of_day = ms_total.rem_euclid(86_400_000);
    let (year, month, day) = civil_from_days(days);
    let hour = ms_of_day / 3_600_000;
    let minute = ms_of_day / 60_000 % 60;
    let second = ms_of_day / 1000 % 60;
    let ms = ms_of_day % 1000;
    if ms == 0 {
        format!("{year:04}-{month:02}-{day:02}T{hour:02}:{minute:02}:{second:02}Z")
    } else {
        format!("{year:04}-{month:02}-{day:02}T{hour:02}:{minute:02}:{second:02}.{ms:03}Z")
    }
}

/// Reads a time given as text and returns it as Unix seconds (UTC).
///
/// Accepts ISO 8601 dates (`2026-05-01`, midnight UTC), date-times with minutes or seconds and an
/// optional fraction (`2026-05-01T12:00`, `2026-05-01 12:00:00.5`), each with an optional zone
/// (`Z`, `+02:00`, `-0500`, `+02`; none means UTC), and decimal years (`2026.33`, `2026`).
pub fn parse_utc(s: &str) -> Result<f64> {
    let text = s.trim();
    let fail = |why: &str| {
        Error::invalid(format!(
            "could not read the time \"{text}\": {why}; give {ACCEPTED_TIME_FORMS}"
        ))
    };
    if text.is_empty() {
        return Err(fail("it is empty"));
    }
    if is_decimal_year(text) {
        let year: f64 = text
            .parse()
            .map_err(|_| fail("it is not a valid decimal year"))?;
        return Ok(unix_s_from_decimal_year(year));
    }
    let bytes = text.as_bytes();
    let digits = |from: usize, n: usize| -> Option<i64> {
        let part = bytes.get(from..from + n)?;
        if part.iter().all(u8::is_ascii_digit) {
            std::str::from_utf8(part).ok()?.parse().ok()
        } else {
            None
        }
    };
    let date_shape = bytes.len() >= 10 && bytes[4] == b'-' && bytes[7] == b'-';
    let (year, month, day) = match (date_shape, digits(0, 4), digits(5, 2), digits(8, 2)) {
        (true, Some(y), Some(m), Some(d)) => (y, m, d),
        _ => return Err(fail("it does not start with a date YYYY-MM-DD")),
    };
    if !(1..=12).contains(&month) {
        return Err(fail(&format!("month {month} is not between 1 and 12")));
    }
    if day < 1 || day > days_in_month(year, month) {
        return Err(fail(&format!(
            "day {day} does not exist in {year:04}-{month:02}"
        )));
    }
    let mut seconds_of_day = 0.0;
    let mut rest = &text[10..];
    if !rest.is_empty() {
        let Some(after) = rest.strip_prefix(['T', 't', ' ']) else {
            return Err(fail("the date must be followed by 'T' and a time HH:MM"));
        };
        let b = after.as_bytes();
        let two = |from: usize| -> Option<i64> {
            let part = b.get(from..from + 2)?;
            if part.iter().all(u8::is_ascii_digit) {
                Some(i64::from(part[0] - b'0') * 10 + i64::from(part[1] - b'0'))
            } else {
                None
            }
        };
        let (hour, minute) = match (two(0), b.get(2), two(3)) {
            (Some(h), Some(b':'), Some(m)) => (h, m),
            _ => return Err(fail("the time of day must be written HH:MM")),
        };
        let mut used = 5;
        let mut second = 0.0;
        if b.get(5) == Some(&b':') {
            let Some(whole) = two(6) else {
                return Err(fail("the seconds must be written :SS"));
            };
            used = 8;
            let mut frac_end = used;
            if matches!(b.get(8), Some(b'.') | Some(b',')) {
                frac_end = 9;
                while b.get(frac_end).is_some_and(u8::is_ascii_digit) {
                    frac_end += 1;
                }
                if frac_end == 9 {
                    return Err(fail("the decimal point after the seconds has no digits"));
                }
            }
            let frac: f64 = if frac_end > 8 {
                format!("0.{}", &after[9..frac_end]).parse().unwrap_or(0.0)
            } else {
                0.0
            };
            second = whole as f64 + frac;
            used = frac_end;
        }
        if hour > 24 || (hour == 24 && (minute != 0 || second != 0.0)) {
            return Err(fail(&format!("hour {hour} is not between 0 and 23")));
        }
        if minute > 59 {
            return Err(fail(&format!("minute {minute} is not between 0 and 59")));
        }
        // A leap second (:60) is accepted and lands on the next minute, as Unix time does.
        if second >= 61.0 {
            return Err(fail(&format!("second {second} is not between 0 and 60")));
        }
        seconds_of_day = (hour * 3600 + minute * 60) as f64 + second;
        rest = &after[used..];
    }
    let offset_s = parse_zone(rest).ok_or_else(|| {
        fail(&format!(
            "\"{rest}\" is not a time zone; write Z for UTC or an offset such as +02:00"
        ))
    })?;
    Ok(days_from_civil(year, month, day) as f64 * SECONDS_PER_DAY + seconds_of_day - offset_s)
}

/// True for `2026`, `2026.`, `2026.33`: four digits, optionally a point and digits.
fn is_decimal_year(text: &str) -> bool {
    let (whole, frac) = match text.split_once('.') {
        Some((w, f)) => (w, f),
        None => (text, ""),
    };
    whole.len() == 4
        && whole.bytes().all(|c| c.is_ascii_digit())
        && frac.bytes().all(|c| c.is_ascii_digit())
}

/// The offset of a zone designator east of UTC in seconds: `""` and `Z` are 0, `+02:00`, `+0200`
/// and `+02` are 7200. `None` when the text is not a zone.
fn parse_zone(zone: &str) -> Option<f64> {
    if zone.is_empty() || zone == "Z" || zone == "z" {
        return Some(0.0);
    }
    let sign = match zone.as_bytes()[0] {
        b'+' => 1.0,
        b'-' => -1.0,
        _ => return None,
    };
    let body = zone[1..].replace(':', "");
    if !body.bytes().all(|c| c.is_ascii_digit()) || !(body.len() == 2 || body.len() == 4) {
        return None;
    }
    let hours: f64 = body[..2].parse().ok()?;
    let minutes: f64 = if body.len() == 4 {
        body[2..].parse().ok()?
    } else {
        0.0
    };
    if hours > 18.0 || minutes > 59.0 {
        return None;
    }
    Some(sign * (hours * 3600.0 + minutes * 60.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_documented_forms() {
        let noon = 1_777_636_800.0; // 2026-05-01T12:00:00Z
        assert_eq!(parse_utc("2026-05-01T12:00Z").unwrap(), noon);
        assert_eq!(parse_utc("2026-05-01T12:00").unwrap(), noon);
        assert_eq!(parse_utc("2026-05-01 12:00:00Z").unwrap(), noon);
        assert_eq!(
            parse_utc("2026-05-01T14:00:00.5+02:00").unwrap(),
            noon + 0.5
        );
        assert_eq!(parse_utc("2026-05-01T07:00-0500").unwrap(), noon);
        assert_eq!(parse_utc("2026-05-01").unwrap(), noon - 43_200.0);
        assert_eq!(parse_utc("1970-01-01T00:00Z").unwrap(), 0.0);
        let y = decimal_year_from_unix_s(parse_utc("2026.33").unwrap());
        assert!((y - 2026.33).abs() < 1e-12);
        assert_eq!(parse_utc("2026").unwrap(), parse_utc("2026-01-01").unwrap());
    }

    #[test]
    fn refuses_with_the_reason_and_the_accepted_forms() {
        for (bad, why) in [
            ("", "empty"),
            ("2026-13-01", "month 13"),
            ("2025-02-29", "day 29"),
            ("2026-05-01T25:00Z", "hour 25"),
            ("2026-05-01T12:61Z", "minute 61"),
            ("2026-05-01T12:00 CET", "time zone"),
            ("May 1 2026", "YYYY-MM-DD"),
            ("2026-05-01T12", "HH:MM"),
        ] {
            let e = parse_utc(bad).unwrap_err();
            assert!(e.message.contains(why), "{bad}: {}", e.message);
            assert!(e.message.contains("2026-05-01T12:00Z"), "{}", e.message);
        }
    }

    #[test]
    fn decimal_years_count_the_days_of_each_year() {
        assert_eq!(
            decimal_year_from_unix_s(parse_utc("2024-01-01").unwrap()),
            2024.0
        );
        // 2024 is a leap year: 1 July is day 182 of 366.
        let july = decimal_year_from_unix_s(parse_utc("2024-07-01").unwrap());
        assert!((july - (2024.0 + 182.0 / 366.0)).abs() < 1e-12);
        let july = decimal_year_from_unix_s(parse_utc("2025-07-01").unwrap());
        assert!((july - (2025.0 + 181.0 / 365.0)).abs() < 1e-12);
        let old = decimal_year_from_unix_s(parse_utc("1900-03-01").unwrap());
        assert!((old - (1900.0 + 59.0 / 365.0)).abs() < 1e-12);
        for y in [1900.0, 1969.999, 2000.5, 2026.33, 2034.99] {
            assert!((decimal_year_from_unix_s(unix_s_from_decimal_year(y)) - y).abs() < 1e-11);
        }
        assert!(decimal_year_from_unix_s(f64::NAN).is_nan());
    }

    #[test]
    fn formats_utc() {
        assert_eq!(format_utc(1_777_636_800.0), "2026-05-01T12:00:00Z");
        assert_eq!(format_utc(1_777_636_800.25), "2026-05-01T12:00:00.250Z");
        assert_eq!(format_utc(-1.0), "1969-12-31T23:59:59Z");
    }
}
