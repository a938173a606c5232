//! Which magnetometer a binary log is fitted on: the candidates a reader found (each with its
//! name as `--mag-instance` spells it, a description and its count of valid samples), the
//! default (the first usable one, in the reader's order), and the one a user asked for, with
//! the list of what the log has when it holds no such magnetometer. How a request names a
//! magnetometer (`MAG:1`, `MAG2`, `sensor_mag:1`, a bare number) is the reader's to parse.

use crate::error::{Error, Result};

/// One magnetometer stream of a log.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate<K> {
    /// How the reader finds the stream again.
    pub key: K,
    /// How `--mag-instance` names it, e.g. `MAG:1`, `sensor_mag:0`.
    pub label: String,
    /// What it is, e.g. `raw, per sensor, device_id 396825`, `10 of 12 samples healthy`.
    pub description: String,
    /// Samples with a finite, non-zero vector.
    pub valid: usize,
    /// Whether it may be the default (valid samples, some of them healthy).
    pub usable: bool,
}

/// `label (N samples), …` for messages that list the candidates.
pub fn list<K>(cands: &[Candidate<K>]) -> String {
    cands
        .iter()
        .map(|c| format!("{} ({} samples)", c.label, c.valid))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The default: the first usable candidate, else the first (`None` when there is none).
pub fn default<K: Clone>(cands: &[Candidate<K>]) -> Option<K> {
    cands
        .iter()
        .find(|c| c.usable)
        .or_else(|| cands.first())
        .map(|c| c.key.clone())
}

/// The compasses of a log for a fit of every one: the default and the usable candidates of the
/// same kind (`same(default, candidate)`), by label.
pub fn compasses<K: Clone + PartialEq>(
    cands: &[Candidate<K>],
    same: impl Fn(&K, &K) -> bool,
) -> Vec<String> {
    let Some(first) = default(cands) else {
        return Vec::new();
    };
    cands
        .iter()
        .filter(|c| c.key == first || (c.usable && same(&first, &c.key)))
        .map(|c| c.label.clone())
        .collect()
}

/// Each compass of a log (`compasses`, by label), built from one reading of the file
/// (`collected`, with the reading's `warnings`) by `build` with that compass chosen.
pub fn build_each<C>(
    collected: &C,
    compasses: Vec<String>,
    options: &crate::log::ReadOptions,
    warnings: &[crate::error::Warning],
    build: impl Fn(
        &C,
        &crate::log::ReadOptions,
        &mut Vec<crate::error::Warning>,
    ) -> Result<crate::log::Log>,
) -> Vec<(String, Result<crate::error::Parsed<crate::log::Log>>)> {
    compasses
        .into_iter()
        .map(|label| {
            let mut o = options.clone();
            o.mag_instance = Some(label.clone());
            let mut w = warnings.to_vec();
            let log = build(collected, &o, &mut w)
                .map(|value| crate::error::Parsed { value, warnings: w });
            (label, log)
        })
        .collect()
}

/// The first candidate `matches` accepts, else an error naming the request and listing the
/// log's magnetometers.
pub fn find<K: Clone>(
    cands: &[Candidate<K>],
    want: &str,
    matches: impl Fn(&Candidate<K>) -> bool,
) -> Result<K> {
    cands
        .iter()
        .find(|c| matches(c))
        .map(|c| c.key.clone())
        .ok_or_else(|| {
            Error::invalid(format!(
                "--mag-instance {want}: no such magnetometer in this log; it has: {}",
                list(cands)
            ))
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cand(key: u8, usable: bool) -> Candidate<u8> {
        Candidate {
            key,
            label: format!("MAG:{key}"),
            description: String::new(),
            valid: 10 * key as usize,
            usable,
        }
    }

    #[test]
    fn the_default_is_the_first_usable_and_a_missing_request_lists_the_log() {
        let c = [cand(0, false), cand(1, true), cand(2, true)];
        assert_eq!(default(&c), Some(1));
        assert_eq!(default(&[cand(0, false)]), Some(0));
        assert_eq!(default::<u8>(&[]), None);
        assert_eq!(find(&c, "2", |x| x.key == 2).unwrap(), 2);
        let e = find(&c, "MAG:7", |x| x.key == 7).unwrap_err().to_string();
        assert!(
            e.contains("--mag-instance MAG:7")
                && e.contains("MAG:0 (0 samples), MAG:1 (10 samples)"),
            "{e}"
        );
    }
}
