// Performance of the page, measured in Chromium on this machine (`npm run perf`, which builds the
// page first). Prints numbers; it is not part of the test suite's pass/fail.
//
// 1. A 1e6-sample CSV (simulated by the CLI) is opened in the served page; the time from the file
//    input's `change` event (the same File a drop delivers) to the first result plot on screen, and
//    to the last plot, against the target of 3 s.
// 2. The longest main-thread task in that time, from a Long Tasks observer installed before the
//    page loads, against the target of 100 ms.
// 3. The fit alone as WebAssembly under Node (`bench_fit`), for 1e4, 1e5 and 1e6 samples.
//
// Options: --samples N (default 1000000), --runs N (default 3; the median is reported).

import { chromium } from 'playwright-core';
import { execFileSync } from 'node:child_process';
import { closeSync, existsSync, mkdirSync, openSync, readFileSync, renameSync, statSync } from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath, pathToFileURL } from 'node:url';
import { serve } from './serve.mjs';

const root = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '..');
const web = path.join(root, 'web');
const args = process.argv.slice(2);
const option = (name, fallback) => {
  const i = args.indexOf(name);
  return i >= 0 ? Number(args[i + 1]) : fallback;
};
const samples = option('--samples', 1_000_000);
const runs = option('--runs', 3);

function cli() {
  const targetDir = process.env.CARGO_TARGET_DIR ? path.resolve(process.env.CARGO_TARGET_DIR) : path.join(root, 'target');
  const binary = path.join(targetDir, 'release', 'magcomp');
  if (!existsSync(binary)) execFileSync('cargo', ['build', '--release', '--bin', 'magcomp'], { cwd: root, stdio: 'inherit' });
  return binary;
}

const median = (values) => [...values].sort((a, b) => a - b)[Math.floor(values.length / 2)];

async function pagePerf() {
  const dir = path.join(os.tmpdir(), 'magcomp-perf');
  mkdirSync(dir, { recursive: true });
  const file = path.join(dir, `sim-${samples}.csv`);
  if (!existsSync(file)) {
    console.log(`[perf] simulating ${samples} samples with the CLI`);
    const out = openSync(`${file}.part`, 'w');
    execFileSync(cli(), ['simulate', '--samples', String(samples), '--seed', '3'], { stdio: ['ignore', out, 'inherit'] });
    closeSync(out);
    renameSync(`${file}.part`, file);
  }
  const size = statSync(file).size;
  const { server, url } = await serve({ root: web, port: 0 });
  const browser = await chromium.launch({
    executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking', '--disable-component-update', '--disable-sync'],
  });
  const results = [];
  results.version = browser.version();
  try {
    for (let run = 0; run < runs; run += 1) {
      const context = await browser.newContext({ viewport: { width: 1280, height: 800 } });
      const page = await context.newPage();
      await page.addInitScript(() => {
        window.__perf = { longTasks: [], opened: null };
        new PerformanceObserver((list) => {
          for (const entry of list.getEntries()) window.__perf.longTasks.push({ start: entry.startTime, duration: entry.duration });
        }).observe({ type: 'longtask', buffered: true });
        window.__perf.stages = [];
        document.addEventListener('DOMContentLoaded', () => {
          const status = document.querySelector('[data-testid=status]');
          new MutationObserver(() => window.__perf.stages.push([performance.now(), status.textContent])).observe(status, { childList: true, characterData: true, subtree: true });
        });
        document.addEventListener('change', (event) => {
          if (event.target && event.target.dataset && event.target.dataset.testid === 'file-input') window.__perf.opened = performance.now();
        }, true);
      });
      await page.goto(url);
      await page.waitForSelector('body[data-ready="1"]', { timeout: 30_000 });
      await page.setInputFiles('[data-testid=file-input]', file);
      await page.waitForFunction(() => Number(document.body.dataset.fitted || 0) > 0 || document.querySelector('[data-testid=status]').dataset.state === 'error', null, { timeout: 120_000 });
      const measured = await page.evaluate(() => {
        const perf = window.__perf;
        const first = Number(document.body.dataset.firstPlot);
        const done = Number(document.body.dataset.plotsDone || first);
        const during = perf.longTasks.filter((t) => t.start + t.duration >= perf.opened && t.start <= done);
        return {
          status: document.querySelector('[data-testid=status]').textContent,
          firstPlotMs: first - perf.opened,
          allPlotsMs: done - perf.opened,
          longestTaskMs: during.reduce((m, t) => Math.max(m, t.duration), 0),
          longTasks: during.length,
          stages: perf.stages.filter(([t]) => t >= perf.opened).map(([t, text]) => `${(t - perf.opened).toFixed(0).padStart(5)} ms  ${text}`),
        };
      });
      results.push(measured);
      if (run === 0) console.log(`[perf] where the time goes (first run):\n  ${measured.stages.join('\n  ')}`);
      console.log(`[perf] run ${run + 1}: first plot ${measured.firstPlotMs.toFixed(0)} ms, all plots ${measured.allPlotsMs.toFixed(0)} ms, longest main-thread task ${measured.longestTaskMs.toFixed(0)} ms (${measured.longTasks} tasks over 50 ms); status: ${measured.status}`);
      await context.close();
    }
  } finally {
    await browser.close();
    server.closeAllConnections();
    server.close();
  }
  return { size, results, version: results.version };
}

async function wasmBench() {
  const glue = await import(pathToFileURL(path.join(web, 'pkg', 'magcomp.js')).href);
  glue.initSync({ module: readFileSync(path.join(web, 'pkg', 'magcomp_bg.wasm')) });
  const rows = [];
  for (const n of [1e4, 1e5, 1e6]) rows.push(glue.bench_fit(n, n >= 1e6 ? 3 : 5));
  return rows;
}

const { size, results, version } = await pagePerf();
const first = median(results.map((r) => r.firstPlotMs));
const all = median(results.map((r) => r.allPlotsMs));
const longest = Math.max(...results.map((r) => r.longestTaskMs));
const bench = await wasmBench();

console.log('');
console.log(`Chromium ${version} (headless) on ${os.cpus().length} cores, load average ${os.loadavg()[0].toFixed(1)}; ${samples} samples, ${(size / 1024 / 1024).toFixed(1)} MB CSV, median of ${runs} runs:`);
console.log(`  open → first result plot:  ${first.toFixed(0)} ms   (target < 3000 ms: ${first < 3000 ? 'met' : 'NOT met'})`);
console.log(`  open → all result plots:   ${all.toFixed(0)} ms`);
console.log(`  longest main-thread task:  ${longest.toFixed(0)} ms   (target ≤ 100 ms: ${longest <= 100 ? 'met' : 'NOT met'}; worst of all runs)`);
console.log('WebAssembly under Node, the fit alone (bench_fit, best of repeats):');
for (const row of bench) console.log(`  ${String(row.samples).padStart(8)} samples: ${row.best_ms.toFixed(1)} ms (${(row.samples_per_s / 1e6).toFixed(1)} M samples/s)`);
