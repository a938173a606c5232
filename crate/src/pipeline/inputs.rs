//! What the report and the page know about each input of a fit, computed once here so the page
//! derives none of it: the model as the fit applies it to input `i` (the shared model with that
//! input's own lag), the sanity verdict on its measured field ([`crate::sanity`]) with the fit's
//! `inclination_mismatch` warning taken from it, and the loadable file's plot series (the file
//! the verdict graded, applied by the firmware emulation; see [`crate::scoring::calibration_series`]).

use super::LoadedLog;
use crate::error::Warning;
use crate::estimate::Estimate;
use crate::firmware::emulate;
use crate::model::Model;
use crate::sanity::{self, Sanity};
use crate::scoring;
use crate::series::Series;

/// The chosen model with input `i`'s own lag.
pub(super) fn model_for_input(est: &Estimate, i: usize) -> Model {
    let mut m = est.model.clone();
    if let Some(&lag) = est.time_lags_s.get(i) {
        m.time_lag_s = lag;
    }
    m
}

/// The sanity verdict of every input against its own reference, and the fit's warnings for the
/// inputs whose axes do not match the attitude (located by file name when there are several).
pub(super) fn sanity_of(logs: &[LoadedLog]) -> (Vec<Sanity>, Vec<Warning>) {
    let verdicts: Vec<Sanity> = logs
        .iter()
        .map(|l| sanity::of_log(&l.log, &l.field))
        .collect();
    let warnings = logs
        .iter()
        .zip(&verdicts)
        .filter_map(|(l, s)| {
            s.inclination_warning().map(|w| {
                if logs.len() > 1 {
                    w.at(l.file_name.clone())
                } else {
                    w
                }
            })
        })
        .collect();
    (verdicts, warnings)
}

/// Gives the first input's series the loadable file's lines when the verdict graded a firmware
/// file (`loaded`, as the emulation loaded it); a log without firmware keeps the model's
/// compensated field as its loadable line (see [`Series`]).
pub(super) fn add_loadable_series(
    series: &mut Series,
    first: &LoadedLog,
    loaded: Option<emulate::Loaded>,
    plot_buckets: usize,
) {
    let Some(loaded) = loaded else { return };
    let bound = emulate::Bound::new(loaded, &first.log);
    let decimation =
        scoring::calibration_series(&first.log, &first.field, plot_buckets, &|k, raw| {
            bound.apply(k, raw)
        });
    series.set_loadable(decimation);
}
