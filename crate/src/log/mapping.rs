//! Guessing which column of a delimited file plays which role.
//!
//! Names first: a header name is split into lower-case tokens (at punctuation, camelCase and
//! letter/digit boundaries, `magnetometer_ga[0]` → `magnetometer ga 0`), a trailing unit token or
//! a bracketed unit (`mag_x [uT]`, `time_ms`, `lat_deg`) is taken off and kept as a unit hint, and
//! each role scores the remaining tokens (`mag_x`, `MagX`, `Bx`, `flux_b_x`, `roll`, `ins_roll`,
//! `heading`, `azimuth`, `q0..q3`, `qw..qz`, `lat`, `lon`, `alt`, `time`, `TimeUS`, …). The
//! highest scores are assigned greedily, one column per role and one role per column. Without a
//! header, roles are guessed from values: a non-decreasing first column is time, the first three
//! consecutive columns whose vector magnitude is a plausible geomagnetic field are the
//! magnetometer, and the columns after them are a quaternion (unit norm) or Euler angles.
//!
//! Airborne survey exports add their own names: several vector magnetometers in one file
//! (`FLUXA_X` … `FLUXD_Z`) are grouped into triples by what their names share besides the axis
//! ([`Mapping::magnetometers`]); the best-named triple is used unless `mag_instance` names
//! another (its stem, `FLUXB`, or its 0-based position). `YEAR` + `DOY` or a `DATE` column give
//! each row's day, `TIME` then being the time of day. Of two columns that read alike, the one
//! with fewer missing values wins, and latitude/longitude columns whose values all lie within
//! ±π/2 and ±π (radians, `INS_LAT`) yield to ones in degrees (`LAT`).
//!
//! Every assignment carries a confidence in [0, 1] and a reason, shown by `magcomp inspect`;
//! the caller overrides any of them with `--map ROLE=COLUMN`.

use std::collections::BTreeMap;

use super::units::{parse_any_unit, AnyUnit};
use super::{Convention, QuatOrder};
use crate::error::{Error, Result, Warning};

/// A column role.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    Time,
    TimeUtc,
    MagX,
    MagY,
    MagZ,
    Alpha,
    Beta,
    Gamma,
    Roll,
    Pitch,
    Yaw,
    Qw,
    Qx,
    Qy,
    Qz,
    RefN,
    RefE,
    RefD,
    RefU,
    Lat,
    Lon,
    Height,
    Current,
    Throttle,
    /// The calendar year of a row (survey exports: `YEAR` with `DOY` and `TIME`).
    Year,
    /// The day of the year, 1 = 1 January (`DOY`, `JDAY`).
    Doy,
    /// A calendar date without time of day (`DATE`: `2020-06-29`, `2020/06/29`, `20200629`).
    Date,
}

impl Role {
    pub const ALL: [Role; 27] = [
        Role::Time,
        Role::TimeUtc,
        Role::MagX,
        Role::MagY,
        Role::MagZ,
        Role::Alpha,
        Role::Beta,
        Role::Gamma,
        Role::Roll,
        Role::Pitch,
        Role::Yaw,
        Role::Qw,
        Role::Qx,
        Role::Qy,
        Role::Qz,
        Role::RefN,
        Role::RefE,
        Role::RefD,
        Role::RefU,
        Role::Lat,
        Role::Lon,
        Role::Height,
        Role::Current,
        Role::Throttle,
        Role::Year,
        Role::Doy,
        Role::Date,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Role::Time => "time",
            Role::TimeUtc => "time_utc",
            Role::MagX => "mag_x",
            Role::MagY => "mag_y",
            Role::MagZ => "mag_z",
            Role::Alpha => "alpha",
            Role::Beta => "beta",
            Role::Gamma => "gamma",
            Role::Roll => "roll",
            Role::Pitch => "pitch",
            Role::Yaw => "yaw",
            Role::Qw => "qw",
            Role::Qx => "qx",
            Role::Qy => "qy",
            Role::Qz => "qz",
            Role::RefN => "ref_n",
            Role::RefE => "ref_e",
            Role::RefD => "ref_d",
            Role::RefU => "ref_u",
            Role::Lat => "lat",
            Role::Lon => "lon",
            Role::Height => "height",
            Role::Current => "current",
            Role::Throttle => "throttle",
            Role::Year => "year",
            Role::Doy => "doy",
            Role::Date => "date",
        }
    }

    pub fn parse(text: &str) -> Option<Role> {
        let t = text.trim().to_ascii_lowercase().replace('-', "_");
        let t = match t.as_str() {
            "t" | "time_s" => "time",
            "utc" => "time_utc",
            "heading" => "yaw",
            "alt" | "altitude" | "height_m" => "height",
            "latitude" => "lat",
            "longitude" | "lng" => "lon",
            "q0" => "qw",
            "q1" => "qx",
            "q2" => "qy",
            "q3" => "qz",
            "day_of_year" | "jday" => "doy",
            other => other,
        };
        Role::ALL.iter().copied().find(|r| r.name() == t)
    }

    fn is_mag(self) -> bool {
        matches!(self, Role::MagX | Role::MagY | Role::MagZ)
    }
}

/// What is known about a column before assignment.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ColumnInfo {
    pub index: usize,
    pub name: String,
    /// Lower-case name tokens, the unit removed.
    pub tokens: Vec<String>,
    /// The unit given in the name, as written.
    pub unit_hint: Option<String>,
    /// Share of sampled cells that parse as numbers.
    pub numeric_share: f64,
    /// Share of sampled cells that parse as ISO 8601 date-times.
    pub iso_share: f64,
    /// Share of sampled cells that are a calendar date alone (`2020-06-29`, `2020/06/29`,
    /// `20200629`).
    pub date_share: f64,
    /// Share of sampled cells that are a time of day (`13:50:20.5`).
    pub clock_share: f64,
    /// Whether the sampled numeric values never decrease.
    pub non_decreasing: bool,
}

/// One role's column with the confidence and the reason.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Assignment {
    pub role: Role,
    pub column: usize,
    pub column_name: String,
    pub confidence: f64,
    pub reason: String,
}

/// The complete mapping guess.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Mapping {
    pub assignments: Vec<Assignment>,
    /// The attitude convention implied by the assigned roles (or given).
    pub convention: Option<Convention>,
    pub quat_order: QuatOrder,
    /// Columns that got no role.
    pub unused_columns: Vec<String>,
    /// Every complete magnetometer triple the names show (`FLUXA_X..Z`, `FLUXB_X..Z`, …), the
    /// one in use marked; empty without a header.
    pub magnetometers: Vec<MagGroup>,
}

/// A magnetometer triple found by name.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MagGroup {
    /// What `mag_instance` takes to pick it: the names' common stem (`FLUXB`); the 0-based
    /// position in this list works too.
    pub id: String,
    /// The x, y and z column names.
    pub columns: [String; 3],
    /// The 0-based column indices of x, y, z.
    pub indices: [usize; 3],
    /// The one the mapping uses.
    pub selected: bool,
    /// The sum of the three name scores; without `mag_instance` the highest wins.
    #[serde(skip)]
    pub score: f64,
}

impl Mapping {
    pub fn column(&self, role: Role) -> Option<usize> {
        self.assignments
            .iter()
            .find(|a| a.role == role)
            .map(|a| a.column)
    }

    pub fn get(&self, role: Role) -> Option<&Assignment> {
        self.assignments.iter().find(|a| a.role == role)
    }
}

/// Split a column name into tokens and a unit hint.
pub fn tokenize(name: &str) -> (Vec<String>, Option<String>) {
    let name = name.trim().trim_matches('"').trim_matches('\'').trim();
    let mut unit: Option<String> = None;
    let mut index_tokens: Vec<String> = Vec::new();
    // Bracketed parts: a unit, or an array index.
    let mut core = String::new();
    let mut chars = name.chars().peekable();
    while let Some(c) = chars.next() {
        let close = match c {
            '[' => Some(']'),
            '(' => Some(')'),
            '{' => Some('}'),
            _ => None,
        };
        if let Some(close) = close {
            let mut inner = String::new();
            for d in chars.by_ref() {
                if d == close {
                    break;
                }
                inner.push(d);
            }
            let inner = inner.trim().to_string();
            if !inner.is_empty() && inner.chars().all(|c| c.is_ascii_digit()) {
                index_tokens.push(inner);
            } else if !inner.is_empty() {
                unit = Some(inner);
            }
            core.push(' ');
        } else {
            core.push(c);
        }
    }
    // Tokens at punctuation, camelCase and letter/digit boundaries.
    let mut tokens: Vec<String> = Vec::new();
    let mut current = String::new();
    let mut prev: Option<char> = None;
    for c in core.chars() {
        if !c.is_alphanumeric() {
            if !current.is_empty() {
                tokens.push(std::mem::take(&mut current));
            }
            prev = None;
            continue;
        }
        if let Some(p) = prev {
            let boundary = (p.is_lowercase() && c.is_uppercase())
                || (p.is_alphabetic() && c.is_ascii_digit())
                || (p.is_ascii_digit() && c.is_alphabetic());
            if boundary && !current.is_empty() {
                tokens.push(std::mem::take(&mut current));
            }
        }
        current.extend(c.to_lowercase());
        prev = Some(c);
    }
    if !current.is_empty() {
        tokens.push(current);
    }
    // A trailing unit token ("mag_x_nt", "time_ms", "lat_deg"), when something else remains.
    if unit.is_none() && tokens.len() >= 2 {
        let last = tokens[tokens.len() - 1].as_str();
        let is_unit = match last {
            // Axis letters and index-like tokens are never units here.
            "x" | "y" | "z" | "n" | "e" | "d" | "u" | "w" => false,
            "t" | "g" | "m" | "s" | "a" => {
                // Single letters are units only after a complete quantity name.
                let before = tokens[tokens.len() - 2].as_str();
                matches!(
                    before,
                    "x" | "y"
                        | "z"
                        | "time"
                        | "height"
                        | "alt"
                        | "altitude"
                        | "current"
                        | "n"
                        | "e"
                        | "d"
                        | "u"
                ) || (last == "s" && before == "time")
            }
            _ => parse_any_unit(last).is_some(),
        };
        if is_unit {
            unit = tokens.pop();
        }
    }
    tokens.extend(index_tokens);
    (tokens, unit)
}

const MAG_WORDS: &[&str] = &[
    "mag",
    "magnetometer",
    "magnetic",
    "magn",
    "compass",
    "flux",
    "fluxgate",
    "field",
    "b",
    "h",
    "m",
];
const REF_WORDS: &[&str] = &[
    "ref",
    "reference",
    "igrf",
    "wmm",
    "model",
    "expected",
    "geo",
    "earth",
];
const NEGATIVE_WORDS: &[&str] = &[
    "ofs",
    "offset",
    "offsets",
    "mofs",
    "gyro",
    "acc",
    "accel",
    "std",
    "var",
    "sigma",
    "err",
    "error",
    "residual",
    "res",
    "des",
    "desired",
    "target",
    "sp",
    "setpoint",
    "cmd",
    "rate",
    "raw_count",
    "noise",
    "bias",
    "cov",
];
const PREFIX_WORDS: &[&str] = &[
    "ins", "att", "attitude", "imu", "ahrs", "est", "nav", "vehicle", "body", "sensor", "veh",
    "gps", "gnss", "pos", "position", "meas", "measured", "obs", "raw", "data", "fg", "ekf", "1",
];

fn axis_of(token: &str) -> Option<usize> {
    match token {
        "x" => Some(0),
        "y" => Some(1),
        "z" => Some(2),
        _ => None,
    }
}

/// Score a column for a role from its tokens; `None` when it does not fit at all.
fn name_score(tokens: &[String], role: Role, index_base: usize) -> Option<f64> {
    let has = |w: &str| tokens.iter().any(|t| t == w);
    let any = |ws: &[&str]| tokens.iter().any(|t| ws.contains(&t.as_str()));
    let negative = any(NEGATIVE_WORDS);
    // Tokens not explained by the role or common prefixes lower the score.
    let extra_penalty = |explained: &[&str]| {
        let n = tokens
            .iter()
            .filter(|t| !explained.contains(&t.as_str()) && !PREFIX_WORDS.contains(&t.as_str()))
            .count();
        0.15 * n as f64
    };
    match role {
        Role::MagX | Role::MagY | Role::MagZ => {
            if negative || any(REF_WORDS) {
                return None;
            }
            let want = match role {
                Role::MagX => 0,
                Role::MagY => 1,
                _ => 2,
            };
            // Numbered or lettered instruments: "fluxa x", "fluxb y" (airborne surveys).
            let instrument = tokens.iter().any(|t| instrument_head(t).is_some());
            // Combined forms: "bx", "magx", "mx", "hx".
            for t in tokens {
                if t.len() >= 2 && t.is_ascii() {
                    let (head, tail) = t.split_at(t.len() - 1);
                    if MAG_WORDS.contains(&head) && axis_of(tail) == Some(want) {
                        let explained: Vec<&str> = vec![t.as_str()];
                        return Some(0.9 - extra_penalty(&explained));
                    }
                }
            }
            if !any(MAG_WORDS) && !instrument {
                return None;
            }
            let mut explained: Vec<&str> = MAG_WORDS.to_vec();
            explained.extend(
                tokens
                    .iter()
                    .filter(|t| instrument_head(t).is_some())
                    .map(|t| t.as_str()),
            );
            explained.extend([
                "x", "y", "z", "ga", "gauss", "ut", "nt", "mg", "0", "1", "2", "3",
            ]);
            if let Some(a) = tokens.iter().rev().find_map(|t| axis_of(t)) {
                if a == want {
                    return Some(1.0 - extra_penalty(&explained));
                }
                return None;
            }
            // Array index: magnetometer_ga[0].
            if let Some(i) = tokens.last().and_then(|t| t.parse::<usize>().ok()) {
                if i >= index_base && i - index_base == want {
                    return Some(0.85 - extra_penalty(&explained));
                }
            }
            None
        }
        Role::RefN | Role::RefE | Role::RefD | Role::RefU => {
            if !any(REF_WORDS) || negative {
                return None;
            }
            let want: &[&str] = match role {
                Role::RefN => &["n", "north", "x"],
                Role::RefE => &["e", "east", "y"],
                Role::RefD => &["d", "down", "z"],
                _ => &["u", "up"],
            };
            let last_axis = tokens.iter().rev().find(|t| {
                matches!(
                    t.as_str(),
                    "n" | "e" | "d" | "u" | "north" | "east" | "down" | "up" | "x" | "y" | "z"
                )
            })?;
            if want.contains(&last_axis.as_str()) {
                // x/y/z read as north/east/down (IGRF's X, Y, Z) is a weaker reading.
                Some(
                    if last_axis.len() == 1 && "xyz".contains(last_axis.as_str()) {
                        0.7
                    } else {
                        1.0
                    },
                )
            } else {
                None
            }
        }
        Role::Alpha | Role::Beta | Role::Gamma => {
            let w = match role {
                Role::Alpha => "alpha",
                Role::Beta => "beta",
                _ => "gamma",
            };
            if has(w) && !negative {
                Some(1.0 - extra_penalty(&[w]))
            } else {
                None
            }
        }
        Role::Roll | Role::Pitch | Role::Yaw => {
            let words: &[&str] = match role {
                Role::Roll => &["roll", "phi", "bank"],
                Role::Pitch => &["pitch", "theta"],
                _ => &["yaw", "heading", "hdg", "azimuth", "psi", "head", "azi"],
            };
            if negative || !any(words) {
                return None;
            }
            let mut explained = words.to_vec();
            explained.extend(["true", "angle"]);
            Some(1.0 - extra_penalty(&explained))
        }
        Role::Qw | Role::Qx | Role::Qy | Role::Qz => {
            if negative {
                return None;
            }
            let qword = any(&["q", "quat", "quaternion", "qtn", "orientation"]);
            let want_letter = match role {
                Role::Qw => "w",
                Role::Qx => "x",
                Role::Qy => "y",
                _ => "z",
            };
            for t in tokens {
                if t.len() == 2 && t.starts_with('q') && &t[1..] == want_letter {
                    return Some(1.0 - extra_penalty(&[t.as_str()]));
                }
            }
            if qword && has(want_letter) {
                return Some(0.95);
            }
            // Numbered components are resolved in `assign_quaternion_indices`.
            None
        }
        Role::Lat => (any(&["lat", "latitude"]) && !negative).then_some(1.0),
        Role::Lon => (any(&["lon", "lng", "long", "longitude"]) && !negative).then_some(1.0),
        Role::Height => {
            if negative {
                return None;
            }
            if any(&["height", "hae", "ellipsoid"]) {
                Some(1.0)
            } else if any(&["msl"]) {
                // Survey exports' GPS height above mean sea level (SGL's `MSL-Z`): after a plain
                // altitude or the INS's (`INS_HGT`, 0.9), before other qualified heights (SGL's
                // `OGS_HGT`, 0.87, has gaps); the geoid's tens of metres from the ellipsoid do
                // not matter to the reference field.
                Some(0.89)
            } else if any(&["radar", "clearance"]) {
                // Height above the ground is no position.
                None
            } else if any(&["baro"]) {
                Some(0.4)
            } else if any(&["alt", "altitude", "elevation", "elev", "hgt"]) {
                Some(if any(&["rel", "relative", "agl", "baro"]) {
                    0.5
                } else {
                    0.9
                })
            } else {
                None
            }
        }
        Role::Time => {
            let words = [
                "time",
                "t",
                // MagNav.jl's HDF5 and CSV field for the time of day, s.
                "tt",
                "timestamp",
                "timeus",
                "timems",
                "sec",
                "seconds",
                "elapsed",
                "tow",
                "epoch",
                "datetime",
            ];
            if !any(&words) || any(&["utc", "date", "iso"]) || negative {
                return None;
            }
            Some(if tokens.len() == 1 { 1.0 } else { 0.9 })
        }
        Role::TimeUtc => {
            if any(&["utc", "iso", "datetime", "date"]) && !negative {
                Some(0.9)
            } else {
                None
            }
        }
        Role::Current => {
            if any(&["current", "curr", "ibat", "amps", "amp"]) && !negative {
                Some(if any(&["bat", "battery", "batt"]) || tokens.len() == 1 {
                    1.0
                } else {
                    0.7
                })
            } else {
                None
            }
        }
        Role::Throttle => (any(&["throttle", "thr", "thrust"]) && !negative).then_some(0.9),
        Role::Year => (any(&["year", "yr", "yyyy"]) && !any(&["day", "doy"]) && !negative)
            .then_some(if tokens.len() == 1 { 1.0 } else { 0.8 }),
        Role::Doy => {
            let named =
                any(&["doy", "jday", "julian", "yday", "dayofyear"]) || (has("day") && has("year"));
            (named && !negative).then_some(1.0)
        }
        Role::Date => (has("date") && !any(&["time", "utc", "iso"]) && !negative).then_some(0.95),
    }
}

/// The instrument stem of a token like `fluxa`, `fluxb`, `maga` (a magnetometer word followed by
/// one letter a–h), as airborne surveys name several vector magnetometers.
fn instrument_head(token: &str) -> Option<&str> {
    if !token.is_ascii() || token.len() < 2 {
        return None;
    }
    let (head, tail) = token.split_at(token.len() - 1);
    let letter = tail.as_bytes()[0];
    (matches!(head, "flux" | "fluxgate" | "mag" | "vmag" | "tfg")
        && (b'a'..=b'h').contains(&letter))
    .then_some(head)
}

/// Parse a column reference: a header name (exact, then case-insensitive) or `#N` (1-based).
pub fn resolve_column(reference: &str, columns: &[ColumnInfo]) -> Result<usize> {
    let r = reference.trim();
    if let Some(n) = r.strip_prefix('#') {
        if let Ok(i) = n.parse::<usize>() {
            if i >= 1 && i <= columns.len() {
                return Ok(i - 1);
            }
        }
        return Err(Error::invalid(format!(
            "column {r} does not exist: the file has {} columns (#1..#{})",
            columns.len(),
            columns.len()
        )));
    }
    if let Some(c) = columns.iter().find(|c| c.name == r) {
        return Ok(c.index);
    }
    if let Some(c) = columns.iter().find(|c| c.name.eq_ignore_ascii_case(r)) {
        return Ok(c.index);
    }
    Err(Error::invalid(format!(
        "there is no column named '{r}'; columns are: {}; name one of them or use #N (1-based)",
        list_names(columns)
    )))
}

pub fn list_names(columns: &[ColumnInfo]) -> String {
    columns
        .iter()
        .map(|c| c.name.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

/// Guess the mapping from names (and values, for headerless files). `overrides` maps role names
/// to column references. `column_values` gives the sampled numeric values per column (NaN where
/// a cell is not a number).
#[allow(clippy::too_many_arguments)]
pub fn guess(
    columns: &[ColumnInfo],
    column_values: &[Vec<f64>],
    has_header: bool,
    overrides: &BTreeMap<String, String>,
    convention: Option<Convention>,
    quat_order: Option<QuatOrder>,
    mag_instance: Option<&str>,
    warnings: &mut Vec<Warning>,
) -> Result<Mapping> {
    let mut assignments: Vec<Assignment> = Vec::new();
    let mut used_cols: Vec<bool> = vec![false; columns.len()];
    let mut unmapped_roles: Vec<Role> = Vec::new();
    let mut magnetometers: Vec<MagGroup> = Vec::new();

    // Overrides first.
    for (role_name, reference) in overrides {
        let role = Role::parse(role_name).ok_or_else(|| {
            Error::invalid(format!(
                "unknown role '{role_name}' in a column mapping; roles are: {}",
                Role::ALL.map(|r| r.name()).join(", ")
            ))
        })?;
        if reference.trim().eq_ignore_ascii_case("none") {
            unmapped_roles.push(role);
            continue;
        }
        let col = resolve_column(reference, columns)?;
        used_cols[col] = true;
        assignments.retain(|a| a.role != role);
        assignments.push(Assignment {
            role,
            column: col,
            column_name: columns[col].name.clone(),
            confidence: 1.0,
            reason: "given by the caller".to_string(),
        });
    }
    let taken = |assignments: &Vec<Assignment>, role: Role| {
        assignments.iter().any(|a| a.role == role) || unmapped_roles.contains(&role)
    };

    if has_header {
        // Index base for numbered magnetometer columns: 0 when any mag-like column ends in 0.
        let index_base = if columns.iter().any(|c| {
            c.tokens.last().map(|t| t == "0").unwrap_or(false)
                && c.tokens.iter().any(|t| MAG_WORDS.contains(&t.as_str()))
        }) {
            0
        } else {
            1
        };
        let mut candidates: Vec<(f64, Role, usize)> = Vec::new();
        for c in columns {
            for role in Role::ALL {
                if let Some(mut s) = name_score(&c.tokens, role, index_base) {
                    // Values must fit: numbers for numeric roles, date-times for UTC.
                    match role {
                        Role::TimeUtc => {
                            if (c.iso_share < 0.5 && c.numeric_share < 0.5) || c.date_share >= 0.5 {
                                continue;
                            }
                        }
                        Role::Date => {
                            if c.date_share < 0.5 {
                                continue;
                            }
                        }
                        Role::Time => {
                            if c.numeric_share < 0.5 && c.clock_share < 0.5 {
                                if c.iso_share >= 0.5 {
                                    s -= 0.05; // an ISO "time" column serves as both.
                                } else {
                                    continue;
                                }
                            }
                        }
                        _ => {
                            if c.numeric_share < 0.5 {
                                continue;
                            }
                        }
                    }
                    if let Some(u) = &c.unit_hint {
                        // A unit that contradicts the role weakens it.
                        let fits = match (role, parse_any_unit(u)) {
                            (r, Some(AnyUnit::Mag(_))) if r.is_mag() => true,
                            (
                                Role::RefN | Role::RefE | Role::RefD | Role::RefU,
                                Some(AnyUnit::Mag(_)),
                            ) => true,
                            (Role::Time, Some(AnyUnit::Time(_))) => true,
                            (Role::Height, Some(AnyUnit::Metre)) => true,
                            (Role::Current, Some(AnyUnit::Ampere)) => true,
                            (Role::Throttle, Some(AnyUnit::Percent)) => true,
                            (
                                Role::Alpha
                                | Role::Beta
                                | Role::Gamma
                                | Role::Roll
                                | Role::Pitch
                                | Role::Yaw
                                | Role::Lat
                                | Role::Lon,
                                Some(AnyUnit::Angle(_)),
                            ) => true,
                            (_, None) => true,
                            _ => false,
                        };
                        if !fits {
                            s -= 0.4;
                        }
                    }
                    // Of two columns that read alike, the one with fewer missing values wins
                    // (OGS_HGT with `*` against INS_HGT).
                    let vals: &[f64] = column_values.get(c.index).map_or(&[], |v| v);
                    if !vals.is_empty() && role != Role::Time {
                        let missing = vals.iter().filter(|v| v.is_nan()).count();
                        s -= 0.1 * missing as f64 / vals.len() as f64;
                    }
                    if matches!(role, Role::Lat | Role::Lon)
                        && c.unit_hint.is_none()
                        && radian_range(role, vals)
                    {
                        // Degrees are preferred when a file has both (LAT and INS_LAT).
                        s -= 0.05;
                    }
                    if s > 0.2 {
                        candidates.push((s, role, c.index));
                    }
                }
            }
        }
        candidates.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.2.cmp(&b.2)));
        magnetometers = mag_groups(columns, index_base);
        let mag_overridden = [Role::MagX, Role::MagY, Role::MagZ]
            .iter()
            .any(|r| taken(&assignments, *r));
        if let Some(k) = choose_mag_group(&magnetometers, mag_instance, mag_overridden)? {
            magnetometers[k].selected = true;
            let several = magnetometers.len() > 1;
            for (axis, role) in [Role::MagX, Role::MagY, Role::MagZ].into_iter().enumerate() {
                let col = magnetometers[k].indices[axis];
                let score = name_score(&columns[col].tokens, role, index_base).unwrap_or(0.5);
                used_cols[col] = true;
                assignments.push(Assignment {
                    role,
                    column: col,
                    column_name: columns[col].name.clone(),
                    confidence: score.clamp(0.0, 1.0),
                    reason: if several {
                        format!(
                            "magnetometer {} of {} found by name ({}); pick another with \
                             mag_instance",
                            magnetometers[k].id,
                            magnetometers.len(),
                            magnetometers
                                .iter()
                                .map(|g| g.id.as_str())
                                .collect::<Vec<_>>()
                                .join(", ")
                        )
                    } else {
                        format!("the name '{}' reads as {}", columns[col].name, role.name())
                    },
                });
            }
        }
        for (s, role, col) in candidates {
            if taken(&assignments, role) || used_cols[col] {
                continue;
            }
            used_cols[col] = true;
            let unit = columns[col]
                .unit_hint
                .as_ref()
                .map(|u| format!(" (unit {u} in the name)"))
                .unwrap_or_default();
            assignments.push(Assignment {
                role,
                column: col,
                column_name: columns[col].name.clone(),
                confidence: s.clamp(0.0, 1.0),
                reason: format!(
                    "the name '{}' reads as {}{unit}",
                    columns[col].name,
                    role.name()
                ),
            });
        }
        assign_quaternion_indices(
            columns,
            &mut assignments,
            &mut used_cols,
            quat_order,
            warnings,
        );
    } else {
        guess_from_values(
            columns,
            column_values,
            &mut assignments,
            &mut used_cols,
            warnings,
        );
    }

    // The convention follows from the attitude roles present, unless given.
    let has_all = |roles: &[Role]| {
        roles
            .iter()
            .all(|r| assignments.iter().any(|a| a.role == *r))
    };
    let found_paper = has_all(&[Role::Alpha, Role::Beta, Role::Gamma]);
    let found_aero = has_all(&[Role::Roll, Role::Pitch, Role::Yaw]);
    let found_quat = has_all(&[Role::Qw, Role::Qx, Role::Qy, Role::Qz]);
    let convention = match convention {
        Some(c) => Some(c),
        None => {
            let found: Vec<Convention> = [
                (found_quat, Convention::Quaternion),
                (found_aero, Convention::Aerospace),
                (found_paper, Convention::Paper),
            ]
            .iter()
            .filter(|(f, _)| *f)
            .map(|(_, c)| *c)
            .collect();
            if found.len() > 1 {
                warnings.push(Warning::caution(
                    "several_attitude_groups",
                    format!(
                        "the file has more than one attitude group ({}); using {:?}; choose with \
                     --convention",
                        found
                            .iter()
                            .map(|c| format!("{c:?}").to_lowercase())
                            .collect::<Vec<_>>()
                            .join(", "),
                        found[0]
                    ),
                ));
            }
            found.first().copied()
        }
    };

    let mut unused_columns = Vec::new();
    for c in columns {
        if !used_cols[c.index] {
            unused_columns.push(c.name.clone());
        }
    }
    assignments.sort_by_key(|a| a.role);
    Ok(Mapping {
        assignments,
        convention,
        quat_order: quat_order.unwrap_or_default(),
        unused_columns,
        magnetometers,
    })
}

/// Whether the finite sampled values of a latitude (longitude) column all lie within ±π/2 (±π),
/// so that they read as radians: as degrees they would all lie within 1.6° of 0° N 0° E, at sea.
pub fn radian_range(role: Role, values: &[f64]) -> bool {
    let limit = if role == Role::Lat {
        std::f64::consts::FRAC_PI_2
    } else {
        std::f64::consts::PI
    };
    let mut finite = values.iter().filter(|v| v.is_finite()).peekable();
    finite.peek().is_some() && finite.all(|v| v.abs() <= limit)
}

/// The magnetometer triples the header names: the columns that score as magnetometer x, y or z,
/// grouped by what remains of their tokens without the axis (`fluxa x` → `fluxa`); complete
/// groups only, in column order of their x.
fn mag_groups(columns: &[ColumnInfo], index_base: usize) -> Vec<MagGroup> {
    let mut partial: Vec<(Vec<String>, [Option<usize>; 3])> = Vec::new();
    for c in columns {
        if c.numeric_share < 0.5 {
            continue;
        }
        let Some(axis) = [Role::MagX, Role::MagY, Role::MagZ]
            .iter()
            .position(|r| name_score(&c.tokens, *r, index_base).is_some())
        else {
            continue;
        };
        let key = mag_key(&c.tokens);
        match partial.iter_mut().find(|(k, _)| *k == key) {
            Some((_, slots)) if slots[axis].is_none() => slots[axis] = Some(c.index),
            Some(_) => {}
            None => {
                let mut slots = [None; 3];
                slots[axis] = Some(c.index);
                partial.push((key, slots));
            }
        }
    }
    partial
        .into_iter()
        .filter_map(|(_, slots)| {
            let [Some(x), Some(y), Some(z)] = slots else {
                return None;
            };
            let names = [
                columns[x].name.clone(),
                columns[y].name.clone(),
                columns[z].name.clone(),
            ];
            let score = [(x, Role::MagX), (y, Role::MagY), (z, Role::MagZ)]
                .iter()
                .filter_map(|(c, r)| name_score(&columns[*c].tokens, *r, index_base))
                .sum();
            Some(MagGroup {
                id: group_id(&names, x),
                columns: names,
                indices: [x, y, z],
                selected: false,
                score,
            })
        })
        .collect()
}

/// A magnetometer column's tokens without the axis: axis letters and a trailing array index
/// dropped, `bx` → `b`.
fn mag_key(tokens: &[String]) -> Vec<String> {
    let mut key: Vec<String> = tokens
        .iter()
        .filter(|t| axis_of(t).is_none())
        .map(|t| {
            if t.len() >= 2 && t.is_ascii() {
                let (head, tail) = t.split_at(t.len() - 1);
                if MAG_WORDS.contains(&head) && axis_of(tail).is_some() {
                    return head.to_string();
                }
            }
            t.clone()
        })
        .collect();
    if tokens.iter().all(|t| axis_of(t).is_none())
        && key.last().is_some_and(|t| t.parse::<usize>().is_ok())
    {
        key.pop();
    }
    key
}

/// The common stem of three column names (`FLUXB_X`, `FLUXB_Y`, `FLUXB_Z` → `FLUXB`), or `#N`
/// (the x column, 1-based) when they share none.
fn group_id(names: &[String; 3], x: usize) -> String {
    let a: Vec<char> = names[0].chars().collect();
    let mut len = a.len();
    for other in &names[1..] {
        let b: Vec<char> = other.chars().collect();
        len = len.min(a.iter().zip(&b).take_while(|(p, q)| p == q).count());
    }
    let stem: String = a[..len].iter().collect();
    let stem = stem.trim_end_matches(|c: char| !c.is_alphanumeric());
    if stem.is_empty() {
        format!("#{}", x + 1)
    } else {
        stem.to_string()
    }
}

/// Which group to use: the one `mag_instance` names (its id, case-insensitively, or its 0-based
/// position), else the first. `None` when there is none or the caller mapped the axes.
fn choose_mag_group(
    groups: &[MagGroup],
    mag_instance: Option<&str>,
    overridden: bool,
) -> Result<Option<usize>> {
    if overridden {
        return Ok(None);
    }
    let list = || {
        groups
            .iter()
            .enumerate()
            .map(|(k, g)| format!("{k}: {} ({})", g.id, g.columns.join(", ")))
            .collect::<Vec<_>>()
            .join("; ")
    };
    match mag_instance.map(str::trim).filter(|w| !w.is_empty()) {
        None => Ok(groups
            .iter()
            .enumerate()
            .fold(None, |best: Option<(usize, f64)>, (k, g)| match best {
                Some((_, s)) if s >= g.score => best,
                _ => Some((k, g.score)),
            })
            .map(|(k, _)| k)),
        Some(want) => {
            let by_id = groups.iter().position(|g| g.id.eq_ignore_ascii_case(want));
            let by_number = want.parse::<usize>().ok().filter(|&k| k < groups.len());
            match by_id.or(by_number) {
                Some(k) => Ok(Some(k)),
                None if groups.is_empty() => Err(Error::invalid(format!(
                    "mag_instance {want}: the header names no complete magnetometer triple \
                     (x, y, z); map the columns with --map mag_x=NAME --map mag_y=NAME --map \
                     mag_z=NAME"
                ))),
                None => Err(Error::invalid(format!(
                    "mag_instance {want}: no such magnetometer; the file has {}; give one of the \
                     names or its number",
                    list()
                ))),
            }
        }
    }
}

/// `q0..q3`, `q1..q4`, `q[0]..q[3]`, `quat_0..`: four numbered columns with a quaternion word.
fn assign_quaternion_indices(
    columns: &[ColumnInfo],
    assignments: &mut Vec<Assignment>,
    used_cols: &mut [bool],
    quat_order: Option<QuatOrder>,
    warnings: &mut Vec<Warning>,
) {
    if [Role::Qw, Role::Qx, Role::Qy, Role::Qz]
        .iter()
        .any(|r| assignments.iter().any(|a| a.role == *r))
    {
        return;
    }
    let mut numbered: Vec<(usize, usize)> = Vec::new(); // (number, column)
    for c in columns {
        if used_cols[c.index] {
            continue;
        }
        let qword = c
            .tokens
            .iter()
            .any(|t| matches!(t.as_str(), "q" | "quat" | "quaternion" | "qtn"));
        if !qword {
            continue;
        }
        if let Some(n) = c.tokens.last().and_then(|t| t.parse::<usize>().ok()) {
            numbered.push((n, c.index));
        }
    }
    numbered.sort();
    if numbered.len() < 4 {
        return;
    }
    let base = numbered[0].0;
    let group: Vec<usize> = (0..4)
        .filter_map(|k| numbered.iter().find(|(n, _)| *n == base + k).map(|x| x.1))
        .collect();
    if group.len() != 4 {
        return;
    }
    let order = quat_order.unwrap_or_default();
    let roles = match order {
        QuatOrder::Wxyz => [Role::Qw, Role::Qx, Role::Qy, Role::Qz],
        QuatOrder::Xyzw => [Role::Qx, Role::Qy, Role::Qz, Role::Qw],
    };
    let certain = quat_order.is_some() || base == 0;
    if !certain {
        warnings.push(
            Warning::info(
                "quaternion_order_assumed",
                format!(
            "quaternion columns numbered from {base}: the first is read as the scalar part (w, \
             x, y, z order); if the scalar comes last pass --quat-order xyzw"
        ),
            )
            .with("base", base),
        );
    }
    for (k, col) in group.into_iter().enumerate() {
        used_cols[col] = true;
        assignments.push(Assignment {
            role: roles[k],
            column: col,
            column_name: columns[col].name.clone(),
            confidence: if certain { 0.9 } else { 0.6 },
            reason: format!("numbered quaternion component, {:?} order", order).to_lowercase(),
        });
    }
}

/// Roles for a file without a header, from values only.
fn guess_from_values(
    columns: &[ColumnInfo],
    values: &[Vec<f64>],
    assignments: &mut Vec<Assignment>,
    used_cols: &mut [bool],
    warnings: &mut Vec<Warning>,
) {
    let numeric: Vec<bool> = columns.iter().map(|c| c.numeric_share >= 0.9).collect();
    let is_free = |used: &[bool], i: usize| i < columns.len() && !used[i];
    let push = |assignments: &mut Vec<Assignment>,
                used: &mut [bool],
                role: Role,
                col: usize,
                conf: f64,
                reason: String| {
        if assignments.iter().any(|a| a.role == role) || used[col] {
            return;
        }
        used[col] = true;
        assignments.push(Assignment {
            role,
            column: col,
            column_name: columns[col].name.clone(),
            confidence: conf,
            reason,
        });
    };
    // Time: the first column that is ISO date-time text or non-decreasing and not constant.
    if !assignments.iter().any(|a| a.role == Role::Time) {
        for c in columns {
            if !is_free(used_cols, c.index) {
                continue;
            }
            if c.iso_share >= 0.9 {
                push(
                    assignments,
                    used_cols,
                    Role::Time,
                    c.index,
                    0.8,
                    "date-time text".into(),
                );
                break;
            }
            let v = &values[c.index];
            let varies = v.iter().any(|x| *x != v[0]);
            if numeric[c.index] && c.non_decreasing && varies {
                push(
                    assignments,
                    used_cols,
                    Role::Time,
                    c.index,
                    0.6,
                    "the first non-decreasing column".into(),
                );
                break;
            }
        }
    }
    // Magnetometer: the first triple of consecutive numeric columns whose magnitude looks like
    // the geomagnetic field in one of the known units.
    let have_mag = assignments.iter().any(|a| a.role.is_mag());
    let mut mag_end = None;
    if !have_mag && columns.len() >= 3 {
        for i in 0..columns.len() - 2 {
            if !(is_free(used_cols, i) && is_free(used_cols, i + 1) && is_free(used_cols, i + 2)) {
                continue;
            }
            if !(numeric[i] && numeric[i + 1] && numeric[i + 2]) {
                continue;
            }
            // Sampled columns can differ in length on ragged rows; use the rows all three have.
            let rows = values[i]
                .len()
                .min(values[i + 1].len())
                .min(values[i + 2].len());
            if rows == 0 {
                continue;
            }
            let norms: Vec<f64> = (0..rows)
                .map(|k| {
                    (values[i][k].powi(2) + values[i + 1][k].powi(2) + values[i + 2][k].powi(2))
                        .sqrt()
                })
                .collect();
            let med = super::units::median(&norms);
            let (g, _) = super::units::guess_mag_unit(med, None);
            // A steady magnitude (spread below 50 %) in a plausible unit.
            let spread = {
                let dev: Vec<f64> = norms.iter().map(|n| (n - med).abs()).collect();
                super::units::median(&dev) / med
            };
            if g.confidence >= 0.5 && spread < 0.5 {
                for (k, role) in [Role::MagX, Role::MagY, Role::MagZ].into_iter().enumerate() {
                    push(
                        assignments,
                        used_cols,
                        role,
                        i + k,
                        0.5,
                        format!(
                            "columns #{}..#{} have a steady magnitude like a geomagnetic field \
                             ({})",
                            i + 1,
                            i + 3,
                            g.reason
                        ),
                    );
                }
                mag_end = Some(i + 3);
                break;
            }
        }
    }
    // Attitude: the columns after the magnetometer (or the first free ones).
    let start = mag_end.unwrap_or(0);
    let free: Vec<usize> = (start..columns.len())
        .filter(|&i| is_free(used_cols, i) && numeric[i])
        .collect();
    if free.len() >= 4 {
        // Sampled columns can differ in length on ragged rows; use the rows all four have.
        let rows = (0..4).map(|j| values[free[j]].len()).min().unwrap_or(0);
        let unit_norm = (0..rows).all(|k| {
            let n = (0..4)
                .map(|j| values[free[j]][k].powi(2))
                .sum::<f64>()
                .sqrt();
            (n - 1.0).abs() < 0.02
        });
        if unit_norm && rows > 0 {
            for (j, role) in [Role::Qw, Role::Qx, Role::Qy, Role::Qz]
                .into_iter()
                .enumerate()
            {
                push(
                    assignments,
                    used_cols,
                    role,
                    free[j],
                    0.5,
                    "four columns of unit norm read as a w, x, y, z quaternion".into(),
                );
            }
            warnings.push(Warning::info(
                "headerless_quaternion",
                "no header: four unit-norm columns are read as a quaternion w, x, y, z rotating \
                 body into NED; override with --map and --quat-order",
            ));
            return;
        }
    }
    if free.len() >= 3 {
        for (j, role) in [Role::Roll, Role::Pitch, Role::Yaw].into_iter().enumerate() {
            push(
                assignments,
                used_cols,
                role,
                free[j],
                0.4,
                "the three columns after the magnetometer read as roll, pitch, yaw".into(),
            );
        }
        warnings.push(Warning::caution(
            "headerless_euler",
            "no header: the three columns after the magnetometer are read as roll, pitch, yaw \
             (aerospace, NED); if they are the paper's alpha, beta, gamma use --convention paper, \
             or map columns with --map ROLE=#N",
        ));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn toks(s: &str) -> (Vec<String>, Option<String>) {
        tokenize(s)
    }

    #[test]
    fn tokenizer_examples() {
        assert_eq!(
            toks("mag_x_nt"),
            (vec!["mag".into(), "x".into()], Some("nt".into()))
        );
        assert_eq!(toks("MagX").0, vec!["mag", "x"]);
        assert_eq!(toks("Bx").0, vec!["bx"]);
        assert_eq!(toks("flux_b_x").0, vec!["flux", "b", "x"]);
        assert_eq!(
            toks("mag_x [uT]"),
            (vec!["mag".into(), "x".into()], Some("uT".into()))
        );
        assert_eq!(toks("TimeUS"), (vec!["time".into()], Some("us".into())));
        assert_eq!(toks("time_s"), (vec!["time".into()], Some("s".into())));
        assert_eq!(
            toks("magnetometer_ga[0]"),
            (vec!["magnetometer".into(), "0".into()], Some("ga".into()))
        );
        assert_eq!(toks("q0").0, vec!["q", "0"]);
        assert_eq!(
            toks("\"lat_deg\""),
            (vec!["lat".into()], Some("deg".into()))
        );
        assert_eq!(toks("height_m"), (vec!["height".into()], Some("m".into())));
        assert_eq!(
            toks("ref_d_nt"),
            (vec!["ref".into(), "d".into()], Some("nt".into()))
        );
        assert_eq!(toks("t").0, vec!["t"]);
    }

    #[test]
    fn scores() {
        let s = |n: &str, r: Role| name_score(&tokenize(n).0, r, 0);
        assert!(s("mag_x", Role::MagX).is_some());
        assert!(s("mag_x", Role::MagY).is_none());
        assert!(s("Bx", Role::MagX).is_some());
        assert!(s("mx", Role::MagX).is_some());
        assert!(s("flux_b_z", Role::MagZ).is_some());
        assert!(s("OfsX", Role::MagX).is_none());
        assert!(s("ref_e_nt", Role::RefE).is_some());
        assert!(s("ref_e_nt", Role::MagX).is_none());
        assert!(s("ins_roll", Role::Roll).is_some());
        assert!(s("heading", Role::Yaw).is_some());
        assert!(s("azimuth", Role::Yaw).is_some());
        assert!(s("des_roll", Role::Roll).is_none());
        assert!(s("qw", Role::Qw).is_some());
        assert!(s("magnetometer_ga[1]", Role::MagY).is_some());
    }
}
