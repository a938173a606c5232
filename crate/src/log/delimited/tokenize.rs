//! Tokenising delimited text: physical lines, comment and blank lines, and splitting a line into
//! fields.
//!
//! Lines are split at `\n` with a trailing `\r` removed and a UTF-8 byte-order mark skipped, so
//! line `k` of [`lines`] is line index `k` everywhere in the readers. Fields honour double quotes
//! (`"mag x"`, `""` for a quote inside). [`split_fields`] allocates and serves sniffing and
//! inspection; the row parser reads fields in place and uses `field_text` only for cells its
//! fast number path cannot take.

/// How fields are separated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Delimiter {
    /// One byte: `,`, `\t`, `;`, `|`.
    Byte(u8),
    /// Runs of spaces and tabs.
    Whitespace,
}

impl Delimiter {
    pub fn describe(self) -> String {
        match self {
            Delimiter::Byte(b'\t') => "tab".to_string(),
            Delimiter::Byte(b) => format!("'{}'", b as char),
            Delimiter::Whitespace => "whitespace".to_string(),
        }
    }
}

/// Iterate the physical lines of a file (split at `\n`, a trailing `\r` removed). Line `k` of
/// this iterator is line index `k` in [`crate::log::Log::source_rows`] and
/// [`super::Dialect::header_line`].
pub fn lines(bytes: &[u8]) -> impl Iterator<Item = &[u8]> {
    let bytes = strip_bom(bytes);
    let ends_with_newline = bytes.last() == Some(&b'\n');
    let mut it = bytes.split(|&b| b == b'\n').peekable();
    std::iter::from_fn(move || {
        let line = it.next()?;
        if ends_with_newline && it.peek().is_none() {
            return None;
        }
        Some(line.strip_suffix(b"\r").unwrap_or(line))
    })
}

/// The number of [`lines`], counted with `memchr` (several times faster than iterating them):
/// the text after the last line end is a line, unless it is empty (a final `\n`); an empty text
/// is one empty line. (A byte-order mark, which holds no line end, changes nothing.)
pub fn count_lines(bytes: &[u8]) -> usize {
    let bytes = strip_bom(bytes);
    let newlines = memchr::memchr_iter(b'\n', bytes).count();
    if bytes.last() == Some(&b'\n') {
        newlines
    } else {
        newlines + 1
    }
}

pub(crate) fn strip_bom(bytes: &[u8]) -> &[u8] {
    bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes)
}

/// A comment line: starting with `#`, `%` or `/` (which covers `//` and the Geosoft XYZ comment
/// and column-name lines) after blanks.
pub(crate) fn is_comment(line: &[u8]) -> bool {
    let t = trim_ascii(line);
    t.starts_with(b"#") || t.starts_with(b"%") || t.starts_with(b"/")
}

/// A Geosoft XYZ line marker: `Line 1003.01`, `Tie 20`, `Trend 5` (the keyword, case-insensitive,
/// then one label), which starts a survey line's rows and is no data row.
pub fn is_line_marker(line: &[u8]) -> bool {
    let t = trim_ascii(line);
    let mut words = t
        .split(|&b| b == b' ' || b == b'\t')
        .filter(|w| !w.is_empty());
    let (Some(keyword), Some(label), None) = (words.next(), words.next(), words.next()) else {
        return false;
    };
    ["line", "tie", "trend"]
        .iter()
        .any(|k| keyword.eq_ignore_ascii_case(k.as_bytes()))
        && label
            .iter()
            .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'.' | b':' | b'_' | b'-'))
}

/// The Geosoft XYZ mark of a missing value (its "dummy").
pub const MISSING: &str = "*";

/// Whether a cell is the missing-value mark `*`.
pub fn is_missing(cell: &str) -> bool {
    cell.trim() == MISSING
}

pub(crate) fn trim_ascii(s: &[u8]) -> &[u8] {
    let mut a = 0;
    let mut b = s.len();
    while a < b && (s[a] == b' ' || s[a] == b'\t' || s[a] == b'\r') {
        a += 1;
    }
    while b > a && (s[b - 1] == b' ' || s[b - 1] == b'\t' || s[b - 1] == b'\r') {
        b -= 1;
    }
    &s[a..b]
}

/// Split one line into fields, honouring double quotes. Used for sniffing and for the slow path.
pub fn split_fields(line: &[u8], delimiter: Delimiter) -> Vec<String> {
    let mut out = Vec::new();
    for_each_field(line, delimiter, |field, quoted| {
        let text = String::from_utf8_lossy(field);
        out.push(if quoted {
            text.to_string()
        } else {
            text.trim().to_string()
        });
    });
    out
}

/// The number of fields [`split_fields`] would return, without allocating them.
pub fn count_fields(line: &[u8], delimiter: Delimiter) -> usize {
    let mut count = 0;
    for_each_field(line, delimiter, |_, _| count += 1);
    count
}

/// Call `sink(bytes, quoted)` for each field of a line (quotes removed, doubled quotes undone).
fn for_each_field(line: &[u8], delimiter: Delimiter, mut sink: impl FnMut(&[u8], bool)) {
    let mut field: Vec<u8> = Vec::new();
    let mut i = 0;
    let n = line.len();
    if delimiter == Delimiter::Whitespace {
        while i < n && (line[i] == b' ' || line[i] == b'\t') {
            i += 1;
        }
        if i >= n {
            return;
        }
    }
    let is_delim = |b: u8| match delimiter {
        Delimiter::Byte(d) => b == d,
        Delimiter::Whitespace => b == b' ' || b == b'\t',
    };
    loop {
        // One field.
        field.clear();
        let mut quoted = false;
        // Leading spaces before a quote.
        let mut j = i;
        while j < n && line[j] == b' ' && delimiter != Delimiter::Whitespace {
            j += 1;
        }
        if j < n && line[j] == b'"' {
            quoted = true;
            i = j + 1;
            while i < n {
                if line[i] == b'"' {
                    if i + 1 < n && line[i + 1] == b'"' {
                        field.push(b'"');
                        i += 2;
                        continue;
                    }
                    i += 1;
                    break;
                }
                field.push(line[i]);
                i += 1;
            }
        }
        while i < n && !is_delim(line[i]) {
            if !quoted {
                field.push(line[i]);
            }
            i += 1;
        }
        sink(&field, quoted);
        if i >= n {
            break;
        }
        // Skip the delimiter (a run of them for whitespace).
        i += 1;
        if delimiter == Delimiter::Whitespace {
            while i < n && is_delim(line[i]) {
                i += 1;
            }
            if i >= n {
                break;
            }
        }
    }
}

/// The text of the field starting at `pos` (quotes removed) and the index after it.
pub(crate) fn field_text(bytes: &[u8], mut pos: usize, delim: u8, ws: bool) -> (String, usize) {
    let n = bytes.len();
    let mut out: Vec<u8> = Vec::new();
    while pos < n && bytes[pos] == b' ' && !ws {
        pos += 1;
    }
    if pos < n && bytes[pos] == b'"' {
        pos += 1;
        while pos < n && bytes[pos] != b'\n' {
            if bytes[pos] == b'"' {
                if pos + 1 < n && bytes[pos + 1] == b'"' {
                    out.push(b'"');
                    pos += 2;
                    continue;
                }
                pos += 1;
                break;
            }
            out.push(bytes[pos]);
            pos += 1;
        }
    }
    while pos < n {
        let b = bytes[pos];
        if b == b'\n' || b == delim || (ws && b == b'\t') {
            break;
        }
        if b != b'\r' {
            out.push(b);
        }
        pos += 1;
    }
    (String::from_utf8_lossy(&out).trim().to_string(), pos)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_are_counted_as_iterated() {
        for text in [
            "",
            "\n",
            "a",
            "a\n",
            "a\nb",
            "a\r\nb\r\n",
            "\n\n",
            "\u{feff}",
            "\u{feff}a\n",
            "a\n\nb\n\n",
        ] {
            let bytes = text.as_bytes();
            assert_eq!(count_lines(bytes), lines(bytes).count(), "{text:?}");
        }
    }

    #[test]
    fn comments_markers_and_missing() {
        assert!(is_comment(b"/   LINE   FLT  YEAR"));
        assert!(is_comment(b"  // note"));
        assert!(is_comment(b"/"));
        assert!(!is_comment(b"1003.01 1003 2020"));
        assert!(is_line_marker(b"Line 1003.01"));
        assert!(is_line_marker(b"  TIE\t20"));
        assert!(!is_line_marker(b"Line 1003.01 extra"));
        assert!(!is_line_marker(b"lines 10"));
        assert!(!is_line_marker(b"1003.01 1003"));
        assert!(is_missing(" * ") && !is_missing("*1"));
    }

    #[test]
    fn split_quotes() {
        assert_eq!(
            split_fields(br#"a,"b,c","d""e""#, Delimiter::Byte(b',')),
            vec!["a", "b,c", "d\"e"]
        );
        assert_eq!(
            split_fields(b"  1  2\t3 ", Delimiter::Whitespace),
            vec!["1", "2", "3"]
        );
    }
}
