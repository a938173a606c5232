//! The survey side-table of a delimited file: the scalar magnetometers, fluxgates, line numbers,
//! diurnal, measured total field and height that an airborne survey's Tolles–Lawson fit needs.
//!
//! The [`super::super::Log`] holds what the vector fit needs (one magnetometer triple with its
//! attitude); a survey file carries more, and a Tolles–Lawson fit needs neither attitude nor a
//! reference. So the survey columns are read beside the log, from every data row of the file,
//! into a [`SurveyTable`]: row `k` came from physical line `source_rows[k]`, the same line index
//! as [`super::super::Log::source_rows`], which is how a table row and a log sample are matched.
//!
//! ## Names
//! A requested name matches a header name when both agree after lower-casing and dropping `_`,
//! `-` and blanks (`mag_4_uc` = `MAG4UC` = `Mag-4-UC`). The SGL Geosoft XYZ and MagNav.jl HDF5
//! names of the same sensor are aliases: `mag_N_uc` = `UNCOMPMAGN`, `mag_N_c` = `COMPMAGN`. A
//! fluxgate is named by its stem (`flux_a`, `FLUXB`): its columns are `STEM_X`, `STEM_Y`,
//! `STEM_Z` under the same rule. Line numbers are `LINE`/`line`, the diurnal `DIURNAL`/`diurnal`,
//! the measured total field `COMPMAG1`/`mag_1_c` unless another column is named; the height is
//! the column the mapping chose ([`super::super::mapping`]: `INS_HGT`, `MSL-Z`, `ALT`/`alt`,
//! `BARO`, in that order), reported by a coded info diagnostic (`survey_height_column`).
//! Aircraft currents and voltages (the regressors of `current:NAME` terms) are found by their
//! name as written, else under the same rule (`cur_strb` = `CUR_STRB`); an unknown one is an
//! error that lists the file's `cur_*`/`v_*` columns (any case), or its numeric columns when it
//! has none.
//!
//! ## Units
//! Fields in nT as the file writes them (survey exports use nT), currents and voltages in the
//! file's unit (A, V) as written, time in seconds of the time
//! column plus 86 400 s per day of the `DOY` column after the first row's, heights in m. A `*`
//! or an empty cell is NaN; a row without a time is dropped.

use super::super::mapping::Role;
use super::super::ReadOptions;
use super::{data_lines, layout, parse_cell, split_fields, Layout};
use crate::error::{Error, ErrorKind, Parsed, Result, Warning};
use nalgebra::Vector3;

/// Which survey columns to read.
#[derive(Debug, Clone, Default, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(default)]
pub struct SurveyColumns {
    /// Scalar magnetometers by name (`mag_4_uc`, `UNCOMPMAG4`).
    pub scalars: Vec<String>,
    /// Fluxgates by stem (`flux_b`, `FLUXB`).
    pub vectors: Vec<String>,
    /// The measured total-field column; default `COMPMAG1`/`mag_1_c` when present.
    pub total_field: Option<String>,
    /// Aircraft currents or voltages by name (`cur_strb`, `CUR_STRB`, `V_BAT1`), the regressors
    /// of `current:NAME` Tolles–Lawson terms.
    pub currents: Vec<String>,
}

/// A named scalar series, nT.
#[derive(Debug, Clone, PartialEq)]
pub struct NamedSeries {
    /// The name as requested.
    pub name: String,
    /// The header name it matched.
    pub column: String,
    pub values: Vec<f64>,
}

/// A named fluxgate, body frame as the file writes it, nT.
#[derive(Debug, Clone, PartialEq)]
pub struct NamedVectors {
    /// The stem as requested.
    pub stem: String,
    /// The x, y, z header names.
    pub columns: [String; 3],
    pub values_nt: Vec<Vector3<f64>>,
}

/// The survey columns of every data row.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SurveyTable {
    /// Physical line index of each row (as [`super::super::Log::source_rows`]).
    pub source_rows: Vec<usize>,
    /// Seconds on the file's clock (see the module docs).
    pub time_s: Vec<f64>,
    /// The time column's header name.
    pub time_column: String,
    pub line: Option<NamedSeries>,
    pub diurnal_nt: Option<NamedSeries>,
    pub total_field_nt: Option<NamedSeries>,
    pub height_m: Option<NamedSeries>,
    /// In the order requested.
    pub scalars: Vec<NamedSeries>,
    pub vectors: Vec<NamedVectors>,
    /// The currents requested, in the order requested, in the file's unit (A, V).
    pub currents: Vec<NamedSeries>,
}

impl SurveyTable {
    pub fn len(&self) -> usize {
        self.time_s.len()
    }

    pub fn is_empty(&self) -> bool {
        self.time_s.is_empty()
    }

    /// The median interval between rows, s (NaN with fewer than two rows).
    pub fn median_interval_s(&self) -> f64 {
        let mut d: Vec<f64> = self
            .time_s
            .windows(2)
            .map(|w| w[1] - w[0])
            .filter(|d| d.is_finite() && *d > 0.0)
            .collect();
        if d.is_empty() {
            return f64::NAN;
        }
        d.sort_by(f64::total_cmp);
        d[d.len() / 2]
    }
}

/// A name lower-cased without `_`, `-` and blanks.
pub fn normalise(name: &str) -> String {
    name.chars()
        .filter(|c| !matches!(c, '_' | '-' | ' ' | '"'))
        .flat_map(char::to_lowercase)
        .collect()
}

/// The other spelling of an SGL / MagNav.jl scalar name (`mag4uc` ↔ `uncompmag4`, `mag1c` ↔
/// `compmag1`), both normalised.
fn alias(normalised: &str) -> Option<String> {
    let digits = |s: &str| !s.is_empty() && s.chars().all(|c| c.is_ascii_digit());
    if let Some(n) = normalised.strip_prefix("uncompmag").filter(|n| digits(n)) {
        return Some(format!("mag{n}uc"));
    }
    if let Some(n) = normalised.strip_prefix("compmag").filter(|n| digits(n)) {
        return Some(format!("mag{n}c"));
    }
    let rest = normalised.strip_prefix("mag")?;
    if let Some(n) = rest.strip_suffix("uc").filter(|n| digits(n)) {
        return Some(format!("uncompmag{n}"));
    }
    rest.strip_suffix('c')
        .filter(|n| digits(n))
        .map(|n| format!("compmag{n}"))
}

/// The column whose header matches `name` (directly, else by its alias).
fn find(names: &[String], name: &str) -> Option<usize> {
    let want = normalise(name);
    let hit = |w: &str| names.iter().position(|n| normalise(n) == w);
    hit(&want).or_else(|| alias(&want).and_then(|a| hit(&a)))
}

/// The column named exactly `name`, else the one [`find`] matches.
fn find_exact(names: &[String], name: &str) -> Option<usize> {
    names
        .iter()
        .position(|n| n == name)
        .or_else(|| find(names, name))
}

/// Whether a header name is an aircraft current or voltage: it starts with `cur_` or `v_`
/// (any case), as SGL's `CUR_STRB`, `CUR_ACHi`, `V_BAT1`.
pub fn is_current_name(name: &str) -> bool {
    let lower = name.to_lowercase();
    lower.starts_with("cur_") || lower.starts_with("v_")
}

/// The current and voltage columns among the names ([`is_current_name`]), in file order.
pub fn current_names(names: &[String]) -> Vec<String> {
    names
        .iter()
        .filter(|n| is_current_name(n))
        .cloned()
        .collect()
}

/// The x, y, z columns of a fluxgate stem.
fn find_vector(names: &[String], stem: &str) -> Option<[usize; 3]> {
    let s = normalise(stem);
    let axis = |a: &str| names.iter().position(|n| normalise(n) == format!("{s}{a}"));
    Some([axis("x")?, axis("y")?, axis("z")?])
}

/// The stems of every complete `…_X/_Y/_Z` triple among the names, for messages.
pub fn vector_stems(names: &[String]) -> Vec<String> {
    names
        .iter()
        .filter_map(|n| {
            let stem = n.strip_suffix("_X").or_else(|| n.strip_suffix("_x"))?;
            find_vector(names, stem).map(|_| stem.to_string())
        })
        .collect()
}

fn missing_column(what: &str, name: &str, file_name: &str, names: &[String], hint: &str) -> Error {
    Error::invalid(format!(
        "{file_name}: no {what} column '{name}' (names are compared without case, '_' and '-'); \
         the file has: {}; {hint}",
        names.join(", ")
    ))
}

/// The error for a current column the file does not have: it lists the file's current and
/// voltage columns, or, when it has none, every column with a number in its first data rows.
fn missing_current(
    name: &str,
    file_name: &str,
    names: &[String],
    bytes: &[u8],
    layout: &Layout,
) -> Error {
    let currents = current_names(names);
    let (what, listed) = if currents.is_empty() {
        (
            "no cur_*/v_* column; its numeric columns are",
            numeric_names(bytes, layout),
        )
    } else {
        ("its current and voltage columns are", currents)
    };
    Error::invalid(format!(
        "{file_name}: no current column '{name}' for the term current:{name} (names are \
         compared as written, then without case, '_' and '-'); {what}: {}; name one of them \
         in --tl-terms (e.g. 18,current:{}) or leave the current term out",
        listed.join(", "),
        listed.first().map_or("NAME", String::as_str)
    ))
}

/// The columns that hold a number in at least one of the first 100 data rows.
fn numeric_names(bytes: &[u8], layout: &Layout) -> Vec<String> {
    let dialect = &layout.dialect;
    let mut numeric = vec![false; dialect.names.len()];
    for (_, line) in data_lines(bytes, dialect).take(100) {
        for (n, f) in numeric
            .iter_mut()
            .zip(split_fields(line, dialect.delimiter))
        {
            *n |= parse_cell(&f, dialect.decimal_comma).is_some();
        }
    }
    dialect
        .names
        .iter()
        .zip(numeric)
        .filter(|(_, n)| *n)
        .map(|(name, _)| name.clone())
        .collect()
}

/// Reads the survey columns of a delimited file.
pub fn read_survey(
    bytes: &[u8],
    file_name: &str,
    options: &ReadOptions,
    request: &SurveyColumns,
) -> Result<Parsed<SurveyTable>> {
    let Parsed {
        value: layout,
        mut warnings,
    } = layout(bytes, options)?;
    let names = &layout.dialect.names;
    if layout.dialect.header_line.is_none() {
        return Err(Error::invalid(format!(
            "{file_name}: the file has no header line, so its survey columns cannot be found by \
             name; add a header (Geosoft XYZ: a `/` line with the column names)"
        )));
    }
    let mut scalar_cols = Vec::new();
    for name in &request.scalars {
        let col = find(names, name).ok_or_else(|| {
            missing_column(
                "scalar magnetometer",
                name,
                file_name,
                names,
                "name one with --scalar (e.g. mag_4_uc or UNCOMPMAG4)",
            )
        })?;
        scalar_cols.push((name.clone(), col));
    }
    let mut vector_cols = Vec::new();
    for stem in &request.vectors {
        let cols = find_vector(names, stem).ok_or_else(|| {
            let stems = vector_stems(names);
            missing_column(
                "fluxgate",
                &format!("{stem}_x/_y/_z"),
                file_name,
                names,
                &if stems.is_empty() {
                    "the file has no x/y/z triple to use as a fluxgate".to_string()
                } else {
                    format!("fluxgate stems found: {}", stems.join(", "))
                },
            )
        })?;
        vector_cols.push((stem.clone(), cols));
    }
    let mut current_cols = Vec::new();
    for name in &request.currents {
        let col = find_exact(names, name)
            .ok_or_else(|| missing_current(name, file_name, names, bytes, &layout))?;
        current_cols.push((name.clone(), col));
    }
    let total_col = match &request.total_field {
        Some(name) => Some((
            name.clone(),
            find(names, name).ok_or_else(|| {
                missing_column(
                    "total-field",
                    name,
                    file_name,
                    names,
                    "name the measured total field (e.g. COMPMAG1 or mag_1_c)",
                )
            })?,
        )),
        None => find(names, "mag_1_c").map(|c| ("mag_1_c".to_string(), c)),
    };
    let time_col = layout.mapping.column(Role::Time).ok_or_else(|| {
        Error::invalid(format!(
            "{file_name}: no time column was found; name it with --map time=NAME"
        ))
    })?;
    let height_col = layout.mapping.column(Role::Height);
    if let Some(h) = height_col {
        warnings.push(
            Warning::info(
                "survey_height_column",
                format!("heights are taken from the column '{}'", names[h]),
            )
            .with("column", names[h].as_str()),
        );
    }
    let mut table = SurveyTable {
        time_column: names[time_col].clone(),
        ..SurveyTable::default()
    };
    let single = |col: Option<usize>, name: &str| {
        col.map(|c| NamedSeries {
            name: name.to_string(),
            column: names[c].clone(),
            values: Vec::new(),
        })
    };
    table.line = single(find(names, "line"), "line");
    table.diurnal_nt = single(find(names, "diurnal"), "diurnal");
    table.height_m = single(height_col, "height");
    table.total_field_nt = total_col.as_ref().and_then(|(n, c)| single(Some(*c), n));
    table.scalars = scalar_cols
        .iter()
        .filter_map(|(n, c)| single(Some(*c), n))
        .collect();
    table.currents = current_cols
        .iter()
        .filter_map(|(n, c)| single(Some(*c), n))
        .collect();
    table.vectors = vector_cols
        .iter()
        .map(|(stem, c)| NamedVectors {
            stem: stem.clone(),
            columns: c.map(|i| names[i].clone()),
            values_nt: Vec::new(),
        })
        .collect();
    let cols = Columns {
        time: time_col,
        doy: layout.mapping.column(Role::Doy),
        line: find(names, "line"),
        diurnal: find(names, "diurnal"),
        height: height_col,
        total: total_col.map(|(_, c)| c),
        scalars: scalar_cols.iter().map(|(_, c)| *c).collect(),
        vectors: vector_cols.iter().map(|(_, c)| *c).collect(),
        currents: current_cols.iter().map(|(_, c)| *c).collect(),
    };
    fill_rows(bytes, &layout, &cols, &mut table);
    if table.is_empty() {
        return Err(Error::new(
            ErrorKind::TooFewSamples,
            format!(
                "{file_name}: no data row with a time in column '{}' was found",
                table.time_column
            ),
        ));
    }
    Ok(Parsed {
        value: table,
        warnings,
    })
}

/// The column indices of the table.
struct Columns {
    time: usize,
    doy: Option<usize>,
    line: Option<usize>,
    diurnal: Option<usize>,
    height: Option<usize>,
    total: Option<usize>,
    scalars: Vec<usize>,
    vectors: Vec<[usize; 3]>,
    currents: Vec<usize>,
}

/// Parses every data row into the table's columns.
fn fill_rows(bytes: &[u8], layout: &Layout, cols: &Columns, table: &mut SurveyTable) {
    let dialect = &layout.dialect;
    let mut first_doy: Option<f64> = None;
    for (index, line) in data_lines(bytes, dialect) {
        let fields = split_fields(line, dialect.delimiter);
        let num = |c: usize| {
            fields
                .get(c)
                .and_then(|f| parse_cell(f, dialect.decimal_comma))
                .unwrap_or(f64::NAN)
        };
        let mut t = num(cols.time);
        if let Some(d) = cols.doy.map(num).filter(|d| d.is_finite()) {
            t += 86_400.0 * (d - *first_doy.get_or_insert(d));
        }
        if !t.is_finite() {
            continue;
        }
        table.source_rows.push(index);
        table.time_s.push(t);
        for (series, col) in [
            (&mut table.line, cols.line),
            (&mut table.diurnal_nt, cols.diurnal),
            (&mut table.height_m, cols.height),
            (&mut table.total_field_nt, cols.total),
        ] {
            if let (Some(s), Some(c)) = (series.as_mut(), col) {
                s.values.push(num(c));
            }
        }
        for (s, c) in table.scalars.iter_mut().zip(&cols.scalars) {
            s.values.push(num(*c));
        }
        for (s, c) in table.currents.iter_mut().zip(&cols.currents) {
            s.values.push(num(*c));
        }
        for (v, c) in table.vectors.iter_mut().zip(&cols.vectors) {
            v.values_nt
                .push(Vector3::new(num(c[0]), num(c[1]), num(c[2])));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const XYZ: &str =
        "/ survey\n/ LINE TIME DOY MSL-Z UNCOMPMAG4 FLUXB_X FLUXB_Y FLUXB_Z COMPMAG1 DIURNAL\n\
        Line 1006.04\n\
        1006.04 100.0 181 3000 54000.5 17000 -3000 51000 54010 2.5\n\
        1006.04 100.1 181 3001 * 17001 -3001 51001 54011 2.6\n\
        1006.04 86399.9 181 3002 54001 17002 -3002 51002 54012 2.7\n\
        1006.04 0.0 182 3003 54002 17003 -3003 51003 54013 2.8\n";

    fn request() -> SurveyColumns {
        SurveyColumns {
            scalars: vec!["mag_4_uc".into()],
            vectors: vec!["flux_b".into()],
            ..SurveyColumns::default()
        }
    }

    const CURRENTS: &str =
        "/ LINE TIME UNCOMPMAG4 FLUXB_X FLUXB_Y FLUXB_Z CUR_STRB cur_strb V_BAT1\n\
        1001.01 0.0 54000 17000 -3000 51000 1.5 2.5 28.1\n\
        1001.01 0.1 54001 17001 -3001 51001 * 2.6 28.2\n";

    #[test]
    fn currents_are_read_by_exact_name_first_then_without_case() {
        let mut r = request();
        r.currents = vec!["cur_strb".into(), "CUR_STRB".into(), "v_bat1".into()];
        let t = read_survey(CURRENTS.as_bytes(), "t.xyz", &ReadOptions::default(), &r)
            .unwrap()
            .value;
        let got: Vec<(&str, &str)> = t
            .currents
            .iter()
            .map(|c| (c.name.as_str(), c.column.as_str()))
            .collect();
        assert_eq!(
            got,
            [
                ("cur_strb", "cur_strb"),
                ("CUR_STRB", "CUR_STRB"),
                ("v_bat1", "V_BAT1")
            ]
        );
        assert_eq!(t.currents[0].values, [2.5, 2.6]);
        assert_eq!(t.currents[1].values[0], 1.5);
        assert!(t.currents[1].values[1].is_nan(), "a '*' is NaN");
    }

    #[test]
    fn an_unknown_current_lists_the_current_columns_or_the_numeric_ones() {
        let mut r = request();
        r.currents = vec!["cur_heater".into()];
        let e = read_survey(CURRENTS.as_bytes(), "t.xyz", &ReadOptions::default(), &r).unwrap_err();
        assert!(
            e.message.contains("cur_heater")
                && e.message.contains("CUR_STRB, cur_strb, V_BAT1")
                && !e.message.contains("UNCOMPMAG4"),
            "{}",
            e.message
        );
        // Without any cur_*/v_* column, the numeric columns are the candidates.
        let e = read_survey(XYZ.as_bytes(), "t.xyz", &ReadOptions::default(), &r).unwrap_err();
        assert!(
            e.message
                .contains("numeric columns are: LINE, TIME, DOY, MSL-Z, UNCOMPMAG4"),
            "{}",
            e.message
        );
    }

    #[test]
    fn names_match_across_sgl_and_magnav_spellings() {
        let names: Vec<String> = ["UNCOMPMAG4", "COMPMAG1", "FLUXA_X", "FLUXA_Y", "FLUXA_Z"]
            .map(String::from)
            .to_vec();
        assert_eq!(find(&names, "mag_4_uc"), Some(0));
        assert_eq!(find(&names, "MAG4UC"), Some(0));
        assert_eq!(find(&names, "uncompmag4"), Some(0));
        assert_eq!(find(&names, "mag_1_c"), Some(1));
        assert_eq!(find(&names, "mag_5_uc"), None);
        assert_eq!(find_vector(&names, "flux_a"), Some([2, 3, 4]));
        assert_eq!(find_vector(&names, "FLUXA"), Some([2, 3, 4]));
        assert_eq!(vector_stems(&names), vec!["FLUXA".to_string()]);
    }

    #[test]
    fn the_table_holds_every_requested_column_in_internal_units() {
        let got =
            read_survey(XYZ.as_bytes(), "t.xyz", &ReadOptions::default(), &request()).unwrap();
        let t = got.value;
        assert_eq!(t.len(), 4);
        assert_eq!(t.source_rows, vec![3, 4, 5, 6]);
        // The day after: 86 400 s on.
        assert_eq!(t.time_s, vec![100.0, 100.1, 86399.9, 86400.0]);
        assert!(t.scalars[0].values[1].is_nan());
        assert_eq!(t.scalars[0].column, "UNCOMPMAG4");
        assert_eq!(
            t.vectors[0].values_nt[2],
            Vector3::new(17002.0, -3002.0, 51002.0)
        );
        assert_eq!(t.line.as_ref().unwrap().values[0], 1006.04);
        assert_eq!(t.diurnal_nt.as_ref().unwrap().values[3], 2.8);
        assert_eq!(t.total_field_nt.as_ref().unwrap().column, "COMPMAG1");
        assert_eq!(t.height_m.as_ref().unwrap().column, "MSL-Z");
        let w = got
            .warnings
            .iter()
            .find(|w| w.code == "survey_height_column")
            .unwrap();
        assert_eq!(w.values["column"], "MSL-Z");
    }

    #[test]
    fn an_unknown_name_says_what_the_file_has() {
        let mut r = request();
        r.scalars = vec!["mag_9_uc".into()];
        let e = read_survey(XYZ.as_bytes(), "t.xyz", &ReadOptions::default(), &r).unwrap_err();
        assert!(
            e.message.contains("mag_9_uc") && e.message.contains("UNCOMPMAG4"),
            "{}",
            e.message
        );
        let mut r = request();
        r.vectors = vec!["flux_q".into()];
        let e = read_survey(XYZ.as_bytes(), "t.xyz", &ReadOptions::default(), &r).unwrap_err();
        assert!(e.message.contains("stems found: FLUXB"), "{}", e.message);
    }
}
