// The compute worker: it owns the one wasm instance and runs every crate call off the main thread.
//
// Protocol (see client.js for the other side). The page sends `{ id, op, ...args }`; the worker
// answers with any number of `{ id, type: 'progress', stage, message }` followed by exactly one
// `{ id, type: 'result', value }` or `{ id, type: 'error', message, kind, fatal }`. `fatal` means
// the wasm instance may be damaged (a Rust panic or an out-of-memory trap): the page then throws
// this worker away and starts a fresh one. Both also carry `timeline` (the request's stages, for
// scripts/perf.mjs) and `memory_bytes` (the size of the wasm memory, which the page uses to replace
// a worker that a large log has left holding much memory).
//
// Logs travel as `{ key, blob, name }`. A Blob or File is passed by reference, so sending it with
// every request is cheap. The worker keeps no copy of a file for long. The page reads the Blob
// for the worker: during a request the worker sends `{ id, type: 'read', read, key, offset, end }`
// and the page answers `{ type: 'chunk', read, buffer }`, the bytes `offset..end` of that log in
// an ArrayBuffer it transfers, or `{ type: 'chunk', read, error: { name, message } }` (see
// `readSlice`). A fit of delimited text reads the Blob (backed by the file on disk, or by the
// browser's blob store) chunk by chunk and parses each chunk as it lands, so the file is never
// whole in wasm memory (`fitAsItArrives`).
// Other requests read it straight into wasm memory, hold those bytes while requests about the
// same log follow one another, and free them 1.5 s after the last (see `withFile`), so a request
// minutes later reads the file again (about 0.1–0.3 s per 100 MB here) instead of the worker
// holding a copy of every file it has seen.

import init, * as wasm from './pkg/magcomp.js';
import { HELPER_MIN_BYTES, ParseHelper, Pieces, TRANSFER, helperOperations, warmUpCsv } from './parse-helper.js';

let ready = null;
let instance = null;
/** The compiled module, which a parse helper (parse-helper.js) instantiates without compiling. */
let wasmModule = null;

/** The size of the wasm instance's memory, bytes (it grows and never shrinks). */
function wasmMemoryBytes() {
  return instance && instance.memory ? instance.memory.buffer.byteLength : null;
}

// Each request's timeline: `[stage, ms]` pairs on the shared clock (`performance.timeOrigin +
// performance.now()`, so that the page can put them beside its own), sent with the result for
// `npm run perf` to show where the time goes.
const timelines = new Map();
function mark(id, stage) {
  const timeline = timelines.get(id);
  if (timeline) timeline.push([stage, performance.timeOrigin + performance.now()]);
}

function post(message, transfer) {
  self.postMessage(message, transfer || []);
}

function progress(id, stage, message, fraction = null) {
  mark(id, stage);
  post({ id, type: 'progress', stage, message, fraction });
}

/** What each stage of a fit is doing, for the progress line. */
const FIT_STAGES = {
  reading: 'Reading and aligning the samples',
  reference: 'Computing the reference field',
  fitting: 'Fitting the candidate models, the baseline and the plots',
  done: 'Sending the result to the page',
};

/**
 * What each stage of a survey fit is doing (web/fit-settings.js `SurveySettings`); the crate's
 * stages are `reading`, `vector_fit:STEM`, `tolles_lawson:NAME` and `done`
 * (crate/src/pipeline/survey.rs, "Progress").
 */
function surveyStage(stage) {
  const [kind, name] = stage.split(/:(.*)/s);
  if (kind === 'reading') return 'Reading the survey table';
  if (kind === 'vector_fit') return `Fitting the vector model of fluxgate ${name}`;
  if (kind === 'tolles_lawson') return `Calibrating ${name} by Tolles–Lawson`;
  return FIT_STAGES[stage] || stage;
}

/**
 * A file is read from its Blob in chunks, with `READS_IN_FLIGHT` reads under way at a time, each
 * chunk handed on in order: at most `READS_IN_FLIGHT × wasm.chunk_bytes()` lives in the JavaScript
 * heap (the crate's `log::delimited::CHUNK_BYTES`, 8 MB: one source for the reads and the parse).
 * The first chunks are small (`FIRST_CHUNK_BYTES`, then doubling), so that the parse starts a few
 * milliseconds after the file is chosen instead of after a whole 32 MB read; later ones are
 * large, so that few reads are needed. Measured on the 588 MB log under load (scripts/perf.mjs,
 * when the worker still read the Blob itself): 32 MB × 4 at 1.2–1.3 s, one read of the whole file
 * 1.5–3.0 s, one 32 MB chunk after another 1.7–2.9 s. On the 139 MB log a first chunk of 32 MB
 * landed 185 ms after the file was chosen, one of 2 MB after 28 ms: the parse's head start. Since
 * the parse helper (parse-helper.js) takes every other chunk, chunks are 8 MB rather than 32: the
 * last piece the fitting worker waits for is then short (with 32 MB it waited up to 260 ms).
 */
const FIRST_CHUNK_BYTES = 2 * 1024 * 1024;
const READS_IN_FLIGHT = 4;

/** Reads asked of the page and not answered yet, by number: `{ resolve, reject }`. */
const pageReads = new Map();
let lastRead = 0;

/**
 * The bytes `offset..end` of a log's Blob, read by the page (client.js) and transferred here. A
 * Blob read delivers its bytes on the thread that asked for them: read here, they would wait
 * whenever this thread is busy parsing the chunk before, so the reads and the parse would take
 * turns on one core; read by the page's idle main thread, they land while the parse goes on.
 * Measured with `npm run perf`, three alternating runs each: the 588 MB log from choosing it to
 * the first plot in 2.86–2.93 s against 3.19–3.30 s read here; the 139 MB log in a median of
 * 1.03 s against 1.09 s over twelve runs each, the machine's load varying.
 */
function readSlice(id, log, offset, end) {
  lastRead += 1;
  const read = lastRead;
  return new Promise((resolve, reject) => {
    pageReads.set(read, { resolve, reject });
    post({ id, type: 'read', read, key: log.key, offset, end });
  });
}

/** Resolves in a task of its own, after the messages that are already waiting. */
const taskChannel = new MessageChannel();
const taskQueue = [];
taskChannel.port1.onmessage = () => taskQueue.shift()();
function nextTask() {
  return new Promise((resolve) => {
    taskQueue.push(resolve);
    taskChannel.port2.postMessage(null);
  });
}

/** The page's answer to a `read`: the bytes, or the error the read ended with. */
function answerRead({ read, buffer, error }) {
  const pending = pageReads.get(read);
  if (!pending) return;
  pageReads.delete(read);
  if (buffer) pending.resolve(buffer);
  else pending.reject(Object.assign(new Error(error.message), { name: error.name }));
}

/**
 * Reads a log's Blob in order, chunk by chunk (see `wasm.chunk_bytes()`), handing each chunk as it lands
 * to `onChunk(chunk, offset)`, a `Uint8Array` of the JavaScript heap; `onChunk` returns false to
 * stop reading. `onStart()` runs once the first reads are under way.
 */
async function readChunks(id, log, onChunk, onStart = () => {}) {
  if (!log || !log.blob) throw Object.assign(new Error('No log is open yet: open a file or try the simulated flight first.'), { kind: 'invalid_input' });
  const size = log.blob.size;
  progress(id, 'reading', `Reading ${log.name} (${formatSize(size)})`);
  mark(id, 'read file');
  const reads = [];
  let next = 0;
  const largest = wasm.chunk_bytes();
  let chunkBytes = FIRST_CHUNK_BYTES;
  const launch = () => {
    const offset = next;
    next = Math.min(size, next + chunkBytes);
    chunkBytes = Math.min(largest, chunkBytes * 2);
    const buffer = readSlice(id, log, offset, next);
    // Awaited below; a read left behind by an error must not be reported as unhandled.
    buffer.catch(() => {});
    reads.push({ offset, buffer });
  };
  while (next < size && reads.length < READS_IN_FLIGHT) launch();
  onStart();
  mark(id, 'allocated');
  try {
    while (reads.length) {
      const { offset, buffer } = reads.shift();
      const chunk = new Uint8Array(await buffer);
      if (next < size) launch();
      if (onChunk(chunk, offset) === false) return false;
      // The reads are usually ahead, so awaiting the next one would not let the messages that
      // arrived meanwhile (the parse helper's answers) in; a task boundary does.
      await nextTask();
    }
  } catch (error) {
    // Chromium refuses to read a File changed on disk after it was chosen (NotReadableError) or
    // removed since (NotFoundError).
    if (error && (error.name === 'NotReadableError' || error.name === 'NotFoundError')) {
      throw Object.assign(new Error(`${log.name} could not be read any more (${error.message}): it was probably moved or changed after it was opened. Open it again.`), { kind: 'invalid_input' });
    }
    throw error;
  }
  mark(id, 'file read');
  return true;
}

/**
 * Reads a log's Blob straight into a `FileBytes` buffer in wasm memory, so that the file never
 * lives whole in the JavaScript heap. The buffer only reserves its room: each chunk's pages are
 * touched when it lands (`grow_to`), so the first one is written without waiting for the whole
 * file's page faults. The caller frees the buffer when it is done with it.
 */
async function readIntoWasm(id, log) {
  let file = null;
  try {
    await readChunks(id, log, (chunk, offset) => {
      file.grow_to(offset + chunk.length);
      // A fresh view for each chunk: memory.buffer is replaced whenever the memory grows.
      new Uint8Array(instance.memory.buffer, file.ptr() + offset, chunk.length).set(chunk);
    }, () => {
      file = new wasm.FileBytes(log.blob.size, log.name);
    });
  } catch (error) {
    if (file) file.free();
    throw error;
  }
  return file;
}

/**
 * The parse helper ready for the next long file (parse-helper.js), started after the warm-up and
 * again after each fit that used one: a helper's memory grows with the chunks it parsed, so each
 * is stopped after its file, and starting one takes a few hundred milliseconds, which should not
 * fall inside a fit.
 */
let spareHelper = null;
/** After a fit, the next helper starts once the page has drawn the result. */
const SPARE_HELPER_DELAY_MS = 1500;

function takeHelper() {
  const helper = spareHelper && !spareHelper.dead ? spareHelper : null;
  spareHelper = null;
  return helper || (wasmModule ? new ParseHelper(self.location.href, wasmModule) : null);
}

function spareHelperSoon() {
  setTimeout(() => {
    if (!spareHelper && wasmModule) spareHelper = new ParseHelper(self.location.href, wasmModule);
  }, SPARE_HELPER_DELAY_MS);
}

/**
 * Fits delimited text while it is read: each chunk is pushed into a `LogStream` as it lands,
 * which parses every complete line of it, so the file is never whole in wasm memory and is parsed
 * while the rest is read. Returns null, having stopped reading at the chunk that told, when the
 * file is not delimited text or the early parse refused it (the caller then fits the file read
 * whole, which also reports any refusal in full).
 */
async function fitAsItArrives(id, log, request, describe, report) {
  const stream = new wasm.LogStream(log.blob.size, log.name, request);
  // A long file is parsed with a helper worker, on the other core (parse-helper.js).
  const helper = log.blob.size >= HELPER_MIN_BYTES ? takeHelper() : null;
  const pieces = new Pieces(stream, helper, {
    name: log.name,
    request,
    reread: (from, to) => readSlice(id, log, from, to),
  });
  let usable = true;
  try {
    await readChunks(id, log, (chunk, offset) => pieces.add(chunk, offset));
    usable = await pieces.finish();
  } catch (error) {
    stream.free();
    throw error;
  } finally {
    pieces.close();
    if (helper) spareHelperSoon();
  }
  if (!usable) {
    stream.free();
    return null;
  }
  mark(id, `parsed in ${pieces.chunks} chunks, ${pieces.byHelper} by the helper`);
  // `fit_stream` consumes the stream.
  return wasm.fit_stream(stream, report, Boolean(describe));
}

/**
 * The last log read, held while requests about it follow one another (opening a log sends a fit,
 * then, unless the fit described the file, an inspection, then perhaps a preview or an export):
 * `{ key, file, users, timer }`, with
 * `file` the promise of its `FileBytes`. It is freed `HOLD_MS` after its last request ended, or
 * when another log is read while it is not in use. Holding it costs no memory that the worker
 * would otherwise give back: wasm memory does not shrink, and the next request reuses the space.
 */
let held = null;
const HOLD_MS = 1500;

/** Holds `entry` (or nothing) and tells the page, which shows it as `body[data-held-log]`. */
function hold(entry) {
  held = entry;
  post({ type: 'held', key: entry ? entry.key : null });
}

function freeEntry(entry) {
  entry.file.then((file) => file.free(), () => {});
}

/** Frees the held log now, when no request is using it. */
function dropHeld() {
  if (held && held.users === 0) {
    clearTimeout(held.timer);
    freeEntry(held);
    hold(null);
  }
}

/** Runs `use(file)` on the log's bytes in wasm memory: those held, or read now. */
async function withFile(id, log, use) {
  if (!log || !log.blob) throw Object.assign(new Error('No log is open yet: open a file or try the simulated flight first.'), { kind: 'invalid_input' });
  let entry = held && held.key === log.key ? held : null;
  if (!entry) {
    dropHeld();
    entry = { key: log.key, file: readIntoWasm(id, log), users: 0, timer: null };
    if (!held) hold(entry);
  }
  clearTimeout(entry.timer);
  entry.users += 1;
  try {
    return use(await entry.file);
  } catch (error) {
    // A file that could not be read is not held (readIntoWasm has freed it).
    if (held === entry) entry.file.catch(() => { if (held === entry) hold(null); });
    throw error;
  } finally {
    entry.users -= 1;
    if (entry.users === 0) {
      if (held !== entry) {
        freeEntry(entry);
      } else {
        entry.timer = setTimeout(() => {
          if (held === entry && entry.users === 0) {
            hold(null);
            freeEntry(entry);
          }
        }, HOLD_MS);
      }
    }
  }
}

function formatSize(bytes) {
  if (bytes < 1024) return `${bytes} B`;
  if (bytes < 1024 * 1024) return `${(bytes / 1024).toFixed(1)} kB`;
  return `${(bytes / 1024 / 1024).toFixed(1)} MB`;
}

/**
 * `series` is the first input's series again; one object in both places is copied to the page
 * once (structured cloning keeps shared references), which halves what the page has to read.
 */
function shareFirstSeries(outcome) {
  if (outcome.series_by_input && outcome.series_by_input.length) outcome.series_by_input[0] = outcome.series;
  return outcome;
}

const operations = {
  async init(id, { wasm: wasmBytes }) {
    if (!ready) {
      // Served pages fetch `magcomp_bg.wasm` beside the glue; the single-file build hands over
      // the bytes it decoded from the page, and a parse helper the module its worker compiled.
      ready = (async () => {
        if (wasmBytes instanceof WebAssembly.Module) wasmModule = wasmBytes;
        else {
          let bytes = wasmBytes;
          if (!bytes) {
            const response = await fetch(new URL('./pkg/magcomp_bg.wasm', import.meta.url));
            if (!response.ok) throw new Error(`The compute engine (pkg/magcomp_bg.wasm) could not be loaded: HTTP ${response.status}.`);
            bytes = await response.arrayBuffer();
          }
          wasmModule = await WebAssembly.compile(bytes);
        }
        return init({ module_or_path: wasmModule });
      })();
    }
    instance = await ready;
    return { version: typeof wasm.version === 'function' ? wasm.version() : null };
  },

  // Chromium first runs wasm with a baseline compiler and optimises functions once they have run
  // for a while; a long loop that starts unoptimised stays so for that call. A small fit right
  // after start-up gets the hot functions optimised before the user's log arrives (measured: a
  // 1e6-sample fit in 1.5 s instead of 2.4 s).
  async warmup() {
    wasm.fit(warmUpCsv(), 'warm-up.csv', { plot_buckets: 64 });
    // The parse helper for long files starts now, while the page waits for a file.
    if (!spareHelper && wasmModule) spareHelper = new ParseHelper(self.location.href, wasmModule);
    if (spareHelper) await spareHelper.warm.catch(() => {});
    return null;
  },

  async simulate(id, { request }) {
    progress(id, 'simulating', 'Simulating a flight');
    const simulation = wasm.simulate(request || {});
    // The CSV goes back as a Blob so that the page can offer it for download and send it back for
    // fitting without copying the text through the main thread.
    const blob = new Blob([simulation.csv], { type: 'text/csv' });
    delete simulation.csv;
    simulation.blob = blob;
    return simulation;
  },

  async inspect(id, { log, read }) {
    return withFile(id, log, (file) => {
      progress(id, 'parsing', `Reading the columns of ${log.name}`);
      return wasm.inspect_file(file, read || {});
    });
  },

  // Delimited text is fitted while it is read (`fitAsItArrives`), unless its bytes are held
  // from a request just before; with `describe`, that fit also returns `described`: the
  // `inspect` result for the file, made from the rows the fit read, so that opening a log parses
  // it once (the page asks `inspect` itself when it is absent). Other files are read whole.
  // A survey fit (`request.survey`: Tolles–Lawson per scalar magnetometer) is the same call; the
  // crate reads the file whole for it, so it is never fitted as it arrives.
  async fit(id, { log, request, describe }) {
    // The crate calls back between stages; each message reaches the page while the fit goes on.
    const survey = Boolean(request && request.survey);
    const report = (stage, fraction) => progress(id, stage, survey ? surveyStage(stage) : FIT_STAGES[stage] || stage, fraction);
    if (!survey && !(held && held.key === log.key)) {
      dropHeld();
      const outcome = await fitAsItArrives(id, log, request || {}, describe, report);
      if (outcome) return shareFirstSeries(outcome);
    }
    return withFile(id, log, (file) => shareFirstSeries(wasm.fit_file(file, request || {}, report)));
  },

  // Several logs of one vehicle, one shared model (each with its own reference and lag).
  // The files are handed over to the crate, which frees them when the call returns.
  async fit_many(id, { logs, request }) {
    dropHeld();
    const files = [];
    try {
      for (const log of logs) files.push(await readIntoWasm(id, log));
    } catch (error) {
      for (const file of files) file.free();
      throw error;
    }
    return shareFirstSeries(wasm.fit_many_files(files, request || {}, (stage, fraction) => {
      progress(id, stage, FIT_STAGES[stage] || stage, fraction);
    }));
  },

  async preview(id, { log, read, buckets }) {
    return withFile(id, log, (file) => {
      progress(id, 'preview', `Drawing ${log.name}`);
      return wasm.preview_file(file, read || {}, buckets || 1000);
    });
  },

  // The compensated CSV (and, for a Geosoft XYZ input of a survey report, the `.xyz` in the
  // input's layout) arrive as bytes in wasm memory; the Blobs copy them out.
  async apply(id, { log, model, request }) {
    return withFile(id, log, (file) => {
      progress(id, 'applying', `Applying the model to ${log.name}`);
      const outcome = wasm.apply_file(file, model, request || {});
      const { csv, xyz } = outcome;
      try {
        outcome.blob = new Blob([new Uint8Array(instance.memory.buffer, csv.ptr(), csv.len)], { type: 'text/csv' });
        if (xyz) outcome.xyzBlob = new Blob([new Uint8Array(instance.memory.buffer, xyz.ptr(), xyz.len)], { type: 'text/plain' });
      } finally {
        csv.free();
        if (xyz) xyz.free();
      }
      delete outcome.csv;
      delete outcome.xyz;
      return outcome;
    });
  },

  // What the file offers a survey fit: its scalar magnetometers, fluxgates and line numbers.
  async survey_columns(id, { log, read }) {
    return withFile(id, log, (file) => {
      progress(id, 'parsing', `Looking for scalar magnetometers in ${log.name}`);
      return wasm.survey_columns_file(file, read || {});
    });
  },

  // The fitted model as firmware parameters. With the open log the firmware form is fitted and
  // scored on it (the crate reads the log again with the fit's read options): a few seconds on a
  // long flight, so it runs here like the fit.
  async export(id, { log, report, firmware, compass, request }) {
    const slot = compass === null || compass === undefined ? undefined : compass;
    const output = log
      ? await withFile(id, log, (file) => {
        progress(id, 'exporting', `Fitting the ${firmware === 'px4' ? 'PX4' : 'ArduPilot'} form on ${log.name}`);
        return wasm.export_firmware_file(report, firmware, slot, file, request || {});
      })
      : wasm.export_firmware(report, firmware, slot, undefined, undefined, request || {});
    output.blob = new Blob([output.text], { type: 'text/plain' });
    return output;
  },

  async igrf(id, { request }) {
    return wasm.igrf(request || {});
  },

  async coordinates(id, { text }) {
    return wasm.parse_coordinates(String(text || ''));
  },

  async sanity(id, { request }) {
    return wasm.sanity(request || {});
  },

  // What a fitting worker asks of this worker when it is its parse helper.
  ...helperOperations,
};

self.onmessage = async (event) => {
  if (event.data && event.data.type === 'chunk') {
    answerRead(event.data);
    return;
  }
  const { id, op, ...args } = event.data || {};
  const operation = operations[op];
  if (!operation) {
    post({ id, type: 'error', message: `The worker has no operation "${op}".`, kind: 'internal', fatal: false });
    return;
  }
  try {
    if (op !== 'init') {
      if (!ready) throw new Error('The compute worker was used before it was initialised.');
      await ready;
    }
    timelines.set(id, [['received', performance.timeOrigin + performance.now()]]);
    const value = await operation(id, args);
    mark(id, 'returned');
    post({ id, type: 'result', value, timeline: timelines.get(id), memory_bytes: wasmMemoryBytes() }, value && value[TRANSFER]);
  } catch (error) {
    // A Rust `Error` arrives as a plain JS Error carrying `kind`. A WebAssembly.RuntimeError is a
    // trap (panic, out of memory): the instance cannot be trusted after it.
    const fatal = error instanceof WebAssembly.RuntimeError || error instanceof RangeError;
    const text = String((error && error.message) || error);
    post({
      id,
      type: 'error',
      message: fatal
        ? `the compute engine stopped (${text}). That happens when a log does not fit in the browser's WebAssembly memory (4 GB, so roughly 1 GB of text), or on an internal error; for very large logs use the magcomp command line, or cut the file.`
        : text,
      kind: (error && error.kind) || (fatal ? 'crash' : 'internal'),
      fatal,
      memory_bytes: fatal ? null : wasmMemoryBytes(),
    });
  } finally {
    timelines.delete(id);
  }
};
