//! The streaming reader (`read_log_from`, `delimited::read_from`) against the reader of bytes in
//! memory (`read_log`): the same log, the same warnings with the same line numbers, the same
//! errors, on the real logs beside the repository (binary ones are read whole) and on generated
//! delimited text cut into chunks of many sizes, down to chunks shorter than a line.

mod common;

use std::io::Cursor;

use magcomp::log::{delimited, read_log, read_log_from, ReadOptions};

/// Debug text of a read: logs with NaN (missing cells) compare equal this way.
fn shown<T: std::fmt::Debug>(r: &magcomp::Result<T>) -> String {
    format!("{r:?}")
}

/// Text with comments, blank lines, a header after a comment, quoted, empty, non-numeric, NaN and
/// missing (`*`) cells, short rows, exponents and a last line without a line end.
fn awkward_csv(header: &str, rows: usize) -> String {
    let mut text = format!("# generated\n\n{header}\n");
    for i in 0..rows {
        let t = i as f64 * 0.01;
        let line = match i % 211 {
            5 => format!("{t},abc,2,3,1,2,3"),
            17 => format!("{t},1,2"),
            33 => format!("{t},nan,2,3,1,2,3"),
            41 => format!("{t},*,2,3,1,2,3"),
            55 => "# a comment between rows".to_string(),
            60 => String::new(),
            71 => format!("{t},\"{}\",2,3,1,2,3", 20000 + i),
            88 => format!("{t},1.5e4,,3,1,2,3"),
            99 => format!("{t},2.5E+4,-3000.125,40000,1,2,3\r"),
            _ => format!(
                "{t},{},{},{},{},{},{}",
                20000 + i % 1000,
                (i % 77) as f64 - 3000.0,
                40000 - i % 500,
                (i % 60) as f64 - 30.0,
                (i % 40) as f64 * 0.5,
                (i % 360) as f64 - 180.0
            ),
        };
        text.push_str(&line);
        if i + 1 < rows {
            text.push('\n');
        }
    }
    text
}

#[test]
fn chunked_text_reads_like_bytes() {
    let opts = ReadOptions::default();
    for header in [
        "time_s,mag_x_nt,mag_y_nt,mag_z_nt,roll_deg,pitch_deg,yaw_deg",
        "time,mag_x,mag_y,mag_z,roll,pitch,yaw",
    ] {
        let text = awkward_csv(header, 3000);
        let want = shown(&read_log(text.as_bytes(), "a.csv", &opts));
        assert!(want.contains("dropped"), "{header}: the drops are reported");
        assert_eq!(shown(&read_log_from(text.as_bytes(), "a.csv", &opts)), want);
        for chunk in [7, 100, 1000, 4096, 65_536] {
            for head in [0, 10, 4096] {
                let head = text.as_bytes()[..head].to_vec();
                let rest = Cursor::new(&text.as_bytes()[head.len()..]);
                let got = delimited::read_from(rest, head, "a.csv", &opts, chunk);
                assert_eq!(shown(&got), want, "{header}: chunks of {chunk}");
            }
        }
    }
}

#[test]
fn comments_longer_than_a_chunk_and_errors_read_alike() {
    let opts = ReadOptions::default();
    // The first chunk grows until it holds the rows the layout is guessed from.
    let mut text = "# comment line of some length\n".repeat(500);
    text.push_str(&awkward_csv(
        "time_s,mag_x_nt,mag_y_nt,mag_z_nt,roll_deg,pitch_deg,yaw_deg",
        1000,
    ));
    let want = shown(&read_log(text.as_bytes(), "c.csv", &opts));
    assert!(want.starts_with("Ok"), "{want}");
    let got = delimited::read_from(text.as_bytes(), Vec::new(), "c.csv", &opts, 512);
    assert_eq!(shown(&got), want);
    // No magnetometer: the same refusal.
    let bad = "time_s,a,b,c\n".to_string() + &"1,2,3,4\n".repeat(300);
    let want = shown(&read_log(bad.as_bytes(), "b.csv", &opts));
    assert!(want.starts_with("Err"), "{want}");
    let got = delimited::read_from(bad.as_bytes(), Vec::new(), "b.csv", &opts, 100);
    assert_eq!(shown(&got), want);
    assert_eq!(shown(&read_log_from(bad.as_bytes(), "b.csv", &opts)), want);
    // Empty input.
    assert_eq!(
        shown(&read_log_from(&b""[..], "e.csv", &opts)),
        shown(&read_log(b"", "e.csv", &opts))
    );
}

/// Every log in `../shared/data` (data/README.md), binary ones and the survey text.
const REAL_LOGS: [&str; 8] = [
    "flights/ap33dev_erle_2014-11-26.BIN",
    "flights/ap437_uob_auto_2023-07-06.bin",
    "flights/px4_1140_fmuv6c_2023-06-23.ulg",
    "flights/px4_190_fmuv3_esc_status.ulg",
    "ulog/sample_log_small.ulg",
    "dataflash/sample_ac364.bin",
    "dataflash/test.BIN",
    "survey/sgl2020_flt1003_sample.xyz",
];

#[test]
fn real_logs_read_alike() {
    let mut compared = 0;
    for relative in REAL_LOGS {
        // A missing file is a visible skip, and fails under CI.
        let Some(bytes) = common::shared_file(relative) else {
            continue;
        };
        let name = relative.rsplit('/').next().unwrap();
        let opts = ReadOptions::default();
        let want = shown(&read_log(&bytes, name, &opts));
        let file = std::fs::File::open(common::shared_data_dir().join(relative)).unwrap();
        assert_eq!(shown(&read_log_from(file, name, &opts)), want, "{name}");
        if name.ends_with(".xyz") {
            for chunk in [64, 1000] {
                let got = delimited::read_from(&bytes[..], Vec::new(), name, &opts, chunk);
                assert_eq!(shown(&got), want, "{name}: chunks of {chunk}");
            }
        }
        compared += 1;
    }
    // Outside CI a missing folder skips (said above); where the folder is, every log in it is compared.
    if common::shared_data_dir().is_dir() {
        assert_eq!(compared, REAL_LOGS.len(), "real logs compared");
    }
}

/// The list above is every log in the folder: a file added there is compared too, or listed here.
#[test]
fn real_logs_are_all_listed() {
    let root = common::shared_data_dir();
    if !root.is_dir() {
        common::skip(&format!("{} is not there", root.display()));
        return;
    }
    let mut found = Vec::new();
    for dir in ["flights", "ulog", "dataflash", "survey"] {
        for entry in std::fs::read_dir(root.join(dir)).unwrap().flatten() {
            let name = entry.file_name().to_string_lossy().to_string();
            // Licence files beside the logs.
            if !(name.ends_with(".txt") || name.ends_with(".md")) {
                found.push(format!("{dir}/{name}"));
            }
        }
    }
    found.sort();
    let mut listed: Vec<String> = REAL_LOGS.iter().map(|s| s.to_string()).collect();
    listed.sort();
    assert_eq!(found, listed);
}

/// The text given to a [`delimited::stream::Stream`] `step` bytes at a time: pushed (as the
/// page's worker and the reader of a stream do), or fed from the first byte not consumed yet.
fn pushed(
    bytes: &[u8],
    name: &str,
    opts: &ReadOptions,
    step: usize,
) -> magcomp::Result<magcomp::Parsed<magcomp::log::Log>> {
    // Told the size (as the page's worker does) for odd steps, not for even ones.
    let mut stream = if step % 2 == 1 {
        delimited::stream::Stream::with_total_bytes(name, opts, bytes.len())
    } else {
        delimited::stream::Stream::new(name, opts)
    };
    // Every third step size pushes the chunks (the stream keeps what it has not parsed); the
    // others feed the text from the first byte not consumed, as a holder of the bytes does.
    if step % 3 == 0 {
        for chunk in bytes.chunks(step.max(1)) {
            stream.push(chunk)?;
        }
        assert_eq!(stream.pushed_bytes(), bytes.len());
        return stream.finish_pushed().map(|f| {
            assert_eq!(
                f.lines,
                delimited::count_lines(bytes),
                "the parser's line count"
            );
            magcomp::Parsed {
                value: f.read.value.0,
                warnings: f.read.warnings,
            }
        });
    }
    let (mut consumed, mut available) = (0, 0);
    while available < bytes.len() {
        available = (available + step).min(bytes.len());
        consumed += stream.feed(&bytes[consumed..available])?;
    }
    stream.finish(&bytes[consumed..]).map(|p| magcomp::Parsed {
        value: p.value.0,
        warnings: p.warnings,
    })
}

#[test]
fn pushed_text_reads_like_bytes() {
    let opts = ReadOptions::default();
    let mut text = "# comment line of some length\n".repeat(50);
    text.push_str(&awkward_csv(
        "time_s,mag_x_nt,mag_y_nt,mag_z_nt,roll_deg,pitch_deg,yaw_deg",
        3000,
    ));
    let want = shown(&read_log(text.as_bytes(), "p.csv", &opts));
    assert!(want.contains("dropped"), "the drops are reported");
    for step in [1, 333, 4096, 50_000, 50_001, usize::MAX / 2] {
        assert_eq!(
            shown(&pushed(text.as_bytes(), "p.csv", &opts, step)),
            want,
            "steps of {step}"
        );
    }
    // A file that ends before the layout could be guessed, and one that cannot be read.
    let short = awkward_csv(
        "time_s,mag_x_nt,mag_y_nt,mag_z_nt,roll_deg,pitch_deg,yaw_deg",
        50,
    );
    let want = shown(&read_log(short.as_bytes(), "s.csv", &opts));
    assert_eq!(shown(&pushed(short.as_bytes(), "s.csv", &opts, 100)), want);
    let bad = "time_s,a,b,c\n".to_string() + &"1,2,3,4\n".repeat(300);
    let want = shown(&read_log(bad.as_bytes(), "b.csv", &opts));
    assert!(want.starts_with("Err"), "{want}");
    assert_eq!(shown(&pushed(bad.as_bytes(), "b.csv", &opts, 1000)), want);
}

/// The row parser's count of the lines (what describes a file read as it arrived) is
/// `count_lines` of the text, whatever follows the last row: a line end or none, blank lines,
/// blanks, comments, CR LF.
#[test]
fn the_parser_counts_the_lines_as_count_lines_does() {
    let opts = ReadOptions::default();
    let body = awkward_csv(
        "time_s,mag_x_nt,mag_y_nt,mag_z_nt,roll_deg,pitch_deg,yaw_deg",
        400,
    );
    for tail in [
        "",
        "\n",
        "\n\n",
        "\n  ",
        "\n# end\n",
        "\n# end",
        "\r\n",
        "\n \t\r\n\n",
    ] {
        let text = format!("# a comment\n\n{body}{tail}");
        let bytes = text.as_bytes();
        for step in [3, 999, bytes.len()] {
            let mut stream = delimited::stream::Stream::new("l.csv", &opts);
            for chunk in bytes.chunks(step) {
                stream.push(chunk).unwrap();
            }
            let finished = stream.finish_pushed().unwrap();
            assert_eq!(
                finished.lines,
                delimited::count_lines(bytes),
                "tail {tail:?}, steps of {step}"
            );
        }
    }
}

/// `pipeline::fit_stream` (what the page's worker calls) on text pushed in steps gives the
/// report `fit_bytes` gives on the whole text.
#[test]
fn a_fit_of_pushed_text_is_the_fit_of_the_bytes() {
    let sim = magcomp::pipeline::simulate(&magcomp::pipeline::SimulateRequest {
        samples: Some(4000),
        seed: Some(11),
        ..Default::default()
    })
    .unwrap();
    let bytes = sim.csv.as_bytes();
    let req = magcomp::pipeline::FitRequest::default();
    let whole = magcomp::pipeline::fit_bytes(bytes, "sim.csv", &req).unwrap();
    let mut stream = delimited::stream::Stream::with_total_bytes("sim.csv", &req.read, bytes.len());
    for chunk in bytes.chunks(30_000) {
        stream.push(chunk).unwrap();
    }
    assert!(stream.started(), "the text was parsed while it arrived");
    let (pushed, described) =
        magcomp::pipeline::fit_stream(stream, "sim.csv", &req, true, &mut |_, _| {}).unwrap();
    assert_eq!(
        serde_json::to_string(&pushed.report).unwrap(),
        serde_json::to_string(&whole.report).unwrap()
    );
    // The description made from the fit's rows is the inspection of the file, word for word.
    let inspected = magcomp::pipeline::inspect(bytes, "sim.csv", &req.read).unwrap();
    let described = described.expect("delimited text is described");
    assert_eq!(
        serde_json::to_string(&described.value).unwrap(),
        serde_json::to_string(&inspected.value).unwrap()
    );
    assert_eq!(described.warnings, inspected.warnings);
}

/// The description that comes with a fit of pushed text is the inspection of the file for
/// files with warnings, units to guess and a position too.
#[test]
fn a_fit_of_pushed_text_describes_the_file_like_inspect() {
    // Angles without units in their names (guessed), a bad row, a latitude/longitude track.
    let mut text = String::from("t,bx,by,bz,roll,pitch,yaw,lat,lon\n");
    for k in 0..3000 {
        let a = k as f64 * 0.01;
        text.push_str(&format!(
            "{a},{},{},{},{},{},{},{},{}\n",
            20_000.0 + 9_000.0 * (a * 1.3).sin(),
            3_000.0 + 9_000.0 * (a * 0.7).cos(),
            40_000.0 + 5_000.0 * (a * 0.9).sin(),
            40.0 * (a * 0.5).sin(),
            30.0 * (a * 0.4).cos(),
            (a * 20.0) % 360.0 - 180.0,
            48.1 + a * 1e-5,
            11.5
        ));
        if k == 1000 {
            text.push_str("oops,1,2\n");
        }
    }
    let bytes = text.as_bytes();
    let req = magcomp::pipeline::FitRequest {
        reference: magcomp::reference::ReferenceSpec {
            choice: magcomp::reference::ReferenceChoice::ConstantNed {
                ned_nt: [20_000.0, 1_000.0, 44_000.0],
            },
            ..Default::default()
        },
        ..Default::default()
    };
    let mut stream = delimited::stream::Stream::with_total_bytes("t.csv", &req.read, bytes.len());
    let (first, second) = bytes.split_at(bytes.len() / 2);
    stream.push(first).unwrap();
    stream.push(second).unwrap();
    let described = magcomp::pipeline::fit_stream(stream, "t.csv", &req, true, &mut |_, _| {})
        .expect("the fit succeeds")
        .1
        .expect("delimited text is described");
    let inspected = magcomp::pipeline::inspect(bytes, "t.csv", &req.read).unwrap();
    assert_eq!(
        serde_json::to_string(&described.value).unwrap(),
        serde_json::to_string(&inspected.value).unwrap()
    );
    assert_eq!(described.warnings, inspected.warnings);
    assert!(!inspected.warnings.is_empty(), "the bad row is reported");
    assert!(inspected.value.position.is_some());
    assert!(inspected.value.units.is_some());
}

/// A file read by a stream that parses some of its chunks itself and appends the others as
/// pieces parsed by a second stream started on the same first bytes, their bytes encoded and
/// decoded between the two (as the page's worker and its helper do): the log and warnings of
/// the whole text, line numbers included. Each chunk goes in three parts: pushed up to its first
/// line end (completing the line the last one cut), its whole lines as a piece, and the cut line
/// at its end pushed.
fn pieced(
    bytes: &[u8],
    name: &str,
    opts: &ReadOptions,
    first: usize,
    step: usize,
) -> magcomp::Result<magcomp::Parsed<magcomp::log::Log>> {
    use delimited::piece::Piece;
    let mut stream = delimited::stream::Stream::with_total_bytes(name, opts, bytes.len());
    stream.push(&bytes[..first])?;
    let start = stream
        .start_bytes()
        .expect("the first chunk fixes the layout");
    let mut helper = delimited::stream::Stream::new(name, opts);
    helper.push(&bytes[..start])?;
    assert_eq!(helper.start_bytes(), Some(start));
    for (k, chunk) in bytes[first..].chunks(step).enumerate() {
        let Some(head) = chunk.iter().position(|&b| b == b'\n') else {
            stream.push(chunk)?;
            continue;
        };
        let tail = chunk.iter().rposition(|&b| b == b'\n').unwrap() + 1;
        stream.push(&chunk[..=head])?;
        let lines = &chunk[head + 1..tail];
        let piece = if k % 2 == 0 {
            let encoded = helper.parse_piece(lines)?.encode();
            Piece::decode(&encoded)?
        } else {
            stream.parse_piece(lines)?
        };
        assert_eq!(piece.text_bytes(), lines.len());
        stream.append_piece(piece)?;
        stream.push(&chunk[tail..])?;
    }
    assert_eq!(stream.pushed_bytes(), bytes.len());
    stream.finish_pushed().map(|f| magcomp::Parsed {
        value: f.read.value.0,
        warnings: f.read.warnings,
    })
}

#[test]
fn text_parsed_in_pieces_elsewhere_reads_like_bytes() {
    let opts = ReadOptions::default();
    for header in [
        "time_s,mag_x_nt,mag_y_nt,mag_z_nt,roll_deg,pitch_deg,yaw_deg",
        // No angle unit in the names: the pieces hold raw angles until the unit is guessed.
        "time,mag_x,mag_y,mag_z,roll,pitch,yaw",
        // Quaternions, one of them not a rotation, and a reference field.
        "time_s,mag_x_nt,mag_y_nt,mag_z_nt,qw,qx,qy,qz",
    ] {
        let mut text = awkward_csv(header, 4000);
        if header.contains("qw") {
            text = text
                .replace(",1,2,3\n", ",1,0,0,0\n")
                .replace(",3000,", ",7,");
        }
        let bytes = text.as_bytes();
        let want = shown(&read_log(bytes, "p.csv", &opts));
        assert!(want.contains("dropped"), "{header}: the drops are reported");
        for (first, step) in [(20_000, 1), (20_000, 37), (30_000, 4096), (20_000, 50_000)] {
            assert_eq!(
                shown(&pieced(bytes, "p.csv", &opts, first, step)),
                want,
                "{header}: first {first}, steps of {step}"
            );
        }
    }
}

/// Pieces the stream cannot place are refused with a reason: given before the layout is known,
/// after a cut line, from a stream of another layout, or bytes that are not a whole piece.
#[test]
fn a_piece_out_of_place_or_damaged_is_refused() {
    use delimited::piece::Piece;
    let opts = ReadOptions::default();
    let text = awkward_csv(
        "time_s,mag_x_nt,mag_y_nt,mag_z_nt,roll_deg,pitch_deg,yaw_deg",
        3000,
    );
    let bytes = text.as_bytes();
    let cut = bytes[..20_000].iter().rposition(|&b| b == b'\n').unwrap() + 1;
    let lines = &bytes[cut..cut + 300];
    let lines = &lines[..=lines.iter().rposition(|&b| b == b'\n').unwrap()];
    let mut stream = delimited::stream::Stream::new("p.csv", &opts);
    assert!(stream.parse_piece(lines).is_err(), "no layout yet");
    stream.push(&bytes[..cut - 5]).unwrap();
    let piece = stream.parse_piece(lines).unwrap();
    let message = stream.append_piece(piece).unwrap_err().message;
    assert!(message.contains("cut line"), "{message}");
    assert!(
        stream.parse_piece(&lines[..lines.len() - 1]).is_err(),
        "a cut line"
    );
    // A stream of other columns parses pieces with other slots.
    let other = awkward_csv(
        "time_s,mag_x_nt,mag_y_nt,mag_z_nt,alpha_deg,beta_deg,gamma_deg,height_m",
        3000,
    );
    let mut foreign = delimited::stream::Stream::new("o.csv", &opts);
    foreign.push(other.as_bytes()).unwrap();
    stream.push(&bytes[cut - 5..cut]).unwrap();
    let message = stream
        .append_piece(foreign.parse_piece(lines).unwrap())
        .unwrap_err()
        .message;
    assert!(message.contains("another layout"), "{message}");
    // Every cut of an encoded piece, and every byte of it changed, is an error or a piece, never
    // a panic; the whole encoding decodes to the same bytes.
    let encoded = stream.parse_piece(lines).unwrap().encode();
    assert_eq!(Piece::decode(&encoded).unwrap().encode(), encoded);
    for end in 0..encoded.len() {
        let message = Piece::decode(&encoded[..end])
            .err()
            .expect("cut short")
            .message;
        assert!(message.contains("could not be read"), "{message}");
    }
    for at in 0..encoded.len() {
        let mut damaged = encoded.clone();
        damaged[at] ^= 0x5a;
        let _ = Piece::decode(&damaged);
    }
}
