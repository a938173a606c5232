//! The JavaScript boundary: the crate's shared operations ([`crate::pipeline`]) for the web page.
//!
//! This is the only module that knows wasm-bindgen, and it stays thin: each function deserialises
//! its options with serde-wasm-bindgen, calls the pipeline, and serialises the result as plain JS
//! objects (JSON-compatible: maps become objects, `None` becomes `null`). A crate [`Error`]
//! becomes a JS `Error` with the same message and a `kind` property (`invalid_input`,
//! `insufficient_excitation`, …, the snake-case [`crate::ErrorKind`]), so the page can show the
//! message as it is and branch on the kind. Options that cannot be read are reported the same way,
//! with kind `invalid_input`.
//!
//! The fit result also carries `report_json`: the report written by the same `serde_json` call as
//! the CLI's `--out`, so a report downloaded from the page is the CLI's file byte for byte.
//!
//! A survey fit (Tolles–Lawson per scalar magnetometer, issue 26) is the same `fit`/`fit_file`
//! call with a `survey` field in the request (a [`SurveyRequest`], as `magcomp fit --scalar …`
//! builds it), so the page has one fit path: the result has the fit's shape (`report`, `series`
//! with `series.tolles_lawson`, `warnings`, `report_json`), the report being the vector fit's with
//! its `tolles_lawson` entries, or the Tolles–Lawson-only report when no vector fit could run.
//! `apply` likewise applies a report with Tolles–Lawson entries as `magcomp apply` does
//! ([`pipeline::survey::apply_survey`]), with the `.xyz` in the input's layout when the input is
//! Geosoft XYZ. [`survey_columns`] lists what a file offers a survey fit.
//!
//! Files reach the crate in one of two ways. The functions taking `bytes: &[u8]` copy a
//! JavaScript `Uint8Array` into wasm memory. The `*_file` functions take a [`FileBytes`] instead:
//! a buffer inside wasm memory that JavaScript fills in place, chunk by chunk, straight from a
//! `Blob`, so that a file crosses once and never lives whole in the JavaScript heap (the page's
//! worker uses these and frees the buffer after each call).

use serde::{Deserialize, Serialize};
use wasm_bindgen::prelude::*;
use wasm_bindgen::JsCast;

use crate::error::{Error, ErrorKind};
use crate::log::delimited::piece::Piece;
use crate::log::ReadOptions;
use crate::pipeline::survey::SurveyRequest;
use crate::pipeline::{self, FitRequest, IgrfRequest, SimulateRequest};

/// Turns a crate error into a JS `Error` with the same message and a `kind` property.
fn js_error(error: &Error) -> JsValue {
    let js = js_sys::Error::new(&error.message);
    let kind = serde_json::to_value(error.kind)
        .ok()
        .and_then(|v| v.as_str().map(str::to_owned))
        .unwrap_or_else(|| format!("{:?}", error.kind));
    // Setting a property on a fresh Error object cannot fail.
    let _ = js_sys::Reflect::set(&js, &JsValue::from_str("kind"), &JsValue::from_str(&kind));
    js.into()
}

fn to_js<T: Serialize>(value: &T) -> Result<JsValue, JsValue> {
    value
        .serialize(&serde_wasm_bindgen::Serializer::json_compatible())
        .map_err(|e| {
            js_error(&Error::invalid(format!(
                "the result could not be passed to JavaScript: {e}"
            )))
        })
}

/// Reads options; `undefined` and `null` mean "all defaults", like `{}`.
fn from_js<T: serde::de::DeserializeOwned + Default>(
    value: JsValue,
    what: &str,
) -> Result<T, JsValue> {
    if value.is_undefined() || value.is_null() {
        return Ok(T::default());
    }
    serde_wasm_bindgen::from_value(value).map_err(|e| {
        js_error(&Error::new(
            ErrorKind::InvalidInput,
            format!("the {what} options are not valid: {e}"),
        ))
    })
}

/// The crate's version, for the page footer.
/// The largest piece of a file the page's worker reads and hands on at once, bytes: the
/// delimited parser's own chunk ([`crate::log::delimited::CHUNK_BYTES`]), one source for both.
#[wasm_bindgen]
pub fn chunk_bytes() -> usize {
    crate::log::delimited::CHUNK_BYTES
}

#[wasm_bindgen]
pub fn version() -> String {
    env!("CARGO_PKG_VERSION").to_string()
}

/// A file's bytes inside the wasm instance's memory, with the file's name.
///
/// `new FileBytes(size, name)` reserves room for a file of `size` bytes and holds none yet.
/// JavaScript writes the file in order, chunk by chunk: `file.grow_to(end)` first makes the bytes
/// up to `end` part of the file, then the chunk goes into
/// `new Uint8Array(memory.buffer, file.ptr() + offset, length)` (a fresh view each time: anything
/// that grows the memory replaces `memory.buffer`). `ptr()` does not move, because the file never
/// grows past the room reserved. `file.free()` returns the bytes to the instance's allocator once
/// the file is no longer needed.
#[wasm_bindgen]
pub struct FileBytes {
    name: String,
    /// The bytes written so far: every one up to the last `grow_to`.
    bytes: Vec<u8>,
    /// The size the file has once written whole (the room reserved).
    size: usize,
}

#[wasm_bindgen]
impl FileBytes {
    /// Reserves room for a file of `size` bytes, or says that it does not fit in wasm memory.
    ///
    /// The reservation is fallible, so a file too large is an error the page shows rather than a
    /// trap. It touches no page: fresh memory costs a page fault per page when first written
    /// (about 0.45 ms per MB here), and [`FileBytes::grow_to`] takes those chunk by chunk as the
    /// reads land, so the first chunk is written and parsed without waiting for the whole file's
    /// (measured in Chromium on 139 MB: the first chunk could be written 75 ms after the request
    /// when the whole buffer was zeroed up front, 4 ms now).
    #[wasm_bindgen(constructor)]
    pub fn new(size: usize, name: String) -> Result<FileBytes, JsValue> {
        let mut bytes = Vec::new();
        bytes.try_reserve_exact(size).map_err(|_| {
            js_error(&Error::invalid(format!(
                "{name} ({:.0} MB) does not fit in the browser's WebAssembly memory (4 GB in all, for the file and what is read from it): use the magcomp command line, or cut the file",
                size as f64 / 1e6
            )))
        })?;
        Ok(FileBytes { name, bytes, size })
    }

    /// Makes the first `len` bytes part of the file (those new to it are zeroed, for JavaScript to
    /// overwrite), within the size given when it was created. A file never shrinks.
    pub fn grow_to(&mut self, len: usize) -> Result<(), JsValue> {
        if len > self.size {
            return Err(js_error(&Error::invalid(format!(
                "{} grew to {len} bytes, more than the {} it had when opened: it changed while it was read; open it again",
                self.name, self.size
            ))));
        }
        if len > self.bytes.len() {
            self.bytes.resize(len, 0);
        }
        Ok(())
    }

    /// Where the bytes start in wasm memory.
    pub fn ptr(&self) -> *const u8 {
        self.bytes.as_ptr()
    }

    /// The number of bytes.
    #[wasm_bindgen(getter)]
    pub fn len(&self) -> usize {
        self.bytes.len()
    }

    /// Whether the file is empty.
    #[wasm_bindgen(js_name = isEmpty)]
    pub fn is_empty(&self) -> bool {
        self.bytes.is_empty()
    }

    /// The file's name.
    #[wasm_bindgen(getter)]
    pub fn name(&self) -> String {
        self.name.clone()
    }
}

/// Simulates a log: `{ file_name, csv, truth }`. `request` is a `SimulateRequest` (`{}` for the
/// default scenario).
#[wasm_bindgen]
pub fn simulate(request: JsValue) -> Result<JsValue, JsValue> {
    let request: SimulateRequest = from_js(request, "simulation")?;
    let output = pipeline::simulate(&request).map_err(|e| js_error(&e))?;
    to_js(&output)
}

/// What a fit returns to the page: the pipeline's outcome plus the report as the CLI writes it.
#[derive(Serialize)]
struct FitResult<'a> {
    #[serde(flatten)]
    outcome: &'a pipeline::FitOutcome,
    report_json: String,
}

/// Reads a log, resolves its reference, fits the model ladder and returns the report (also as
/// the JSON text the CLI writes), the plot series and the warnings. `progress(stage, fraction)`
/// is called as the work advances.
#[wasm_bindgen]
pub fn fit(
    bytes: &[u8],
    file_name: &str,
    request: JsValue,
    progress: Option<js_sys::Function>,
) -> Result<JsValue, JsValue> {
    fit_files(&[(bytes, file_name)], request, progress)
}

/// [`fit`] on a file already in wasm memory.
#[wasm_bindgen]
pub fn fit_file(
    file: &FileBytes,
    request: JsValue,
    progress: Option<js_sys::Function>,
) -> Result<JsValue, JsValue> {
    fit_files(&[(&file.bytes, &file.name)], request, progress)
}

/// Delimited text parsed while its bytes arrive: the page reads a file in chunks for its worker,
/// several reads under way at once, and the worker pushes each as it lands, in order
/// ([`LogStream::push`]); every complete line is parsed at once, where the chunk lies, and only
/// the line the chunk cut is kept for the next, so the file never lives whole in wasm memory (for
/// a 588 MB log, 588 MB of fresh memory not touched, which here costs a page fault per 64 KiB
/// page). [`fit_stream`] then parses the rest and fits. A file that is not delimited text (a ULog
/// or DataFlash log, detected from the first chunk as [`crate::log::detect_format`] does) is
/// refused by the first push, and the worker has it read whole for [`fit_file`].
#[wasm_bindgen]
pub struct LogStream {
    request: FitRequest,
    file_name: String,
    /// The size of the whole file, bytes.
    size: usize,
    /// `None` until the first bytes are pushed, then whether the file is delimited text.
    delimited: Option<bool>,
    stream: crate::log::delimited::stream::Stream,
}

#[wasm_bindgen]
impl LogStream {
    /// A stream for a file of `size` bytes named `file_name`, fitted with `request` (the `fit`
    /// request).
    #[wasm_bindgen(constructor)]
    pub fn new(size: usize, file_name: String, request: JsValue) -> Result<LogStream, JsValue> {
        let (request, survey) = page_request(request)?;
        if survey.is_some() {
            return Err(js_error(&Error::invalid(format!(
                "{file_name}: a survey fit reads the file whole, not as it arrives; fit it with \
                 fit_file"
            ))));
        }
        let stream = crate::log::delimited::stream::Stream::with_total_bytes(
            &file_name,
            &request.read,
            size,
        );
        Ok(LogStream {
            request,
            file_name,
            size,
            delimited: None,
            stream,
        })
    }

    /// The next bytes of the file, in order: parses every complete line
    /// ([`crate::log::delimited::stream::Stream::push`]). Returns whether the file is delimited
    /// text (decided at the first push); when it is not, nothing is kept and the stream cannot
    /// fit it.
    pub fn push(&mut self, chunk: &[u8]) -> Result<bool, JsValue> {
        let delimited = *self
            .delimited
            .get_or_insert_with(|| is_delimited(chunk, &self.file_name, &self.request.read));
        if delimited {
            self.stream.push(chunk).map_err(|e| js_error(&e))?;
        }
        Ok(delimited)
    }

    /// Once the first rows have fixed the layout, how many bytes at the start of the file it was
    /// guessed from: a [`PieceParser`] started on them parses pieces this stream appends.
    pub fn start_bytes(&self) -> Option<usize> {
        self.stream.start_bytes()
    }

    /// Parses `text`, whole lines that follow the lines pushed so far somewhere later in the
    /// file, into a piece for [`LogStream::append_piece`] (so that this worker can parse a chunk
    /// while the helper's piece before it is still under way).
    pub fn parse_piece(&self, text: &[u8]) -> Result<LogPiece, JsValue> {
        let piece = self.stream.parse_piece(text).map_err(|e| js_error(&e))?;
        Ok(LogPiece { piece })
    }

    /// Appends a piece this stream parsed; the lines pushed so far must end with a line end.
    pub fn append_piece(&mut self, piece: LogPiece) -> Result<(), JsValue> {
        self.stream
            .append_piece(piece.piece)
            .map_err(|e| js_error(&e))
    }

    /// Appends a piece a [`PieceParser`] parsed, given as the bytes it returned.
    pub fn append_encoded(&mut self, bytes: &[u8]) -> Result<(), JsValue> {
        let piece = Piece::decode(bytes).map_err(|e| js_error(&e))?;
        self.stream.append_piece(piece).map_err(|e| js_error(&e))
    }
}

/// Rows of a file parsed apart from the rows before them ([`LogStream::parse_piece`]).
#[wasm_bindgen]
pub struct LogPiece {
    piece: Piece,
}

/// The parser of the page's helper worker, a second wasm instance: started on the first bytes
/// of a file (those [`LogStream::start_bytes`] names), it guesses the layout the fitting
/// worker's stream guessed, and parses the chunks it is given into pieces that stream appends
/// ([`LogStream::append_encoded`]), while that stream parses others.
#[wasm_bindgen]
pub struct PieceParser {
    stream: crate::log::delimited::stream::Stream,
}

#[wasm_bindgen]
impl PieceParser {
    /// A parser for the file `file_name` read with `request` (the `fit` request), started on
    /// its first bytes `start`.
    #[wasm_bindgen(constructor)]
    pub fn new(file_name: String, request: JsValue, start: &[u8]) -> Result<PieceParser, JsValue> {
        let request: FitRequest = from_js(request, "fit")?;
        let mut stream = crate::log::delimited::stream::Stream::new(&file_name, &request.read);
        stream.push(start).map_err(|e| js_error(&e))?;
        if stream.start_bytes() != Some(start.len()) {
            return Err(js_error(&Error::invalid(format!(
                "{file_name}: the {} bytes given do not fix the layout as the fitting stream's \
                 first bytes did; give exactly the bytes LogStream.start_bytes names",
                start.len()
            ))));
        }
        Ok(PieceParser { stream })
    }

    /// The whole lines `text` parsed into a piece, as bytes for [`LogStream::append_encoded`].
    pub fn parse(&self, text: &[u8]) -> Result<Vec<u8>, JsValue> {
        let piece = self.stream.parse_piece(text).map_err(|e| js_error(&e))?;
        Ok(piece.encode())
    }
}

/// Whether a file starting with `bytes` is delimited text ([`crate::log::detect_format`] on its
/// first 4 kB, as the reader of a stream decides).
fn is_delimited(bytes: &[u8], file_name: &str, read: &ReadOptions) -> bool {
    crate::log::detect_format(&bytes[..bytes.len().min(4096)], file_name, read)
        == crate::log::Format::Delimited
}

/// Fits the file pushed into `stream`, whole, the same as [`fit_file`] on its bytes; the stream is
/// consumed. With `describe`, the result also carries `described`: what [`inspect_file`] returns
/// for the file with the fit's read options, made from the rows the fit read.
#[wasm_bindgen]
pub fn fit_stream(
    stream: LogStream,
    progress: Option<js_sys::Function>,
    describe: Option<bool>,
) -> Result<JsValue, JsValue> {
    let LogStream {
        request,
        file_name,
        size,
        delimited,
        stream,
    } = stream;
    if delimited != Some(true) && size > 0 {
        return Err(js_error(&Error::invalid(format!(
            "{file_name} is not delimited text, so it cannot be fitted as it arrives; fit it whole"
        ))));
    }
    let pushed = stream.pushed_bytes();
    if pushed != size {
        return Err(js_error(&Error::invalid(format!(
            "{file_name} gave {pushed} bytes where it had {size} when opened: it changed while it \
             was read; open it again"
        ))));
    }
    let mut report_progress = progress_callback(progress);
    let (outcome, described) = pipeline::fit_stream(
        stream,
        &file_name,
        &request,
        describe.unwrap_or(false),
        &mut report_progress,
    )
    .map_err(|e| js_error(&e))?;
    let result = fit_result(&outcome)?;
    if let Some(parsed) = described {
        let described = to_js(&InspectResult {
            inspection: &parsed.value,
            warnings: &parsed.warnings,
        })?;
        // Setting a property on a fresh object cannot fail.
        let _ = js_sys::Reflect::set(&result, &JsValue::from_str("described"), &described);
    }
    Ok(result)
}

/// [`fit_many`] on files already in wasm memory; they are consumed (freed when the call returns).
#[wasm_bindgen]
pub fn fit_many_files(
    files: Vec<FileBytes>,
    request: JsValue,
    progress: Option<js_sys::Function>,
) -> Result<JsValue, JsValue> {
    let refs: Vec<(&[u8], &str)> = files
        .iter()
        .map(|f| (f.bytes.as_slice(), f.name.as_str()))
        .collect();
    fit_files(&refs, request, progress)
}

/// Several logs of one vehicle, one shared model: `files` is an array of
/// `{name: string, bytes: Uint8Array}`.
#[wasm_bindgen]
pub fn fit_many(
    files: js_sys::Array,
    request: JsValue,
    progress: Option<js_sys::Function>,
) -> Result<JsValue, JsValue> {
    let mut owned: Vec<(Vec<u8>, String)> = Vec::with_capacity(files.length() as usize);
    for (i, f) in files.iter().enumerate() {
        let name = js_sys::Reflect::get(&f, &JsValue::from_str("name"))
            .ok()
            .and_then(|v| v.as_string())
            .unwrap_or_else(|| format!("file {}", i + 1));
        let bytes = js_sys::Reflect::get(&f, &JsValue::from_str("bytes"))
            .ok()
            .filter(|v| v.is_instance_of::<js_sys::Uint8Array>())
            .map(|v| js_sys::Uint8Array::from(v).to_vec())
            .ok_or_else(|| {
                js_error(&Error::invalid(format!(
                    "file {} ({name}) has no bytes: pass {{name, bytes: Uint8Array}}",
                    i + 1
                )))
            })?;
        owned.push((bytes, name));
    }
    let refs: Vec<(&[u8], &str)> = owned
        .iter()
        .map(|(b, n)| (b.as_slice(), n.as_str()))
        .collect();
    fit_files(&refs, request, progress)
}

/// The page's fit request: the crate's [`FitRequest`] and, for a survey fit, what to
/// compensate by Tolles–Lawson. Read by [`page_request`], which refuses unknown fields.
#[derive(Deserialize, Default)]
#[serde(default)]
struct PageFitRequest {
    #[serde(flatten)]
    fit: FitRequest,
    survey: Option<SurveyRequest>,
}

/// The page's fit request, refusing a field it does not know at the top, in `fit` and in
/// `survey`, naming the field and the known ones. serde-wasm-bindgen reads a struct's known
/// properties only, so `deny_unknown_fields` never sees a mistyped `lamda` or `surveys`, and
/// the fit would run without a word with the default instead; the keys are checked here.
fn page_request(request: JsValue) -> Result<(FitRequest, Option<SurveyRequest>), JsValue> {
    let mut top = field_names::<FitRequest>().to_vec();
    top.push("survey");
    refuse_unknown(&request, &top, "fit request")?;
    for (key, known) in [
        ("fit", field_names::<pipeline::FitSettings>()),
        ("survey", field_names::<SurveyRequest>()),
    ] {
        if request.is_object() {
            let part = js_sys::Reflect::get(&request, &JsValue::from_str(key))?;
            refuse_unknown(&part, known, &format!("fit request's `{key}`"))?;
        }
    }
    let PageFitRequest { fit, survey } = from_js(request, "fit")?;
    Ok((fit, survey))
}

/// An error naming the first property of `value` (an object) that is not among `known` and is
/// not `undefined` (which serde-wasm-bindgen reads as absent).
fn refuse_unknown(value: &JsValue, known: &[&str], what: &str) -> Result<(), JsValue> {
    let Some(object) = value.dyn_ref::<js_sys::Object>() else {
        return Ok(());
    };
    for key in js_sys::Object::keys(object).iter() {
        let name = key.as_string().unwrap_or_default();
        if known.contains(&name.as_str()) || js_sys::Reflect::get(value, &key)?.is_undefined() {
            continue;
        }
        return Err(js_error(&Error::invalid(format!(
            "the {what} has no field `{name}`; the known fields are {}",
            known
                .iter()
                .map(|k| format!("`{k}`"))
                .collect::<Vec<_>>()
                .join(", ")
        ))));
    }
    Ok(())
}

/// The field names a struct's derived `Deserialize` knows: serde hands them to
/// `deserialize_struct`, where this deserializer keeps them and stops.
fn field_names<T: serde::de::DeserializeOwned>() -> &'static [&'static str] {
    struct Names<'a>(&'a mut &'static [&'static str]);
    impl<'de> serde::Deserializer<'de> for Names<'_> {
        type Error = serde::de::value::Error;
        fn deserialize_any<V: serde::de::Visitor<'de>>(
            self,
            _: V,
        ) -> Result<V::Value, Self::Error> {
            Err(serde::de::Error::custom("not a struct"))
        }
        fn deserialize_struct<V: serde::de::Visitor<'de>>(
            self,
            _: &'static str,
            fields: &'static [&'static str],
            _: V,
        ) -> Result<V::Value, Self::Error> {
            *self.0 = fields;
            Err(serde::de::Error::custom("field names read"))
        }
        serde::forward_to_deserialize_any! {
            bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf
            option unit unit_struct newtype_struct seq tuple tuple_struct map enum identifier
            ignored_any
        }
    }
    let mut fields: &'static [&'static str] = &[];
    let _ = T::deserialize(Names(&mut fields));
    fields
}

fn fit_files(
    files: &[(&[u8], &str)],
    request: JsValue,
    progress: Option<js_sys::Function>,
) -> Result<JsValue, JsValue> {
    let (fit, survey) = page_request(request)?;
    match (survey, files) {
        (None, _) => fit_requested(files, &fit, progress),
        (Some(survey), [(bytes, name)]) => fit_survey(bytes, name, &fit, &survey, progress),
        (Some(_), _) => Err(js_error(&Error::invalid(
            "a survey fit takes one file; fit each flight on its own",
        ))),
    }
}

/// What a survey fit without a vector fit returns: the fit's shape with the Tolles–Lawson-only
/// report and only the Tolles–Lawson series.
#[derive(Serialize)]
struct TlOnlyResult<'a> {
    report: &'a pipeline::survey::TlOnlyReport,
    series: TlOnlySeries<'a>,
    warnings: &'a [crate::Warning],
    report_json: String,
}

#[derive(Serialize)]
struct TlOnlySeries<'a> {
    tolles_lawson: &'a [crate::series::TollesLawsonSeries],
}

/// The survey fit ([`pipeline::survey::fit_survey`]); `progress` hears each of its stages
/// (`reading`, `vector_fit:STEM`, `tolles_lawson:NAME`, `done`).
fn fit_survey(
    bytes: &[u8],
    file_name: &str,
    request: &FitRequest,
    survey: &SurveyRequest,
    progress: Option<js_sys::Function>,
) -> Result<JsValue, JsValue> {
    let mut report_progress = progress_callback(progress);
    let outcome =
        pipeline::survey::fit_survey(bytes, file_name, request, survey, &mut report_progress)
            .map_err(|e| js_error(&e))?;
    // The CLI's `--out` of a survey fit: `serde_json::to_string_pretty` of `report_json()`.
    let report_json = outcome
        .report_json()
        .and_then(|v| {
            serde_json::to_string_pretty(&v)
                .map_err(|e| Error::invalid(format!("the report could not be written: {e}")))
        })
        .map_err(|e| js_error(&e))?;
    match (&outcome.vector, &outcome.tl_only) {
        (Some(vector), _) => to_js(&FitResult {
            outcome: vector,
            report_json,
        }),
        (None, Some(report)) => to_js(&TlOnlyResult {
            report,
            series: TlOnlySeries {
                tolles_lawson: &outcome.tolles_lawson_series,
            },
            warnings: &outcome.warnings,
            report_json,
        }),
        (None, None) => Err(js_error(&Error::invalid(
            "the survey fit produced no report",
        ))),
    }
}

/// What a file offers a survey fit (`pipeline::survey_columns`): `{ candidates: { scalars:
/// [{column, compensated, proposed}], fluxgates, proposed_fluxgate, line_column, lines,
/// total_field, defaults }, warnings }`; no scalars for a file that is not a survey.
#[wasm_bindgen]
pub fn survey_columns(bytes: &[u8], file_name: &str, read: JsValue) -> Result<JsValue, JsValue> {
    let read: ReadOptions = from_js(read, "read")?;
    let parsed = pipeline::survey_columns::survey_columns(bytes, file_name, &read)
        .map_err(|e| js_error(&e))?;
    #[derive(Serialize)]
    struct SurveyColumnsResult<'a> {
        candidates: &'a pipeline::survey_columns::SurveyCandidates,
        warnings: &'a [crate::Warning],
    }
    to_js(&SurveyColumnsResult {
        candidates: &parsed.value,
        warnings: &parsed.warnings,
    })
}

/// [`survey_columns`] on a file already in wasm memory.
#[wasm_bindgen]
pub fn survey_columns_file(file: &FileBytes, read: JsValue) -> Result<JsValue, JsValue> {
    survey_columns(&file.bytes, &file.name, read)
}

/// `progress(stage, fraction)` as the pipeline's progress callback (nothing without one).
fn progress_callback(progress: Option<js_sys::Function>) -> impl FnMut(&str, f64) {
    move |stage: &str, fraction: f64| {
        if let Some(callback) = &progress {
            let _ = callback.call2(
                &JsValue::NULL,
                &JsValue::from_str(stage),
                &JsValue::from_f64(fraction),
            );
        }
    }
}

fn fit_requested(
    files: &[(&[u8], &str)],
    request: &FitRequest,
    progress: Option<js_sys::Function>,
) -> Result<JsValue, JsValue> {
    let mut report_progress = progress_callback(progress);
    let outcome = pipeline::fit_files_with_progress(files, request, &mut report_progress)
        .map_err(|e| js_error(&e))?;
    fit_result(&outcome)
}

/// The outcome as the page receives it.
fn fit_result(outcome: &pipeline::FitOutcome) -> Result<JsValue, JsValue> {
    // The CLI writes `--out` with `serde_json::to_string_pretty` too.
    let report_json = serde_json::to_string_pretty(&outcome.report).map_err(|e| {
        js_error(&Error::invalid(format!(
            "the report could not be written as JSON: {e}"
        )))
    })?;
    to_js(&FitResult {
        outcome,
        report_json,
    })
}

/// Applies a saved model (a report JSON, or any JSON with `a_sm` and `h_p`) to a file:
/// `{ csv, file_name, xyz, xyz_file_name, metrics, warnings }` (`xyz`: the compensated data in
/// a Geosoft XYZ input's own layout, else null). A report with Tolles–Lawson entries adds each
/// `<scalar>_comp_nt`, as `magcomp apply` does.
#[wasm_bindgen]
pub fn apply(
    bytes: &[u8],
    file_name: &str,
    model_json: &str,
    request: JsValue,
) -> Result<JsValue, JsValue> {
    let request: FitRequest = from_js(request, "apply")?;
    let outcome = apply_any(bytes, file_name, model_json, &request).map_err(|e| js_error(&e))?;
    to_js(&outcome)
}

/// `magcomp apply`'s choice: a report with Tolles–Lawson entries is applied as a survey
/// ([`pipeline::survey::apply_survey`]: the vector columns when it has a vector model, then each
/// `<scalar>_comp_nt`, and the `.xyz` in the input's layout), any other model as a vector model.
fn apply_any(
    bytes: &[u8],
    file_name: &str,
    model_json: &str,
    request: &FitRequest,
) -> crate::Result<pipeline::ApplyOutcome> {
    if pipeline::survey::entries_from_json(model_json).is_ok_and(|e| !e.is_empty()) {
        pipeline::survey::apply_survey(bytes, file_name, model_json, request)
    } else {
        pipeline::apply_bytes(bytes, file_name, model_json, request)
    }
}

/// [`apply`] on a file already in wasm memory. The compensated CSV comes back as `csv`, a
/// [`FileBytes`] (the text as UTF-8 in wasm memory) rather than a string: the page makes a `Blob`
/// straight from a view of it and frees it, so a long log's output is never a JavaScript string.
/// `xyz`, when there is one, comes back the same way.
#[wasm_bindgen]
pub fn apply_file(
    file: &FileBytes,
    model_json: &str,
    request: JsValue,
) -> Result<JsValue, JsValue> {
    let request: FitRequest = from_js(request, "apply")?;
    let mut outcome =
        apply_any(&file.bytes, &file.name, model_json, &request).map_err(|e| js_error(&e))?;
    let text_file = |text: String, name: &str| {
        let bytes = text.into_bytes();
        FileBytes {
            name: name.to_string(),
            size: bytes.len(),
            bytes,
        }
    };
    let csv = text_file(std::mem::take(&mut outcome.csv), &outcome.file_name);
    let xyz = outcome
        .xyz
        .take()
        .map(|x| text_file(x, outcome.xyz_file_name.as_deref().unwrap_or_default()));
    let result = to_js(&outcome)?;
    // Setting a property on a fresh object cannot fail.
    let _ = js_sys::Reflect::set(&result, &JsValue::from_str("csv"), &JsValue::from(csv));
    if let Some(xyz) = xyz {
        let _ = js_sys::Reflect::set(&result, &JsValue::from_str("xyz"), &JsValue::from(xyz));
    }
    Ok(result)
}

/// What `export_firmware` returns: the firmware file with its loss and score rows, and the warnings.
#[derive(Serialize)]
struct ExportResult<'a> {
    #[serde(flatten)]
    output: &'a crate::firmware::ExportOutput,
    warnings: &'a [crate::Warning],
}

/// Writes the fitted model as firmware parameters: `firmware` is `ardupilot` or `px4`,
/// `compass` the ArduPilot compass 1–3 or the PX4 slot 0–3 (`undefined` for the log's own
/// magnetometer, or every compass of a report that fitted several; `request.compasses`,
/// `request.mag_instances` and `request.force` choose among those, see `ExportRequest`). With the log's bytes the firmware form is fitted and scored on it, read with
/// `request.read` and compared against `request.reference` (`auto`: the report's own reference).
/// Returns `{ file_name, text, method, rung, loss, rows, …, warnings }` (see
/// [`crate::firmware::ExportOutput`]).
#[wasm_bindgen]
pub fn export_firmware(
    report_json: &str,
    firmware: &str,
    compass: Option<usize>,
    log_bytes: Option<Vec<u8>>,
    log_name: Option<String>,
    request: JsValue,
) -> Result<JsValue, JsValue> {
    let name = log_name.unwrap_or_default();
    let log_file = log_bytes.as_deref().map(|b| (b, name.as_str()));
    export_with(report_json, firmware, compass, log_file, request)
}

/// [`export_firmware`] fitted and scored on a log already in wasm memory.
#[wasm_bindgen]
pub fn export_firmware_file(
    report_json: &str,
    firmware: &str,
    compass: Option<usize>,
    file: &FileBytes,
    request: JsValue,
) -> Result<JsValue, JsValue> {
    export_with(
        report_json,
        firmware,
        compass,
        Some((&file.bytes, &file.name)),
        request,
    )
}

/// What the page may add to an export's request: which compasses of a report with several go
/// into the file (`compasses`: ArduPilot 1–3 / PX4 slot 0–3, or `mag_instances`: `MAG:1`; both
/// absent: every compass) and `force` (write `do_not_load` compasses too, after the page's
/// second confirmation).
#[derive(Deserialize, Default)]
#[serde(default)]
struct ExportRequest {
    #[serde(flatten)]
    fit: FitRequest,
    compasses: Vec<usize>,
    mag_instances: Vec<String>,
    force: bool,
}

fn export_with(
    report_json: &str,
    firmware: &str,
    compass: Option<usize>,
    log_file: Option<(&[u8], &str)>,
    request: JsValue,
) -> Result<JsValue, JsValue> {
    let request: ExportRequest = from_js(request, "export")?;
    let firmware = crate::firmware::firmware_from_name(firmware).map_err(|e| js_error(&e))?;
    let choice = crate::firmware::compasses::Choice {
        compasses: compass.into_iter().chain(request.compasses).collect(),
        mag_instances: request.mag_instances,
        force: request.force,
    };
    let parsed = crate::firmware::compasses::export_bytes(
        report_json,
        firmware,
        &choice,
        log_file,
        &request.fit.read,
        &request.fit.reference,
    )
    .map_err(|e| js_error(&e))?;
    to_js(&ExportResult {
        output: &parsed.value,
        warnings: &parsed.warnings,
    })
}

/// What `inspect` returns: the inspection and the warnings collected while making it.
#[derive(Serialize)]
struct InspectResult<'a> {
    inspection: &'a crate::log::Inspection,
    warnings: &'a [crate::Warning],
}

/// Describes a file: `{ inspection, warnings }`. `read` is a `ReadOptions` (`{}` to guess all).
#[wasm_bindgen]
pub fn inspect(bytes: &[u8], file_name: &str, read: JsValue) -> Result<JsValue, JsValue> {
    let read: ReadOptions = from_js(read, "read")?;
    let parsed = pipeline::inspect(bytes, file_name, &read).map_err(|e| js_error(&e))?;
    to_js(&InspectResult {
        inspection: &parsed.value,
        warnings: &parsed.warnings,
    })
}

/// [`inspect`] on a file already in wasm memory.
#[wasm_bindgen]
pub fn inspect_file(file: &FileBytes, read: JsValue) -> Result<JsValue, JsValue> {
    inspect(&file.bytes, &file.name, read)
}

/// The whole log decimated for the time plot, ignoring any window: `{ preview, warnings }` with
/// `preview = { samples, decimated, time_s, mag_body_nt, intensity_nt, roll_deg, pitch_deg,
/// yaw_deg }`. `buckets` min/max pairs (default 1000).
#[wasm_bindgen]
pub fn preview(
    bytes: &[u8],
    file_name: &str,
    read: JsValue,
    buckets: Option<usize>,
) -> Result<JsValue, JsValue> {
    let read: ReadOptions = from_js(read, "read")?;
    let parsed = pipeline::preview(bytes, file_name, &read, buckets.unwrap_or(1000))
        .map_err(|e| js_error(&e))?;
    to_js(&PreviewResult {
        preview: &parsed.value,
        warnings: &parsed.warnings,
    })
}

/// [`preview`] on a file already in wasm memory.
#[wasm_bindgen]
pub fn preview_file(
    file: &FileBytes,
    read: JsValue,
    buckets: Option<usize>,
) -> Result<JsValue, JsValue> {
    preview(&file.bytes, &file.name, read, buckets)
}

#[derive(Serialize)]
struct PreviewResult<'a> {
    preview: &'a pipeline::Preview,
    warnings: &'a [crate::Warning],
}

/// Times the fit alone on `samples` simulated samples, best of `repeats`:
/// `{ samples, repeats, best_ms, samples_per_s }`, timed with `performance.now()`.
/// Times the estimator (auto, lag search, robust weights) on a simulated flight.
#[cfg(feature = "bench")]
#[wasm_bindgen]
pub fn bench_estimate(samples: usize, repeats: usize) -> Result<JsValue, JsValue> {
    let output =
        crate::bench::bench_estimate(samples, repeats, &now_ms).map_err(|e| js_error(&e))?;
    to_js(&output)
}

#[cfg(feature = "bench")]
#[wasm_bindgen]
pub fn bench_fit(samples: usize, repeats: usize) -> Result<JsValue, JsValue> {
    let output = crate::bench::bench_fit(samples, repeats, &now_ms).map_err(|e| js_error(&e))?;
    to_js(&output)
}

/// Times the delimited-text reader on a generated CSV of `rows` rows (7 columns, about 76 bytes
/// a row), parsed from memory into a log, best of `repeats`:
/// `{ rows, bytes, repeats, best_ms, mb_per_s, samples }`.
#[cfg(feature = "bench")]
#[wasm_bindgen]
pub fn bench_read_csv(rows: usize, repeats: usize) -> Result<JsValue, JsValue> {
    let output = crate::log::delimited::bench::bench_read(rows, repeats, &now_ms)
        .map_err(|e| js_error(&e))?;
    to_js(&output)
}

/// The DataFlash reader's throughput (`crate::log::dataflash::bench`): a generated ArduPilot log
/// of `seconds` of flight with a real flight's message mix, read from memory into a log, best of
/// `repeats`: `{ rows (the messages), bytes, repeats, best_ms, mb_per_s, samples }`.
#[cfg(feature = "bench")]
#[wasm_bindgen]
pub fn bench_read_dataflash(seconds: f64, repeats: usize) -> Result<JsValue, JsValue> {
    let output = crate::log::dataflash::bench::bench_read(seconds, repeats, &now_ms)
        .map_err(|e| js_error(&e))?;
    to_js(&output)
}

/// `performance.now()` where the host has it (browsers, workers, Node), else `Date.now()`.
#[cfg(feature = "bench")]
fn now_ms() -> f64 {
    let global = js_sys::global();
    js_sys::Reflect::get(&global, &JsValue::from_str("performance"))
        .ok()
        .filter(|p| p.is_object())
        .and_then(|performance| {
            let now = js_sys::Reflect::get(&performance, &JsValue::from_str("now")).ok()?;
            let now: js_sys::Function = now.dyn_into().ok()?;
            now.call0(&performance).ok()?.as_f64()
        })
        .unwrap_or_else(js_sys::Date::now)
}

/// Evaluates IGRF-14 at one place and time. `request` is `{ lat_deg, lon_deg, height_m, time }`.
#[wasm_bindgen]
pub fn igrf(request: JsValue) -> Result<JsValue, JsValue> {
    let request: IgrfRequest = serde_wasm_bindgen::from_value(request).map_err(|e| {
        js_error(&Error::new(
            ErrorKind::InvalidInput,
            format!("the IGRF options are not valid: {e}"),
        ))
    })?;
    let output = pipeline::igrf(&request).map_err(|e| js_error(&e))?;
    to_js(&output)
}

/// Reads a latitude and longitude (and perhaps a height) pasted in any common form: decimal,
/// degrees-minutes-seconds, with N/S/E/W (`coordinates::parse_coordinates`). Returns
/// `{ lat_deg, lon_deg, height_m }`, `height_m` null when the text gave none.
#[wasm_bindgen]
pub fn parse_coordinates(text: &str) -> Result<JsValue, JsValue> {
    let coordinates = crate::coordinates::parse_coordinates(text).map_err(|e| js_error(&e))?;
    to_js(&coordinates)
}

/// The sanity verdict on a measured field (`crate::sanity::judge`), for the page's sanity line
/// before a fit. `request` is `{ measured: { intensity_nt, inclination_deg }, expected: … | null }`.
#[wasm_bindgen]
pub fn sanity(request: JsValue) -> Result<JsValue, JsValue> {
    #[derive(serde::Deserialize, Default)]
    struct SanityRequest {
        measured: crate::sanity::Measured,
        #[serde(default)]
        expected: Option<crate::sanity::Measured>,
    }
    let request: SanityRequest = from_js(request, "sanity")?;
    to_js(&crate::sanity::judge(request.measured, request.expected))
}
