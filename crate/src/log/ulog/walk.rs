//! ULog message framing: walking the messages, skipping damage, following appended data.
//!
//! Format (PX4 "ULog File Format"): a 16-byte header (`ULog` magic, version, start time), then
//! messages `size: u16, type: u8, payload[size]`. The flag-bits message `B` right after the
//! header names up to three file offsets where appended-data sections start (data written after
//! the log was closed, e.g. after a crash); the walker jumps there, dropping any incomplete
//! message before them. Sync messages `S` carry an 8-byte magic so that a reader can find the
//! message boundaries again after damage.
//!
//! Damage. A message is sound when its type is one the spec defines, it fits in the file, its
//! keys fit in their payload, a data message names a subscribed `msg_id`, and a sync message
//! carries the magic. At an unsound message the walker scans forward for the next sync message,
//! or else for the next offset where four sound messages follow each other, and records the
//! skipped region with its offset, length and reason.
//!
//! Resource limits. Message sizes are `u16`, so no message can claim more than 65 535 bytes and
//! no count in the file sizes an allocation directly. What a damaged file can claim is a format
//! that flattens into millions of fields: formats with an array of more than 256 nested
//! messages, and more than 2000 formats, are refused here; the `px4-ulog` crate itself stops
//! flattening a format past 65 535 bytes of offsets.

use super::is_primitive;

/// The sync message's payload (ULog spec: "Synchronization message", type `S`).
const SYNC_MAGIC: [u8; 8] = [0x2F, 0x73, 0x13, 0x20, 0x25, 0x0C, 0xBB, 0x12];
/// The message types the ULog spec defines.
const KINDS: &[u8] = b"ABCDFILMOPQRS";

/// A region of the file that was skipped, with the reason.
#[derive(Debug, Clone, PartialEq)]
pub struct Skipped {
    pub offset: usize,
    pub bytes: usize,
    pub why: String,
}

/// Walks the message framing of a ULog file: yields `(offset, total length)` of each message
/// that is structurally sound, skips damage by resynchronising, and jumps to the appended-data
/// sections named by the flag-bits message.
pub struct Walker<'a> {
    bytes: &'a [u8],
    pos: usize,
    appended: Vec<usize>,
    subscribed: Vec<bool>,
    formats: usize,
    pub skipped: Vec<Skipped>,
}

impl<'a> Walker<'a> {
    pub fn new(bytes: &'a [u8]) -> Self {
        Walker {
            bytes,
            pos: 16,
            appended: Vec::new(),
            subscribed: vec![false; 1 << 16],
            formats: 0,
            skipped: Vec::new(),
        }
    }

    /// Why the message at `at` is not sound, or its total length.
    fn check(&self, at: usize) -> std::result::Result<usize, String> {
        let b = self.bytes;
        let n = b.len();
        if at + 3 > n {
            return Err("the file ends inside a message header".into());
        }
        let size = u16::from_le_bytes([b[at], b[at + 1]]) as usize;
        let kind = b[at + 2];
        if !KINDS.contains(&kind) {
            return Err(format!("byte {kind:#04x} is not a ULog message type"));
        }
        if at + 3 + size > n {
            return Err(format!(
                "the file is truncated: a '{}' message of {size} bytes runs past the end",
                kind as char
            ));
        }
        let p = &b[at + 3..at + 3 + size];
        match kind {
            b'P' if p.is_empty() || 1 + p[0] as usize > p.len() => {
                Err("a parameter message is shorter than its key".into())
            }
            b'Q' if p.len() < 2 || 2 + p[1] as usize > p.len() => {
                Err("a parameter-default message is shorter than its key".into())
            }
            b'I' if p.is_empty() || 1 + p[0] as usize > p.len() => {
                Err("an info message is shorter than its key".into())
            }
            b'M' if p.len() < 2 || 2 + p[1] as usize > p.len() => {
                Err("a multi-info message is shorter than its key".into())
            }
            b'A' if p.len() < 3 => Err("a subscription message is too short".into()),
            b'D' if p.len() < 2 => Err("a data message is too short".into()),
            b'D' if !self.subscribed[u16::from_le_bytes([p[0], p[1]]) as usize] => Err(format!(
                "a data message for msg_id {} that was never subscribed",
                u16::from_le_bytes([p[0], p[1]])
            )),
            b'S' if p.len() < 8 || p[..8] != SYNC_MAGIC => {
                Err("a sync message without the sync magic".into())
            }
            b'F' => {
                if self.formats >= 2000 {
                    return Err("more than 2000 format definitions".into());
                }
                let Ok(text) = std::str::from_utf8(p) else {
                    return Err("a format definition is not text".into());
                };
                // Large arrays of nested types would make flattening explode.
                let nested_big = text.split(';').any(|f| {
                    let ty = f.split(' ').next().unwrap_or("");
                    let ty = ty.rsplit(':').next().unwrap_or(ty);
                    match ty.split_once('[') {
                        Some((base, rest)) => {
                            let count: i64 = rest.trim_end_matches(']').parse().unwrap_or(0);
                            !is_primitive(base) && count > 256
                        }
                        None => false,
                    }
                });
                if nested_big {
                    Err("a format has an oversized array of nested messages".into())
                } else {
                    Ok(3 + size)
                }
            }
            _ => Ok(3 + size),
        }
    }

    /// Whether reading can plausibly resume at `at`: four sound messages in a row (or fewer
    /// up to the end of the file or an appended section).
    fn resumes_at(&self, at: usize) -> bool {
        let mut q = at;
        for _ in 0..4 {
            if q == self.bytes.len() || self.appended.first() == Some(&q) {
                return true;
            }
            match self.check(q) {
                Ok(len) => q += len,
                Err(_) => return false,
            }
        }
        true
    }

    /// Skip from a damaged message at `self.pos` to the next sync message, or else to the next
    /// place where four sound messages follow each other.
    fn resync(&mut self, why: String) {
        let b = self.bytes;
        let start = self.pos;
        let limit = self.appended.first().copied().unwrap_or(b.len());
        let mut found = None;
        let mut q = start + 1;
        while q + 3 <= limit {
            // A sync message: 08 00 'S' and the magic.
            if b[q] == 8 && b[q + 1] == 0 && b[q + 2] == b'S' && self.resumes_at(q) {
                found = Some(q);
                break;
            }
            if KINDS.contains(&b[q + 2]) && self.resumes_at(q) {
                found = Some(q);
                break;
            }
            q += 1;
        }
        let end = found.unwrap_or(limit);
        self.skipped.push(Skipped {
            offset: start,
            bytes: end - start,
            why,
        });
        self.pos = end;
    }

    /// The next sound message, `(offset, length)`.
    pub fn next_message(&mut self) -> Option<(usize, usize)> {
        let n = self.bytes.len();
        loop {
            while let Some(&next) = self.appended.first() {
                if self.pos < next {
                    break;
                }
                if self.pos > next {
                    // A message ran across the start of the appended section.
                    self.skipped.push(Skipped {
                        offset: next,
                        bytes: 0,
                        why: "a message ran into the appended-data section".into(),
                    });
                }
                self.pos = next;
                self.appended.remove(0);
            }
            if self.pos >= n {
                return None;
            }
            let at = self.pos;
            match self.check(at) {
                Ok(len) => {
                    if let Some(&next) = self.appended.first() {
                        if at + len > next {
                            self.skipped.push(Skipped {
                                offset: at,
                                bytes: next - at,
                                why: "an incomplete message before the appended-data section"
                                    .into(),
                            });
                            self.pos = next;
                            continue;
                        }
                    }
                    self.learn(at, len);
                    self.pos = at + len;
                    return Some((at, len));
                }
                Err(why) => self.resync(why),
            }
        }
    }

    /// What the walk needs to know from a sound message: subscriptions, formats, appended offsets.
    fn learn(&mut self, at: usize, len: usize) {
        let b = self.bytes;
        let p = &b[at + 3..at + len];
        match b[at + 2] {
            b'A' => self.subscribed[u16::from_le_bytes([p[1], p[2]]) as usize] = true,
            b'F' => self.formats += 1,
            b'B' if p.len() >= 40 => {
                for k in 0..3 {
                    let o =
                        u64::from_le_bytes(p[16 + 8 * k..24 + 8 * k].try_into().unwrap_or([0; 8]));
                    if o as usize > at && (o as usize) < b.len() {
                        self.appended.push(o as usize);
                    }
                }
                self.appended.sort_unstable();
            }
            _ => {}
        }
    }
}

/// One parsed format definition: its name and fields `(type, field name)`.
struct ParsedFormat<'a> {
    name: &'a str,
    nested: Vec<&'a str>,
}

/// Parses a format definition by the rules the `px4-ulog` parser applies (`name:type
/// name;…`, types `base` or `base[n]` with `n` an `i16`, unique field names).
fn parse_format(p: &[u8]) -> std::result::Result<ParsedFormat<'_>, String> {
    let text = std::str::from_utf8(p).map_err(|_| "it is not text".to_string())?;
    let (name, fields) = match text.split(':').collect::<Vec<_>>()[..] {
        [n, f] if !n.is_empty() => (n, f),
        _ => return Err("it is not 'name:fields'".into()),
    };
    let mut nested = Vec::new();
    let mut names = std::collections::HashSet::new();
    for f in fields.split(';').filter(|s| !s.is_empty()) {
        let (ty, field) = match f.split(' ').collect::<Vec<_>>()[..] {
            [t, n] if !t.is_empty() && !n.is_empty() => (t, n),
            _ => return Err(format!("field {f:?} is not 'type name'")),
        };
        let base = match ty.split('[').collect::<Vec<_>>()[..] {
            [b] => b,
            [b, n] if n.ends_with(']') && n[..n.len() - 1].parse::<i16>().is_ok() => b,
            _ => return Err(format!("type {ty:?} is not 'type' or 'type[n]'")),
        };
        if !is_primitive(base) {
            nested.push(base);
        }
        if !names.insert(field) {
            return Err(format!("field name {field:?} repeats"));
        }
    }
    Ok(ParsedFormat { name, nested })
}

/// Which of a set of format definitions the parser can flatten: each must parse, and each
/// nested type must name another usable definition without a circular reference. The
/// `px4-ulog` parser flattens every definition when the data section starts and fails the
/// whole file on one bad definition, so the unusable ones are held back. Returns the reason
/// for each unusable one (`None` for a usable one).
pub fn check_formats(defs: &[&[u8]]) -> Vec<Option<String>> {
    let parsed: Vec<_> = defs.iter().map(|p| parse_format(p)).collect();
    let mut why: Vec<Option<String>> = parsed
        .iter()
        .map(|p| p.as_ref().err().map(|e| format!("malformed: {e}")))
        .collect();
    // The last definition of a name is the one the parser keeps.
    let mut by_name = std::collections::HashMap::new();
    for (i, p) in parsed.iter().enumerate() {
        if let Ok(f) = p {
            by_name.insert(f.name, i);
        }
    }
    // Depth of nesting; more than 32 levels (which no PX4 message has) is a circular reference.
    fn depth(
        i: usize,
        parsed: &[std::result::Result<ParsedFormat<'_>, String>],
        by_name: &std::collections::HashMap<&str, usize>,
        level: usize,
    ) -> std::result::Result<(), String> {
        if level > 32 {
            return Err("nested types refer to each other in a circle".into());
        }
        let Ok(f) = &parsed[i] else {
            return Err("a nested type is malformed".into());
        };
        for n in &f.nested {
            match by_name.get(n) {
                Some(&k) => depth(k, parsed, by_name, level + 1)?,
                None => return Err(format!("nested type {n:?} is not defined")),
            }
        }
        Ok(())
    }
    for i in 0..defs.len() {
        if why[i].is_none() {
            if let Err(e) = depth(i, &parsed, &by_name, 0) {
                why[i] = Some(e);
            }
        }
    }
    why
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unusable_formats_are_found() {
        let defs: Vec<&[u8]> = vec![
            b"a:uint64_t timestamp;b[2] inner",
            b"b:float x;float y",
            b"c:uint64_t timestamp;float[4]q",
            b"d:missing m",
            b"e:e self",
            b"f:float x;float x",
            b"g:float[70000] x",
            b"h:d via",
        ];
        let why = check_formats(&defs);
        assert!(why[0].is_none() && why[1].is_none(), "{why:?}");
        for (k, says) in [
            (2, "not 'type name'"),
            (3, "not defined"),
            (4, "circle"),
            (5, "repeats"),
            (6, "not 'type' or"),
            (7, "not defined"),
        ] {
            assert!(
                why[k].as_deref().unwrap_or("").contains(says),
                "{k}: {:?}",
                why[k]
            );
        }
    }
}
