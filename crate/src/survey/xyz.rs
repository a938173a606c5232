//! Writing columns as Geosoft XYZ or CSV text, the formats airborne surveys exchange.
//!
//! Geosoft XYZ: `/` comment lines, the column names on a `/` line, whitespace-separated values
//! right-aligned in columns as wide as the widest entry, `*` for a missing value. CSV: one header
//! line, commas, an empty field for a missing value. Numbers are written with the shortest text
//! that reads back to the same `f64` (Rust's `Display`), so nothing is lost in a round trip.
//!
//! Written back in the input's own layout ([`append_to_input`]): every line of a Geosoft XYZ
//! file is kept byte for byte (the `/` comment and header lines, the `Line`/`Tie` records, blank
//! lines, the data rows with their own number formats and column order), the names of the added
//! columns are appended to the header line and each data row gets the added values, right-aligned
//! in columns as wide as the widest entry, `*` where a row has no value (a row the reader dropped,
//! a sample without one).

/// One column: its name and one value per row (NaN: missing).
#[derive(Debug, Clone, Copy)]
pub struct Column<'a> {
    pub name: &'a str,
    pub values: &'a [f64],
}

fn rows(columns: &[Column<'_>]) -> usize {
    columns.iter().map(|c| c.values.len()).max().unwrap_or(0)
}

fn cell(columns: &[Column<'_>], j: usize, k: usize, missing: &str) -> String {
    match columns[j].values.get(k) {
        Some(v) if v.is_finite() => format!("{v}"),
        _ => missing.to_string(),
    }
}

/// The width of a right-aligned column: its widest entry or its name.
fn width<'s>(name: &str, texts: impl Iterator<Item = &'s String>) -> usize {
    texts.map(String::len).max().unwrap_or(0).max(name.len())
}

/// The columns as Geosoft XYZ, after the given comment lines (written with a leading `/ `).
pub fn to_geosoft_xyz(comments: &[String], columns: &[Column<'_>]) -> String {
    let n = rows(columns);
    let cells: Vec<Vec<String>> = (0..columns.len())
        .map(|j| (0..n).map(|k| cell(columns, j, k, "*")).collect())
        .collect();
    let widths: Vec<usize> = columns
        .iter()
        .zip(&cells)
        .map(|(c, v)| width(c.name, v.iter()))
        .collect();
    let mut out = String::new();
    for c in comments {
        out.push_str("/ ");
        out.push_str(c);
        out.push('\n');
    }
    out.push('/');
    for (c, w) in columns.iter().zip(&widths) {
        out.push_str(&format!(" {:>w$}", c.name, w = *w));
    }
    out.push('\n');
    for k in 0..n {
        out.push(' ');
        for (j, w) in widths.iter().enumerate() {
            out.push_str(&format!(" {:>w$}", cells[j][k], w = *w));
        }
        out.push('\n');
    }
    out
}

/// The columns as CSV with one header line.
pub fn to_csv(columns: &[Column<'_>]) -> String {
    let n = rows(columns);
    let mut out = columns.iter().map(|c| c.name).collect::<Vec<_>>().join(",");
    out.push('\n');
    for k in 0..n {
        let row: Vec<String> = (0..columns.len())
            .map(|j| cell(columns, j, k, ""))
            .collect();
        out.push_str(&row.join(","));
        out.push('\n');
    }
    out
}

/// A column to append to the lines of an input file: `values[i]` belongs to the physical line
/// `lines[i]` (0-based, as [`crate::log::Log::source_rows`] numbers them).
#[derive(Debug, Clone, Copy)]
pub struct LineColumn<'a> {
    pub name: &'a str,
    pub lines: &'a [usize],
    pub values: &'a [f64],
}

/// Whether a delimited file is Geosoft XYZ: whitespace-separated with its column names on a `/`
/// line.
pub fn is_geosoft_xyz(dialect: &crate::log::delimited::Dialect, lines: &[&[u8]]) -> bool {
    dialect.delimiter == crate::log::delimited::Delimiter::Whitespace
        && dialect
            .header_line
            .and_then(|i| lines.get(i))
            .is_some_and(|l| l.trim_ascii_start().starts_with(b"/"))
}

/// The input's lines with `columns` appended, in the input's own layout (see the module docs).
/// `header_line` is the line that names the columns and `first_data_line` the first line that
/// can hold data; after it, every line that is not blank, a `/` comment or a `Line`/`Tie` record
/// is a data row. Lines are joined with `\n`; invalid UTF-8 is replaced.
pub fn append_to_input(
    lines: &[&[u8]],
    header_line: Option<usize>,
    first_data_line: usize,
    columns: &[LineColumn<'_>],
) -> String {
    // Per column, its text on each physical line.
    let texts: Vec<Vec<Option<String>>> = columns
        .iter()
        .map(|c| {
            let mut t = vec![None; lines.len()];
            for (&line, &v) in c.lines.iter().zip(c.values) {
                if let Some(slot) = t.get_mut(line) {
                    *slot = v.is_finite().then(|| format!("{v}"));
                }
            }
            t
        })
        .collect();
    let widths: Vec<usize> = columns
        .iter()
        .zip(&texts)
        .map(|(c, t)| width(c.name, t.iter().flatten()).max(1))
        .collect();
    let is_data = |i: usize, line: &[u8]| {
        let t = line.trim_ascii();
        i >= first_data_line
            && Some(i) != header_line
            && !t.is_empty()
            && !t.starts_with(b"/")
            && !crate::log::delimited::tokenize::is_line_marker(line)
    };
    let mut out = String::with_capacity(lines.iter().map(|l| l.len() + 1).sum::<usize>());
    for (i, line) in lines.iter().enumerate() {
        out.push_str(&String::from_utf8_lossy(line));
        if Some(i) == header_line {
            for (c, w) in columns.iter().zip(&widths) {
                out.push_str(&format!(" {:>w$}", c.name, w = *w));
            }
        } else if is_data(i, line) {
            for (t, w) in texts.iter().zip(&widths) {
                out.push_str(&format!(" {:>w$}", t[i].as_deref().unwrap_or("*"), w = *w));
            }
        }
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn appended_columns_keep_every_input_line() {
        let input = "/ flight 7\n/   LINE     TIME  MAG  \nLine 1001.01\n 1001.01  10.00  5.1  \n 1001.01  10.10    *  \n\nTie 20\n 20.00  10.20  5.3\n";
        let lines: Vec<&[u8]> = input.as_bytes().split(|&b| b == b'\n').collect();
        let lines = &lines[..lines.len() - 1];
        let values = [1.25, -0.5];
        let cols = [LineColumn {
            name: "MAG_comp_nt",
            lines: &[3, 7],
            values: &values,
        }];
        let out = append_to_input(lines, Some(1), 2, &cols);
        let expected = "/ flight 7\n/   LINE     TIME  MAG   MAG_comp_nt\nLine 1001.01\n 1001.01  10.00  5.1          1.25\n 1001.01  10.10    *             *\n\nTie 20\n 20.00  10.20  5.3        -0.5\n";
        assert_eq!(out, expected);
    }

    #[test]
    fn xyz_marks_missing_values_and_aligns_columns() {
        let a = [1.5, f64::NAN];
        let b = [1002.01, 1002.01];
        let cols = [
            Column {
                name: "UNCOMPMAG1",
                values: &a,
            },
            Column {
                name: "LINE",
                values: &b,
            },
        ];
        let text = to_geosoft_xyz(&["flight 1".into()], &cols);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "/ flight 1");
        assert_eq!(lines[1], "/ UNCOMPMAG1    LINE");
        assert_eq!(lines[2], "         1.5 1002.01");
        assert_eq!(lines[3], "           * 1002.01");
        assert_eq!(to_csv(&cols), "UNCOMPMAG1,LINE\n1.5,1002.01\n,1002.01\n");
    }
}
