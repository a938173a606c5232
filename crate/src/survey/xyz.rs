//! Writing columns as Geosoft XYZ or CSV text, the formats airborne surveys exchange.
//!
//! Geosoft XYZ: `/` comment lines, the column names on a `/` line, whitespace-separated values
//! right-aligned in columns as wide as the widest entry, `*` for a missing value. CSV: one header
//! line, commas, an empty field for a missing value. Numbers are written with the shortest text
//! that reads back to the same `f64` (Rust's `Display`), so nothing is lost in a round trip.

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

/// The columns as Geosoft XYZ, after the given comment lines (written with a leading `/ `).
pub fn to_geosoft_xyz(comments: &[String], columns: &[Column<'_>]) -> String {
    let n = rows(columns);
    let cells: Vec<Vec<String>> = (0..columns.len())
        .map(|j| (0..n).map(|k| cell(columns, j, k, "*")).collect())
        .collect();
    let widths: Vec<usize> = columns
        .iter()
        .zip(&cells)
        .map(|(c, v)| {
            v.iter()
                .map(String::len)
                .max()
                .unwrap_or(0)
                .max(c.name.len())
        })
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

#[cfg(test)]
mod tests {
    use super::*;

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
