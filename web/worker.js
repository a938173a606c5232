// The compute worker: it owns the one wasm instance and runs every crate call off the main thread.
//
// Protocol (see client.js for the other side). The page sends `{ id, op, ...args }`; the worker
// answers with any number of `{ id, type: 'progress', stage, message }` followed by exactly one
// `{ id, type: 'result', value }` or `{ id, type: 'error', message, kind, fatal }`. `fatal` means
// the wasm instance may be damaged (a Rust panic or an out-of-memory trap): the page then throws
// this worker away and starts a fresh one.
//
// Logs travel as `{ key, blob, name }`. A Blob or File is passed by reference, so sending it with
// every request is cheap; the worker reads its bytes once and keeps them under `key` until a
// different log arrives in the same slot. The open log is slot `main`; when several logs are
// fitted together, the others are `main:1`, `main:2`, … (dropped when a new `main` arrives).

import init, * as wasm from './pkg/magcomp.js';

let ready = null;
let instance = null;

/** The size of the wasm instance's memory, bytes (it grows and never shrinks). */
function wasmMemoryBytes() {
  return instance && instance.memory ? instance.memory.buffer.byteLength : null;
}
const slots = new Map();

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

async function bytesOf(id, slot, log) {
  if (!log || !log.blob) throw Object.assign(new Error('No log is open yet: open a file or try the simulated flight first.'), { kind: 'invalid_input' });
  const cached = slots.get(slot);
  if (cached && cached.key === log.key) return cached.bytes;
  if (slot === 'main') {
    for (const name of [...slots.keys()]) if (name.startsWith('main:')) slots.delete(name);
  }
  progress(id, 'reading', `Reading ${log.name} (${formatSize(log.blob.size)})`);
  mark(id, 'read file');
  const bytes = new Uint8Array(await log.blob.arrayBuffer());
  mark(id, 'file read');
  slots.set(slot, { key: log.key, bytes });
  return bytes;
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
      // Served pages let the glue fetch `magcomp_bg.wasm` next to itself; the single-file build
      // hands over the bytes it decoded from the page.
      ready = wasmBytes ? init({ module_or_path: wasmBytes }) : init();
    }
    instance = await ready;
    return { version: typeof wasm.version === 'function' ? wasm.version() : null };
  },

  // Chromium first runs wasm with a baseline compiler and optimises functions once they have run
  // for a while; a long loop that starts unoptimised stays so for that call. A small fit right
  // after start-up gets the hot functions optimised before the user's log arrives (measured: a
  // 1e6-sample fit in 1.5 s instead of 2.4 s).
  async warmup() {
    const simulation = wasm.simulate({ samples: 20000, seed: 1 });
    const bytes = new TextEncoder().encode(simulation.csv);
    wasm.fit(bytes, 'warm-up.csv', { plot_buckets: 64 });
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
    const bytes = await bytesOf(id, 'main', log);
    progress(id, 'parsing', `Reading the columns of ${log.name}`);
    return wasm.inspect(bytes, log.name, read || {});
  },

  async fit(id, { log, request }) {
    const bytes = await bytesOf(id, 'main', log);
    // The crate calls back between stages; each message reaches the page while the fit goes on.
    return shareFirstSeries(wasm.fit(bytes, log.name, request || {}, (stage, fraction) => {
      progress(id, stage, FIT_STAGES[stage] || stage, fraction);
    }));
  },

  // Several logs of one vehicle, one shared model (each with its own reference and lag).
  async fit_many(id, { logs, request }) {
    const files = [];
    for (let i = 0; i < logs.length; i += 1) {
      files.push({ name: logs[i].name, bytes: await bytesOf(id, i ? `main:${i}` : 'main', logs[i]) });
    }
    for (const name of [...slots.keys()]) {
      if (name.startsWith('main:') && Number(name.slice(5)) >= logs.length) slots.delete(name);
    }
    return shareFirstSeries(wasm.fit_many(files, request || {}, (stage, fraction) => {
      progress(id, stage, FIT_STAGES[stage] || stage, fraction);
    }));
  },

  async preview(id, { log, read, buckets }) {
    const bytes = await bytesOf(id, 'main', log);
    progress(id, 'preview', `Drawing ${log.name}`);
    return wasm.preview(bytes, log.name, read || {}, buckets || 1000);
  },


  async apply(id, { log, slot, model, request }) {
    const bytes = await bytesOf(id, slot || 'other', log);
    progress(id, 'applying', `Applying the model to ${log.name}`);
    const outcome = wasm.apply(bytes, log.name, model, request || {});
    outcome.blob = new Blob([outcome.csv], { type: 'text/csv' });
    delete outcome.csv;
    return outcome;
  },

  // The fitted model as firmware parameters. With the open log the firmware form is fitted and
  // scored on it (the crate reads the log again with the fit's read options): a few seconds on a
  // long flight, so it runs here like the fit.
  async export(id, { log, report, firmware, compass, request }) {
    const bytes = log ? await bytesOf(id, 'main', log) : undefined;
    progress(id, 'exporting', log ? `Fitting the ${firmware === 'px4' ? 'PX4' : 'ArduPilot'} form on ${log.name}` : 'Writing the parameters');
    const output = wasm.export_firmware(report, firmware, compass === null || compass === undefined ? undefined : compass, bytes, log ? log.name : undefined, request || {});
    output.blob = new Blob([output.text], { type: 'text/plain' });
    return output;
  },

  async igrf(id, { request }) {
    return wasm.igrf(request || {});
  },
};

self.onmessage = async (event) => {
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
    post({ id, type: 'result', value, timeline: timelines.get(id), memory_bytes: wasmMemoryBytes() });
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
    });
  } finally {
    timelines.delete(id);
  }
};
