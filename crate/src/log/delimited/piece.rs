//! A piece of delimited text parsed apart from the log it belongs to, and its bytes: what lets a
//! second parser (the page's helper worker, another WebAssembly instance with no memory in
//! common) parse some chunks of a file while the stream that builds the log parses others.
//!
//! A piece covers whole lines (it starts at a line start and ends with a line end) and holds
//! what [`super::stream::Stream`] would have gathered from them, with line numbers counted from
//! the piece's first line. [`super::stream::Stream::append_piece`] moves them to their place, so
//! a log assembled from pieces is the log read in one go, warnings and line numbers included.
//!
//! The bytes ([`Piece::encode`], [`Piece::decode`]) are little-endian: a magic `MCP1`, the key
//! of the layout the piece was parsed with (a stream appends only pieces of its own layout), the
//! counts, then each vector as its length and its values (`f64`, `u64` for lines and indices).
//! Quaternions travel as their four coordinates `(i, j, k, w)`, bit for bit.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use super::gather::Gathered;
use super::rows::{Columns, Example};
use crate::error::{Error, Result};

const MAGIC: &[u8; 4] = b"MCP1";

/// Rows parsed from whole lines of a file, apart from the rows before them.
pub struct Piece {
    pub(crate) gathered: Gathered,
    /// The bytes of text the piece was parsed from.
    pub(crate) text_bytes: usize,
    /// The key of the layout it was parsed with (see `stream::layout_key`).
    pub(crate) layout_key: u64,
}

impl Piece {
    pub fn text_bytes(&self) -> usize {
        self.text_bytes
    }

    /// The piece as bytes, for another instance of the parser to [`Piece::decode`].
    pub fn encode(&self) -> Vec<u8> {
        let g = &self.gathered;
        let c = &g.columns;
        let mut out = Vec::new();
        out.extend_from_slice(MAGIC);
        put(self.layout_key, &mut out);
        for n in [
            self.text_bytes,
            c.values.len(),
            c.bad_rows,
            c.nan_rows,
            c.short_rows,
            c.rows_seen,
            c.missing_rows,
            c.end_line,
        ] {
            put(n as u64, &mut out);
        }
        let flags = u64::from(g.pending_angles)
            | u64::from(c.unzoned_iso) << 1
            | u64::from(c.relative_lines) << 2;
        put(flags, &mut out);
        out.extend_from_slice(&g.att_max_abs.to_le_bytes());
        for column in c.values.iter().chain([&c.rows]) {
            put_floats(&mut out, column.len(), column.iter().copied());
        }
        put_u64s(&mut out, &c.lines);
        put_u64s(&mut out, &g.bad_quat);
        put_floats(
            &mut out,
            3 * g.mag_raw.len(),
            g.mag_raw.iter().flat_map(|v| [v.x, v.y, v.z]),
        );
        put_floats(
            &mut out,
            3 * g.ref_raw.len(),
            g.ref_raw.iter().flat_map(|v| [v.x, v.y, v.z]),
        );
        put_floats(
            &mut out,
            4 * g.quats.len(),
            g.quats.iter().flat_map(|q| {
                let [i, j, k, w] = q.coords.into();
                [i, j, k, w]
            }),
        );
        for examples in [&c.bad_examples, &c.missing_examples] {
            put(examples.len() as u64, &mut out);
            for e in examples {
                put(e.line as u64, &mut out);
                put(e.rest.len() as u64, &mut out);
                out.extend_from_slice(e.rest.as_bytes());
            }
        }
        out
    }

    /// A piece from the bytes [`Piece::encode`] made; an error names what is wrong with bytes
    /// that did not come from it whole.
    pub fn decode(bytes: &[u8]) -> Result<Piece> {
        let mut r = Reader { bytes, at: 0 };
        if r.take(4)? != MAGIC {
            return Err(r.error("it does not start with MCP1"));
        }
        let layout_key = r.u64()?;
        let text_bytes = r.count()?;
        let slots = r.count()?;
        if slots > 64 {
            return Err(r.error("it has more than 64 columns"));
        }
        let mut c = Columns::empty(slots);
        c.bad_rows = r.count()?;
        c.nan_rows = r.count()?;
        c.short_rows = r.count()?;
        c.rows_seen = r.count()?;
        c.missing_rows = r.count()?;
        c.end_line = r.count()?;
        let flags = r.u64()?;
        let pending_angles = flags & 1 != 0;
        c.unzoned_iso = flags & 2 != 0;
        c.relative_lines = flags & 4 != 0;
        let att_max_abs = r.f64()?;
        for column in c.values.iter_mut() {
            *column = r.floats()?;
        }
        c.rows = r.floats()?;
        c.lines = r.counts()?;
        let mut g = Gathered::empty(slots, pending_angles);
        g.att_max_abs = att_max_abs;
        g.bad_quat = r.counts()?;
        let vectors = |v: Vec<f64>| {
            v.chunks_exact(3)
                .map(|p| Vector3::new(p[0], p[1], p[2]))
                .collect()
        };
        let mag = r.floats()?;
        let reference = r.floats()?;
        let quats = r.floats()?;
        if mag.len() % 3 != 0 || reference.len() % 3 != 0 || quats.len() % 4 != 0 {
            return Err(r.error("a vector or quaternion is cut short"));
        }
        g.mag_raw = vectors(mag);
        g.ref_raw = vectors(reference);
        g.quats = quats
            .chunks_exact(4)
            .map(|q| UnitQuaternion::new_unchecked(Quaternion::new(q[3], q[0], q[1], q[2])))
            .collect();
        for examples in [&mut c.bad_examples, &mut c.missing_examples] {
            let n = r.count()?;
            for _ in 0..n {
                let line = r.count()?;
                let len = r.count()?;
                let rest = String::from_utf8(r.take(len)?.to_vec())
                    .map_err(|_| r.error("a message is not UTF-8"))?;
                examples.push(Example { line, rest });
            }
        }
        let n = c.lines.len();
        if g.mag_raw.len() != n
            || g.quats.len() != n
            || !(g.ref_raw.is_empty() || g.ref_raw.len() == n)
            || c.values.iter().any(|v| !v.is_empty() && v.len() != n)
        {
            return Err(r.error("its columns have different lengths"));
        }
        if g.bad_quat.iter().any(|&i| i >= n) {
            return Err(r.error("a row index lies past its rows"));
        }
        if r.at != bytes.len() {
            return Err(r.error("bytes follow its end"));
        }
        g.columns = c;
        Ok(Piece {
            gathered: g,
            text_bytes,
            layout_key,
        })
    }
}

fn put(v: u64, out: &mut Vec<u8>) {
    out.extend_from_slice(&v.to_le_bytes());
}

fn put_floats(out: &mut Vec<u8>, len: usize, values: impl Iterator<Item = f64>) {
    put(len as u64, out);
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
}

fn put_u64s(out: &mut Vec<u8>, values: &[usize]) {
    put(values.len() as u64, out);
    for &v in values {
        put(v as u64, out);
    }
}

/// Reads the encoding from the front, every read checked against the end.
struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn error(&self, what: &str) -> Error {
        Error::invalid(format!(
            "a parsed piece of text could not be read at byte {} of {}: {what}. It must be \
             passed on exactly as Piece::encode made it.",
            self.at,
            self.bytes.len()
        ))
    }

    fn take(&mut self, n: usize) -> Result<&[u8]> {
        let end = self
            .at
            .checked_add(n)
            .filter(|&end| end <= self.bytes.len())
            .ok_or_else(|| self.error("it ends too soon"))?;
        let out = &self.bytes[self.at..end];
        self.at = end;
        Ok(out)
    }

    fn u64(&mut self) -> Result<u64> {
        let b = self.take(8)?;
        Ok(u64::from_le_bytes([
            b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7],
        ]))
    }

    fn f64(&mut self) -> Result<f64> {
        self.u64().map(f64::from_bits)
    }

    fn count(&mut self) -> Result<usize> {
        let v = self.u64()?;
        usize::try_from(v).map_err(|_| self.error("a count is too large for this platform"))
    }

    fn words(&mut self) -> Result<&[u8]> {
        let len = self.count()?;
        let bytes = len
            .checked_mul(8)
            .ok_or_else(|| self.error("a length is too large"))?;
        self.take(bytes)
    }

    fn floats(&mut self) -> Result<Vec<f64>> {
        Ok(self
            .words()?
            .chunks_exact(8)
            .map(|b| f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]))
            .collect())
    }

    fn counts(&mut self) -> Result<Vec<usize>> {
        let words = self.words()?;
        let mut out = Vec::with_capacity(words.len() / 8);
        for b in words.chunks_exact(8) {
            let v = u64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]);
            out.push(usize::try_from(v).map_err(|_| {
                Error::invalid(
                    "a parsed piece of text holds a line number too large for this platform",
                )
            })?);
        }
        Ok(out)
    }
}
