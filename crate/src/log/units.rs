//! Units met at the edge, their guesses, and ISO 8601 date-times.
//!
//! Inside the crate the field is in nT, angles in radians and time in seconds. Files use
//! nanotesla (geophysics), microtesla (hobby tools), milligauss (ArduPilot, 1 mG = 100 nT),
//! gauss (PX4, 1 G = 1e5 nT) and tesla (ROS). The magnetometer unit is guessed from the median
//! field magnitude: the geomagnetic intensity is 20 000–70 000 nT everywhere on Earth, so the five
//! candidate units give disjoint bands of plausible medians.
//!
//! Dates and times come as ISO 8601 date-times, calendar dates alone (`2020-06-29`,
//! `2020/06/29`, `20200629`), times of day (`13:50:20.5`), a year with a day of the year (survey
//! `YEAR` + `DOY`), or GPS week and milliseconds. [`ChosenUnits`] records which unit a reader used
//! for each quantity, whether given, named in the columns or guessed, with its evidence; it goes
//! into the provenance, `magcomp inspect` and the page's mapping step.

use crate::error::Warning;

/// A magnetic field unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MagUnit {
    /// Nanotesla.
    Nt,
    /// Microtesla.
    Ut,
    /// Milligauss (ArduPilot).
    Mg,
    /// Gauss (PX4).
    G,
    /// Tesla (ROS).
    T,
}

impl MagUnit {
    pub const ALL: [MagUnit; 5] = [
        MagUnit::Nt,
        MagUnit::Ut,
        MagUnit::Mg,
        MagUnit::G,
        MagUnit::T,
    ];

    /// Nanotesla per unit.
    pub fn to_nt(self) -> f64 {
        match self {
            MagUnit::Nt => 1.0,
            MagUnit::Ut => 1e3,
            MagUnit::Mg => 100.0,
            MagUnit::G => 1e5,
            MagUnit::T => 1e9,
        }
    }

    pub fn symbol(self) -> &'static str {
        match self {
            MagUnit::Nt => "nT",
            MagUnit::Ut => "uT",
            MagUnit::Mg => "mG",
            MagUnit::G => "G",
            MagUnit::T => "T",
        }
    }

    /// Parse a unit written by a person or a file: `nT`, `uT`, `µT`, `mG`, `mGauss`, `G`, `Ga`,
    /// `gauss`, `T`, `tesla` (case-insensitive except that a lone `mg`/`MG` is milligauss).
    pub fn parse(text: &str) -> Option<MagUnit> {
        let t = text.trim().to_ascii_lowercase();
        let t = t.replace('µ', "u").replace('μ', "u");
        Some(match t.as_str() {
            "nt" | "nanotesla" | "gamma" => MagUnit::Nt,
            "ut" | "microtesla" | "mut" => MagUnit::Ut,
            "mg" | "mga" | "mgauss" | "milligauss" => MagUnit::Mg,
            "g" | "ga" | "gauss" => MagUnit::G,
            "t" | "tesla" => MagUnit::T,
            _ => return None,
        })
    }
}

/// An angle unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum AngleUnit {
    Deg,
    Rad,
}

impl AngleUnit {
    pub fn to_rad(self) -> f64 {
        match self {
            AngleUnit::Deg => std::f64::consts::PI / 180.0,
            AngleUnit::Rad => 1.0,
        }
    }

    pub fn parse(text: &str) -> Option<AngleUnit> {
        match text.trim().to_ascii_lowercase().as_str() {
            "deg" | "degree" | "degrees" | "°" => Some(AngleUnit::Deg),
            "rad" | "radian" | "radians" => Some(AngleUnit::Rad),
            _ => None,
        }
    }
}

/// A unit of a numeric time column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TimeUnit {
    S,
    Ms,
    Us,
    Ns,
    /// Seconds since 1970-01-01 UTC (the values also give the UTC time).
    UnixS,
}

impl TimeUnit {
    pub fn to_s(self) -> f64 {
        match self {
            TimeUnit::S | TimeUnit::UnixS => 1.0,
            TimeUnit::Ms => 1e-3,
            TimeUnit::Us => 1e-6,
            TimeUnit::Ns => 1e-9,
        }
    }

    pub fn parse(text: &str) -> Option<TimeUnit> {
        match text.trim().to_ascii_lowercase().as_str() {
            "s" | "sec" | "secs" | "second" | "seconds" => Some(TimeUnit::S),
            "ms" | "msec" | "millisecond" | "milliseconds" => Some(TimeUnit::Ms),
            "us" | "µs" | "usec" | "microsecond" | "microseconds" => Some(TimeUnit::Us),
            "ns" | "nanosecond" | "nanoseconds" => Some(TimeUnit::Ns),
            "unix" | "unix_s" | "epoch" | "posix" => Some(TimeUnit::UnixS),
            _ => None,
        }
    }
}

/// The band of plausible geomagnetic intensities, nT.
pub const TYPICAL_FIELD_NT: (f64, f64) = (20_000.0, 70_000.0);

/// The result of a unit guess: the unit, how sure, and a sentence saying why.
#[derive(Debug, Clone, PartialEq)]
pub struct UnitGuess {
    pub unit: MagUnit,
    /// 1 when the median falls inside the expected band, lower the further away it is.
    pub confidence: f64,
    pub reason: String,
}

/// Guess the magnetometer unit from the median vector magnitude in file units.
///
/// With `reference_intensity_nt` the unit that brings the median closest to it wins; otherwise
/// the unit that brings it into 20 000–70 000 nT. Returns a warning too when the guess is weak.
pub fn guess_mag_unit(
    median_magnitude: f64,
    reference_intensity_nt: Option<f64>,
) -> (UnitGuess, Option<Warning>) {
    let (lo, hi) = match reference_intensity_nt {
        Some(f) if f.is_finite() && f > 0.0 => (f, f),
        _ => TYPICAL_FIELD_NT,
    };
    if !(median_magnitude.is_finite() && median_magnitude > 0.0) {
        let guess = UnitGuess {
            unit: MagUnit::Nt,
            confidence: 0.0,
            reason: format!("the median |B| is {median_magnitude}, so no unit fits; assuming nT"),
        };
        let w = Warning::caution(
            "mag_unit_unknown",
            format!(
                "the magnetometer unit cannot be guessed ({}); give it with --mag-unit",
                guess.reason
            ),
        )
        .with("reason", &guess.reason);
        return (guess, Some(w));
    }
    // The distance, in decades, from the band for each unit.
    let mut scored: Vec<(MagUnit, f64)> = MagUnit::ALL
        .iter()
        .map(|&u| {
            let v = median_magnitude * u.to_nt();
            let d = if v < lo {
                (lo / v).log10()
            } else if v > hi {
                (v / hi).log10()
            } else {
                0.0
            };
            (u, d)
        })
        .collect();
    scored.sort_by(|a, b| a.1.total_cmp(&b.1));
    let (best, d_best) = scored[0];
    let d_second = scored[1].1;
    let band = match reference_intensity_nt {
        Some(f) if f.is_finite() && f > 0.0 => format!("the reference intensity {f:.0} nT"),
        _ => "the geomagnetic range 20 000–70 000 nT".to_string(),
    };
    let in_nt = median_magnitude * best.to_nt();
    let reason = format!(
        "median |B| = {median_magnitude:.6} in file units, {in_nt:.0} nT if {}, against {band}",
        best.symbol()
    );
    // Confident when the best unit is within a factor 2 of the band (0.3 decades) and the next
    // best is at least half a decade worse.
    let confidence = if d_best <= 0.3 && d_second - d_best >= 0.5 {
        1.0 - d_best
    } else {
        (0.5 - d_best).clamp(0.05, 0.5)
    };
    let warning = if confidence < 0.7 {
        Some(
            Warning::caution(
                "mag_unit_ambiguous",
                format!(
                    "the magnetometer unit is ambiguous: {reason}; next best is {} ; assuming {}. \
             Give the unit with --mag-unit (nt, ut, mg, g, t) or the site intensity with \
             --reference-intensity-nt",
                    scored[1].0.symbol(),
                    best.symbol()
                ),
            )
            .with("assumed", best.symbol())
            .with("next_best", scored[1].0.symbol()),
        )
    } else {
        None
    };
    (
        UnitGuess {
            unit: best,
            confidence,
            reason,
        },
        warning,
    )
}

/// Parse an ISO 8601 date-time (`2021-04-21T10:11:12.5Z`, `2021-04-21 10:11:12`, with an optional
/// `±hh:mm` offset) into Unix seconds. Returns the value and whether a zone was given.
pub fn parse_iso8601(text: &str) -> Option<(f64, bool)> {
    let s = text.trim().trim_matches('"').as_bytes();
    if s.len() < 10 {
        return None;
    }
    let num = |a: usize, b: usize| -> Option<i64> {
        let part = s.get(a..b)?;
        if part.is_empty() || !part.iter().all(|c| c.is_ascii_digit()) {
            return None;
        }
        std::str::from_utf8(part).ok()?.parse().ok()
    };
    let year = num(0, 4)?;
    if s[4] != b'-' || s[7] != b'-' {
        return None;
    }
    let month = num(5, 7)?;
    let day = num(8, 10)?;
    if !(1..=12).contains(&month) || !(1..=31).contains(&day) {
        return None;
    }
    let mut seconds = days_from_civil(year, month, day) as f64 * 86_400.0;
    let mut zoned = false;
    if s.len() > 10 {
        if s[10] != b'T' && s[10] != b' ' && s[10] != b't' {
            return None;
        }
        let hour = num(11, 13)?;
        if s.get(13) != Some(&b':') {
            return None;
        }
        let minute = num(14, 16)?;
        let mut i = 16;
        let mut sec = 0.0;
        if s.get(16) == Some(&b':') {
            let start = 17;
            i = start;
            while i < s.len() && (s[i].is_ascii_digit() || s[i] == b'.' || s[i] == b',') {
                i += 1;
            }
            let text = std::str::from_utf8(&s[start..i]).ok()?.replace(',', ".");
            sec = text.parse::<f64>().ok()?;
        }
        if hour > 24 || minute > 59 || !(0.0..61.0).contains(&sec) {
            return None;
        }
        seconds += hour as f64 * 3600.0 + minute as f64 * 60.0 + sec;
        let rest = &s[i..];
        if rest == b"Z" || rest == b"z" {
            zoned = true;
        } else if !rest.is_empty() {
            let sign = match rest[0] {
                b'+' => 1.0,
                b'-' => -1.0,
                _ => return None,
            };
            let r = std::str::from_utf8(&rest[1..]).ok()?.replace(':', "");
            if r.len() != 4 && r.len() != 2 {
                return None;
            }
            let oh: f64 = r.get(0..2)?.parse().ok()?;
            let om: f64 = if r.len() == 4 {
                r.get(2..4)?.parse().ok()?
            } else {
                0.0
            };
            seconds -= sign * (oh * 3600.0 + om * 60.0);
            zoned = true;
        }
    }
    Some((seconds, zoned))
}

/// Parse a calendar date alone: `2020-06-29`, `2020/06/29` or `20200629` (years 1900–2199), as
/// the Unix seconds of its midnight UTC.
pub fn parse_date(text: &str) -> Option<f64> {
    let t = text.trim().trim_matches('"').trim();
    let b = t.as_bytes();
    let digits = |s: &[u8]| !s.is_empty() && s.iter().all(|c| c.is_ascii_digit());
    let (y, m, d) = match b.len() {
        8 if digits(b) => (&t[0..4], &t[4..6], &t[6..8]),
        10 if (b[4] == b'-' && b[7] == b'-') || (b[4] == b'/' && b[7] == b'/') => {
            if !(digits(&b[0..4]) && digits(&b[5..7]) && digits(&b[8..10])) {
                return None;
            }
            (&t[0..4], &t[5..7], &t[8..10])
        }
        _ => return None,
    };
    let (y, m, d): (i64, i64, i64) = (y.parse().ok()?, m.parse().ok()?, d.parse().ok()?);
    if !(1900..2200).contains(&y)
        || !(1..=12).contains(&m)
        || !(1..=days_in_month(y, m)).contains(&d)
    {
        return None;
    }
    Some(days_from_civil(y, m, d) as f64 * 86_400.0)
}

/// The number of days of a month of the proleptic Gregorian calendar.
pub fn days_in_month(y: i64, m: i64) -> i64 {
    match m {
        4 | 6 | 9 | 11 => 30,
        2 if (y % 4 == 0 && y % 100 != 0) || y % 400 == 0 => 29,
        2 => 28,
        _ => 31,
    }
}

/// Parse a time of day `hh:mm` or `hh:mm:ss[.fff]` into seconds past midnight. Hours up to 47
/// are accepted (exports that count on past midnight); a decimal comma is read as a point.
pub fn parse_clock(text: &str) -> Option<f64> {
    let t = text.trim().trim_matches('"').trim();
    let mut parts = t.split(':');
    let (h, m, sec) = (parts.next()?, parts.next()?, parts.next());
    if parts.next().is_some() {
        return None;
    }
    let two = |s: &str| s.len() <= 2 && !s.is_empty() && s.bytes().all(|c| c.is_ascii_digit());
    if !two(h) || m.len() != 2 || !two(m) {
        return None;
    }
    let (h, m): (f64, f64) = (h.parse().ok()?, m.parse().ok()?);
    let sec = match sec {
        None => 0.0,
        Some(s) => {
            let s = s.replace(',', ".");
            let whole = s.split('.').next().unwrap_or("");
            if whole.len() != 2 || !s.bytes().all(|c| c.is_ascii_digit() || c == b'.') {
                return None;
            }
            s.parse::<f64>().ok()?
        }
    };
    if h >= 48.0 || m >= 60.0 || !(0.0..61.0).contains(&sec) {
        return None;
    }
    Some(h * 3600.0 + m * 60.0 + sec)
}

/// The Unix seconds of midnight UTC starting day `doy` (1 = 1 January) of `year`, or `None`
/// outside years 1900–2199 and days 1–366 (366 only in leap years); both must be whole numbers.
pub fn year_doy_to_unix_s(year: f64, doy: f64) -> Option<f64> {
    if year.fract() != 0.0 || doy.fract() != 0.0 || !(1900.0..2200.0).contains(&year) {
        return None;
    }
    let y = year as i64;
    let leap = (y % 4 == 0 && y % 100 != 0) || y % 400 == 0;
    let last = if leap { 366.0 } else { 365.0 };
    if !(1.0..=last).contains(&doy) {
        return None;
    }
    Some((days_from_civil(y, 1, 1) as f64 + (doy - 1.0)) * 86_400.0)
}

/// Days since 1970-01-01 of a proleptic Gregorian date (H. Hinnant's algorithm).
pub fn days_from_civil(y: i64, m: i64, d: i64) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = if y >= 0 { y } else { y - 399 } / 400;
    let yoe = y - era * 400;
    let mp = (m + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// Format Unix seconds as an ISO 8601 UTC string with milliseconds.
pub fn format_iso8601(unix_s: f64) -> String {
    if !unix_s.is_finite() {
        return "invalid".to_string();
    }
    let total_ms = (unix_s * 1000.0).round() as i64;
    let days = total_ms.div_euclid(86_400_000);
    let ms_of_day = total_ms.rem_euclid(86_400_000);
    // Civil from days (H. Hinnant).
    let z = days + 719_468;
    let era = if z >= 0 { z } else { z - 146_096 } / 146_097;
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = if m <= 2 { y + 1 } else { y };
    let h = ms_of_day / 3_600_000;
    let mi = (ms_of_day / 60_000) % 60;
    let s = (ms_of_day / 1000) % 60;
    let ms = ms_of_day % 1000;
    format!("{y:04}-{m:02}-{d:02}T{h:02}:{mi:02}:{s:02}.{ms:03}Z")
}

/// GPS time (week, milliseconds of week) to Unix seconds, with the leap-second table.
///
/// GPS time started 1980-01-06 and does not count leap seconds; UTC = GPS − (leap seconds since
/// 1980), 18 s since 2017-01-01.
pub fn gps_to_unix_s(week: f64, ms_of_week: f64) -> f64 {
    let gps_s = week * 604_800.0 + ms_of_week / 1000.0;
    let unix_no_leap = 315_964_800.0 + gps_s;
    unix_no_leap - leap_seconds_at_unix(unix_no_leap)
}

/// GPS − UTC in seconds at a Unix time (the leap seconds since 1980).
pub fn leap_seconds_at_unix(unix_s: f64) -> f64 {
    // Unix times (UTC) at which GPS − UTC increased by one second.
    const STEPS: [f64; 18] = [
        362_793_600.0,   // 1981-07-01
        394_329_600.0,   // 1982-07-01
        425_865_600.0,   // 1983-07-01
        489_024_000.0,   // 1985-07-01
        567_993_600.0,   // 1988-01-01
        631_152_000.0,   // 1990-01-01
        662_688_000.0,   // 1991-01-01
        709_948_800.0,   // 1992-07-01
        741_484_800.0,   // 1993-07-01
        773_020_800.0,   // 1994-07-01
        820_454_400.0,   // 1996-01-01
        867_715_200.0,   // 1997-07-01
        915_148_800.0,   // 1999-01-01
        1_136_073_600.0, // 2006-01-01
        1_230_768_000.0, // 2009-01-01
        1_341_100_800.0, // 2012-07-01
        1_435_708_800.0, // 2015-07-01
        1_483_228_800.0, // 2017-01-01
    ];
    STEPS.iter().filter(|&&t| unix_s >= t).count() as f64
}

/// Check an angle unit against the values of roll/pitch/yaw-like columns.
///
/// Returns the guess, its confidence and a sentence. Any |value| above 2π + 0.1 means degrees;
/// otherwise radians are likely but not certain (small angles in degrees look the same).
pub fn guess_angle_unit(max_abs: f64) -> (AngleUnit, f64, String) {
    if max_abs > std::f64::consts::TAU + 0.1 {
        (
            AngleUnit::Deg,
            0.95,
            format!("the largest |angle| is {max_abs:.3}, beyond 2π, so degrees"),
        )
    } else if max_abs > 0.0 {
        (
            AngleUnit::Rad,
            0.6,
            format!(
                "every |angle| is at most {max_abs:.4} (≤ 2π), so radians are assumed; if they are \
                 degrees give --angle-unit deg"
            ),
        )
    } else {
        (
            AngleUnit::Deg,
            0.3,
            "all angles are zero; degrees assumed".to_string(),
        )
    }
}

/// Parse a unit written inside a column name suffix or brackets, whichever quantity it is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AnyUnit {
    Mag(MagUnit),
    Angle(AngleUnit),
    Time(TimeUnit),
    Metre,
    Ampere,
    Percent,
}

pub fn parse_any_unit(text: &str) -> Option<AnyUnit> {
    let t = text.trim();
    if t.is_empty() {
        return None;
    }
    if let Some(u) = AngleUnit::parse(t) {
        return Some(AnyUnit::Angle(u));
    }
    // "m" is metres, not milli-anything; "s" seconds.
    match t.to_ascii_lowercase().as_str() {
        "m" | "metre" | "meter" | "metres" | "meters" => return Some(AnyUnit::Metre),
        "a" | "amp" | "amps" | "ampere" => return Some(AnyUnit::Ampere),
        "%" | "pct" | "percent" => return Some(AnyUnit::Percent),
        _ => {}
    }
    if let Some(u) = TimeUnit::parse(t) {
        return Some(AnyUnit::Time(u));
    }
    if let Some(u) = MagUnit::parse(t) {
        return Some(AnyUnit::Mag(u));
    }
    None
}

/// Where a unit the reader used came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum UnitSource {
    /// The caller gave it (`--mag-unit`, `mag_unit`, …).
    Given,
    /// The column names say it (`mag_x_nt`, `lat [rad]`).
    Named,
    /// Guessed from the values (median |B|, angle ranges, time magnitudes).
    Guessed,
    /// Fixed by the format or the convention (quaternions have no angle unit).
    Fixed,
}

/// One unit the reader chose, with its evidence, for the summary, the provenance and the page.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct UnitChoice {
    /// The unit as `ReadOptions` spells it: `nt`, `ut`, `mg`, `g`, `t`, `deg`, `rad`, `s`, `ms`,
    /// `us`, `ns`, `unix_s`.
    pub unit: String,
    /// As people write it: `nT`, `µT`, `°`, `rad`, `s`.
    pub symbol: String,
    pub source: UnitSource,
    /// In [0, 1]; 1 when given or named.
    pub confidence: f64,
    /// The evidence in a few words, e.g. `median |B| 48 200`.
    pub evidence: String,
    /// The evidence in a sentence.
    pub reason: String,
}

impl UnitChoice {
    /// A unit given, named or fixed, with its evidence.
    pub fn certain(unit: &str, symbol: &str, source: UnitSource, evidence: String) -> UnitChoice {
        UnitChoice {
            unit: unit.to_string(),
            symbol: symbol.to_string(),
            source,
            confidence: 1.0,
            reason: evidence.clone(),
            evidence,
        }
    }

    /// The provenance sentence: `magnetometer unit nT guessed (confidence 1.00): median |B| …`.
    pub fn sentence(&self, quantity: &str) -> String {
        match self.source {
            UnitSource::Given => format!("{quantity} unit {} (given)", self.symbol),
            UnitSource::Named => format!(
                "{quantity} unit {} (from the column names: {})",
                self.symbol, self.evidence
            ),
            UnitSource::Guessed => format!(
                "{quantity} unit {} guessed (confidence {:.2}): {}",
                self.symbol, self.confidence, self.reason
            ),
            UnitSource::Fixed => format!("{quantity} unit {} ({})", self.symbol, self.evidence),
        }
    }
}

/// The units a delimited-text reader used, each when the file has that quantity.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct ChosenUnits {
    pub mag_unit: Option<UnitChoice>,
    pub angle_unit: Option<UnitChoice>,
    pub time_unit: Option<UnitChoice>,
    pub position_unit: Option<UnitChoice>,
}

impl ChosenUnits {
    /// One provenance sentence per unit, in a fixed order.
    pub fn sentences(&self) -> Vec<String> {
        [
            ("magnetometer", &self.mag_unit),
            ("angle", &self.angle_unit),
            ("time", &self.time_unit),
            ("position", &self.position_unit),
        ]
        .iter()
        .filter_map(|(q, c)| c.as_ref().map(|c| c.sentence(q)))
        .collect()
    }
}

impl MagUnit {
    /// The spelling of `ReadOptions` (serde): `nt`, `ut`, `mg`, `g`, `t`.
    pub fn option_name(self) -> &'static str {
        match self {
            MagUnit::Nt => "nt",
            MagUnit::Ut => "ut",
            MagUnit::Mg => "mg",
            MagUnit::G => "g",
            MagUnit::T => "t",
        }
    }
}

impl AngleUnit {
    /// The spelling of `ReadOptions` (serde) and the symbol: (`deg`, `°`), (`rad`, `rad`).
    pub fn names(self) -> (&'static str, &'static str) {
        match self {
            AngleUnit::Deg => ("deg", "°"),
            AngleUnit::Rad => ("rad", "rad"),
        }
    }
}

impl TimeUnit {
    /// The spelling of `ReadOptions` (serde) and the symbol.
    pub fn names(self) -> (&'static str, &'static str) {
        match self {
            TimeUnit::S => ("s", "s"),
            TimeUnit::Ms => ("ms", "ms"),
            TimeUnit::Us => ("us", "µs"),
            TimeUnit::Ns => ("ns", "ns"),
            TimeUnit::UnixS => ("unix_s", "s since 1970 (UTC)"),
        }
    }
}

/// A number with a thin space between thousands for short evidence texts: `48 200`.
pub fn group_thousands(value: f64) -> String {
    if !value.is_finite() {
        return format!("{value}");
    }
    let rounded = value.round() as i64;
    let digits = rounded.unsigned_abs().to_string();
    let mut out = String::new();
    for (k, c) in digits.chars().enumerate() {
        if k > 0 && (digits.len() - k).is_multiple_of(3) {
            out.push(' ');
        }
        out.push(c);
    }
    if rounded < 0 {
        out.insert(0, '-');
    }
    out
}

/// A value with three significant digits for evidence texts (`0.482`, `48.2`), thousands grouped
/// from 1000 on (`48 213`).
pub fn short_number(value: f64) -> String {
    if !value.is_finite() || value.abs() >= 1000.0 {
        return group_thousands(value);
    }
    if value == 0.0 {
        return "0".to_string();
    }
    let decimals = (2 - value.abs().log10().floor() as i64).clamp(0, 12) as usize;
    format!("{value:.decimals$}")
}

/// The median of finite values (NaN when none), by selection on a copy.
pub fn median(values: &[f64]) -> f64 {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    let mid = v.len() / 2;
    let (_, m, _) = v.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
    *m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_guess_bands() {
        assert_eq!(guess_mag_unit(48_000.0, None).0.unit, MagUnit::Nt);
        assert_eq!(guess_mag_unit(48.0, None).0.unit, MagUnit::Ut);
        assert_eq!(guess_mag_unit(480.0, None).0.unit, MagUnit::Mg);
        assert_eq!(guess_mag_unit(0.48, None).0.unit, MagUnit::G);
        assert_eq!(guess_mag_unit(4.8e-5, None).0.unit, MagUnit::T);
        assert!(guess_mag_unit(48.0, None).1.is_none());
        // Halfway between µT and mG in decades is ambiguous.
        assert!(guess_mag_unit(130.0, None).1.is_some());
    }

    #[test]
    fn iso_dates() {
        assert_eq!(parse_iso8601("1970-01-01T00:00:00Z"), Some((0.0, true)));
        let (t, z) = parse_iso8601("2021-04-21T10:11:12.5+02:00").unwrap();
        assert!(z);
        assert_eq!(format_iso8601(t), "2021-04-21T08:11:12.500Z");
        assert_eq!(parse_iso8601("2021-04-21"), Some((1_618_963_200.0, false)));
        assert!(parse_iso8601("2021-13-01").is_none());
        assert!(parse_iso8601("hello world").is_none());
    }

    #[test]
    fn dates_clocks_and_days_of_year() {
        let d = parse_date("2020-06-29").unwrap();
        assert_eq!(format_iso8601(d), "2020-06-29T00:00:00.000Z");
        assert_eq!(parse_date("2020/06/29"), Some(d));
        assert_eq!(parse_date("20200629"), Some(d));
        assert!(parse_date("2021-02-29").is_none());
        assert!(parse_date("2020-06-29T10:00").is_none());
        assert!(parse_date("12345678").is_none());
        assert_eq!(parse_clock("13:50:20.5"), Some(49_820.5));
        assert_eq!(parse_clock("00:00"), Some(0.0));
        assert_eq!(parse_clock("25:00:00"), Some(90_000.0));
        assert!(parse_clock("13:5:20").is_none());
        assert!(parse_clock("1.5").is_none());
        assert!(parse_clock("13:60:00").is_none());
        // Day 181 of 2020 (a leap year) is 29 June.
        let t = year_doy_to_unix_s(2020.0, 181.0).unwrap();
        assert_eq!(format_iso8601(t), "2020-06-29T00:00:00.000Z");
        assert!(year_doy_to_unix_s(2019.0, 366.0).is_none());
        assert!(year_doy_to_unix_s(2020.0, 366.0).is_some());
        assert!(year_doy_to_unix_s(2020.5, 10.0).is_none());
        assert_eq!(group_thousands(48_213.4), "48 213");
        assert_eq!(group_thousands(-1_234_567.0), "-1 234 567");
        assert_eq!(short_number(0.48213), "0.482");
        assert_eq!(short_number(48.213), "48.2");
        assert_eq!(short_number(48_213.0), "48 213");
    }

    #[test]
    fn gps_time() {
        // GPS week 2046, 0 ms is 2019-03-24T00:00:00 GPS = 23:59:42 UTC the day before.
        let t = gps_to_unix_s(2046.0, 0.0);
        assert_eq!(format_iso8601(t), "2019-03-23T23:59:42.000Z");
    }
}
