//! How the reader turns one message type's payloads into numbers, worked out once per `FMT`
//! definition instead of once per message.
//!
//! A log holds a few dozen message types and millions of messages. For each type the plan holds
//! where each field lies in the payload and how it converts to `f64`, which field carries the
//! message's own clock and which its instance, and, per series the type feeds, each field's
//! FMTU/MULT (or legacy) scaling. A message then costs its fields' decoding and nothing else: no
//! allocation, no label search, no map lookup by name. Messages the reader does not keep cost
//! one field, their clock, which a later message without a clock borrows.
//!
//! The values are those of `ardupilot-binlog`'s `decode_fields` followed by `as_f64`, bit for bit
//! ([`field_f64`]; text and array fields are NaN, as `as_f64` gives none), and the scaling is the
//! same arithmetic in the same order as before the plan existed (`x · 100 · μ` for the centi
//! formats, `x · μ` otherwise, the legacy factor when the log has no FMTU).

use std::sync::Arc;

use ardupilot_binlog::MessageFormat;

use super::{frame, legacy};

/// How one field's value is scaled on its way into a series.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Scale {
    None,
    /// An FMTU multiplier.
    Mul(f64),
    /// An FMTU multiplier of a `c`/`C`/`e`/`E` field, which the decoder divided by 100 already.
    Centi(f64),
    /// The firmware's convention for a log without FMTU ([`legacy::scale_without_fmtu`]).
    Legacy(f64),
}

impl Scale {
    #[inline]
    pub(super) fn apply(self, x: f64) -> f64 {
        match self {
            Scale::None => x,
            Scale::Mul(mu) => x * mu,
            Scale::Centi(mu) => x * 100.0 * mu,
            Scale::Legacy(s) => x * s,
        }
    }
}

/// What a message type is to the reader.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Kind {
    /// `FMT`, `FMTU`, `MULT`: read by the framer and the first pass.
    Framing,
    /// `PARM`, `MSG`: text fields, decoded by the crate.
    Text,
    /// Anything else: numbers, kept in a series when [`Plan::wanted`].
    Numbers,
}

/// The plan of one message type (one `FMT` definition).
pub(super) struct Plan {
    /// The definition this plan was made from: a type that a later `FMT` redefines gets a new
    /// plan.
    pub format: Arc<MessageFormat>,
    pub decodable: bool,
    pub kind: Kind,
    pub wanted: bool,
    /// Per field: its format character and where it starts in the payload.
    pub fields: Vec<(char, usize)>,
    /// The field holding the message's own time, and its factor to seconds.
    pub time: Option<(usize, f64)>,
    /// The field holding the instance, when it is a number: `I` or `Instance` (MAG, GPS, BAT, ESC
    /// in newer logs), else `C` (the EKF core of `XKQ` and friends).
    pub instance: Option<usize>,
    /// The messages of this type so far, and those that could not be decoded; they are added to
    /// the counts by name when the plan is dropped.
    pub count: usize,
    pub undecodable: usize,
    /// The series this type feeds, by instance: its index, and each field's scaling.
    pub feeds: Vec<(u8, usize, Vec<Scale>)>,
}

impl Plan {
    pub(super) fn new(format: Arc<MessageFormat>, decodable: bool, wanted: bool) -> Plan {
        let mut fields = Vec::new();
        let mut at = 0;
        for c in format.format.chars() {
            fields.push((c, at));
            at += frame::field_size(c).unwrap_or(0);
        }
        let labels: &[String] = &format.labels;
        let kind = match format.name.as_str() {
            "FMT" | "FMTU" | "MULT" => Kind::Framing,
            "PARM" | "MSG" => Kind::Text,
            _ => Kind::Numbers,
        };
        let numeric = |k: usize| {
            fields
                .get(k)
                .is_some_and(|(c, _)| !matches!(c, 'n' | 'N' | 'Z' | 'a'))
        };
        let position = |l: &str| labels.iter().position(|x| x == l);
        // The first label present whose field gives a number, as `get_f64` chains them.
        let instance = ["I", "Instance", "C"]
            .iter()
            .filter_map(|l| position(l))
            .find(|&k| numeric(k));
        let time = legacy::time_field(labels).filter(|&(k, _)| k < fields.len());
        Plan {
            format,
            decodable,
            kind,
            wanted,
            fields,
            time,
            instance,
            count: 0,
            undecodable: 0,
            feeds: Vec::new(),
        }
    }

    /// Field `k` of `payload` as a number (NaN for text, arrays, or a payload too short).
    #[inline]
    pub(super) fn value(&self, payload: &[u8], k: usize) -> f64 {
        let (c, at) = self.fields[k];
        payload.get(at..).map_or(f64::NAN, |b| field_f64(c, b))
    }

    /// Every field of `payload`, into `out`.
    #[inline]
    pub(super) fn values_into(&self, payload: &[u8], out: &mut Vec<f64>) {
        out.clear();
        out.extend((0..self.fields.len()).map(|k| self.value(payload, k)));
    }

    /// The message's own time, seconds, when it has one and it is finite.
    #[inline]
    pub(super) fn own_time_s(&self, payload: &[u8]) -> Option<f64> {
        let (k, to_s) = self.time?;
        let t = self.value(payload, k) * to_s;
        t.is_finite().then_some(t)
    }
}

/// The bytes at the start of `b` as the field of format character `c`, converted to `f64` as
/// `ardupilot-binlog` decodes them and `FieldValue::as_f64` converts them: integers exactly, the
/// centi formats divided by 100, text and arrays NaN (`as_f64` gives none for them). NaN too
/// when `b` is shorter than the field.
#[inline]
pub(super) fn field_f64(c: char, b: &[u8]) -> f64 {
    fn le<const N: usize>(b: &[u8]) -> Option<[u8; N]> {
        b.get(..N).and_then(|s| s.try_into().ok())
    }
    let v = match c {
        'b' => le::<1>(b).map(|a| a[0] as i8 as f64),
        'B' | 'M' => le::<1>(b).map(|a| a[0] as f64),
        'h' => le(b).map(|a| i16::from_le_bytes(a) as f64),
        'H' => le(b).map(|a| u16::from_le_bytes(a) as f64),
        'i' | 'L' => le(b).map(|a| i32::from_le_bytes(a) as f64),
        'I' => le(b).map(|a| u32::from_le_bytes(a) as f64),
        'q' => le(b).map(|a| i64::from_le_bytes(a) as f64),
        'Q' => le(b).map(|a| u64::from_le_bytes(a) as f64),
        'f' => le(b).map(|a| f32::from_le_bytes(a) as f64),
        'd' => le(b).map(f64::from_le_bytes),
        'c' => le(b).map(|a| i16::from_le_bytes(a) as f64 / 100.0),
        'C' => le(b).map(|a| u16::from_le_bytes(a) as f64 / 100.0),
        'e' => le(b).map(|a| i32::from_le_bytes(a) as f64 / 100.0),
        'E' => le(b).map(|a| u32::from_le_bytes(a) as f64 / 100.0),
        _ => None,
    };
    v.unwrap_or(f64::NAN)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ardupilot_binlog::FieldValue;

    /// A definition of `format` with `labels` (`f0`, `f1`, … when none are given).
    fn definition(format: &str, labels: &[&str]) -> Arc<MessageFormat> {
        let size: usize = format.chars().filter_map(frame::field_size).sum();
        let labels: Vec<String> = if labels.is_empty() {
            (0..format.len()).map(|k| format!("f{k}")).collect()
        } else {
            labels.iter().map(|l| l.to_string()).collect()
        };
        Arc::new(MessageFormat {
            msg_type: 1,
            msg_len: (size + 3) as u8,
            name: "TEST".into(),
            format: format.into(),
            labels: Arc::from(labels),
        })
    }

    /// The crate's decoding followed by `as_f64`, for comparison.
    fn crate_value(format: &str, payload: &[u8]) -> Vec<f64> {
        definition(format, &[])
            .decode_fields(payload)
            .unwrap()
            .iter()
            .map(|v: &FieldValue| v.as_f64().unwrap_or(f64::NAN))
            .collect()
    }

    #[test]
    fn fields_decode_as_the_crate_does_bit_for_bit() {
        // Every format character, over payloads of many byte patterns (extremes included).
        let format = "bBMhHcCiIeEfLnqQdNZa";
        let size: usize = format.chars().filter_map(frame::field_size).sum();
        let plan = Plan::new(definition(format, &[]), true, true);
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let mut out = Vec::new();
        for round in 0..2000 {
            let payload: Vec<u8> = (0..size)
                .map(|i| match round {
                    0 => 0x00,
                    1 => 0xFF,
                    2 => {
                        if i % 8 == 7 {
                            0x7F
                        } else {
                            0xFF
                        }
                    }
                    3 => {
                        if i % 8 == 7 {
                            0x80
                        } else {
                            0x00
                        }
                    }
                    _ => {
                        state ^= state << 13;
                        state ^= state >> 7;
                        state ^= state << 17;
                        (state >> 24) as u8
                    }
                })
                .collect();
            plan.values_into(&payload, &mut out);
            let expected = crate_value(format, &payload);
            assert_eq!(out.len(), expected.len());
            for (k, (a, b)) in out.iter().zip(&expected).enumerate() {
                assert!(
                    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()),
                    "round {round}, field {k} ({}): {a} against {b}",
                    &format[k..=k]
                );
            }
        }
        // A payload cut short gives NaN rather than a panic.
        assert!(plan.value(&[1, 2], 5).is_nan());
    }

    #[test]
    fn the_plan_finds_the_clock_and_the_instance() {
        let plan =
            |format: &str, labels: &[&str]| Plan::new(definition(format, labels), true, true);
        let p = plan("QBf", &["TimeUS", "I", "V"]);
        assert_eq!(p.time, Some((0, 1e-6)));
        assert_eq!(p.instance, Some(1));
        assert_eq!(p.fields, vec![('Q', 0), ('B', 8), ('f', 9)]);
        // A text field named I is passed over for the next label, as `get_f64` does.
        let p = plan("IZB", &["TimeMS", "I", "Instance"]);
        assert_eq!(p.time, Some((0, 1e-3)));
        assert_eq!(p.instance, Some(2));
        // The old GPS layout: boot milliseconds in T, with a week number.
        let p = plan("BIHI", &["Status", "TimeMS", "Week", "T"]);
        assert_eq!(p.time, Some((3, 1e-3)));
        let p = plan("Bf", &["Status", "V"]);
        assert_eq!((p.time, p.instance), (None, None));
    }
}
