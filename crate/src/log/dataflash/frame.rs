//! DataFlash message framing: splitting the byte stream into messages, learning the `FMT`
//! definitions, and resynchronising after damage.
//!
//! Format. A DataFlash file is a sequence of messages `A3 95 TYPE PAYLOAD`, where the length of
//! `PAYLOAD` is `Length − 3` from the `FMT` message that defined `TYPE`. `FMT` itself is type
//! 0x80, 89 bytes long: `Type` (u8), `Length` (u8, the whole message including the header),
//! `Name` (4 chars), `Format` (16 chars, one character per field), `Labels` (64 chars,
//! comma-separated). Reference: ArduPilot `libraries/AP_Logger/LogStructure.h`
//! (`LOG_PACKET_HEADER`, `log_Format`).
//!
//! Why the framing is ours. The `ardupilot-binlog` crate's `Reader` skips damage silently: it does
//! not say where or how many bytes it skipped, and it gives up after 256 consecutive errors,
//! dropping the rest of the file. This module does the framing and keeps a list of every skipped
//! region with its offset, length and reason; the crate's [`MessageFormat::decode_fields`] still
//! decodes the payloads.
//!
//! Resynchronisation. At an offset that does not hold a valid message (wrong magic, a type never
//! defined), the framer scans forward for the next `A3 95` followed by a defined type whose
//! message ends inside the file and is followed by another header or the end of the file; the
//! second header check keeps a payload that happens to contain `A3 95` from being taken for a
//! message. A message cut by the end of the file is reported as a truncation.
//!
//! Resource limits. `Length` is one byte, so no DataFlash message can claim more than 255 bytes
//! and no count in the file sizes an allocation. What a damaged file can claim is an impossible
//! definition: a `Length` below the 3-byte header, a `Length` that disagrees with the sizes of
//! its `Format` characters, an unknown format character, or a redefinition of `FMT` itself.
//! Such definitions are not learnt (an inconsistent one still frames by its `Length`, so the
//! stream stays in step, but its messages are not decoded), and each is reported.

use std::sync::Arc;

use ardupilot_binlog::MessageFormat;

/// The header bytes of every DataFlash message.
pub const MAGIC: [u8; 2] = [0xA3, 0x95];
/// The message type of `FMT`.
pub const FMT_TYPE: u8 = 0x80;
const FMT_LEN: usize = 89;

/// The byte size of one `Format` character, `None` for a character ArduPilot never defined.
pub fn field_size(c: char) -> Option<usize> {
    Some(match c {
        'b' | 'B' | 'M' => 1,
        'h' | 'H' | 'c' | 'C' => 2,
        'i' | 'I' | 'e' | 'E' | 'f' | 'L' | 'n' => 4,
        'q' | 'Q' | 'd' => 8,
        'N' => 16,
        'a' | 'Z' => 64,
        _ => return None,
    })
}

/// One message type as learnt from its `FMT`.
#[derive(Debug, Clone)]
pub struct Definition {
    pub format: Arc<MessageFormat>,
    /// Whether the payloads can be decoded (the `Format` characters are known and their sizes
    /// add up to `Length − 3`).
    pub decodable: bool,
}

/// One framed message.
#[derive(Debug, Clone, Copy)]
pub struct Message<'a> {
    /// The byte offset of the header in the file.
    pub offset: usize,
    pub msg_type: u8,
    /// The payload, `Length − 3` bytes.
    pub payload: &'a [u8],
}

/// A region of the file that was not read as messages.
#[derive(Debug, Clone, PartialEq)]
pub struct Skipped {
    pub offset: usize,
    pub bytes: usize,
    pub why: String,
}

/// A definition that was not learnt or not decodable.
#[derive(Debug, Clone, PartialEq)]
pub struct BadDefinition {
    pub offset: usize,
    pub why: String,
}

/// The framer: an iterator over the messages of a file that records what it skipped.
pub struct Framer<'a> {
    bytes: &'a [u8],
    pos: usize,
    defs: Vec<Option<Definition>>,
    pub skipped: Vec<Skipped>,
    pub bad_definitions: Vec<BadDefinition>,
}

fn text(b: &[u8]) -> String {
    let end = b.iter().position(|&x| x == 0).unwrap_or(b.len());
    String::from_utf8_lossy(&b[..end]).trim_end().to_string()
}

impl<'a> Framer<'a> {
    pub fn new(bytes: &'a [u8]) -> Self {
        let mut defs = vec![None; 256];
        defs[FMT_TYPE as usize] = Some(Definition {
            format: Arc::new(MessageFormat {
                msg_type: FMT_TYPE,
                msg_len: FMT_LEN as u8,
                name: "FMT".into(),
                format: "BBnNZ".into(),
                labels: Arc::from(
                    ["Type", "Length", "Name", "Format", "Labels"]
                        .map(String::from)
                        .to_vec(),
                ),
            }),
            decodable: true,
        });
        Framer {
            bytes,
            pos: 0,
            defs,
            skipped: Vec::new(),
            bad_definitions: Vec::new(),
        }
    }

    /// The definition of a message type, when one was learnt.
    pub fn definition(&self, msg_type: u8) -> Option<&Definition> {
        self.defs[msg_type as usize].as_ref()
    }

    /// The total length of a message of `msg_type` (header included), when defined.
    fn length(&self, msg_type: u8) -> Option<usize> {
        self.defs[msg_type as usize]
            .as_ref()
            .map(|d| d.format.msg_len as usize)
    }

    /// Whether a complete message of a defined type starts at `at`.
    fn message_at(&self, at: usize) -> Option<usize> {
        let b = self.bytes;
        if at + 3 > b.len() || b[at] != MAGIC[0] || b[at + 1] != MAGIC[1] {
            return None;
        }
        let len = self.length(b[at + 2])?;
        (at + len <= b.len()).then_some(len)
    }

    /// Whether `at` is a plausible place to resume: a complete message that is followed by the
    /// end of the file or by the start of another header.
    fn resumes_at(&self, at: usize) -> bool {
        let Some(len) = self.message_at(at) else {
            return false;
        };
        let next = at + len;
        let b = self.bytes;
        next == b.len()
            || (next + 2 <= b.len() && b[next] == MAGIC[0] && b[next + 1] == MAGIC[1])
            || (next < b.len() && b.len() - next < 2 && b[next] == MAGIC[0])
    }

    /// Learn the definition in an `FMT` payload, or record why it is refused.
    fn learn(&mut self, offset: usize, p: &[u8]) {
        let ty = p[0];
        let len = p[1] as usize;
        let name = text(&p[2..6]);
        let format = text(&p[6..22]);
        let labels_text = text(&p[22..86]);
        let refuse = |why: String| BadDefinition {
            offset,
            why: format!("FMT of type {ty} ({name:?}): {why}"),
        };
        if ty == FMT_TYPE {
            if len != FMT_LEN || format != "BBnNZ" {
                self.bad_definitions
                    .push(refuse("redefines FMT itself; ignored".into()));
            }
            return;
        }
        if len < 3 {
            self.bad_definitions.push(refuse(format!(
                "Length {len} is shorter than the 3-byte header; ignored"
            )));
            return;
        }
        let sizes: Option<usize> = format.chars().map(field_size).sum();
        let decodable = match sizes {
            Some(s) if s + 3 == len => true,
            Some(s) => {
                self.bad_definitions.push(refuse(format!(
                    "Length {len} disagrees with its format {format:?} ({} bytes); its messages \
                     are skipped",
                    s + 3
                )));
                false
            }
            None => {
                self.bad_definitions.push(refuse(format!(
                    "format {format:?} has a character ArduPilot does not define; its messages \
                     are skipped"
                )));
                false
            }
        };
        let mut labels: Vec<String> = labels_text.split(',').map(str::to_string).collect();
        let n = format.chars().count();
        while labels.len() < n {
            labels.push(format!("field_{}", labels.len()));
        }
        labels.truncate(n.max(1));
        self.defs[ty as usize] = Some(Definition {
            format: Arc::new(MessageFormat {
                msg_type: ty,
                msg_len: len as u8,
                name,
                format,
                labels: labels.into(),
            }),
            decodable,
        });
    }

    /// Skip from `self.pos` to the next place a message can resume, recording the region.
    fn resync(&mut self, why: &str) {
        let start = self.pos;
        let b = self.bytes;
        let mut at = start + 1;
        let found = loop {
            match b[at.min(b.len())..]
                .windows(2)
                .position(|w| w == MAGIC)
                .map(|k| at + k)
            {
                Some(k) if self.resumes_at(k) => break Some(k),
                Some(k) => at = k + 1,
                None => break None,
            }
        };
        let end = found.unwrap_or(b.len());
        self.skipped.push(Skipped {
            offset: start,
            bytes: end - start,
            why: why.to_string(),
        });
        self.pos = end;
    }
}

/// A unit definition: `FMTU` (message type, unit ids, multiplier ids) or `MULT` (id, factor).
#[derive(Debug, Clone, PartialEq)]
pub enum Units {
    Fmtu(u8, String, String),
    Mult(char, f64),
}

impl<'a> Framer<'a> {
    /// Only the `FMTU` and `MULT` messages of the file, decoded.
    pub fn into_units(mut self) -> Vec<Units> {
        let mut out = Vec::new();
        while let Some(m) = self.next() {
            let Some(d) = self.definition(m.msg_type) else {
                continue;
            };
            let name = d.format.name.as_str();
            if !d.decodable || !(name == "FMTU" || name == "MULT") {
                continue;
            }
            let Ok(values) = d.format.decode_fields(m.payload) else {
                continue;
            };
            let get = |l: &str| {
                d.format
                    .labels
                    .iter()
                    .position(|x| x == l)
                    .and_then(|k| values.get(k))
            };
            let num = |l: &str| get(l).and_then(|v| v.as_f64());
            let text = |l: &str| {
                get(l)
                    .and_then(|v| v.as_str())
                    .unwrap_or_default()
                    .to_string()
            };
            if name == "FMTU" {
                if let Some(ty) = num("FmtType").filter(|t| (0.0..256.0).contains(t)) {
                    out.push(Units::Fmtu(ty as u8, text("UnitIds"), text("MultIds")));
                }
            } else if let (Some(id), Some(mu)) = (num("Id"), num("Mult")) {
                if let Some(ch) = char::from_u32(id as u32) {
                    out.push(Units::Mult(ch, mu));
                }
            }
        }
        out
    }
}

impl<'a> Iterator for Framer<'a> {
    type Item = Message<'a>;

    fn next(&mut self) -> Option<Message<'a>> {
        let b = self.bytes;
        loop {
            if self.pos >= b.len() {
                return None;
            }
            if self.pos + 3 > b.len() {
                let n = b.len() - self.pos;
                self.skipped.push(Skipped {
                    offset: self.pos,
                    bytes: n,
                    why: "the file ends inside a message header".into(),
                });
                self.pos = b.len();
                return None;
            }
            if b[self.pos] != MAGIC[0] || b[self.pos + 1] != MAGIC[1] {
                self.resync("no message header (A3 95) here");
                continue;
            }
            let ty = b[self.pos + 2];
            let Some(len) = self.length(ty) else {
                self.resync(&format!("message type {ty} was never defined by an FMT"));
                continue;
            };
            if self.pos + len > b.len() {
                // A complete message may still follow if this header is noise; look first.
                let start = self.pos;
                self.resync("");
                let last = self.skipped.last_mut().expect("resync records a region");
                last.why = if self.pos >= b.len() {
                    format!(
                        "the file ends inside a message of type {ty} ({len} bytes needed, {} left)",
                        b.len() - start
                    )
                } else {
                    format!("a message of type {ty} would run past the end of the file")
                };
                continue;
            }
            let offset = self.pos;
            let payload = &b[offset + 3..offset + len];
            self.pos += len;
            if ty == FMT_TYPE {
                self.learn(offset, payload);
            }
            return Some(Message {
                offset,
                msg_type: ty,
                payload,
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fmt(ty: u8, len: u8, name: &str, format: &str, labels: &str) -> Vec<u8> {
        let mut v = vec![0xA3, 0x95, 0x80, ty, len];
        let mut pad = |s: &str, n: usize| {
            let mut b = s.as_bytes().to_vec();
            b.resize(n, 0);
            v.extend_from_slice(&b);
        };
        pad(name, 4);
        pad(format, 16);
        pad(labels, 64);
        v
    }

    #[test]
    fn resynchronises_and_reports_the_gap() {
        let mut f = fmt(0x81, 7, "TST", "I", "TimeMS");
        for k in 0..3u32 {
            f.extend_from_slice(&[0xA3, 0x95, 0x81]);
            f.extend_from_slice(&k.to_le_bytes());
        }
        let garbage_at = f.len();
        // Garbage that contains a lone header with an undefined type.
        f.extend_from_slice(&[1, 2, 3, 0xA3, 0x95, 0x99, 7, 7]);
        for k in 3..5u32 {
            f.extend_from_slice(&[0xA3, 0x95, 0x81]);
            f.extend_from_slice(&k.to_le_bytes());
        }
        // A truncated last message.
        f.extend_from_slice(&[0xA3, 0x95, 0x81, 9]);
        let mut fr = Framer::new(&f);
        let tst: Vec<u32> = fr
            .by_ref()
            .filter(|m| m.msg_type == 0x81)
            .map(|m| u32::from_le_bytes(m.payload.try_into().unwrap()))
            .collect();
        assert_eq!(tst, vec![0, 1, 2, 3, 4]);
        assert_eq!(fr.skipped.len(), 2, "{:?}", fr.skipped);
        assert_eq!(fr.skipped[0].offset, garbage_at);
        assert_eq!(fr.skipped[0].bytes, 8);
        assert_eq!(fr.skipped[1].bytes, 4);
        assert!(fr.skipped[1].why.contains("ends inside"));
    }

    #[test]
    fn impossible_definitions_are_refused() {
        let mut f = fmt(0x81, 2, "SHRT", "I", "A");
        f.extend(fmt(0x82, 9, "BAD", "I", "A"));
        f.extend(fmt(0x83, 7, "UNK", "x", "A"));
        f.extend(fmt(0x80, 10, "FMT", "B", "A"));
        let mut fr = Framer::new(&f);
        assert_eq!(fr.by_ref().count(), 4);
        assert_eq!(fr.bad_definitions.len(), 4, "{:?}", fr.bad_definitions);
        assert!(fr.definition(0x81).is_none());
        assert!(!fr.definition(0x82).unwrap().decodable);
        assert!(!fr.definition(0x83).unwrap().decodable);
        assert_eq!(fr.definition(0x80).unwrap().format.msg_len, 89);
    }
}
