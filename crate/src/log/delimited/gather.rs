//! Gathering parsed rows into samples: the magnetometer and attitude columns of each parsed
//! piece become vectors and quaternions in the thread that parsed it, and their columns are
//! dropped there; the other columns (time, reference, position, day, regressors) are appended
//! whole for the clock and the unit guesses that need every row.
//!
//! The reference field columns, when the file has them, become vectors the same way (in the
//! file's unit and order, converted in place once the unit is known).
//!
//! The magnetometer stays in the file's unit until the unit is guessed from all rows (the median
//! |B| of a subsample); then every vector is scaled in place. The attitude becomes quaternions at
//! once when the angle unit is known before reading (given, or named in the columns, or a
//! quaternion); when it is guessed from the largest |angle| of all rows, each element holds the
//! raw angles until then ([`Gathered::pending_angles`]) and is converted in place. So the samples
//! are built without a second copy of the columns, and a file read in chunks
//! ([`super::stream`]) holds one chunk's columns at a time.

use std::sync::Mutex;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use super::plan::Plan;
use super::rows::{parse_pieces, Columns, RowSpec, Split};
use crate::error::Result;
use crate::log::mapping::Role;
use crate::log::{frames, Convention};

/// How each piece's magnetometer and attitude columns are converted.
pub(crate) struct Converter {
    pub convention: Convention,
    /// The factor to radians of the attitude angles when it is known before reading; `None`
    /// leaves the raw angles in the quaternions' place (see [`Gathered::pending_angles`]).
    pub to_rad: Option<f64>,
    /// The slots of the magnetometer components and of the attitude columns.
    pub mag: [usize; 3],
    pub att: Vec<usize>,
    /// The slots of the reference field columns, when the file has them: N, E, D or E, N, U.
    pub reference: Option<[usize; 3]>,
}

impl Converter {
    pub fn new(plan: &Plan, to_rad: Option<f64>) -> Option<Converter> {
        let mag = [
            plan.slot(Role::MagX)?,
            plan.slot(Role::MagY)?,
            plan.slot(Role::MagZ)?,
        ];
        let att = plan
            .attitude_roles
            .iter()
            .map(|r| plan.slot(*r))
            .collect::<Option<Vec<usize>>>()?;
        let reference = if plan.ref_ned {
            [Role::RefN, Role::RefE, Role::RefD]
        } else {
            [Role::RefE, Role::RefN, Role::RefU]
        };
        let reference = if plan.ref_ned || plan.ref_enu {
            Some([
                plan.slot(reference[0])?,
                plan.slot(reference[1])?,
                plan.slot(reference[2])?,
            ])
        } else {
            None
        };
        Some(Converter {
            convention: plan.convention,
            to_rad: if plan.convention == Convention::Quaternion {
                Some(1.0)
            } else {
                to_rad
            },
            mag,
            att,
            reference,
        })
    }

    /// Whether slot `s` is converted here (and its column dropped).
    fn converts(&self, s: usize) -> bool {
        self.mag.contains(&s)
            || self.att.contains(&s)
            || self.reference.is_some_and(|r| r.contains(&s))
    }

    /// The rotation of a row: `None` for a quaternion whose norm is not near 1.
    #[inline]
    fn rotation(&self, row: &[f64], k: f64) -> Option<UnitQuaternion<f64>> {
        let a = &self.att;
        match self.convention {
            Convention::Paper => Some(frames::q_from_paper_fast(
                row[a[0]] * k,
                row[a[1]] * k,
                row[a[2]] * k,
            )),
            Convention::Aerospace => Some(frames::q_from_aerospace_fast(
                row[a[0]] * k,
                row[a[1]] * k,
                row[a[2]] * k,
            )),
            Convention::Quaternion => {
                frames::q_from_components(row[a[0]], row[a[1]], row[a[2]], row[a[3]])
            }
        }
    }

    /// Convert one parsed piece, appending to `out` (the rows that come before in the file): its
    /// magnetometer vectors and rotations, and a column for each other slot. The vector the rows
    /// were parsed into is kept in `out` for the next piece.
    pub fn convert_into(&self, mut cols: Columns, out: &mut Gathered) {
        let slots = cols.values.len().max(1);
        let rows = std::mem::take(&mut cols.rows);
        let offset = out.len();
        let n = rows.len() / slots;
        let [sx, sy, sz] = self.mag;
        // The other slots go straight into `out`'s columns, so that appending copies nothing.
        let others: Vec<usize> = (0..cols.values.len())
            .filter(|&s| !self.converts(s))
            .collect();
        for &s in &others {
            out.columns.values[s].reserve(n);
        }
        out.mag_raw.reserve(n);
        out.quats.reserve(n);
        if self.reference.is_some() {
            out.ref_raw.reserve(n);
        }
        let euler = self.convention != Convention::Quaternion;
        let mut max_abs = out.att_max_abs;
        // One pass over the rows (several would read the piece from memory again each time).
        for (i, r) in rows.chunks_exact(slots).enumerate() {
            out.mag_raw.push(Vector3::new(r[sx], r[sy], r[sz]));
            if let Some([a, b, c]) = self.reference {
                out.ref_raw.push(Vector3::new(r[a], r[b], r[c]));
            }
            if euler {
                for &s in &self.att {
                    // A comparison rather than `f64::max` (a call in WebAssembly); NaN is
                    // ignored either way.
                    let a = r[s].abs();
                    if a > max_abs {
                        max_abs = a;
                    }
                }
            }
            let q = match self.to_rad {
                Some(k) => self.rotation(r, k).unwrap_or_else(|| {
                    out.bad_quat.push(offset + i);
                    UnitQuaternion::identity()
                }),
                // The raw angles in the vector part, until the unit is known.
                None => UnitQuaternion::new_unchecked(Quaternion::new(
                    0.0,
                    r[self.att[0]],
                    r[self.att[1]],
                    r[self.att[2]],
                )),
            };
            out.quats.push(q);
            for &s in &others {
                out.columns.values[s].push(r[s]);
            }
        }
        out.att_max_abs = max_abs;
        out.spare_rows = rows;
        out.columns.append(&mut cols);
    }
}

/// The rows read so far.
pub(crate) struct Gathered {
    /// The slots not converted here (the magnetometer and attitude slots are empty), the source
    /// line of each row and the counts of dropped rows.
    pub columns: Columns,
    /// The magnetometer, in the file's unit.
    pub mag_raw: Vec<Vector3<f64>>,
    /// The reference field columns, in the file's unit and order (N, E, D or E, N, U), when it
    /// has them; empty otherwise.
    pub ref_raw: Vec<Vector3<f64>>,
    /// The rotations body → NED; while [`Self::pending_angles`], the raw angles of the row in
    /// the vector part `(i, j, k)` instead.
    pub quats: Vec<UnitQuaternion<f64>>,
    pub pending_angles: bool,
    /// The largest |angle| of the Euler attitude columns (NaN ignored), for the unit guess.
    pub att_max_abs: f64,
    /// The rows whose quaternion is not a rotation.
    pub bad_quat: Vec<usize>,
    /// The vector the last piece's rows were parsed into, kept for the next one.
    spare_rows: Vec<f64>,
    /// One converted piece per parser thread, emptied after each chunk and kept for the next.
    scratch: Vec<Gathered>,
}

impl Gathered {
    pub fn empty(slots: usize, pending_angles: bool) -> Gathered {
        Gathered {
            columns: Columns::empty(slots),
            mag_raw: Vec::new(),
            ref_raw: Vec::new(),
            quats: Vec::new(),
            pending_angles,
            att_max_abs: 0.0,
            bad_quat: Vec::new(),
            spare_rows: Vec::new(),
            scratch: Vec::new(),
        }
    }

    /// The number of rows kept.
    pub fn len(&self) -> usize {
        self.columns.lines.len()
    }

    /// Room for `rows` more rows, so appending never moves the samples (WebAssembly has no
    /// `mremap`: a grown vector is copied).
    pub fn reserve(&mut self, rows: usize, converter: &Converter) {
        self.mag_raw.reserve(rows);
        self.quats.reserve(rows);
        if converter.reference.is_some() {
            self.ref_raw.reserve(rows);
        }
        self.columns.lines.reserve(rows);
        for (s, column) in self.columns.values.iter_mut().enumerate() {
            if !converter.converts(s) {
                column.reserve(rows);
            }
        }
    }

    /// Append the rows of the piece that follows in the file, and leave `piece` empty with its
    /// room kept.
    pub(crate) fn append(&mut self, piece: &mut Gathered) {
        let offset = self.len();
        self.bad_quat
            .extend(piece.bad_quat.drain(..).map(|i| i + offset));
        self.columns.append(&mut piece.columns);
        self.mag_raw.extend_from_slice(&piece.mag_raw);
        piece.mag_raw.clear();
        self.ref_raw.extend_from_slice(&piece.ref_raw);
        piece.ref_raw.clear();
        self.quats.extend_from_slice(&piece.quats);
        piece.quats.clear();
        self.att_max_abs = self.att_max_abs.max(piece.att_max_abs);
        piece.att_max_abs = 0.0;
    }

    /// Parse the data lines of `bytes[start..]` (a line start on physical line `first_line`) and
    /// append them. With several parser threads, each converts its piece into a vector of its
    /// own ([`Self::scratch`], reused from chunk to chunk), copied here in file order.
    pub fn parse_and_append(
        &mut self,
        bytes: &[u8],
        start: usize,
        first_line: usize,
        spec: &RowSpec,
        converter: &Converter,
        split: Split,
    ) -> Result<()> {
        let pieces = split.pieces(bytes.len().saturating_sub(start));
        if pieces < 2 {
            // One piece: converted straight into these vectors, no copy.
            let room = Mutex::new(std::mem::take(&mut self.spare_rows));
            let take =
                |_: usize| std::mem::take(&mut *room.lock().unwrap_or_else(|e| e.into_inner()));
            for cols in parse_pieces(bytes, start, first_line, spec, split, &take, &|_, c| c)? {
                converter.convert_into(cols, self);
            }
            return Ok(());
        }
        // The first piece is converted straight into these vectors, in the thread that parsed
        // it; each later one into a vector of its own, appended here in file order once all are
        // done (a copy in one thread, so the fewer rows it copies the better).
        let slots = self.columns.values.len();
        let pending = self.pending_angles;
        let mut scratch = std::mem::take(&mut self.scratch);
        scratch.resize_with(pieces - 1, || Gathered::empty(slots, pending));
        {
            let first = Mutex::new(&mut *self);
            let later: Vec<Mutex<&mut Gathered>> = scratch.iter_mut().map(Mutex::new).collect();
            let lock = |t: usize| {
                let target = if t == 0 { &first } else { &later[t - 1] };
                target.lock().unwrap_or_else(|e| e.into_inner())
            };
            parse_pieces(
                bytes,
                start,
                first_line,
                spec,
                split,
                &|t| std::mem::take(&mut lock(t).spare_rows),
                &|t, cols| {
                    let mut target = lock(t);
                    if t > 0 {
                        // Numbered from its own start until it is appended to what precedes it.
                        target.columns.relative_lines = cols.relative_lines;
                    }
                    converter.convert_into(cols, &mut target);
                },
            )?;
        }
        for piece in scratch.iter_mut() {
            self.append(piece);
        }
        self.scratch = scratch;
        Ok(())
    }

    /// Frees the room kept for further chunks, once the last one is parsed.
    pub fn release_room(&mut self) {
        self.spare_rows = Vec::new();
        self.scratch = Vec::new();
    }
}

/// The largest chunk of text parsed at once; its columns are the only ones held.
pub const CHUNK_BYTES: usize = 8 << 20;

/// Parse every data line of a file in memory, in chunks of about `chunk_bytes`.
pub(crate) fn gather_bytes(
    bytes: &[u8],
    plan: &Plan,
    spec: &RowSpec,
    converter: &Converter,
    chunk_bytes: usize,
    split: Split,
) -> Result<Gathered> {
    let mut gathered = Gathered::empty(plan.kinds.len(), converter.to_rad.is_none());
    let mut start = spec.dialect.first_data_offset.min(bytes.len());
    let mut line = spec.dialect.first_data_line;
    // At most one row per line (estimated: counting them would be a pass of its own).
    gathered.reserve(super::rows::estimate_lines(bytes, start), converter);
    while start < bytes.len() {
        let guess = (start + chunk_bytes.max(1)).min(bytes.len());
        let end = memchr::memchr(b'\n', &bytes[guess..]).map_or(bytes.len(), |k| guess + k + 1);
        gathered.parse_and_append(&bytes[..end], start, line, spec, converter, split)?;
        line = gathered.columns.end_line;
        start = end;
    }
    gathered.release_room();
    Ok(gathered)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::Warning;
    use crate::log::delimited::{assemble, layout};
    use crate::log::{Log, ReadOptions};

    /// A CSV with every kind of row the parser treats apart: comments, blank lines, quoted,
    /// empty, non-numeric, NaN and missing (`*`) cells, short rows, and a decimal exponent.
    fn awkward_csv(header: &str, rows: usize) -> String {
        let mut text = format!("# generated\n{header}\n");
        for i in 0..rows {
            let t = i as f64 * 0.01;
            let line = match i % 997 {
                5 => format!("{t},abc,2,3,1,2,3"),
                17 => format!("{t},1,2"),
                33 => format!("{t},nan,2,3,1,2,3"),
                41 => format!("{t},*,2,3,1,2,3"),
                55 => "# a comment between rows".to_string(),
                60 => String::new(),
                71 => format!("{t},\"{}\",2,3,1,2,3", 20000 + i),
                88 => format!("{t},1.5e4,,3,1,2,3"),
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
            text.push('\n');
        }
        text
    }

    fn read_split(text: &str, chunk_bytes: usize, split: Split) -> (Log, Vec<Warning>) {
        let options = ReadOptions::default();
        let crate::error::Parsed {
            value: layout,
            mut warnings,
        } = layout(text.as_bytes(), &options).unwrap();
        let plan = Plan::new(&layout, "t.csv").unwrap();
        let spec = plan.row_spec(&layout.dialect);
        let converter = super::super::converter(&layout, &plan, &options).unwrap();
        let gathered = gather_bytes(
            text.as_bytes(),
            &plan,
            &spec,
            &converter,
            chunk_bytes,
            split,
        )
        .unwrap();
        let (log, _) =
            assemble::assemble(gathered, &plan, &layout, "t.csv", &options, &mut warnings).unwrap();
        (log, warnings)
    }

    #[test]
    fn chunks_and_pieces_give_the_same_log_and_warnings() {
        for header in [
            "time_s,mag_x_nt,mag_y_nt,mag_z_nt,roll_deg,pitch_deg,yaw_deg",
            // No angle unit in the names: the quaternions wait for the guess.
            "time,mag_x,mag_y,mag_z,roll,pitch,yaw",
        ] {
            let text = awkward_csv(header, 20_000);
            let whole = read_split(
                &text,
                usize::MAX / 2,
                Split {
                    threads: 1,
                    min_piece_bytes: usize::MAX,
                },
            );
            assert!(whole.0.len() > 19_000 && whole.0.len() < 20_000);
            assert!(whole.1.iter().any(|w| w.message.contains("dropped")));
            for (chunk, threads) in [(4096, 1), (50_000, 3), (7_777, 4)] {
                let split = Split {
                    threads,
                    min_piece_bytes: 100,
                };
                let parts = read_split(&text, chunk, split);
                // Debug text, so the NaN of the missing cells compare equal.
                assert_eq!(
                    format!("{:?}", parts.0),
                    format!("{:?}", whole.0),
                    "{header}: chunk {chunk}, {threads} threads"
                );
                assert_eq!(
                    parts.1, whole.1,
                    "{header}: chunk {chunk}, {threads} threads"
                );
            }
        }
    }
}
