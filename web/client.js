// The page's side of the compute worker: requests with promises, progress, cancel and recovery.
//
// One worker runs at a time and owns the wasm instance. `cancel()` terminates it (a synchronous
// wasm call cannot be interrupted any other way) and starts a fresh one; so does a fatal error
// (a trap inside wasm) or a worker that dies. Requests in flight when that happens are rejected
// with an error whose `kind` is `cancelled` or `crash`.

/** Where the worker script and the wasm come from: served files, or the single-file build. */
function locateAssets() {
  const inlineWorker = document.getElementById('magcomp-worker');
  const inlineWasm = document.getElementById('magcomp-wasm');
  if (inlineWorker && inlineWasm) {
    // The single-file build: a module worker from a `data:` URL (Chromium refuses `blob:` module
    // workers from file://), and the wasm bytes decoded from base64 by fetching a `data:` URL,
    // which happens off the main thread.
    const workerUrl = `data:text/javascript;base64,${inlineWorker.textContent.trim()}`;
    let wasm = null;
    return {
      workerUrl,
      async wasmBytes() {
        if (!wasm) {
          const response = await fetch(`data:application/wasm;base64,${inlineWasm.textContent.trim()}`);
          wasm = await response.arrayBuffer();
        }
        return wasm;
      },
    };
  }
  return { workerUrl: new URL('./worker.js', import.meta.url), async wasmBytes() { return null; } };
}

/**
 * A WebAssembly memory grows and never shrinks: after a large log the worker keeps the memory its
 * largest request needed (about four times the file for a fit) although it has freed the bytes
 * inside. A worker whose memory is larger than this is replaced by a fresh one once it has been
 * idle for `RECYCLE_IDLE_MS`, which gives that memory back; the worker keeps no state between
 * requests (see worker.js), so the next request only waits for the fresh one to start.
 */
const RECYCLE_BYTES = 256 * 1024 * 1024;
const RECYCLE_IDLE_MS = 2000;

export class ComputeError extends Error {
  constructor(message, kind) {
    super(message);
    this.name = 'ComputeError';
    this.kind = kind;
  }
}

export class ComputeClient {
  constructor({ onProgress = () => {}, onRestart = () => {} } = {}) {
    this.assets = locateAssets();
    this.onProgress = onProgress;
    this.onRestart = onRestart;
    this.nextId = 1;
    this.pending = new Map();
    this.generation = 0;
    this.start();
  }

  /** Spawns a worker and sends it the init request; other requests queue behind it. */
  start() {
    this.generation += 1;
    const generation = this.generation;
    // A fresh worker holds no log's bytes.
    delete document.body.dataset.heldLog;
    const worker = new Worker(this.assets.workerUrl, { type: 'module', name: 'magcomp-compute' });
    this.worker = worker;
    worker.onmessage = (event) => this.receive(event.data);
    worker.onerror = (event) => {
      event.preventDefault();
      if (generation === this.generation) {
        this.restart('crash', `The compute worker stopped (${event.message || 'no message'}). It has been restarted; try again.`);
      }
    };
    worker.onmessageerror = () => {
      if (generation === this.generation) this.restart('crash', 'A message from the compute worker could not be read. The worker has been restarted; try again.');
    };
    this.ready = this.assets.wasmBytes().then((wasm) => this.send('init', { wasm }, { initialising: true }));
    // A failed start is reported by the first request that waits on it.
    this.ready.catch(() => {});
    // The warm-up runs behind the page's back; its failure changes nothing for the user.
    this.ready.then(() => this.send('warmup', {}, { initialising: true, quiet: true })).catch(() => {});
  }

  /** Replaces the worker by a fresh one when it is still idle `RECYCLE_IDLE_MS` from now. */
  scheduleRecycle() {
    clearTimeout(this.recycleTimer);
    const generation = this.generation;
    this.recycleTimer = setTimeout(() => {
      // Work in flight reschedules this when its result arrives.
      if (generation !== this.generation || this.pending.size > 0) return;
      this.worker.terminate();
      this.start();
    }, RECYCLE_IDLE_MS);
  }

  /** Rejects everything in flight with `kind`, then starts a fresh worker. */
  restart(kind, message) {
    const pending = [...this.pending.values()];
    this.pending.clear();
    this.worker.terminate();
    for (const request of pending) request.reject(new ComputeError(message, kind));
    this.start();
    this.onRestart(kind);
  }

  /** Stops whatever the worker is doing. Resolves once a fresh worker is being started. */
  cancel() {
    if (this.pending.size === 0) return false;
    this.restart('cancelled', 'Cancelled.');
    return true;
  }

  get busy() {
    for (const request of this.pending.values()) if (!request.initialising) return true;
    return false;
  }

  send(op, args = {}, { initialising = false, quiet = false } = {}) {
    const id = this.nextId;
    this.nextId += 1;
    return new Promise((resolve, reject) => {
      const logs = [args.log, ...(args.logs || [])].filter((log) => log && log.blob);
      this.pending.set(id, { resolve, reject, op, initialising, quiet, logs });
      this.worker.postMessage({ id, op, ...args });
    });
  }

  /**
   * Sends a request once the worker is initialised. `quiet` marks background work whose progress
   * should not replace what the page is showing.
   */
  async call(op, args = {}, { quiet = false } = {}) {
    await this.ready;
    return this.send(op, args, { quiet });
  }

  /**
   * Reads the bytes `offset..end` of a log of `request` for the worker and transfers them to it
   * (see `readSlice` in worker.js), or sends the error the read ended with.
   */
  read(request, { read, key, offset, end }) {
    const worker = this.worker;
    const log = request.logs.find((l) => l.key === key);
    const answer = log
      ? log.blob.slice(offset, end).arrayBuffer()
      : Promise.reject(new Error(`internal error: the worker asked for log ${key}, which its request did not send`));
    answer.then(
      (buffer) => worker.postMessage({ type: 'chunk', read, buffer }, [buffer]),
      (error) => worker.postMessage({ type: 'chunk', read, error: { name: error.name, message: error.message } }),
    );
  }

  receive(message) {
    if (message.type === 'held') {
      // For the end-to-end tests: they wait for the worker to let go of a log's bytes.
      if (message.key) document.body.dataset.heldLog = message.key;
      else delete document.body.dataset.heldLog;
      return;
    }
    const request = this.pending.get(message.id);
    if (!request) return;
    if (message.type === 'read') {
      this.read(request, message);
      return;
    }
    if (message.type === 'progress') {
      this.onProgress({ op: request.op, quiet: request.quiet, stage: message.stage, message: message.message, fraction: message.fraction });
      return;
    }
    this.pending.delete(message.id);
    if (message.timeline) {
      // The worker's timeline of the request, for `npm run perf` (scripts/perf.mjs) to read.
      const received = performance.timeOrigin + performance.now();
      dispatchEvent(new CustomEvent('magcomp:timeline', { detail: { op: request.op, timeline: [...message.timeline, ['page received', received]], memoryBytes: message.memory_bytes } }));
    }
    if (message.memory_bytes > RECYCLE_BYTES) this.scheduleRecycle();
    if (message.type === 'result') {
      request.resolve(message.value);
    } else {
      const error = new ComputeError(message.message, message.kind);
      request.reject(error);
      if (message.fatal) this.restart('crash', `${message.message} The compute worker was restarted.`);
    }
  }
}
