// The parse helper: a second compute worker that parses some chunks of a long delimited file
// while the fitting worker parses the others, so that the parse, the longest stage of a fit in
// the page, uses both cores of a small machine instead of one.
//
// The fitting worker (worker.js) starts the helper as a nested worker from its own script and
// hands it its compiled WebAssembly.Module (the compiled and optimised code is shared, so the
// helper starts warm). Then, per file:
// 1. the fitting worker pushes the first chunk into its `LogStream`, which guesses the layout
//    from it, and gives the helper exactly the bytes the layout was guessed from
//    (`LogStream.start_bytes`): the helper's `PieceParser` guesses the same layout;
// 2. each later chunk is cut into its head (up to its first line end: the end of the line the
//    chunk before cut), its whole lines, and its tail (the line it cuts). The whole lines are
//    parsed by the helper when it is idle, into bytes it transfers back, or else by the fitting
//    worker itself into a `LogPiece`;
// 3. `Pieces` puts them in file order: head pushed, piece appended, tail pushed, so the log and
//    its warnings are those of the file pushed in one go (crate/src/log/delimited/piece.rs).
// If the helper fails or dies, its chunks are read again from the file and parsed here; a
// file whose first chunk does not fix the layout is parsed here alone.
//
// Protocol with the helper: the worker's own (`{ id, op, ...args }` answered by one `result`
// or `error`), with the operations `parse_start` and `parse_piece` below.

import * as wasm from './pkg/magcomp.js';

/** Files smaller than this are parsed by the fitting worker alone (the helper's start costs). */
export const HELPER_MIN_BYTES = 8 * 1024 * 1024;

/**
 * The chunks the helper may have been given and not answered yet: two, so that it starts the
 * next as soon as it has finished one, while this worker is still busy with a chunk of its own.
 */
const HELPER_QUEUE = 2;

/** A result's property listing what to transfer rather than copy (see worker.js's `post`). */
export const TRANSFER = Symbol('transfer');

/** The text of the simulated flight both workers warm up on (see `warmup` in worker.js). */
export function warmUpCsv() {
  return new TextEncoder().encode(wasm.simulate({ samples: 20000, seed: 1 }).csv);
}

/** The helper's side: the operations the fitting worker asks of it. */
let parser = null;
export const helperOperations = {
  async parse_start(id, { name, request, start }) {
    if (parser) parser.free();
    parser = new wasm.PieceParser(name, request, new Uint8Array(start));
    return null;
  },

  // A freshly started helper runs its hot functions once, so that they are optimised before the
  // first file arrives (see `warmup` in worker.js).
  async parse_warmup() {
    const csv = warmUpCsv();
    const stream = new wasm.LogStream(csv.length, 'warm-up.csv', {});
    try {
      stream.push(csv.subarray(0, csv.length >> 2));
      const start = stream.start_bytes();
      const warm = new wasm.PieceParser('warm-up.csv', {}, csv.subarray(0, start));
      const cut = csv.lastIndexOf(10) + 1;
      for (let k = 0; k < 4; k += 1) warm.parse(csv.subarray(start, cut));
      warm.free();
    } finally {
      stream.free();
    }
    return null;
  },

  async parse_piece(id, { buffer, from, length }) {
    if (!parser) throw new Error('The parse helper was asked for a piece before it was started.');
    const bytes = parser.parse(new Uint8Array(buffer, from, length));
    return { bytes, [TRANSFER]: [bytes.buffer] };
  },
};

/** The fitting worker's side: a helper worker and its requests. */
export class ParseHelper {
  constructor(scriptUrl, module) {
    this.nextId = 1;
    this.pending = new Map();
    this.dead = false;
    this.worker = new Worker(scriptUrl, { type: 'module', name: 'magcomp-parse' });
    this.worker.onmessage = ({ data }) => {
      if (data.type !== 'result' && data.type !== 'error') return;
      const call = this.pending.get(data.id);
      if (!call) return;
      this.pending.delete(data.id);
      if (data.type === 'result') call.resolve(data.value);
      else call.reject(new Error(`the parse helper failed: ${data.message}`));
    };
    this.worker.onerror = (event) => {
      event.preventDefault();
      this.close(new Error(`the parse helper stopped (${event.message || 'no message'})`));
    };
    // The helper takes its messages in order and answers each once the ones before are done,
    // so nothing waits for an answer before sending the next request.
    this.call('init', { wasm: module }).catch(() => {});
    this.warm = this.call('parse_warmup', {});
    // A failure here fails the calls after it too; it must not be reported as unhandled.
    this.warm.catch(() => {});
  }

  call(op, args, transfer = []) {
    if (this.dead) return Promise.reject(new Error('the parse helper has stopped'));
    const id = this.nextId;
    this.nextId += 1;
    return new Promise((resolve, reject) => {
      this.pending.set(id, { resolve, reject });
      this.worker.postMessage({ id, op, ...args }, transfer);
    });
  }

  start(name, request, start) {
    return this.call('parse_start', { name, request, start: start.buffer }, [start.buffer]);
  }

  /** The whole lines `buffer[from .. from + length]` parsed into a piece's bytes. */
  async parse(buffer, from, length) {
    return (await this.call('parse_piece', { buffer, from, length }, [buffer])).bytes;
  }

  /** Stops the helper; calls still pending fail with `error`. */
  close(error = new Error('the parse helper was closed')) {
    if (this.dead) return;
    this.dead = true;
    this.worker.terminate();
    for (const call of this.pending.values()) call.reject(error);
    this.pending.clear();
  }
}

/**
 * The chunks of one file put in order into its `LogStream`, parsed here or by the helper (see the
 * head of this file). `add` takes each chunk as it is read, in order, and returns false once the
 * stream has refused the text (the caller then fits the file whole, which reports why);
 * `finish` waits for the pieces under way and returns the same. `reread(from, to)` reads bytes of
 * the file again, for a chunk the helper could not parse.
 */
export class Pieces {
  constructor(stream, helper, { name, request, reread }) {
    this.stream = stream;
    this.helper = helper;
    this.name = name;
    this.request = request;
    this.reread = reread;
    this.queue = [];
    this.usable = true;
    this.closed = false;
    this.failure = null;
    this.helperBusy = 0;
    this.chunks = 0;
    this.byHelper = 0;
  }

  add(chunk, offset) {
    if (!this.usable) return false;
    this.chunks += 1;
    if (this.stream.start_bytes() === undefined) {
      // Until the layout is known, the chunks are pushed whole (nothing can be queued yet).
      this.push(() => this.stream.push(chunk));
      const start = this.stream.start_bytes();
      if (this.helper && start !== undefined) {
        if (offset === 0 && start <= chunk.length) {
          // A failure shows in the pieces asked after it.
          this.helper.start(this.name, this.request, chunk.slice(0, start)).catch(() => {});
        } else {
          this.dropHelper();
        }
      }
      return this.usable;
    }
    const first = chunk.indexOf(10);
    if (first < 0 || (!this.helper && this.queue.length === 0)) {
      // No line end, or nothing to keep in order: pushed as it is.
      if (this.queue.length === 0) this.push(() => this.stream.push(chunk));
      else this.queue.push({ whole: chunk });
      return this.usable;
    }
    const last = chunk.lastIndexOf(10);
    const entry = { head: chunk.slice(0, first + 1), tail: chunk.slice(last + 1), piece: null, encoded: null };
    const from = first + 1;
    const length = last - first;
    if (this.helper && this.helperBusy < HELPER_QUEUE) {
      this.helperBusy += 1;
      this.byHelper += 1;
      const helper = this.helper;
      entry.waiting = helper.parse(chunk.buffer, chunk.byteOffset + from, length)
        .then((bytes) => {
          entry.encoded = bytes;
        }, () => {
          // The chunk went to the helper: it is read again from the file and parsed here (unless
          // the fit has ended already, which closed the helper).
          if (this.closed) return undefined;
          this.dropHelper();
          return this.reread(offset + from, offset + from + length).then((buffer) => {
            entry.piece = this.parse(new Uint8Array(buffer));
          });
        })
        .catch((error) => {
          this.failure = this.failure || error;
          this.usable = false;
        })
        .finally(() => {
          if (this.helper === helper) this.helperBusy -= 1;
          entry.waiting = null;
          this.drain();
        });
    } else {
      entry.piece = this.parse(chunk.subarray(from, from + length));
    }
    this.queue.push(entry);
    this.drain();
    return this.usable;
  }

  /** Waits for the pieces under way, puts the rest in order; whether the stream can be fitted. */
  async finish() {
    while (this.queue.some((e) => e.waiting)) {
      await Promise.all(this.queue.filter((e) => e.waiting).map((e) => e.waiting));
    }
    this.drain();
    if (this.failure) throw this.failure;
    return this.usable;
  }

  /** Stops the helper and frees the pieces not appended. */
  close() {
    this.closed = true;
    this.dropHelper();
    for (const entry of this.queue) if (entry.piece) entry.piece.free();
    this.queue = [];
  }

  dropHelper() {
    if (!this.helper) return;
    this.helper.close();
    this.helper = null;
    this.helperBusy = 0;
  }

  parse(lines) {
    try {
      return this.stream.parse_piece(lines);
    } catch (error) {
      this.usable = false;
      return null;
    }
  }

  /** Runs a call into the stream; a refusal makes the file unusable for this path. */
  push(call) {
    try {
      if (call() === false) this.usable = false;
    } catch (error) {
      this.usable = false;
    }
  }

  /** Puts every entry at the front of the queue whose piece has arrived into the stream. */
  drain() {
    while (this.usable && this.queue.length && !this.queue[0].waiting) {
      const entry = this.queue.shift();
      if (entry.whole) {
        this.push(() => this.stream.push(entry.whole));
        continue;
      }
      if (!entry.piece && !entry.encoded) {
        this.usable = false;
        break;
      }
      this.push(() => {
        this.stream.push(entry.head);
        if (entry.piece) this.stream.append_piece(entry.piece);
        else this.stream.append_encoded(entry.encoded);
        this.stream.push(entry.tail);
      });
    }
  }
}
