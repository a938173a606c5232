// The compute worker's `Pieces` (web/parse-helper.js) with a parse helper that dies mid-file, run
// in Node with the page's wasm build (web/pkg, made by `bash scripts/build-web.sh`):
// `node --test tests/node/` (scripts/test.sh runs it).
//
// The page cannot be made to kill its nested parse helper, so this test hands `Pieces` a stand-in
// helper that answers some slices and then fails every call, as a helper that died would. The
// slices it failed must be read again from the file and parsed by the worker, and the fit must
// equal the fit of the whole file.

import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import path from 'node:path';
import test from 'node:test';
import { fileURLToPath, pathToFileURL } from 'node:url';

const web = path.join(path.dirname(fileURLToPath(import.meta.url)), '..', '..', 'web');

/** A helper that answers its first `answers` slices, then fails every call, as a dead one would. */
function dyingHelper(glue, answers) {
  return {
    calls: 0,
    closed: false,
    parser: null,
    async start(fileName, fileRequest, start) {
      this.parser = new glue.PieceParser(fileName, fileRequest, start);
    },
    async parse(buffer, from, length) {
      this.calls += 1;
      const call = this.calls;
      // An answer arrives in a later task, as a worker's message does.
      await new Promise((resolve) => setTimeout(resolve, 0));
      if (this.closed || call > answers) throw new Error('the parse helper stopped (this test)');
      return this.parser.parse(new Uint8Array(buffer, from, length));
    },
    close() {
      this.closed = true;
      if (this.parser) this.parser.free();
      this.parser = null;
    },
  };
}

test('a parse helper that dies mid-file: its slices are read again, and the fit equals the whole file’s', async () => {
  const glue = await import(pathToFileURL(path.join(web, 'pkg', 'magcomp.js')).href);
  glue.initSync({ module: readFileSync(path.join(web, 'pkg', 'magcomp_bg.wasm')) });
  // The same module URL as parse-helper.js imports, so the same initialised instance.
  const { Pieces } = await import(pathToFileURL(path.join(web, 'parse-helper.js')).href);
  // About 3.5 MB of simulated log: a first slice of 1 MiB and a dozen more.
  const bytes = new TextEncoder().encode(glue.simulate({ seed: 14, samples: 30000 }).csv);
  const name = 'dying-helper.csv';
  const request = { plot_buckets: 64 };
  const whole = JSON.parse(glue.fit(bytes, name, request).report_json);

  for (const answers of [0, 1, 2]) {
    const label = `a helper that answers ${answers} slice(s)`;
    const helper = dyingHelper(glue, answers);
    const rereads = [];
    const stream = new glue.LogStream(bytes.length, name, request);
    const pieces = new Pieces(stream, helper, {
      name,
      request,
      reread: async (from, to) => {
        rereads.push([from, to]);
        return bytes.slice(from, to).buffer;
      },
    });
    // A first slice that fixes the layout, then slices of 256 kB cut mid-line, each its own
    // buffer (the helper is handed the whole buffer), a task boundary after each as in worker.js.
    const cuts = [0, 1 << 20];
    while (cuts.at(-1) < bytes.length) cuts.push(Math.min(bytes.length, cuts.at(-1) + (1 << 18) + 77));
    assert.ok(cuts.length > 6, `only ${cuts.length - 1} slices`);
    for (let k = 0; k + 1 < cuts.length; k += 1) {
      assert.ok(pieces.add(bytes.slice(cuts[k], cuts[k + 1]), cuts[k]), `${label}: slice ${k} was refused`);
      await new Promise((resolve) => setTimeout(resolve, 0));
    }
    assert.ok(await pieces.finish(), `${label}: the pieces could not be finished`);
    pieces.close();
    const streamed = JSON.parse(glue.fit_stream(stream, null, false).report_json);
    assert.ok(helper.closed, `${label}: the helper was not closed after it failed`);
    assert.ok(helper.calls > answers, `${label}: it was asked ${helper.calls} time(s)`);
    // The slice it failed, and the one it was asked for meanwhile, at most.
    assert.ok(rereads.length >= 1 && rereads.length <= 2, `${label}: ${rereads.length} slices read again`);
    assert.equal(pieces.byHelper, helper.calls, `${label}: slices given to the helper`);
    assert.ok(pieces.byHelper < pieces.chunks - 1, `${label}: ${pieces.byHelper} of ${pieces.chunks} slices given to the helper`);
    assert.deepEqual(streamed, whole, `${label}: the report differs from the whole file's`);
  }
});
