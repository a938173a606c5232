// Performance of the page, measured in Chromium on this machine (`npm run perf`, which builds the
// page first). Prints numbers beside the targets of issue 11; it is not part of the test suite's
// pass/fail.
//
// 1. A 1e6-sample CSV (simulated by the CLI, cached in the system's temporary folder) is opened in
//    the served page; the time from the file input's `change` event (the same File a drop
//    delivers) to the fitted result on screen (the first result plot, target 1.0 s) and to the last
//    plot, with where the time goes: the compute worker's own timeline of the fit (reading the
//    file, parsing, reference, fitting with series, handing the result to JavaScript, the
//    transfer to the page) and the page's drawing.
// 2. The longest main-thread task in that time, from a Long Tasks observer installed before the
//    page loads, against the target of 50 ms.
// 3. The memory: the worker's WebAssembly memory after the fit (it grows and never shrinks), and
//    the page's and the worker's JavaScript heaps (CDP `Runtime.getHeapUsage` on each target).
// 4. With --large: the same for a 4e6-sample CSV (about 588 MB), against the target of 3 s; one
//    run (it takes a while, and its file takes 588 MB of the temporary folder).
// 5. The fit alone as WebAssembly under Node (`bench_fit`), for 1e4, 1e5 and 1e6 samples.
//
// Options: --samples N (default 1000000), --runs N (default 3; the median is reported),
// --large (add the 4e6-sample case), --only-large (just that case), --no-bench (skip 5),
// --file PATH (any log the page opens, such as a .bin or .ulg, instead of the simulated CSV),
// --web DIR (measure another copy of web/, e.g. `git archive` of an older commit with this
// build's web/pkg copied in, to compare two versions under the same load).

import { chromium } from 'playwright-core';
import { execFileSync } from 'node:child_process';
import { closeSync, existsSync, mkdirSync, openSync, readdirSync, readFileSync, renameSync, statSync } from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath, pathToFileURL } from 'node:url';
import { serve } from './serve.mjs';

const root = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '..');
const args = process.argv.slice(2);
const option = (name, fallback) => {
  const i = args.indexOf(name);
  return i >= 0 ? Number(args[i + 1]) : fallback;
};
const flag = (name) => args.includes(name);
// Another copy of web/ (an older commit's, with a web/pkg built), to compare under the same load.
const web = args.includes('--web') ? path.resolve(args[args.indexOf('--web') + 1]) : path.join(root, 'web');
const samples = option('--samples', 1_000_000);
const runs = option('--runs', 3);
const LARGE_SAMPLES = 4_000_000;

const TARGETS = { fitMs: 1000, largeMs: 3000, taskMs: 50 };

function cli() {
  const targetDir = process.env.CARGO_TARGET_DIR ? path.resolve(process.env.CARGO_TARGET_DIR) : path.join(root, 'target');
  const binary = path.join(targetDir, 'release', 'magcomp');
  if (!existsSync(binary)) execFileSync('cargo', ['build', '--release', '--bin', 'magcomp'], { cwd: root, stdio: 'inherit' });
  return binary;
}

/** The simulated CSV of `n` samples (seed 3), written by the CLI once and kept in the temp folder. */
function simulated(n) {
  const dir = path.join(os.tmpdir(), 'magcomp-perf');
  mkdirSync(dir, { recursive: true });
  const file = path.join(dir, `sim-${n}.csv`);
  if (!existsSync(file)) {
    console.log(`[perf] simulating ${n} samples with the CLI into ${file}`);
    const out = openSync(`${file}.part`, 'w');
    execFileSync(cli(), ['simulate', '--samples', String(n), '--seed', '3'], { stdio: ['ignore', out, 'inherit'] });
    closeSync(out);
    renameSync(`${file}.part`, file);
  }
  return file;
}

const median = (values) => [...values].sort((a, b) => a - b)[Math.floor(values.length / 2)];
const mb = (bytes) => (bytes === null || bytes === undefined ? '?' : `${(bytes / 1024 / 1024).toFixed(0)} MB`);
const load = () => os.loadavg().map((l) => l.toFixed(1)).join(' ');

/**
 * The stages of one fit on the page's clock, from the `change` event: the worker's timeline
 * (`[stage, epoch ms]` pairs, see web/worker.js) and the page's marks, as `[label, ms]` spans.
 */
function breakdown(measured) {
  const fit = measured.timelines.find((t) => t.op === 'fit' || t.op === 'fit_many');
  if (!fit) return [];
  // The first mark of a stage, or its last: the worker's own `reading` (the file) comes before
  // the crate's, and the crate reports `fitting` several times.
  const at = (stage, last = false) => {
    const found = last ? fit.timeline.findLast(([s]) => s === stage) : fit.timeline.find(([s]) => s === stage);
    return found ? found[1] - measured.openedEpoch : null;
  };
  const points = [
    ['page: change event → request sent to the worker', 0],
    ['worker: request received', at('received')],
    ['worker: the first reads under way', at('allocated')],
    ['worker: file read (delimited text parsed as each read lands; other files copied into wasm)', at('file read')],
    ['worker: all read (the parse of the rest starts)', at('reading', true)],
    ['wasm: rest parsed, aligned, reference resolved', at('fitting')],
    ['wasm: fitted, scored, series built', at('done')],
    ['worker: result handed to JavaScript (report JSON, series)', at('returned')],
    ['page: result received (structured clone)', at('page received')],
    ['page: summary and parameters drawn', measured.resultShownMs],
    ['page: first result plot drawn', measured.firstPlotMs],
    ['page: all plots drawn', measured.allPlotsMs],
  ].filter(([, t]) => t !== null && Number.isFinite(t));
  const spans = [];
  for (let i = 1; i < points.length; i += 1) spans.push([points[i][0], points[i][1] - points[i - 1][1], points[i][1]]);
  return spans;
}

/** Opens `file` in a fresh page `count` times; returns the measurements of each run. */
async function pagePerf(browser, url, file, count) {
  const results = [];
  for (let run = 0; run < count; run += 1) {
    const context = await browser.newContext({ viewport: { width: 1280, height: 800 } });
    const page = await context.newPage();
    await page.addInitScript(() => {
      window.__perf = { longTasks: [], opened: null, openedEpoch: null, timelines: [] };
      new PerformanceObserver((list) => {
        for (const entry of list.getEntries()) window.__perf.longTasks.push({ start: entry.startTime, duration: entry.duration });
      }).observe({ type: 'longtask', buffered: true });
      // Long animation frames say what a long task was made of: scripts, style and layout.
      window.__perf.frames = [];
      new PerformanceObserver((list) => {
        for (const f of list.getEntries()) {
          window.__perf.frames.push({
            start: f.startTime,
            duration: f.duration,
            layout: f.styleAndLayoutStart ? f.startTime + f.duration - f.styleAndLayoutStart : 0,
            scripts: f.scripts.map((s) => `${s.invoker || s.name} ${s.duration.toFixed(0)} ms`),
          });
        }
      }).observe({ type: 'long-animation-frame', buffered: true });
      addEventListener('magcomp:timeline', (event) => window.__perf.timelines.push(event.detail));
      document.addEventListener('change', (event) => {
        if (event.target && event.target.dataset && event.target.dataset.testid === 'file-input') {
          window.__perf.opened = performance.now();
          window.__perf.openedEpoch = performance.timeOrigin + window.__perf.opened;
        }
      }, true);
    });
    await page.goto(url);
    await page.waitForSelector('body[data-ready="1"]', { timeout: 30_000 });
    // The warm-up fit (web/client.js) runs right after start-up; a user takes longer than that to
    // choose a file.
    await page.waitForFunction(() => window.__perf.timelines.some((t) => t.op === 'warmup'), null, { timeout: 60_000 });
    await page.setInputFiles('[data-testid=file-input]', file);
    await page.waitForFunction(() => Number(document.body.dataset.fitted || 0) > 0 || document.querySelector('[data-testid=status]').dataset.state === 'error', null, { timeout: 300_000 });
    if (process.env.PERF_TIMELINE) console.log(JSON.stringify(await page.evaluate(() => window.__perf.timelines.filter((t) => t.op === 'fit').map((t) => t.timeline.map(([s, at]) => [s, Math.round(at - window.__perf.openedEpoch)])))));
    const measured = await page.evaluate(() => {
      const perf = window.__perf;
      const first = Number(document.body.dataset.firstPlot);
      const done = Number(document.body.dataset.plotsDone || first);
      const during = perf.longTasks.filter((t) => t.start + t.duration >= perf.opened && t.start <= done);
      return {
        status: document.querySelector('[data-testid=status]').textContent,
        openedEpoch: perf.openedEpoch,
        firstPlotMs: first - perf.opened,
        resultShownMs: Number(document.body.dataset.resultShown) - perf.opened,
        allPlotsMs: done - perf.opened,
        longestTaskMs: during.reduce((m, t) => Math.max(m, t.duration), 0),
        longTasks: during.length,
        longTaskList: during.map((t) => [t.start - perf.opened, t.duration]),
        frames: perf.frames.filter((f) => f.start + f.duration >= perf.opened && f.start <= done && f.duration > 50)
          .map((f) => `${f.duration.toFixed(0)} ms frame at ${(f.start - perf.opened).toFixed(0)} (style and layout ${f.layout.toFixed(0)} ms; ${f.scripts.join(', ') || 'no script'})`),
        timelines: perf.timelines,
      };
    });
    const fit = measured.timelines.find((t) => t.op === 'fit' || t.op === 'fit_many');
    measured.wasmMemoryBytes = fit ? fit.memoryBytes : null;
    measured.heaps = await heaps(page);
    measured.renderer = rendererMemory();
    // A worker left with a large wasm memory is replaced once idle (web/client.js): the memory
    // of the tab after that, when it happens within 20 s.
    const recycled = await page.waitForFunction(() => window.__perf.timelines.filter((t) => t.op === 'warmup').length > 1, null, { timeout: 20_000 }).then(() => true, () => false);
    measured.afterRecycle = recycled ? rendererMemory().rss : null;
    // The longest task from choosing the file until then: also the description of the columns
    // after the fit, and the worker's replacement.
    measured.untilIdle = await page.evaluate(() => {
      const perf = window.__perf;
      const tasks = perf.longTasks.filter((t) => t.start + t.duration >= perf.opened);
      return { longestTaskMs: tasks.reduce((m, t) => Math.max(m, t.duration), 0), tasks: tasks.map((t) => `${t.duration.toFixed(0)} ms at ${(t.start - perf.opened).toFixed(0)}`) };
    });
    measured.drawing = await page.evaluate(() => performance.getEntriesByType('measure').filter((m) => m.name.startsWith('magcomp:') && m.startTime >= window.__perf.opened)
      .map((m) => [m.name.slice(8), m.startTime - window.__perf.opened, m.duration]));
    results.push(measured);
    if (measured.untilIdle.tasks.length > measured.longTaskList.length) console.log(`[perf] run ${run + 1}: tasks over 50 ms until idle: ${measured.untilIdle.tasks.join(', ')}`);
    if (measured.longTaskList.length) {
      console.log(`[perf] run ${run + 1}: tasks over 50 ms: ${measured.longTaskList.map(([start, duration]) => `${duration.toFixed(0)} ms at ${start.toFixed(0)}`).join(', ')}`);
      for (const frame of measured.frames) console.log(`    ${frame}`);
    }
    if (run === 0) {
      console.log(`[perf] ${path.basename(file)}: where the time goes (first run), ms from choosing the file:`);
      for (const [label, span, end] of breakdown(measured)) console.log(`  ${span.toFixed(0).padStart(6)}  (to ${end.toFixed(0).padStart(5)})  ${label}`);
      if (measured.drawing.length) console.log(`  the page's drawing (script only, without layout): ${measured.drawing.map(([name, start, duration]) => `${name} ${duration.toFixed(0)} ms at ${start.toFixed(0)}`).join(', ')}`);
    }
    console.log(`[perf] run ${run + 1}: summary ${measured.resultShownMs.toFixed(0)} ms, first plot ${measured.firstPlotMs.toFixed(0)} ms, all plots ${measured.allPlotsMs.toFixed(0)} ms, longest main-thread task ${measured.longestTaskMs.toFixed(0)} ms (${measured.longTasks} over 50 ms); wasm memory ${mb(measured.wasmMemoryBytes)}, tab (renderer process) ${mb(measured.renderer.rss)} after the fit, ${mb(measured.renderer.peak)} at its peak, ${measured.afterRecycle === null ? 'worker not replaced' : `${mb(measured.afterRecycle)} once the idle worker was replaced`}, page JS heap ${mb(measured.heaps.page)}; load ${load()}; status: ${measured.status.slice(0, 90)}`);
    await context.close();
  }
  return results;
}

/** The page's JavaScript heap in use (the worker's wasm memory is reported by the worker). */
async function heaps(page) {
  try {
    const session = await page.context().newCDPSession(page);
    const { usedSize, backingStorageSize } = await session.send('Runtime.getHeapUsage');
    await session.detach();
    return { page: usedSize + (backingStorageSize || 0) };
  } catch {
    return { page: null };
  }
}

/**
 * The memory of the tab: the resident and the peak resident size (Linux `VmRSS`, `VmHWM`) of the
 * largest Chromium renderer process started by this script (the page and its worker live in one).
 */
function rendererMemory() {
  const kb = (text, key) => {
    const match = text.match(new RegExp(`^${key}:\\s+(\\d+) kB`, 'm'));
    return match ? Number(match[1]) * 1024 : 0;
  };
  const parents = new Map();
  let pids = [];
  try {
    pids = readdirSync('/proc').filter((name) => /^\d+$/.test(name));
  } catch {
    return { rss: null, peak: null };
  }
  for (const pid of pids) {
    try {
      const stat = readFileSync(`/proc/${pid}/stat`, 'utf8');
      parents.set(pid, stat.slice(stat.lastIndexOf(')') + 2).split(' ')[1]);
    } catch {
      // The process ended meanwhile.
    }
  }
  const ours = (pid) => {
    for (let p = pid, hops = 0; p && p !== '0' && hops < 16; p = parents.get(p), hops += 1) if (p === String(process.pid)) return true;
    return false;
  };
  let best = { rss: null, peak: null };
  for (const pid of parents.keys()) {
    try {
      if (!ours(pid) || !readFileSync(`/proc/${pid}/cmdline`, 'utf8').includes('--type=renderer')) continue;
      const status = readFileSync(`/proc/${pid}/status`, 'utf8');
      const found = { rss: kb(status, 'VmRSS'), peak: kb(status, 'VmHWM') };
      if (best.peak === null || found.peak > best.peak) best = found;
    } catch {
      // The process ended meanwhile.
    }
  }
  return best;
}

async function wasmBench() {
  // The benchmarks are built only with the crate's `bench` feature, never into the page's web/pkg.
  const out = path.join(root, 'target', 'bench-wasm');
  execFileSync('wasm-pack', ['--quiet', 'build', '--target', 'web', '--release', '--no-typescript', '--no-pack', '--out-dir', out, '--out-name', 'magcomp', '--', '--no-default-features', '--features', 'bench'], { cwd: path.join(root, 'crate'), stdio: 'inherit' });
  const glue = await import(pathToFileURL(path.join(out, 'magcomp.js')).href);
  glue.initSync({ module: readFileSync(path.join(out, 'magcomp_bg.wasm')) });
  const rows = [];
  for (const n of [1e4, 1e5, 1e6]) rows.push(glue.bench_fit(n, n >= 1e6 ? 3 : 5));
  return rows;
}

const cases = [];
if (!flag('--only-large') && !args.includes('--file')) cases.push({ file: simulated(samples), samples, runs, targetMs: samples === 1_000_000 ? TARGETS.fitMs : null });
if (flag('--large') || flag('--only-large')) cases.push({ file: simulated(LARGE_SAMPLES), samples: LARGE_SAMPLES, runs: 1, targetMs: TARGETS.largeMs });
// Any log the page opens (a .bin, a .ulg, your own CSV), measured the same way, without a target.
if (args.includes('--file')) cases.push({ file: path.resolve(args[args.indexOf('--file') + 1]), samples: null, runs, targetMs: null });

const { server, url } = await serve({ root: web, port: 0 });
const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking', '--disable-component-update', '--disable-sync'],
});
const version = browser.version();
try {
  for (const c of cases) c.results = await pagePerf(browser, url, c.file, c.runs);
} finally {
  await browser.close();
  server.closeAllConnections();
  server.close();
}
const bench = flag('--no-bench') ? [] : await wasmBench();

const verdict = (value, target) => (target === null ? '' : `(target ≤ ${target} ms: ${value <= target ? 'met' : 'NOT met'})`);
console.log('');
console.log(`Chromium ${version} (headless) on ${os.cpus().length} cores, load average ${load()} (1, 5, 15 min):`);
for (const c of cases) {
  const size = statSync(c.file).size;
  const first = median(c.results.map((r) => r.firstPlotMs));
  const shown = median(c.results.map((r) => r.resultShownMs));
  const all = median(c.results.map((r) => r.allPlotsMs));
  const longest = Math.max(...c.results.map((r) => r.longestTaskMs));
  const memory = Math.max(...c.results.map((r) => r.wasmMemoryBytes || 0));
  const peak = Math.max(...c.results.map((r) => r.renderer.peak || 0));
  const spans = breakdown(c.results[0]);
  const core = spans.filter(([label]) => label.startsWith('wasm:')).reduce((s, [, span]) => s + span, 0);
  const what = c.samples === null ? `${path.basename(c.file)}, ${mb(size)}` : `${c.samples} samples, ${mb(size)} CSV`;
  console.log(`${what}, ${c.runs > 1 ? `median of ${c.runs} runs` : 'one run'}:`);
  if (Number.isFinite(shown)) console.log(`  choosing the file → summary and parameters:     ${shown.toFixed(0).padStart(5)} ms`);
  console.log(`  choosing the file → fitted result (first plot): ${first.toFixed(0).padStart(5)} ms  ${verdict(first, c.targetMs)}`);
  console.log(`  choosing the file → all plots drawn:            ${all.toFixed(0).padStart(5)} ms`);
  console.log(`  of which the rest of the parse + fit in wasm:   ${core.toFixed(0).padStart(5)} ms (${((100 * core) / c.results[0].firstPlotMs).toFixed(0)} %; delimited text is mostly parsed while it is read)`);
  console.log(`  longest main-thread task:                       ${longest.toFixed(0).padStart(5)} ms  ${verdict(longest, TARGETS.taskMs)} (worst of the runs)`);
  const idle = Math.max(...c.results.map((r) => r.untilIdle.longestTaskMs));
  console.log(`  … until the page is idle again:                 ${idle.toFixed(0).padStart(5)} ms  (the columns described, the worker replaced)`);
  console.log(`  worker's wasm memory after the fit:             ${mb(memory).padStart(8)} (${(memory / size).toFixed(2)} × the file)`);
  console.log(`  tab's peak resident memory (renderer process):  ${mb(peak).padStart(8)} (${(peak / size).toFixed(2)} × the file)`);
  const after = c.results.map((r) => r.afterRecycle).filter((v) => v !== null);
  if (after.length) console.log(`  tab's resident memory once the worker idled:    ${mb(Math.max(...after)).padStart(8)} (the worker replaced, its wasm memory given back)`);
}
if (bench.length) {
  console.log('WebAssembly under Node, the fit alone (bench_fit, best of repeats):');
  for (const row of bench) console.log(`  ${String(row.samples).padStart(8)} samples: ${row.best_ms.toFixed(1)} ms (${(row.samples_per_s / 1e6).toFixed(1)} M samples/s)`);
}
