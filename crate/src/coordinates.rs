//! Geographic coordinates typed or pasted by a person, in any of the common forms, into a
//! latitude and longitude in degrees (and a height in metres when one is given).
//!
//! Accepted, for the same place:
//!
//! ```text
//! 28.2, 112.9                      decimal degrees, latitude first, north and east positive
//! -33.87 151.21 58                 with a height in metres after them
//! 28.2N 112.9E   N28.2 E112.9      a hemisphere letter after or before each
//! 28°12'00"N 112°54'00"E           degrees, minutes, seconds (also ′ ″ and º)
//! 28 12 0 N, 112 54 0 E            the same with spaces
//! N 28° 12.000' E 112° 54.000'     degrees and decimal minutes (GPS receivers)
//! 112.9E 28.2N                     longitude first when the letters say so
//! ```
//!
//! Conventions: geodetic latitude and longitude in degrees, north and east positive; a `S` or `W`
//! letter or a leading minus makes the value negative (not both). Decimal separators are points;
//! commas and semicolons separate the coordinates. The height, when there is a third part, is in
//! metres above the ellipsoid (an `m` after it is allowed). Nothing else is guessed: a form that
//! could mean two places is refused with what was understood.

use crate::error::{Error, Result};

/// A position read from text: `lat_deg`, `lon_deg` and the height if the text gave one.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Coordinates {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub height_m: Option<f64>,
}

/// One coordinate as written: its numbers (degrees, then minutes, then seconds), a sign and a
/// hemisphere letter.
#[derive(Debug, Default)]
struct Part {
    numbers: Vec<f64>,
    negative: bool,
    hemisphere: Option<char>,
    metres: bool,
}

impl Part {
    fn is_empty(&self) -> bool {
        self.numbers.is_empty() && self.hemisphere.is_none()
    }
}

/// Reads a latitude and longitude (and perhaps a height) from `text`, in any form of the module
/// documentation.
///
/// # Errors
/// [`crate::error::ErrorKind::InvalidInput`] with what could not be read: no numbers, a letter
/// that is not N, S, E or W, two latitudes, minutes or seconds of 60 or more, a latitude beyond
/// ±90° or a longitude beyond −180°…360°.
pub fn parse_coordinates(text: &str) -> Result<Coordinates> {
    let parts = split(text)?;
    let (mut lat, mut lon, height) = match parts.len() {
        2 => (&parts[0], &parts[1], None),
        3 => (&parts[0], &parts[1], Some(&parts[2])),
        n => {
            return Err(Error::invalid(format!(
                "“{}”: expected a latitude and a longitude (and perhaps a height), found {n} \
                 coordinate{}; write them as 28.2, 112.9 or 28°12'N 112°54'E",
                text.trim(),
                if n == 1 { "" } else { "s" }
            )))
        }
    };
    let is_lat = |p: &Part| matches!(p.hemisphere, Some('N') | Some('S'));
    let is_lon = |p: &Part| matches!(p.hemisphere, Some('E') | Some('W'));
    if is_lon(lat) && (is_lat(lon) || lon.hemisphere.is_none()) {
        std::mem::swap(&mut lat, &mut lon);
    }
    if is_lon(lat) || is_lat(lon) {
        return Err(Error::invalid(format!(
            "“{}”: both coordinates are marked {}; one needs N or S, the other E or W",
            text.trim(),
            if is_lat(lon) { "N/S" } else { "E/W" }
        )));
    }
    let lat_deg = degrees(lat, "latitude")?;
    let lon_deg = degrees(lon, "longitude")?;
    if !(-90.0..=90.0).contains(&lat_deg) {
        return Err(Error::invalid(format!(
            "latitude {lat_deg}° is beyond ±90°: is the latitude written first?"
        )));
    }
    if !(-180.0..=360.0).contains(&lon_deg) {
        return Err(Error::invalid(format!(
            "longitude {lon_deg}° is beyond −180° to 360°"
        )));
    }
    let height_m = match height {
        None => None,
        Some(p) if p.numbers.len() == 1 && p.hemisphere.is_none() => Some(if p.negative {
            -p.numbers[0]
        } else {
            p.numbers[0]
        }),
        Some(_) => {
            return Err(Error::invalid(format!(
                "“{}”: the third part should be a height in metres (one number)",
                text.trim()
            )))
        }
    };
    Ok(Coordinates {
        lat_deg,
        lon_deg,
        height_m,
    })
}

/// The value of one coordinate in degrees.
fn degrees(part: &Part, what: &str) -> Result<f64> {
    if part.metres {
        return Err(Error::invalid(format!("the {what} is marked as metres")));
    }
    let n = &part.numbers;
    if n.is_empty() || n.len() > 3 {
        return Err(Error::invalid(format!(
            "the {what} has {} numbers; give degrees, or degrees and minutes, or degrees, \
             minutes and seconds",
            n.len()
        )));
    }
    for (value, name) in n.iter().skip(1).zip(["minutes", "seconds"]) {
        if !(0.0..60.0).contains(value) {
            return Err(Error::invalid(format!(
                "the {what}'s {name} are {value}; they must be at least 0 and below 60"
            )));
        }
    }
    if n.len() > 1 && n[0] < 0.0 {
        return Err(Error::invalid(format!(
            "the {what}'s degrees are negative with minutes after them; write the sign or the \
             hemisphere letter once"
        )));
    }
    let magnitude = n[0] + n.get(1).unwrap_or(&0.0) / 60.0 + n.get(2).unwrap_or(&0.0) / 3600.0;
    let south_west = matches!(part.hemisphere, Some('S') | Some('W'));
    if south_west && part.negative {
        return Err(Error::invalid(format!(
            "the {what} has both a minus sign and {}; give one of them",
            part.hemisphere.unwrap_or('S')
        )));
    }
    Ok(if south_west || part.negative {
        -magnitude
    } else {
        magnitude
    })
}

/// What one scanned piece of the text is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Token {
    Number(f64),
    /// `-` before a number.
    Minus,
    /// `°`, `'` or `"`: the number before was degrees, minutes or seconds.
    Mark(u8),
    Hemisphere(char),
    Metres,
    /// `,` or `;`.
    Separator,
}

fn scan(text: &str) -> Result<Vec<Token>> {
    let mut tokens = Vec::new();
    let chars: Vec<char> = text.chars().collect();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        match c {
            c if c.is_whitespace() => i += 1,
            '0'..='9' | '.' => {
                let start = i;
                while i < chars.len() && (chars[i].is_ascii_digit() || chars[i] == '.') {
                    i += 1;
                }
                let word: String = chars[start..i].iter().collect();
                let value = word
                    .parse::<f64>()
                    .map_err(|_| Error::invalid(format!("“{word}” is not a number")))?;
                tokens.push(Token::Number(value));
            }
            '-' | '−' | '+' => {
                if c != '+' {
                    tokens.push(Token::Minus);
                }
                i += 1;
            }
            '°' | 'º' | '˚' => {
                tokens.push(Token::Mark(0));
                i += 1;
            }
            '\'' | '′' | '’' => {
                // Two single quotes are a seconds mark.
                if i + 1 < chars.len() && matches!(chars[i + 1], '\'' | '′' | '’') {
                    tokens.push(Token::Mark(2));
                    i += 2;
                } else {
                    tokens.push(Token::Mark(1));
                    i += 1;
                }
            }
            '"' | '″' | '”' => {
                tokens.push(Token::Mark(2));
                i += 1;
            }
            ',' | ';' | '/' => {
                tokens.push(Token::Separator);
                i += 1;
            }
            c if c.is_alphabetic() => {
                let start = i;
                while i < chars.len() && chars[i].is_alphabetic() {
                    i += 1;
                }
                let word: String = chars[start..i].iter().collect::<String>().to_lowercase();
                tokens.push(match word.as_str() {
                    "n" | "north" => Token::Hemisphere('N'),
                    "s" | "south" => Token::Hemisphere('S'),
                    "e" | "east" => Token::Hemisphere('E'),
                    "w" | "west" => Token::Hemisphere('W'),
                    "m" => Token::Metres,
                    "deg" | "d" => Token::Mark(0),
                    "lat" | "lon" | "long" | "lng" | "latitude" | "longitude" | "height"
                    | "alt" | "altitude" => continue,
                    _ => {
                        return Err(Error::invalid(format!(
                            "“{word}” is not part of a coordinate; use N, S, E or W for the \
                             hemispheres"
                        )))
                    }
                });
            }
            other => {
                return Err(Error::invalid(format!(
                    "“{other}” is not part of a coordinate"
                )))
            }
        }
    }
    Ok(tokens)
}

/// The coordinates of the text, each with its numbers, sign and letter.
///
/// A coordinate ends at a separator, at a hemisphere letter written after its numbers, before a
/// letter written before the next one's numbers, and after a seconds mark. Without any of these
/// (`28.2 112.9`, `28 12 0 112 54 0`) the numbers are shared out evenly.
fn split(text: &str) -> Result<Vec<Part>> {
    let tokens = scan(text)?;
    if !tokens.iter().any(|t| matches!(t, Token::Number(_))) {
        return Err(Error::invalid(format!(
            "“{}” holds no numbers; paste a latitude and a longitude such as 28.2, 112.9",
            text.trim()
        )));
    }
    let mut parts: Vec<Part> = Vec::new();
    let mut current = Part::default();
    let mut last_mark: Option<u8> = None;
    let mut unmarked_run = true;
    for token in &tokens {
        match *token {
            Token::Separator => {
                if !current.is_empty() {
                    parts.push(std::mem::take(&mut current));
                }
                last_mark = None;
            }
            Token::Hemisphere(letter) => {
                if current.numbers.is_empty() {
                    // A letter before its numbers.
                    current.hemisphere = Some(letter);
                } else if current.hemisphere.is_none() {
                    // A letter after its numbers ends the coordinate.
                    current.hemisphere = Some(letter);
                    parts.push(std::mem::take(&mut current));
                    last_mark = None;
                } else {
                    // The previous coordinate had its letter first; this one starts here.
                    parts.push(std::mem::take(&mut current));
                    current.hemisphere = Some(letter);
                    last_mark = None;
                }
                unmarked_run = false;
            }
            Token::Minus => {
                // A sign never stands before minutes or seconds: after a number it starts the
                // next coordinate (`28.2 -112.9`).
                if !current.numbers.is_empty() {
                    parts.push(std::mem::take(&mut current));
                    last_mark = None;
                }
                current.negative = true;
            }
            Token::Number(value) => {
                // After a seconds mark, or a degrees mark after minutes, a number starts anew.
                if matches!(last_mark, Some(2)) {
                    parts.push(std::mem::take(&mut current));
                    last_mark = None;
                }
                current.numbers.push(value);
            }
            Token::Mark(mark) => {
                if current.numbers.is_empty() {
                    return Err(Error::invalid(format!(
                        "“{}”: a degree, minute or second mark without a number before it",
                        text.trim()
                    )));
                }
                // A degrees mark on a second number: the numbers before it were a coordinate.
                if mark == 0 && current.numbers.len() > 1 {
                    let value = current.numbers.pop().unwrap_or(0.0);
                    parts.push(std::mem::take(&mut current));
                    current.numbers.push(value);
                }
                let expected = current.numbers.len() as u8 - 1;
                if mark != expected {
                    return Err(Error::invalid(format!(
                        "“{}”: the marks ° ' \" are out of order",
                        text.trim()
                    )));
                }
                last_mark = Some(mark);
                unmarked_run = false;
            }
            Token::Metres => current.metres = true,
        }
    }
    if !current.is_empty() {
        parts.push(current);
    }
    // Unmarked numbers only, separated by spaces: share them out.
    if unmarked_run && parts.len() == 1 {
        let all = std::mem::take(&mut parts[0]);
        let n = all.numbers.len();
        let per = match n {
            1..=3 => 1,
            4 => 2,
            6 => 3,
            _ => {
                return Err(Error::invalid(format!(
                    "“{}”: {n} numbers without marks or separators; write them as 28.2, 112.9 \
                     or 28°12'N 112°54'E",
                    text.trim()
                )))
            }
        };
        parts.clear();
        for chunk in all.numbers.chunks(per) {
            parts.push(Part {
                numbers: chunk.to_vec(),
                ..Part::default()
            });
        }
        if all.negative {
            return Err(Error::invalid(format!(
                "“{}”: a minus sign between numbers without separators; put a comma between \
                 the coordinates",
                text.trim()
            )));
        }
    }
    Ok(parts)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> Coordinates {
        parse_coordinates(text).unwrap_or_else(|e| panic!("{text}: {e}"))
    }

    /// Each form of the module documentation gives the same place, to the rounding of its
    /// least significant digit (1e-9° for exact conversions).
    #[test]
    fn every_documented_form_reads_the_same_place() {
        let want = (28.2, 112.9);
        for text in [
            "28.2, 112.9",
            "28.2 112.9",
            "28.2N 112.9E",
            "N28.2 E112.9",
            "28.2 N, 112.9 E",
            "28°12'00\"N 112°54'00\"E",
            "28°12′00″N 112°54′00″E",
            "28º12'N, 112º54'E",
            "28 12 0 N, 112 54 0 E",
            "28 12 0 112 54 0",
            "N 28° 12.000' E 112° 54.000'",
            "28 12.0, 112 54.0",
            "112.9E 28.2N",
            "lat 28.2 lon 112.9",
        ] {
            let c = read(text);
            assert!(
                (c.lat_deg - want.0).abs() < 1e-9 && (c.lon_deg - want.1).abs() < 1e-9,
                "{text}: {c:?}"
            );
            assert_eq!(c.height_m, None, "{text}");
        }
    }

    #[test]
    fn south_west_and_signs_are_negative_and_a_third_number_is_the_height() {
        let c = read("-33.87, 151.21, 58");
        assert_eq!(
            (c.lat_deg, c.lon_deg, c.height_m),
            (-33.87, 151.21, Some(58.0))
        );
        let c = read("33°52'12\"S 151°12'36\"E");
        assert!(
            (c.lat_deg + (33.0 + 52.0 / 60.0 + 12.0 / 3600.0)).abs() < 1e-12,
            "{c:?}"
        );
        let c = read("51.5 -0.12");
        assert_eq!((c.lat_deg, c.lon_deg), (51.5, -0.12));
        let c = read("40.7N 74.0W 10 m");
        assert_eq!(
            (c.lat_deg, c.lon_deg, c.height_m),
            (40.7, -74.0, Some(10.0))
        );
    }

    #[test]
    fn ambiguous_or_impossible_text_is_refused_with_what_is_wrong() {
        for (text, says) in [
            ("", "no numbers"),
            ("hello", "not part of a coordinate"),
            ("28.2", "found 1 coordinate"),
            ("28.2N 112.9N", "both coordinates are marked N/S"),
            ("95, 10", "beyond ±90°"),
            ("28 75 0 N, 112 54 0 E", "minutes are 75"),
            ("-28.2S, 112.9", "both a minus sign and S"),
            ("1 2 3 4 5", "5 numbers"),
            ("28.2, 112.9, 5 N", "height in metres"),
        ] {
            let e = parse_coordinates(text).expect_err(text);
            assert!(e.message.contains(says), "{text}: {}", e.message);
        }
    }
}
