//! The operations the CLI and the page share: simulate, fit a file, apply a model, IGRF.
//!
//! Each takes plain bytes and a serde request (every field optional, so `{}` is a valid request)
//! and returns a serde result, so the command line and the WebAssembly boundary are thin
//! translations of the same calls. Requests and results are edges of the crate: they carry
//! degrees and the user's frames, converted here to the internal radians and NED.
//!
//! One file per job: `simulate` (simulation requests and truth), `settings` (the
//! fit's settings and request), `load` (reading a log with its reference), `fit` (the fit's
//! orchestration and entry points), `compasses` (every magnetometer of a log at once), `joint`
//! (several logs checked against each one's own fit), `assemble` (the report), `inputs` (each
//! input's model, sanity verdict and loadable series), `apply` (a saved model applied to a
//! file), `preview`, `igrf` and `inspect`. Their items are re-exported here, so callers name
//! them `pipeline::X`. `survey` (the airborne-survey job: vector and Tolles–Lawson fits of one
//! file, apply's compensated scalar columns) is a public module of its own, with `survey_columns`
//! (what a file offers it: scalar columns, fluxgates, line numbers, the defaults).

mod apply;
mod assemble;
pub mod compasses;
mod fit;
mod igrf;
mod inputs;
mod inspect;
mod joint;
mod load;
mod preview;
mod settings;
mod simulate;
pub mod survey;
pub mod survey_columns;

pub use crate::reference::fit_reference;
pub use apply::{apply_bytes, input_layout_xyz, ApplyOutcome, COMPENSATED_COLUMNS};
pub use fit::{
    fit_bytes, fit_bytes_with_progress, fit_files_with_progress, fit_loaded, fit_logs, fit_stream,
    FitOutcome, SCORING_PROGRESS,
};
pub use igrf::{igrf, IgrfRequest};
pub use inspect::inspect;
pub use load::{load_log, load_log_from, with_reference, LoadedLog};
pub use preview::{preview, Preview, PreviewTrace};
pub use settings::{FitRequest, FitSettings, InputSpans};
pub use simulate::{scenario, simulate, truth, SimulateRequest, SimulationOutput, Truth};
