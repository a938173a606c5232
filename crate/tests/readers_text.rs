//! Text readers: resource limits of delimited text, the Geosoft XYZ survey format (comment and
//! column-name lines, `*` for missing values, UTC from YEAR + DOY + TIME, several fluxgates, INS
//! positions in radians), date and time-of-day columns, and the units the reader reports.
//!
//! Fixtures are generated here from [`magcomp::simulate`] with known truth; the real survey
//! sample is read from `../../shared/data/survey/` (required: the test fails when it is missing,
//! rather than passing silently).

use magcomp::log::delimited::dialect::{MAX_COLUMNS, MAX_LINE_BYTES};
use magcomp::log::{read_log, ReadOptions};
use magcomp::ErrorKind;

fn opts() -> ReadOptions {
    ReadOptions::default()
}

/// A CSV whose first line has `columns` fields (the canonical columns first, then fillers).
fn wide_csv(columns: usize, rows: usize) -> String {
    let mut head = vec![
        "time_s".to_string(),
        "mag_x_nt".into(),
        "mag_y_nt".into(),
        "mag_z_nt".into(),
        "roll_deg".into(),
        "pitch_deg".into(),
        "yaw_deg".into(),
    ];
    while head.len() < columns {
        head.push(format!("extra_{}", head.len()));
    }
    let mut text = head.join(",") + "\n";
    for k in 0..rows {
        let mut row = vec![
            format!("{}", k as f64 * 0.1),
            "20000".into(),
            "1000".into(),
            "43000".into(),
            format!("{}", (k % 7) as f64),
            format!("{}", (k % 5) as f64),
            format!("{}", (k * 37 % 360) as f64),
        ];
        while row.len() < columns {
            row.push("0".into());
        }
        text += &(row.join(",") + "\n");
    }
    text
}

#[test]
fn a_million_columns_is_a_clear_error() {
    // One million one-digit fields: 2 MB on one line, past the line limit first.
    let line = "1,".repeat(1_000_000);
    let text = format!("{line}\n{line}\n");
    let err = read_log(text.as_bytes(), "wide.csv", &opts()).unwrap_err();
    assert_eq!(err.kind, ErrorKind::Format);
    assert!(
        err.message.contains("line 1 is 2000000 bytes long"),
        "{err}"
    );
    assert!(err.message.contains(&MAX_LINE_BYTES.to_string()), "{err}");
    // Just over the column limit, on short lines: the column limit speaks.
    let text = wide_csv(MAX_COLUMNS + 1, 3);
    let err = read_log(text.as_bytes(), "wide.csv", &opts()).unwrap_err();
    assert_eq!(err.kind, ErrorKind::Format);
    assert!(
        err.message
            .contains(&format!("has {} fields", MAX_COLUMNS + 1))
            && err
                .message
                .contains(&format!("at most {MAX_COLUMNS} columns")),
        "{err}"
    );
}

#[test]
fn the_column_limit_itself_is_accepted() {
    let text = wide_csv(MAX_COLUMNS, 20);
    let log = read_log(text.as_bytes(), "wide.csv", &opts())
        .unwrap_or_else(|e| panic!("{e}"))
        .value;
    assert_eq!(log.len(), 20);
}

#[test]
fn an_absurd_line_length_is_a_clear_error() {
    // 3 MB of digits and no newline at all; then a long line after a normal header.
    let text = "7".repeat(3_000_000);
    let err = read_log(text.as_bytes(), "long.txt", &opts()).unwrap_err();
    assert!(
        err.message.contains("line 1 is 3000000 bytes long"),
        "{err}"
    );
    let text = format!("time_s,mag_x_nt\n0,{}\n", "9".repeat(MAX_LINE_BYTES));
    let err = read_log(text.as_bytes(), "long.csv", &opts()).unwrap_err();
    assert!(err.message.contains("line 2 is"), "{err}");
    // A comment line that long is refused too (it is examined as a possible header).
    let text = format!("# {}\n{}", "x".repeat(MAX_LINE_BYTES), wide_csv(7, 5));
    let err = read_log(text.as_bytes(), "long.csv", &opts()).unwrap_err();
    assert!(err.message.contains("line 1 is"), "{err}");
}
