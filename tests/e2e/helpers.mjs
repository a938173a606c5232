// What the browser tests share: the CLI and the files it makes, pages that record their console
// and requests, waits on the page's state, and comparisons with the CLI's results.
//
// Every wait here is on something the page or its worker says (an attribute, an event, a status
// line), never on time: a loaded machine only makes the tests slower, not wrong. The page's
// automation hooks are the `data-testid` and `data-*` attributes of web/index.html and web/app.js;
// `body[data-ready="1"]` once it can take a file, `body[data-fitted]` the number of fits shown,
// `body[data-held-log]` the log whose bytes the compute worker holds (absent when none, see
// `withFile` in web/worker.js), `[data-testid=status][data-state]` busy, ok, warning or error.

import { execFileSync } from 'node:child_process';
import { existsSync, mkdirSync, mkdtempSync, readFileSync, writeFileSync } from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

export const root = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '..', '..');
export const web = path.join(root, 'web');
export const shots = path.join(root, 'tests', 'e2e', 'screenshots');
/** A scratch directory for the files of one run; the runner removes it at the end. */
export const work = mkdtempSync(path.join(os.tmpdir(), 'magcomp-e2e-'));
mkdirSync(shots, { recursive: true });
/** Real files that nobody on the project wrote live beside the project, not in it. */
export const shared = path.join(root, '..', 'shared', 'data');

/** How long a fit of the test files may take on a loaded 2-core machine before a test fails. */
export const FIT_TIMEOUT = 60_000;

export function assert(condition, message) {
  if (!condition) throw new Error(message);
}

/** Thrown by a test that cannot run here; counted apart from passes and failures (and as a failure under CI). */
export class Skip extends Error {}

/** Skips (fails under CI) unless every file exists. */
export function requireFiles(files) {
  const missing = files.filter((file) => !existsSync(file));
  if (missing.length) throw new Skip(`no ${missing.map((file) => path.relative(root, file)).join(', ')} beside the project`);
}

// ---------------------------------------------------------------------------------------------
// The CLI and the files the tests use.

let magcomp = null;

/**
 * The release CLI, brought up to date with `cargo build --release` once per run (a no-op when it
 * is), so that the CLI the page is compared with is built from the same sources as the page.
 */
export function cli() {
  if (magcomp) return magcomp;
  const targetDir = process.env.CARGO_TARGET_DIR ? path.resolve(process.env.CARGO_TARGET_DIR) : path.join(root, 'target');
  const binary = path.join(targetDir, 'release', 'magcomp');
  execFileSync('cargo', ['build', '--quiet', '--release', '--bin', 'magcomp'], { cwd: root, stdio: ['ignore', 'ignore', 'inherit'] });
  magcomp = binary;
  return binary;
}

/** Runs `magcomp args…` in the scratch directory; returns its stdout. */
export const run = (args, options = {}) => execFileSync(cli(), args, { cwd: work, maxBuffer: 1 << 30, ...options });

/** The message of a CLI run that must fail: its stderr without the `magcomp: error: ` prefix. */
export function cliError(args) {
  try {
    run(args, { stdio: ['ignore', 'ignore', 'pipe'] });
  } catch (error) {
    const stderr = String(error.stderr).trim();
    assert(error.status !== 0 && stderr.startsWith('magcomp: error: '), `\`magcomp ${args.join(' ')}\` did not fail with one error line: ${stderr}`);
    return stderr.slice('magcomp: error: '.length);
  }
  throw new Error(`\`magcomp ${args.join(' ')}\` succeeded; it should have refused the file`);
}

/** `magcomp simulate args…` written to `name` in the scratch directory; returns the path. */
export function simulateFile(name, args) {
  const file = path.join(work, name);
  writeFileSync(file, run(['simulate', ...args]));
  return file;
}

/** `magcomp fit files… flags…` written to `name`; returns the parsed report. */
export function fitReport(name, files, flags = []) {
  const out = path.join(work, name);
  run(['fit', ...files, ...flags, '--out', out], { stdio: ['ignore', 'ignore', 'inherit'] });
  return JSON.parse(readFileSync(out, 'utf8'));
}

/**
 * The files most tests use, made with the CLI once per run (`makeFiles`):
 * `simCsv` (1 500 samples) with the CLI's report `cliReport` (written to `cliReportPath`),
 * `otherCsv`, `renamedCsv` (its magnetometer columns renamed so that nothing can guess them),
 * `surveyCsv` (its own column names, heading/pitch/roll, no reference or position) with
 * `surveyReport`, `brokenCsv` and `brokenBin`.
 */
export const files = {};

export function makeFiles() {
  files.simCsv = simulateFile('sim.csv', ['--seed', '11', '--samples', '1500']);
  files.cliReportPath = path.join(work, 'r.json');
  files.cliReport = fitReport('r.json', [files.simCsv]);
  files.otherCsv = simulateFile('other.csv', ['--seed', '12', '--samples', '800']);

  files.renamedCsv = path.join(work, 'renamed.csv');
  {
    const text = readFileSync(files.simCsv, 'utf8');
    const newline = text.indexOf('\n');
    const header = text.slice(0, newline).replace('mag_x_nt', 'ch_a').replace('mag_y_nt', 'ch_b').replace('mag_z_nt', 'ch_c');
    writeFileSync(files.renamedCsv, header + text.slice(newline));
  }
  files.surveyCsv = path.join(work, 'survey.csv');
  {
    const text = run(['simulate', '--seed', '21', '--samples', '1200', '--convention', 'aerospace', '--no-reference-columns']).toString();
    const newline = text.indexOf('\n');
    writeFileSync(files.surveyCsv, `Time [s],Bx (nT),By (nT),Bz (nT),Roll,Pitch,Heading${text.slice(newline)}`);
  }
  files.surveyReport = fitReport('survey.json', [files.surveyCsv], ['--site', '28.2,112.9,50', '--time', '2015.0']);
  files.brokenCsv = path.join(work, 'broken.csv');
  writeFileSync(files.brokenCsv, 'this is,not,a magnetometer log\nhello,world,!\n');
  files.brokenBin = path.join(work, 'broken.bin');
  writeFileSync(files.brokenBin, Buffer.from([0xa3, 0x95, 0x80, 0x80, 0x01, 0x02, 0x03, 0xff, 0x00, 0x10]));
}

/** The demo's scenario as `magcomp simulate` flags; web/app.js `DEMO` is the same scenario. */
export const DEMO_ARGS = ['--trajectory', 'yaw_tilt', '--tilt-deg', '20', '--rate-hz', '10', '--samples', '3000', '--seed', '3',
  '--time-lag-s', '0.04', '--current-k-nt-per-a', '25,-15,40', '--spike-fraction', '0.01', '--spike-nt', '3000', '--crash-s', '200,5'];

let modelFilesMade = null;
/** The demo's log, its truth and CLI fits of it, and two logs of one vehicle; made once. */
export function modelFiles() {
  if (modelFilesMade) return modelFilesMade;
  const demoCsv = simulateFile('demo.csv', [...DEMO_ARGS, '--truth', path.join(work, 'demo-truth.json')]);
  const demoTruth = JSON.parse(readFileSync(path.join(work, 'demo-truth.json'), 'utf8'));
  // Two flights of the same vehicle (the simulator's default A_sm and H_p) with their own lags.
  const flightA = simulateFile('flight-a.csv', ['--trajectory', 'yaw_tilt', '--tilt-deg', '15', '--rate-hz', '10', '--samples', '1500', '--seed', '41', '--time-lag-s', '0.02']);
  const flightB = simulateFile('flight-b.csv', ['--trajectory', 'yaw_tilt', '--tilt-deg', '25', '--rate-hz', '10', '--samples', '1200', '--seed', '42', '--time-lag-s', '0.06']);
  modelFilesMade = {
    demoCsv,
    demoTruth,
    demoReport: fitReport('demo.json', [demoCsv]),
    offsetsReport: fitReport('demo-offsets.json', [demoCsv], ['--model', 'offsets']),
    plainReport: fitReport('demo-plain.json', [demoCsv], ['--model', 'full', '--time-lag', '0', '--regressor', 'none', '--no-robust']),
    currentReport: fitReport('demo-current.json', [demoCsv], ['--regressor', 'battery_current_a', '--time-lag', '0.04']),
    yawReport: fitReport('demo-yaw.json', [demoCsv], ['--reference-yaw', 'auto']),
    flightA,
    flightB,
    multiReport: fitReport('multi.json', [flightA, flightB]),
  };
  return modelFilesMade;
}

/** The simulated survey's main field, N,E,D nT: the reference of its vector fit (the file has no UTC for IGRF). */
export const SURVEY_MAIN_FIELD = [17600, -3900, 51300];
/** The scalars and settings the survey spec fits with, in the page and with the CLI. */
export const SURVEY_SCALARS = ['UNCOMPMAG1', 'UNCOMPMAG4', 'UNCOMPMAG5'];

let surveyFilesMade = null;
/**
 * The simulated survey box (`magcomp simulate --trajectory survey --seed 26`, Geosoft XYZ), the
 * CLI's survey fit of it (scalars `SURVEY_SCALARS`, calibration line 1001.01, 16 terms, the main
 * field as reference) and `magcomp apply --xyz-out` of that report; made once.
 */
export function surveyFiles() {
  if (surveyFilesMade) return surveyFilesMade;
  const boxXyz = simulateFile('box.xyz', ['--trajectory', 'survey', '--seed', '26', '--survey-format', 'xyz']);
  const flags = [...SURVEY_SCALARS.flatMap((s) => ['--scalar', s]), '--lines', '1001.01', '--tl-terms', '16', '--reference-ned', SURVEY_MAIN_FIELD.join(',')];
  const reportPath = path.join(work, 'box.report.json');
  const report = fitReport('box.report.json', [boxXyz], flags);
  const xyzOut = path.join(work, 'box-cli-compensated.xyz');
  run(['apply', '--model', reportPath, boxXyz, '--reference-ned', SURVEY_MAIN_FIELD.join(','), '--xyz-out', xyzOut], { stdio: ['ignore', 'ignore', 'ignore'] });
  surveyFilesMade = { boxXyz, report, reportPath, xyzOut };
  return surveyFilesMade;
}

/**
 * The survey specs' comparison: wasm and native builds may differ in the last bits of sin, cos
 * and exp, so the page's figures must equal the CLI's to 1e-9 relative (the fit's own rounding is ~1e-15; 1e-9 leaves room for the
 * filter's and the ridge's amplification of it, and is far below any figure's meaning).
 */
const RELATIVE = 1e-9;

export function same(got, want, what) {
  assert(Number.isFinite(got) && Number.isFinite(want), `${what}: page ${got}, CLI ${want}`);
  assert(Math.abs(got - want) <= RELATIVE * Math.max(1, Math.abs(want)), `${what}: page ${got}, CLI ${want}`);
}

/** Waits for the survey controls of step 4 (the file's scalars proposed). */
export async function surveyOffered(page) {
  await page.waitForSelector('[data-testid=survey-controls]:not([hidden]) [data-testid^=survey-scalar-]', { timeout: 60_000 });
}

/** Step 3: a constant NED reference (the simulated box has no UTC for IGRF). */
export async function constantReference(page, ned) {
  await page.check('#ref-constant');
  await page.selectOption('#ref-frame', 'ned');
  for (const [i, value] of ned.entries()) await page.fill(`#ref-c${i + 1}`, String(value));
  await page.dispatchEvent('#ref-c3', 'change');
}

// ---------------------------------------------------------------------------------------------
// Pages. Each test opens its own browser context; the console messages and requests of every
// page are collected here, and the runner fails a test whose pages wrote an error or a warning
// to the console or asked for anything outside the origins the test opened.

export const consoleProblems = [];
export const foreignRequests = [];
const allowedOrigins = new Set();

/** Forgets the console problems that `match` (a problem a test provoked on purpose and checked). */
export function forgetConsoleProblems(match) {
  for (let i = consoleProblems.length - 1; i >= 0; i -= 1) if (match(consoleProblems[i])) consoleProblems.splice(i, 1);
}

/** Forgets the foreign requests that `match` (requests a test provoked on purpose and checked). */
export function forgetForeignRequests(match) {
  for (let i = foreignRequests.length - 1; i >= 0; i -= 1) if (match(foreignRequests[i])) foreignRequests.splice(i, 1);
}

/** Records a page's console errors and warnings and its uncaught errors. */
export function watch(page, label = '') {
  page.on('console', (message) => {
    if (message.type() === 'error' || message.type() === 'warning') consoleProblems.push(`${label}${message.type()}: ${message.text()} (${page.url()})`);
  });
  page.on('pageerror', (error) => consoleProblems.push(`${label}uncaught: ${error.message} (${page.url()})`));
}

/**
 * A fresh context and page. `origin` is the one origin its requests may go to (none for file://).
 * The page records every state of its status area (`window.__statusLog`, for `waitFit` and
 * `settled` and the message of a failing test), and its reads of a log for the compute worker
 * can be held back (`holdReads`).
 */
export async function newPage(ctx, { viewport = { width: 1280, height: 800 }, origin } = {}) {
  const context = await ctx.browser.newContext({ viewport, acceptDownloads: true });
  if (origin) allowedOrigins.add(origin);
  context.on('request', (request) => {
    const url = request.url();
    const scheme = url.slice(0, url.indexOf(':'));
    if (['data', 'blob', 'file'].includes(scheme)) return;
    if (!allowedOrigins.has(new URL(url).origin)) foreignRequests.push(url);
  });
  await context.addInitScript(() => {
    window.__statusLog = [];
    document.addEventListener('DOMContentLoaded', () => {
      const status = document.querySelector('[data-testid=status]');
      if (!status) return;
      new MutationObserver(() => window.__statusLog.push(`${status.dataset.state}: ${status.textContent}`))
        .observe(status, { childList: true, characterData: true, subtree: true, attributes: true });
    });
    // The page reads a log's bytes for the worker with `Blob.arrayBuffer` (web/client.js `read`).
    // While `__holdReads` is set those reads never finish, so a fit stays under way until the
    // test cancels it, however fast the machine is; `__heldReads` counts them.
    window.__holdReads = false;
    window.__heldReads = 0;
    const arrayBuffer = Blob.prototype.arrayBuffer;
    Blob.prototype.arrayBuffer = function heldArrayBuffer() {
      if (!window.__holdReads) return arrayBuffer.call(this);
      window.__heldReads += 1;
      return new Promise(() => {});
    };
  });
  const page = await context.newPage();
  watch(page);
  return { context, page };
}

/** A new page on the served page (`ctx.base`, or `url`), ready for a file. */
export async function openPage(ctx, { url = ctx.base, ...options } = {}) {
  const opened = await newPage(ctx, { origin: new URL(url).origin, ...options });
  await opened.page.goto(url);
  await ready(opened.page);
  return opened;
}

/**
 * Like `openPage`, recording the compute worker's timeline of each request (web/worker.js) in
 * `window.__timelines`: to see when it read a file and how it parsed it.
 */
export async function timedPage(ctx) {
  const { page, context } = await newPage(ctx, { origin: new URL(ctx.base).origin });
  await page.addInitScript(() => {
    window.__timelines = [];
    addEventListener('magcomp:timeline', (event) => window.__timelines.push({ op: event.detail.op, stages: event.detail.timeline.map(([stage]) => stage) }));
  });
  await page.goto(ctx.base);
  await ready(page);
  return { page, context };
}

export async function ready(page) {
  await page.waitForSelector('body[data-ready="1"]', { timeout: 30_000 });
}

export async function screenshot(page, name, options = {}) {
  await page.screenshot({ path: path.join(shots, `${name}.png`), ...options });
}

// ---------------------------------------------------------------------------------------------
// Waiting for the page.

/** The number of fits shown so far; also marks where `waitFit` starts reading the status log. */
export async function fittedCount(page) {
  return Number(await page.evaluate(() => {
    window.__waitFrom = (window.__statusLog || []).length;
    return document.body.dataset.fitted || 0;
  }));
}

/** Chooses `file` (a path or paths) with the file input; returns the fit count before it. */
export async function openFile(page, file) {
  const before = await fittedCount(page);
  await page.setInputFiles('[data-testid=file-input]', file);
  return before;
}

/** Waits until the page has shown a fit after `previous` fits, or fails with the status text. */
export async function waitFit(page, previous) {
  try {
    // An error counts only once the page has moved on from whatever it showed before.
    await page.waitForFunction((n) => {
      const status = document.querySelector('[data-testid=status]');
      const log = window.__statusLog || [];
      const busySeen = log.slice(window.__waitFrom || 0).some((line) => line.startsWith('busy'));
      return Number(document.body.dataset.fitted || 0) > n || (busySeen && status.dataset.state === 'error');
    }, previous, { timeout: FIT_TIMEOUT });
  } catch (error) {
    throw new Error(`no fit within ${FIT_TIMEOUT} ms; status: ${await page.textContent('[data-testid=status]')}`);
  }
  const status = await page.textContent('[data-testid=status]');
  if (await fittedCount(page) <= previous) {
    const history = await page.evaluate(() => (window.__statusLog || []).slice(-8));
    throw new Error(`the fit failed: ${status}\nstatus history:\n  ${history.join('\n  ')}`);
  }
}

/** Presses Fit with whatever step 4 now says and waits for the result. */
export async function fitAgain(page) {
  const before = await fittedCount(page);
  await page.click('[data-testid=fit-button]');
  await waitFit(page, before);
}

/** Marks the status log, so that `settled` waits for what happens after this point. */
export async function mark(page) {
  await page.evaluate(() => { window.__waitFrom = (window.__statusLog || []).length; });
}

/** Waits until the page has been busy since `mark` and is idle again, with no work pending. */
export async function settled(page) {
  await page.waitForFunction(() => {
    const log = (window.__statusLog || []).slice(window.__waitFrom || 0);
    const status = document.querySelector('[data-testid=status]');
    return log.some((line) => line.startsWith('busy')) && status.dataset.state !== 'busy' && document.querySelector('#progress-row').hidden;
  }, null, { timeout: FIT_TIMEOUT });
  return page.textContent('[data-testid=status]');
}

/**
 * Waits until no request is in flight and the compute worker holds no log's bytes (it frees them
 * a while after the last request about the log, web/worker.js `HOLD_MS`): the next request about
 * the log reads its File again.
 */
export async function waitReleased(page) {
  await page.waitForFunction(() => document.querySelector('#progress-row').hidden && !('heldLog' in document.body.dataset), null, { timeout: FIT_TIMEOUT });
}

// ---------------------------------------------------------------------------------------------
// Reading the page.

/** The parameters table, `a_sm[i][j]` and `h_p[i]` → value. */
export async function params(page) {
  return page.$$eval('[data-testid=params-table] td[data-param]', (cells) => Object.fromEntries(cells.map((c) => [c.dataset.param, Number(c.dataset.value)])));
}

/** The cells of the model terms table: `k[name][i]`, `time_lag_s`, `reference_yaw_deg`. */
export async function modelTerms(page) {
  return page.$$eval('[data-testid=model-terms-table] td[data-param]', (cells) => Object.fromEntries(cells.map((c) => [c.dataset.param, Number(c.dataset.value)])));
}

export async function candidateRows(page) {
  return page.$$eval('[data-testid=candidates-table] tbody tr[data-candidate]', (rows) => rows.map((r) => ({ id: r.dataset.candidate, verdict: r.dataset.verdict, highlighted: r.classList.contains('chosen') })));
}

/**
 * The time spans shaded on a time plot, read from its canvas: runs of pixel columns holding the
 * band colour, converted to the x axis through the plotting area's box and the data's time range.
 */
export async function shadedSpans(page, testid, [t0, t1]) {
  return page.$eval(`[data-testid=${testid}]`, (box, [t0, t1]) => {
    const canvas = box.querySelector('.uplot canvas');
    const over = box.querySelector('.u-over').getBoundingClientRect();
    const rect = canvas.getBoundingClientRect();
    const scale = canvas.width / rect.width;
    const data = canvas.getContext('2d').getImageData(0, 0, canvas.width, canvas.height).data;
    const shaded = [];
    for (let x = 0; x < canvas.width; x += 1) {
      let hit = false;
      for (let y = 0; y < canvas.height && !hit; y += 1) {
        const i = 4 * (y * canvas.width + x);
        // BAND_FILL of web/plots.js, rgba(163, 16, 31, 0.16), on a transparent canvas; the
        // canvas stores colours premultiplied by alpha, so they come back within a few units.
        hit = Math.abs(data[i] - 163) <= 6 && Math.abs(data[i + 1] - 16) <= 6 && Math.abs(data[i + 2] - 31) <= 6 && Math.abs(data[i + 3] - 41) <= 2;
      }
      shaded.push(hit);
    }
    const toTime = (px) => t0 + ((px / scale + rect.left - over.left) / over.width) * (t1 - t0);
    const spans = [];
    for (let x = 0; x < shaded.length; x += 1) {
      if (shaded[x] && (x === 0 || !shaded[x - 1])) spans.push([x, x]);
      if (shaded[x]) spans[spans.length - 1][1] = x + 1;
    }
    return spans.map(([a, b]) => [toTime(a), toTime(b)]);
  }, [t0, t1]);
}

/** Clicks a download button and saves the file in the scratch directory: `{ name, file, text }`. */
export async function download(page, testid, { prefix = 'page-' } = {}) {
  const [item] = await Promise.all([page.waitForEvent('download', { timeout: FIT_TIMEOUT }), page.click(`[data-testid=${testid}]`)]);
  const file = path.join(work, `${prefix}${item.suggestedFilename()}`);
  await item.saveAs(file);
  return { name: item.suggestedFilename(), file, text: readFileSync(file, 'utf8') };
}

/**
 * Downloads a firmware file with the button `testid`. A file the page grades "do not load" is
 * written only after a second, explicit confirmation (issue 27): that confirmation is given here,
 * and `confirmed` says whether it was asked for.
 */
export async function downloadFirmware(page, testid) {
  const downloaded = page.waitForEvent('download', { timeout: FIT_TIMEOUT });
  await page.click(`[data-testid=${testid}]`);
  const asked = page.waitForSelector('[data-testid=confirm-do-not-load]', { timeout: FIT_TIMEOUT }).then(() => 'confirm', () => null);
  const first = await Promise.race([downloaded.then(() => 'download'), asked]);
  if (first === 'confirm') await page.click('[data-testid=confirm-do-not-load]');
  const item = await downloaded;
  const file = path.join(work, `page-${item.suggestedFilename()}`);
  await item.saveAs(file);
  return { name: item.suggestedFilename(), file, text: readFileSync(file, 'utf8'), confirmed: first === 'confirm' };
}

// ---------------------------------------------------------------------------------------------
// Comparisons.

export function close(got, want, tolerance, what) {
  assert(Math.abs(got - want) <= tolerance, `${what}: page ${got}, expected ${want} ± ${tolerance}`);
}

/** The page's parameters equal a CLI report's, to `tolerance` relative (1e-9: wasm and native sin/cos may differ in the last bits). */
export function assertParamsEqualReport(shown, report, tolerance = 1e-9) {
  const expected = {};
  report.a_sm.forEach((row, i) => row.forEach((v, j) => { expected[`a_sm[${i}][${j}]`] = v; }));
  report.h_p.forEach((v, i) => { expected[`h_p[${i}]`] = v; });
  assert(Object.keys(shown).length === 12, `the parameters table shows ${Object.keys(shown).length} parameters, not 12`);
  for (const [name, value] of Object.entries(expected)) {
    const got = shown[name];
    assert(Math.abs(got - value) <= tolerance * Math.max(1, Math.abs(value)), `${name}: page ${got}, CLI ${value}`);
  }
}

/**
 * Two CSV texts are the same table: the same lines, the same header, every cell equal as text or,
 * for numbers, to 1e-9 relative (native and wasm builds may differ in the last bits of sin and cos).
 */
export function assertSameCsv(got, want, what) {
  const a = got.split('\n');
  const b = want.split('\n');
  assert(a.length === b.length, `${what}: ${a.length} lines from the page, ${b.length} expected`);
  assert(a[0] === b[0], `${what}: headers differ:\n  page:     ${a[0]}\n  expected: ${b[0]}`);
  for (let i = 1; i < a.length; i += 1) {
    const x = a[i].split(',');
    const y = b[i].split(',');
    const same = x.length === y.length && x.every((cell, j) => cell === y[j] || Math.abs(Number(cell) - Number(y[j])) <= 1e-9 * Math.max(1, Math.abs(Number(y[j]))));
    assert(same, `${what}: line ${i + 1} differs:\n  page:     ${a[i]}\n  expected: ${b[i]}`);
  }
}

/** The nested key layout of a JSON value, for comparing schemas. */
export function shape(value) {
  if (Array.isArray(value)) return value.length ? ['array', shape(value[0])] : ['array'];
  if (value && typeof value === 'object') return Object.fromEntries(Object.keys(value).sort().map((k) => [k, shape(value[k])]));
  return value === null ? 'null' : typeof value;
}
