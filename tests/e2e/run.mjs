// Browser end-to-end tests of the page, with playwright-core driving Debian's Chromium.
//
// Run after `bash scripts/build-web.sh` (scripts/test.sh does both): `node tests/e2e/run.mjs`.
// Optional arguments are substrings of test names to run only those. Screenshots of the main
// states go to tests/e2e/screenshots/ for people reviewing changes. The last line printed is
// `N passed, N failed`; the exit code is non-zero when any test failed. A test that passes only
// on its retry is FLAKY and counts as failed; under CI (CI=true) a skipped test fails too.
//
// The CLI (`magcomp`, built here with `cargo build --release` when it is missing) makes the
// reference results: the parameters the page shows must equal the CLI's report on the same
// file to 1e-9, and the page's report download must have the CLI report's layout.

import { chromium } from 'playwright-core';
import { execFileSync } from 'node:child_process';
import { existsSync, mkdirSync, mkdtempSync, readFileSync, rmSync, statSync, symlinkSync, writeFileSync } from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath, pathToFileURL } from 'node:url';
import { serve } from '../../scripts/serve.mjs';

const root = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '..', '..');
const web = path.join(root, 'web');
const shots = path.join(root, 'tests', 'e2e', 'screenshots');
const work = mkdtempSync(path.join(os.tmpdir(), 'magcomp-e2e-'));
mkdirSync(shots, { recursive: true });

const LAUNCH = {
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking', '--disable-component-update', '--disable-sync'],
};
const FIT_TIMEOUT = 60_000;

// ---------------------------------------------------------------------------------------------
// The CLI and the files the tests use.

function cli() {
  const targetDir = process.env.CARGO_TARGET_DIR ? path.resolve(process.env.CARGO_TARGET_DIR) : path.join(root, 'target');
  const binary = path.join(targetDir, 'release', 'magcomp');
  if (!existsSync(binary)) {
    console.log('[e2e] building the CLI (cargo build --release --bin magcomp)');
    execFileSync('cargo', ['build', '--release', '--bin', 'magcomp'], { cwd: root, stdio: 'inherit' });
  }
  return binary;
}
let magcomp;
const run = (args, options = {}) => execFileSync(magcomp, args, { cwd: work, maxBuffer: 1 << 30, ...options });

/** The message of a CLI run that must fail: its stderr without the `magcomp: error: ` prefix. */
function cliError(args) {
  try {
    run(args, { stdio: ['ignore', 'ignore', 'pipe'] });
  } catch (error) {
    const stderr = String(error.stderr).trim();
    assert(error.status !== 0 && stderr.startsWith('magcomp: error: '), `\`magcomp ${args.join(' ')}\` did not fail with one error line: ${stderr}`);
    return stderr.slice('magcomp: error: '.length);
  }
  throw new Error(`\`magcomp ${args.join(' ')}\` succeeded; it should have refused the file`);
}

function simulateFile(name, args) {
  const file = path.join(work, name);
  writeFileSync(file, run(['simulate', ...args]));
  return file;
}

let simCsv, cliReport, otherCsv, renamedCsv, brokenCsv, brokenBin, surveyCsv, surveyReport;

/** Writes the files the tests use, with the CLI. */
function setup() {
  simCsv = simulateFile('sim.csv', ['--seed', '11', '--samples', '1500']);
  run(['fit', simCsv, '--out', path.join(work, 'r.json')], { stdio: ['ignore', 'ignore', 'inherit'] });
  cliReport = JSON.parse(readFileSync(path.join(work, 'r.json'), 'utf8'));
  otherCsv = simulateFile('other.csv', ['--seed', '12', '--samples', '800']);

  // The simulated log with its magnetometer columns renamed so that nothing can guess them.
  renamedCsv = path.join(work, 'renamed.csv');
  {
    const text = readFileSync(simCsv, 'utf8');
    const newline = text.indexOf('\n');
    const header = text.slice(0, newline).replace('mag_x_nt', 'ch_a').replace('mag_y_nt', 'ch_b').replace('mag_z_nt', 'ch_c');
    writeFileSync(renamedCsv, header + text.slice(newline));
  }
  // A survey-style log: its own column names, heading/pitch/roll, no reference and no position.
  surveyCsv = path.join(work, 'survey.csv');
  {
    const text = run(['simulate', '--seed', '21', '--samples', '1200', '--convention', 'aerospace', '--no-reference-columns']).toString();
    const newline = text.indexOf('\n');
    writeFileSync(surveyCsv, `Time [s],Bx (nT),By (nT),Bz (nT),Roll,Pitch,Heading${text.slice(newline)}`);
  }
  run(['fit', surveyCsv, '--site', '28.2,112.9,50', '--time', '2015.0', '--out', path.join(work, 'survey.json')], { stdio: ['ignore', 'ignore', 'inherit'] });
  surveyReport = JSON.parse(readFileSync(path.join(work, 'survey.json'), 'utf8'));
  brokenCsv = path.join(work, 'broken.csv');
  writeFileSync(brokenCsv, 'this is,not,a magnetometer log\nhello,world,!\n');
  brokenBin = path.join(work, 'broken.bin');
  writeFileSync(brokenBin, Buffer.from([0xa3, 0x95, 0x80, 0x80, 0x01, 0x02, 0x03, 0xff, 0x00, 0x10]));
}

// ---------------------------------------------------------------------------------------------
// A small runner: each test gets a fresh browser context and a page; console messages and
// requests of every page are collected for the two global checks at the end.

const tests = [];
const test = (name, fn) => tests.push({ name, fn });
const consoleProblems = [];
const foreignRequests = [];
let allowedOrigins = new Set();

function assert(condition, message) {
  if (!condition) throw new Error(message);
}

/** Thrown by a test that cannot run here; counted apart from passes and failures. */
class Skip extends Error {}

async function newPage(browser, { viewport = { width: 1280, height: 800 }, origin } = {}) {
  const context = await browser.newContext({ viewport, acceptDownloads: true });
  if (origin) allowedOrigins.add(origin);
  context.on('request', (request) => {
    const url = request.url();
    const scheme = url.slice(0, url.indexOf(':'));
    if (['data', 'blob', 'file'].includes(scheme)) return;
    if (!allowedOrigins.has(new URL(url).origin)) foreignRequests.push(url);
  });
  // Every state of the status area, for the message of a failing test.
  await context.addInitScript(() => {
    window.__statusLog = [];
    document.addEventListener('DOMContentLoaded', () => {
      const status = document.querySelector('[data-testid=status]');
      if (!status) return;
      new MutationObserver(() => window.__statusLog.push(`${status.dataset.state}: ${status.textContent}`))
        .observe(status, { childList: true, characterData: true, subtree: true, attributes: true });
    });
  });
  const page = await context.newPage();
  watch(page);
  return { context, page };
}

function watch(page, label = '') {
  page.on('console', (message) => {
    if (message.type() === 'error' || message.type() === 'warning') consoleProblems.push(`${label}${message.type()}: ${message.text()} (${page.url()})`);
  });
  page.on('pageerror', (error) => consoleProblems.push(`${label}uncaught: ${error.message} (${page.url()})`));
}

async function ready(page) {
  await page.waitForSelector('body[data-ready="1"]', { timeout: 30_000 });
}

/** The number of fits shown so far; also marks where `waitFit` starts reading the status log. */
async function fittedCount(page) {
  return Number(await page.evaluate(() => {
    window.__waitFrom = (window.__statusLog || []).length;
    return document.body.dataset.fitted || 0;
  }));
}

/** Waits until the page has shown a fit after `previous` fits, or fails with the status text. */
async function waitFit(page, previous) {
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

/** Marks the status log, so that `settled` waits for what happens after this point. */
async function mark(page) {
  await page.evaluate(() => { window.__waitFrom = (window.__statusLog || []).length; });
}

/** Waits until the page has been busy since `mark` and is idle again, with no work pending. */
async function settled(page) {
  await page.waitForFunction(() => {
    const log = (window.__statusLog || []).slice(window.__waitFrom || 0);
    const status = document.querySelector('[data-testid=status]');
    return log.some((line) => line.startsWith('busy')) && status.dataset.state !== 'busy' && document.querySelector('#progress-row').hidden;
  }, null, { timeout: FIT_TIMEOUT });
  return page.textContent('[data-testid=status]');
}

async function params(page) {
  return page.$$eval('[data-testid=params-table] td[data-param]', (cells) => Object.fromEntries(cells.map((c) => [c.dataset.param, Number(c.dataset.value)])));
}

function assertParamsEqualReport(shown, report, tolerance = 1e-9) {
  const expected = {};
  report.a_sm.forEach((row, i) => row.forEach((v, j) => { expected[`a_sm[${i}][${j}]`] = v; }));
  report.h_p.forEach((v, i) => { expected[`h_p[${i}]`] = v; });
  assert(Object.keys(shown).length === 12, `the parameters table shows ${Object.keys(shown).length} parameters, not 12`);
  for (const [name, value] of Object.entries(expected)) {
    const got = shown[name];
    assert(Math.abs(got - value) <= tolerance * Math.max(1, Math.abs(value)), `${name}: page ${got}, CLI ${value}`);
  }
}

/** The nested key layout of a JSON value, for comparing schemas. */
function shape(value) {
  if (Array.isArray(value)) return value.length ? ['array', shape(value[0])] : ['array'];
  if (value && typeof value === 'object') return Object.fromEntries(Object.keys(value).sort().map((k) => [k, shape(value[k])]));
  return value === null ? 'null' : typeof value;
}

async function screenshot(page, name, options = {}) {
  await page.screenshot({ path: path.join(shots, `${name}.png`), ...options });
}

async function openFile(page, file) {
  const before = await fittedCount(page);
  await page.setInputFiles('[data-testid=file-input]', file);
  return before;
}

const PROBE = 'http://example.invalid';

/**
 * Checks that a page's Content-Security-Policy is in force: a meta tag whose policy names no
 * remote origin, and a connection, a script and a stylesheet from a remote origin each refused
 * by the policy (a `securitypolicyviolation` event) before any request leaves the page. `.invalid`
 * never resolves, so nothing could reach a network even if the policy failed.
 */
async function assertPolicyInForce(page, label) {
  const policy = await page.$eval('meta[http-equiv="Content-Security-Policy"]', (meta) => meta.content).catch(() => null);
  assert(policy, `${label}: no Content-Security-Policy meta tag`);
  assert(/(^|; )connect-src 'self'/.test(policy), `${label}: connect-src is not 'self': ${policy}`);
  assert(!/https?:|\*|'unsafe-inline'|'unsafe-eval'/.test(policy), `${label}: the policy allows a remote origin or inline code: ${policy}`);
  // Chromium announces an element's request (script, stylesheet) before its policy check blocks
  // it; such a request must then fail as blocked by the policy, not by the network.
  const requests = new Map();
  const onRequest = (request) => { if (request.url().startsWith(PROBE)) requests.set(request, 'announced, not failed'); };
  const onFailed = (request) => { if (requests.has(request)) requests.set(request, request.failure()?.errorText || 'failed'); };
  page.context().on('request', onRequest);
  page.context().on('requestfailed', onFailed);
  const outcome = await page.evaluate(async (probe) => {
    const violations = [];
    const listener = (event) => violations.push(`${event.effectiveDirective} ${event.blockedURI}`);
    document.addEventListener('securitypolicyviolation', listener);
    let fetched;
    try {
      await fetch(`${probe}/probe`);
      fetched = 'resolved';
    } catch (error) {
      fetched = 'rejected';
    }
    const load = (element) => new Promise((resolve) => {
      element.onload = () => resolve('loaded');
      element.onerror = () => resolve('refused');
      document.head.append(element);
    });
    const script = Object.assign(document.createElement('script'), { src: `${probe}/probe.js` });
    const style = Object.assign(document.createElement('link'), { rel: 'stylesheet', href: `${probe}/probe.css` });
    const loads = [await load(script), await load(style)];
    script.remove();
    style.remove();
    // Violation events are queued as tasks; let them arrive.
    await new Promise((resolve) => setTimeout(resolve, 200));
    document.removeEventListener('securitypolicyviolation', listener);
    return { fetched, loads, violations };
  }, PROBE);
  page.context().off('request', onRequest);
  page.context().off('requestfailed', onFailed);
  assert(outcome.fetched === 'rejected' && outcome.loads.every((l) => l === 'refused'), `${label}: a remote fetch ${outcome.fetched}, script and stylesheet ${outcome.loads.join(', ')}`);
  for (const directive of ['connect-src', 'script-src-elem', 'style-src-elem']) {
    assert(outcome.violations.some((v) => v.startsWith(directive) && v.includes('example.invalid')), `${label}: no ${directive} violation; seen: ${outcome.violations.join('; ') || 'none'}`);
  }
  const unblocked = [...requests].filter(([, outcome]) => !['csp', 'net::ERR_BLOCKED_BY_CSP'].includes(outcome));
  assert(unblocked.length === 0, `${label}: requests to ${PROBE} not blocked by the policy: ${unblocked.map(([r, o]) => `${r.url()} (${o})`).join(', ')}`);
  return policy;
}

/**
 * Forgets what the probes provoked: the browser reports each refusal on the console, and the
 * blocked element requests were announced. Checked above; not problems for the global checks.
 */
function forgetProbes() {
  for (let i = consoleProblems.length - 1; i >= 0; i -= 1) {
    if (consoleProblems[i].includes('example.invalid')) consoleProblems.splice(i, 1);
  }
  for (let i = foreignRequests.length - 1; i >= 0; i -= 1) {
    if (foreignRequests[i].startsWith(PROBE)) foreignRequests.splice(i, 1);
  }
}

// ---------------------------------------------------------------------------------------------
// The tests.

let server;
let base;

test('the page starts ready, says the log stays local, and has the automation hooks', async (browser) => {
  const { page, context } = await newPage(browser, { origin: new URL(base).origin });
  await page.goto(base);
  await ready(page);
  assert((await page.textContent('#privacy')).includes('never leaves this machine'), 'no privacy statement');
  for (const id of ['file-input', 'demo-button', 'fit-button', 'cancel-button', 'status', 'report-download', 'csv-download']) {
    assert(await page.$(`[data-testid=${id}]`), `no data-testid=${id}`);
  }
  await screenshot(page, 'start');
  await context.close();
});

test('the Content-Security-Policy refuses every remote origin, and the page still works under it', async (browser) => {
  try {
    await policyTest(browser);
  } finally {
    forgetProbes();
  }
});

async function policyTest(browser) {
  for (const [file, label] of [[path.join(web, 'index.html'), 'web/index.html'], [path.join(web, 'dist', 'magcomp.html'), 'web/dist/magcomp.html']]) {
    const tags = readFileSync(file, 'utf8').match(/<meta http-equiv="Content-Security-Policy" content="[^"]*">/g) || [];
    assert(tags.length === 1, `${label} has ${tags.length} Content-Security-Policy meta tags, not 1`);
  }
  // Served: the page (the service worker and the compute worker run beside it; the demo fits).
  {
    const { page, context } = await newPage(browser, { origin: new URL(base).origin });
    await page.goto(base);
    await ready(page);
    await assertPolicyInForce(page, 'served page');
    const before = await fittedCount(page);
    await page.click('[data-testid=demo-button]');
    await waitFit(page, before);
    await page.evaluate(() => navigator.serviceWorker.ready);
    await context.close();
  }
  // The single-file build from file://: the page, and its compute worker, which starts from a
  // `data:` URL and so runs under the page's policy.
  {
    const { page, context } = await newPage(browser);
    await page.goto(pathToFileURL(path.join(web, 'dist', 'magcomp.html')).href);
    await ready(page);
    await assertPolicyInForce(page, 'single-file build');
    const worker = page.workers()[0];
    assert(worker, 'the single-file build has no compute worker');
    const inWorker = await worker.evaluate(async (probe) => {
      const violations = [];
      self.addEventListener('securitypolicyviolation', (event) => violations.push(`${event.effectiveDirective} ${event.blockedURI}`));
      let fetched;
      try {
        await fetch(`${probe}/probe`);
        fetched = 'resolved';
      } catch (error) {
        fetched = 'rejected';
      }
      await new Promise((resolve) => setTimeout(resolve, 200));
      return { fetched, violations };
    }, PROBE);
    assert(inWorker.fetched === 'rejected' && inWorker.violations.some((v) => v.startsWith('connect-src')), `single-file worker: fetch ${inWorker.fetched}, violations: ${inWorker.violations.join('; ') || 'none'}`);
    const before = await fittedCount(page);
    await page.click('[data-testid=demo-button]');
    await waitFit(page, before);
    await context.close();
  }
}

test('the simulated flight fits and shows its truth beside the result', async (browser) => {
  const { page, context } = await newPage(browser, { origin: new URL(base).origin });
  await page.goto(base);
  await ready(page);
  const before = await fittedCount(page);
  await page.click('[data-testid=demo-button]');
  await waitFit(page, before);
  const shown = await params(page);
  assert(Object.keys(shown).length === 12, 'not 12 parameters');
  assert(await page.isVisible('[data-testid=truth-table]'), 'the truth is not shown');
  // The fitted parameters against the truth shown beside them, each within 4.5 of its own
  // standard error: with 12 parameters a correct fit leaves them all inside with probability
  // 1 − 8e-5. The truth cells print 7 significant digits, so their rounding is added.
  const truth = await page.$$eval('[data-testid=truth-table] tbody tr', (rows) => rows.map((row) => [...row.querySelectorAll('td')].map((cell) => cell.firstChild.textContent)));
  const errors = await page.$$eval('[data-testid=params-table] td[data-param]', (cells) => Object.fromEntries(cells.map((c) => [c.dataset.param, Number(c.querySelector('[data-se]')?.dataset.se)])));
  assert(truth.length === 3 && truth.every((row) => row.length === 4), `the truth table is not 3 rows of A_sm and H_p: ${JSON.stringify(truth)}`);
  for (let row = 0; row < 3; row += 1) {
    for (let column = 0; column < 4; column += 1) {
      const name = column < 3 ? `a_sm[${row}][${column}]` : `h_p[${row}]`;
      const text = truth[row][column];
      const want = Number(text.replace('\u2212', '-'));
      const se = errors[name];
      assert(Number.isFinite(want), `truth ${name} is not a number: ${text}`);
      assert(se > 0, `no standard error shown for ${name}`);
      const rounding = 5e-7 * Math.abs(want);
      const off = Math.abs(shown[name] - want);
      assert(off <= 4.5 * se + rounding, `${name}: fit ${shown[name]}, truth ${want}, ${(off / se).toFixed(1)} standard errors (${se}) apart`);
    }
  }
  assert(await page.isVisible('[data-testid=assumption]'), 'the decomposition assumption is not shown');
  assert((await page.$$('[data-testid=plots] .uplot')).length >= 6, 'the result plots are missing');
  assert(await page.isVisible('[data-testid=window-plot] .uplot'), 'the window plot is missing');
  await screenshot(page, 'demo-1280x800');
  await screenshot(page, 'demo-full', { fullPage: true });
  await context.close();
});

test('dragging across the time plot fits only that window', async (browser) => {
  const { page, context } = await newPage(browser, { origin: new URL(base).origin });
  await page.goto(base);
  await ready(page);
  let before = await openFile(page, simCsv);
  await waitFit(page, before);
  await page.waitForSelector('[data-testid=window-plot] .u-over');
  const over = await page.$('[data-testid=window-plot] .u-over');
  await over.scrollIntoViewIfNeeded();
  const box = await over.boundingBox();
  // From a quarter to three quarters of the plot's width.
  await page.mouse.move(box.x + box.width * 0.25, box.y + box.height / 2);
  await page.mouse.down();
  await page.mouse.move(box.x + box.width * 0.5, box.y + box.height / 2, { steps: 5 });
  await page.mouse.move(box.x + box.width * 0.75, box.y + box.height / 2, { steps: 5 });
  await page.mouse.up();
  const start = Number(await page.inputValue('#window-start'));
  const end = Number(await page.inputValue('#window-end'));
  assert(start > 2 && start < 5 && end > 10 && end < 13, `window ${start} to ${end} s, expected about 3.75 to 11.25 s`);
  before = await fittedCount(page);
  await page.click('[data-testid=fit-button]');
  await waitFit(page, before);
  const used = Number((await page.textContent('[data-testid=summary]')).match(/over (\d+) samples/)[1]);
  assert(used > 600 && used < 900, `${used} samples fitted in the window, expected about 750`);
  // The whole log again, typed rather than dragged.
  await page.click('#window-all');
  before = await fittedCount(page);
  await page.click('[data-testid=fit-button]');
  await waitFit(page, before);
  assertParamsEqualReport(await params(page), cliReport);
  await screenshot(page, 'window');
  await context.close();
});

/**
 * A context with the served page, ready, recording the compute worker's timeline of each request (web/worker.js)
 * in `window.__timelines`: to see when it read a file and how it parsed it.
 */
async function timedPage(browser) {
  const { page, context } = await newPage(browser, { origin: new URL(base).origin });
  await page.addInitScript(() => {
    window.__timelines = [];
    addEventListener('magcomp:timeline', (event) => window.__timelines.push({ op: event.detail.op, stages: event.detail.timeline.map(([stage]) => stage) }));
  });
  await page.goto(base);
  await ready(page);
  return { page, context };
}

test('a log opened with the file input gives the CLI parameters to 1e-9', async (browser) => {
  const { page, context } = await timedPage(browser);
  const before = await openFile(page, simCsv);
  await waitFit(page, before);
  assertParamsEqualReport(await params(page), cliReport);
  // The fit of delimited text describes the file from the rows it read: the mapping step shows
  // the file's columns with no request of its own, so the file was parsed once.
  await page.waitForFunction(() => {
    const summary = document.querySelector('[data-testid=file-summary]');
    return summary && !summary.hidden && /samples/.test(summary.textContent);
  }, null, { timeout: FIT_TIMEOUT });
  const ops = await page.evaluate(() => window.__timelines.map((t) => t.op));
  assert(!ops.includes('inspect'), `the requests after opening: ${JSON.stringify(ops)}`);
  assert((await page.locator('[data-testid=mapping-form] select').count()) > 0, 'the mapping step offers the columns');
  // The worker frees the file's bytes 1.5 s after the last request about it has ended; fitting
  // again reads the File again, to the same result.
  await page.waitForTimeout(2500);
  const again = await fittedCount(page);
  await page.click('[data-testid=fit-button]');
  await waitFit(page, again);
  assertParamsEqualReport(await params(page), cliReport);
  const fits = await page.evaluate(() => window.__timelines.filter((t) => t.op === 'fit').map((t) => t.stages));
  assert(fits.length === 2 && fits.every((stages) => stages.includes('file read')), `the fits' timelines: ${JSON.stringify(fits)}`);
  await context.close();
});

test('a long log is parsed by two workers and gives the CLI parameters to 1e-9', async (browser) => {
  // About 10 MB: above the size from which the compute worker shares the parse with its helper
  // (web/parse-helper.js), in chunks of 8 MB (the first of 2 MB fixes the layout).
  const longCsv = simulateFile('long.csv', ['--seed', '13', '--samples', '70000']);
  assert(statSync(longCsv).size > 8 * 1024 * 1024, `long.csv is ${statSync(longCsv).size} bytes`);
  run(['fit', longCsv, '--out', path.join(work, 'long.json')], { stdio: ['ignore', 'ignore', 'inherit'] });
  const longReport = JSON.parse(readFileSync(path.join(work, 'long.json'), 'utf8'));
  const { page, context } = await timedPage(browser);
  const before = await openFile(page, longCsv);
  await waitFit(page, before);
  assertParamsEqualReport(await params(page), longReport);
  const stages = await page.evaluate(() => window.__timelines.filter((t) => t.op === 'fit').flatMap((t) => t.stages));
  const parsed = stages.find((stage) => stage.startsWith('parsed in'));
  const [, chunks, byHelper] = (parsed || '').match(/parsed in (\d+) chunks, (\d+) by the helper/) || [];
  assert(Number(byHelper) >= 1 && Number(byHelper) < Number(chunks), `the parse: ${parsed}`);
  await context.close();
});

// The page cannot be made to kill its nested parse helper, so this test runs the compute
// worker's own `Pieces` (web/parse-helper.js) and wasm build (web/pkg) in Node, with a stand-in
// helper that answers some slices and then fails every call, as a helper that died would. The
// slices it failed must be read again from the file and parsed by the worker, and the fit must
// equal the fit of the whole file.
test('a parse helper that dies mid-file: its slices are read again, and the fit equals the whole file’s', async () => {
  const glue = await import(pathToFileURL(path.join(web, 'pkg', 'magcomp.js')).href);
  glue.initSync({ module: readFileSync(path.join(web, 'pkg', 'magcomp_bg.wasm')) });
  // The same module URL as parse-helper.js imports, so the same initialised instance.
  const { Pieces } = await import(pathToFileURL(path.join(web, 'parse-helper.js')).href);
  const file = simulateFile('dying-helper.csv', ['--seed', '14', '--samples', '30000']);
  const bytes = new Uint8Array(readFileSync(file));
  const name = 'dying-helper.csv';
  const request = { plot_buckets: 64 };
  const whole = JSON.parse(glue.fit(bytes, name, request).report_json);

  for (const answers of [0, 1, 2]) {
    const helper = {
      calls: 0,
      closed: false,
      parser: null,
      async start(fileName, fileRequest, start) {
        this.parser = new glue.PieceParser(fileName, fileRequest, start);
      },
      async parse(buffer, from, length) {
        this.calls += 1;
        const call = this.calls;
        await new Promise((resolve) => setTimeout(resolve, 2));
        if (this.closed || call > answers) throw new Error('the parse helper stopped (this test)');
        return this.parser.parse(new Uint8Array(buffer, from, length));
      },
      close() {
        this.closed = true;
        if (this.parser) this.parser.free();
        this.parser = null;
      },
    };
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
    for (let k = 0; k + 1 < cuts.length; k += 1) {
      assert(pieces.add(bytes.slice(cuts[k], cuts[k + 1]), cuts[k]), `slice ${k} was refused`);
      await new Promise((resolve) => setTimeout(resolve, 0));
    }
    assert(await pieces.finish(), 'the pieces could not be finished');
    pieces.close();
    const streamed = JSON.parse(glue.fit_stream(stream, null, false).report_json);
    const label = `a helper that answers ${answers} slice(s)`;
    assert(helper.closed, `${label}: the helper was not closed after it failed`);
    assert(helper.calls > answers, `${label}: it was asked ${helper.calls} time(s)`);
    assert(rereads.length >= 1 && rereads.length <= 2, `${label}: ${rereads.length} slices read again`);
    assert(pieces.byHelper === helper.calls && pieces.byHelper < pieces.chunks - 1,
      `${label}: ${pieces.byHelper} of ${pieces.chunks} slices given to the helper`);
    assert(JSON.stringify(streamed) === JSON.stringify(whole),
      `${label}: the report differs from the whole file's (params ${JSON.stringify(streamed.p)} against ${JSON.stringify(whole.p)})`);
  }
});

test('a log dropped on the page (synthetic drop event) fits the same', async (browser) => {
  const { page, context } = await newPage(browser, { origin: new URL(base).origin });
  await page.goto(base);
  await ready(page);
  const before = await fittedCount(page);
  await page.evaluate(({ text, name }) => {
    const transfer = new DataTransfer();
    transfer.items.add(new File([text], name, { type: 'text/csv' }));
    const zone = document.querySelector('[data-testid=drop-zone]');
    zone.dispatchEvent(new DragEvent('dragover', { dataTransfer: transfer, bubbles: true, cancelable: true }));
    zone.dispatchEvent(new DragEvent('drop', { dataTransfer: transfer, bubbles: true, cancelable: true }));
  }, { text: readFileSync(simCsv, 'utf8'), name: 'sim.csv' });
  await waitFit(page, before);
  assertParamsEqualReport(await params(page), cliReport);
  await context.close();
});

test('a mapping overridden by the user is used, and remembered for the same columns', async (browser) => {
  const { page, context } = await newPage(browser, { origin: new URL(base).origin });
  await page.goto(base);
  await ready(page);
  await page.setInputFiles('[data-testid=file-input]', renamedCsv);
  await page.waitForSelector('#map-mag_x');
  // Whatever the guess made of ch_a, ch_b, ch_c, set them explicitly.
  const columns = await page.$$eval('#map-mag_x option', (options) => options.map((o) => [o.value, o.textContent]));
  const value = (name) => columns.find(([, text]) => text === name)[0];
  await page.waitForFunction(() => document.querySelector('[data-testid=status]').dataset.state !== 'busy');
  for (const [role, name] of [['mag_x', 'ch_a'], ['mag_y', 'ch_b'], ['mag_z', 'ch_c']]) {
    await page.selectOption(`#map-${role}`, value(name));
  }
  await page.waitForFunction(() => document.querySelector('#map-mag_z').classList.contains('changed') && document.querySelector('[data-testid=status]').dataset.state !== 'busy' && document.querySelector('#sanity').dataset.level === 'ok');
  await page.locator('#step-mapping').screenshot({ path: path.join(shots, 'mapping-override.png') });
  const before = await fittedCount(page);
  await page.click('[data-testid=fit-button]');
  await waitFit(page, before);
  assertParamsEqualReport(await params(page), cliReport);

  // A wrong unit shows at once in the sanity line.
  await page.selectOption('#map-mag_unit', 'ut');
  await page.waitForFunction(() => document.querySelector('#sanity').dataset.level === 'error');
  assert((await page.textContent('#sanity')).includes('unit'), 'the sanity line does not point at the unit');
  await page.selectOption('#map-mag_unit', '');
  await page.waitForFunction(() => document.querySelector('#sanity').dataset.level === 'ok');

  // A second visit with a file of the same columns opens with the remembered mapping and fits.
  const second = await context.newPage();
  watch(second);
  await second.goto(base);
  await ready(second);
  const fits = await openFile(second, renamedCsv);
  await waitFit(second, fits);
  assertParamsEqualReport(await params(second), cliReport);
  await second.waitForFunction(() => document.querySelector('[data-testid=status]').dataset.state !== 'busy' && document.querySelector('#map-mag_x'));
  const status = await second.textContent('[data-testid=status]');
  assert(status.includes('last time'), `the remembered mapping was not announced: ${status}`);
  await context.close();
});

test('a survey log without position asks for the site and date, then fits against IGRF there', async (browser) => {
  const { page, context } = await newPage(browser, { origin: new URL(base).origin });
  await page.goto(base);
  await ready(page);
  await mark(page);
  await page.setInputFiles('[data-testid=file-input]', surveyCsv);
  const status = await settled(page);
  assert(status.includes('site and date') && await page.$eval('[data-testid=status]', (el) => el.dataset.state === 'warning'), `status: ${status}`);
  assert(await page.isChecked('#ref-igrf_site'), 'IGRF at a site is not the selected reference');
  await page.fill('#ref-lat', '28.2');
  await page.fill('#ref-lon', '112.9');
  await page.fill('#ref-height', '50');
  await page.fill('#ref-time', '2015.0');
  await page.press('#ref-time', 'Tab');
  await page.waitForFunction(() => document.querySelector('#ref-igrf-value').textContent.includes('IGRF-14 there'));
  const before = await fittedCount(page);
  await page.click('[data-testid=fit-button]');
  await waitFit(page, before);
  assertParamsEqualReport(await params(page), surveyReport);
  await page.locator('#step-reference').screenshot({ path: path.join(shots, 'survey-reference.png') });
  await context.close();
});

test('the report and the compensated CSV download and parse', async (browser) => {
  const { page, context } = await newPage(browser, { origin: new URL(base).origin });
  await page.goto(base);
  await ready(page);
  const before = await openFile(page, simCsv);
  await waitFit(page, before);
  const [reportDownload] = await Promise.all([page.waitForEvent('download'), page.click('[data-testid=report-download]')]);
  const reportPath = path.join(work, 'page-report.json');
  await reportDownload.saveAs(reportPath);
  const report = JSON.parse(readFileSync(reportPath, 'utf8'));
  assert(JSON.stringify(shape(report)) === JSON.stringify(shape(cliReport)), 'the page report does not have the CLI report layout');
  assertParamsEqualReport(await params(page), report, 0);
  assert(report.schema === cliReport.schema, 'schema differs');

  const [csvDownload] = await Promise.all([page.waitForEvent('download', { timeout: FIT_TIMEOUT }), page.click('[data-testid=csv-download]')]);
  const csvPath = path.join(work, 'page-compensated.csv');
  await csvDownload.saveAs(csvPath);
  const lines = readFileSync(csvPath, 'utf8').trim().split('\n');
  const header = lines[0].split(',');
  for (const column of ['comp_x_nt', 'comp_y_nt', 'comp_z_nt', 'comp_f_nt']) assert(header.includes(column), `no ${column} column`);
  assert(lines.length === 1501, `${lines.length - 1} data rows, not 1500`);
  const f = header.indexOf('comp_f_nt');
  assert(lines.slice(1).every((line) => Number.isFinite(Number(line.split(',')[f]))), 'a compensated magnitude is not a number');
  await context.close();
});

test('a saved model applies to another log', async (browser) => {
  const { page, context } = await newPage(browser, { origin: new URL(base).origin });
  await page.goto(base);
  await ready(page);
  await page.setInputFiles('[data-testid=apply-model]', path.join(work, 'r.json'));
  await page.setInputFiles('[data-testid=apply-log]', otherCsv);
  const [download] = await Promise.all([page.waitForEvent('download', { timeout: FIT_TIMEOUT }), page.click('[data-testid=apply-button]')]);
  const out = path.join(work, 'applied.csv');
  await download.saveAs(out);
  const expected = run(['apply', '--model', path.join(work, 'r.json'), otherCsv], { stdio: ['ignore', 'pipe', 'ignore'] }).toString();
  // Native and wasm builds may differ in the last bits of sin and cos, so numbers are compared
  // to 1e-9 relative, everything else exactly.
  const got = readFileSync(out, 'utf8').split('\n');
  const want = expected.split('\n');
  assert(got.length === want.length, `${got.length} lines from the page, ${want.length} from \`magcomp apply\``);
  assert(got[0] === want[0], `headers differ:\n  page: ${got[0]}\n  CLI:  ${want[0]}`);
  for (let i = 1; i < got.length; i += 1) {
    const a = got[i].split(',');
    const b = want[i].split(',');
    const same = a.length === b.length && a.every((cell, j) => cell === b[j] || Math.abs(Number(cell) - Number(b[j])) <= 1e-9 * Math.max(1, Math.abs(Number(b[j]))));
    assert(same, `the applied CSV differs from \`magcomp apply\` at line ${i + 1}:\n  page: ${got[i]}\n  CLI:  ${want[i]}`);
  }
  assert((await page.textContent('[data-testid=apply-summary]')).includes('nT RMS'), 'no before/after summary');
  await context.close();
});

test('a broken file shows the crate’s error in the status area', async (browser) => {
  const { page, context } = await newPage(browser, { origin: new URL(base).origin });
  await page.goto(base);
  await ready(page);
  for (const file of [brokenCsv, brokenBin]) {
    await mark(page);
    await page.setInputFiles('[data-testid=file-input]', file);
    const text = await settled(page);
    assert(text.includes(path.basename(file)), `the status does not name the file: ${text}`);
    assert(await page.$eval('[data-testid=status]', (el) => el.dataset.state === 'error'), `not shown as an error: ${text}`);
    // The page says what `magcomp fit` says about the same file (its one stderr line, without
    // the `magcomp: error: ` prefix); the CLI runs beside the file, so both name it alike.
    const cli = cliError(['fit', path.basename(file)]);
    assert(text.includes(cli), `the page's message differs from \`magcomp fit\`:\n  page: ${text}\n  CLI:  ${cli}`);
  }
  await screenshot(page, 'broken-file');
  await context.close();
});

test('a log changed on disk after it was opened says so, and fits again once opened again', async (browser) => {
  const { page, context } = await newPage(browser, { origin: new URL(base).origin });
  await page.goto(base);
  await ready(page);
  // A copy of the simulated log, opened and fitted; the page reads the File for the worker.
  const file = path.join(work, 'changed.csv');
  writeFileSync(file, readFileSync(simCsv));
  await waitFit(page, await openFile(page, file));
  // Once the worker has freed the bytes (1.5 s after the last request), a fit reads the File
  // again; a File changed on disk since it was chosen cannot be read any more.
  await page.waitForTimeout(2500);
  writeFileSync(file, `${readFileSync(simCsv, 'utf8')}\n`);
  await mark(page);
  await page.click('[data-testid=fit-button]');
  const text = await settled(page);
  assert(await page.$eval('[data-testid=status]', (el) => el.dataset.state === 'error'), `not shown as an error: ${text}`);
  assert(/changed\.csv could not be read any more/.test(text) && /Open it again/.test(text), `the status does not say what to do: ${text}`);
  // Opened again, the same file fits.
  await waitFit(page, await openFile(page, file));
  assertParamsEqualReport(await params(page), cliReport);
  await context.close();
});

test('real autopilot logs open and fit the simplest model their motion determines', async (browser) => {
  // Real files that nobody on the project wrote live beside the project, not in it.
  const shared = path.join(root, '..', 'shared', 'data');
  const ulog = path.join(shared, 'ulog', 'sample_log_small.ulg');
  const dataflash = path.join(shared, 'dataflash', 'sample_ac364.bin');
  if (!existsSync(ulog) || !existsSync(dataflash)) throw new Skip(`no ${path.relative(root, shared)} beside the project`);
  const { page, context } = await newPage(browser, { origin: new URL(base).origin });
  await page.goto(base);
  await ready(page);
  for (const file of [ulog, dataflash]) {
    await mark(page);
    await page.setInputFiles('[data-testid=file-input]', file);
    // Both logs barely move: the data determine only the simplest models, and the page shows the
    // one chosen, with a validated error below the raw one.
    const status = await settled(page);
    assert(status.includes('model: vector error') && await page.$eval('[data-testid=status]', (el) => el.dataset.state !== 'error'), `${path.basename(file)}: ${status}`);
    const vector = (row) => page.getAttribute(`[data-testid=candidates-table] tr.${row}`, 'data-validated-vector-nt').then(Number);
    const [validated, raw] = [await vector('chosen'), await vector('raw')];
    assert(validated < raw, `${path.basename(file)}: validated ${validated} nT, raw ${raw} nT`);
    assert(await page.$('#map-mag_instance'), 'no magnetometer choice for a binary log');
  }
  // The PX4 log's magnetometer mounting is wrong; the sanity line says so.
  await mark(page);
  await page.setInputFiles('[data-testid=file-input]', ulog);
  await settled(page);
  await page.waitForFunction(() => document.querySelector('#sanity').dataset.level === 'warning' && document.querySelector('#sanity').textContent.includes('inclination'), null, { timeout: FIT_TIMEOUT });
  await page.locator('#step-mapping').screenshot({ path: path.join(shots, 'ulog-mapping.png') });
  await context.close();
});

test('cancel stops a long fit and the next fit works', async (browser) => {
  const big = simulateFile('big.csv', ['--seed', '5', '--samples', '400000']);
  const { page, context } = await newPage(browser, { origin: new URL(base).origin });
  await page.goto(base);
  await ready(page);
  await page.setInputFiles('[data-testid=file-input]', big);
  await page.waitForFunction(() => !document.querySelector('[data-testid=cancel-button]').disabled);
  await page.click('[data-testid=cancel-button]');
  await page.waitForFunction(() => document.querySelector('[data-testid=status]').textContent.toLowerCase().includes('cancelled'));
  assert(await page.$eval('[data-testid=cancel-button]', (b) => b.disabled), 'cancel is still enabled after cancelling');
  await screenshot(page, 'cancelled');
  // A fresh worker takes over: the small file fits.
  const before = await openFile(page, simCsv);
  await waitFit(page, before);
  assertParamsEqualReport(await params(page), cliReport);
  await context.close();
});

test('a compute worker that dies is replaced and the next fit works', async (browser) => {
  const { page, context } = await newPage(browser, { origin: new URL(base).origin });
  await page.goto(base);
  await ready(page);
  const worker = page.workers()[0];
  assert(worker, 'no compute worker');
  // An uncaught error inside the worker stands in for a worker that crashed.
  await worker.evaluate(() => setTimeout(() => { throw new Error('simulated crash'); }, 0));
  await page.waitForFunction(() => document.querySelector('[data-testid=status]').textContent.includes('restarted'), null, { timeout: 10_000 });
  // That error is expected here; the console check at the end must not count it.
  const index = consoleProblems.findIndex((line) => line.includes('simulated crash'));
  if (index >= 0) consoleProblems.splice(index, 1);
  const before = await openFile(page, simCsv);
  await waitFit(page, before);
  assertParamsEqualReport(await params(page), cliReport);
  await context.close();
});

test('the page works at 480 px wide and from the keyboard', async (browser) => {
  const { page, context } = await newPage(browser, { viewport: { width: 480, height: 900 }, origin: new URL(base).origin });
  await page.goto(base);
  await ready(page);
  await page.focus('[data-testid=demo-button]');
  const before = await fittedCount(page);
  await page.keyboard.press('Enter');
  await waitFit(page, before);
  const fits = await page.waitForFunction(() => document.documentElement.scrollWidth <= document.documentElement.clientWidth, null, { timeout: 5000 }).then(() => true, () => false);
  const overflow = await page.evaluate(() => document.documentElement.scrollWidth - document.documentElement.clientWidth);
  assert(fits, `the page is ${overflow} px wider than a 480 px window`);
  const unlabeled = await page.$$eval('input, select, button', (elements) => elements
    .filter((e) => !e.hidden && e.type !== 'hidden' && e.getClientRects().length)
    .filter((e) => !((e.labels && e.labels.length) || e.getAttribute('aria-label') || (e.tagName === 'BUTTON' && e.textContent.trim())))
    .map((e) => e.id || e.outerHTML.slice(0, 60)));
  assert(unlabeled.length === 0, `controls without a label: ${unlabeled.join(', ')}`);
  await screenshot(page, 'demo-480', { fullPage: true });
  await context.close();
});

test('the embed snippet renders in a narrow documentation column', async (browser) => {
  const docs = mkdtempSync(path.join(work, 'docs-'));
  symlinkSync(web, path.join(docs, 'magcomp'));
  const snippet = readFileSync(path.join(root, 'tests', 'e2e', 'embed-snippet.html'), 'utf8');
  writeFileSync(path.join(docs, 'index.html'), `<!doctype html><html lang="en"><head><meta charset="utf-8"><title>Docs</title><link rel="icon" href="data:,"></head>
<body style="font-family: sans-serif"><main style="width: 480px; margin: 0 auto"><h1>Calibrating the compass</h1><p>Try it here:</p>
${snippet}
</main></body></html>`);
  const docsServer = await serve({ root: docs, port: 0 });
  try {
    const { page, context } = await newPage(browser, { origin: new URL(docsServer.url).origin });
    await page.goto(docsServer.url);
    const frameElement = await page.waitForSelector('iframe');
    const frame = await frameElement.contentFrame();
    await frame.waitForSelector('body.embed[data-ready="1"]', { timeout: 30_000 });
    const box = await frameElement.boundingBox();
    assert(box.width <= 480 && box.width > 300, `the embedded page is ${box.width} px wide`);
    const before = Number(await frame.evaluate(() => document.body.dataset.fitted || 0));
    await frame.click('[data-testid=demo-button]');
    await frame.waitForFunction((n) => Number(document.body.dataset.fitted || 0) > n, before, { timeout: FIT_TIMEOUT });
    // Charts follow their column's width one frame after it changes; give the layout a moment.
    const fits = await frame.waitForFunction(() => document.documentElement.scrollWidth <= document.documentElement.clientWidth, null, { timeout: 5000 }).then(() => true, () => false);
    if (!fits) {
      const widest = await frame.evaluate(() => {
        const limit = document.documentElement.clientWidth;
        return [...document.querySelectorAll('body *')].filter((e) => e.getBoundingClientRect().right > limit + 1).slice(0, 5).map((e) => `${e.tagName.toLowerCase()}#${e.id}.${e.className} right=${e.getBoundingClientRect().right.toFixed(0)}`);
      });
      throw new Error(`the embedded page overflows its ${await frame.evaluate(() => document.documentElement.clientWidth)} px column: ${widest.join(', ')}`);
    }
    await page.waitForFunction(() => document.querySelector('iframe').getBoundingClientRect().height > 1500, null, { timeout: 10_000 });
    await screenshot(page, 'embed', { fullPage: true });
    await context.close();
  } finally {
    docsServer.server.closeAllConnections();
    docsServer.server.close();
  }
});

test('the single-file build fits from file:// with no server', async (browser) => {
  const file = pathToFileURL(path.join(web, 'dist', 'magcomp.html')).href;
  const { page, context } = await newPage(browser);
  await page.goto(file);
  await ready(page);
  let before = await fittedCount(page);
  await page.click('[data-testid=demo-button]');
  await waitFit(page, before);
  before = await openFile(page, simCsv);
  await waitFit(page, before);
  assertParamsEqualReport(await params(page), cliReport);
  await screenshot(page, 'single-file');
  await context.close();
});

test('after one visit the page reloads and fits with the server stopped', async (browser) => {
  const offline = await serve({ root: web, port: 0 });
  const { page, context } = await newPage(browser, { origin: new URL(offline.url).origin });
  await page.goto(offline.url);
  await ready(page);
  await page.evaluate(async () => {
    await navigator.serviceWorker.ready;
    if (!navigator.serviceWorker.controller) await new Promise((resolve) => navigator.serviceWorker.addEventListener('controllerchange', resolve, { once: true }));
  });
  offline.server.closeAllConnections();
  await new Promise((resolve) => offline.server.close(resolve));
  await page.reload();
  await ready(page);
  const before = await fittedCount(page);
  await page.click('[data-testid=demo-button]');
  await waitFit(page, before);
  await page.goto(`${offline.url}?embed=1`);
  await ready(page);
  await screenshot(page, 'offline');
  await context.close();
});

// ---------------------------------------------------------------------------------------------
// The model ladder on the page (issue 8): the candidate table, the controls of step 4, excluded
// segments, the lag, the regressor plot, heading metrics, and several logs fitted together.
// Each of these tests also fails on any console error or warning of its own pages.

/** The demo's scenario as `magcomp simulate` flags; web/app.js `DEMO` is the same scenario. */
const DEMO_ARGS = ['--trajectory', 'yaw_tilt', '--tilt-deg', '20', '--rate-hz', '10', '--samples', '3000', '--seed', '3',
  '--time-lag-s', '0.04', '--current-k-nt-per-a', '25,-15,40', '--spike-fraction', '0.01', '--spike-nt', '3000', '--crash-s', '200,5'];

let modelFilesMade = null;
/** The demo's log, its truth and CLI fits of it, and two logs of one vehicle; made once. */
function modelFiles() {
  if (modelFilesMade) return modelFilesMade;
  const fitReport = (name, files, flags = []) => {
    const out = path.join(work, name);
    run(['fit', ...files, ...flags, '--out', out], { stdio: ['ignore', 'ignore', 'inherit'] });
    return JSON.parse(readFileSync(out, 'utf8'));
  };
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

function assertNoConsoleProblemsSince(start) {
  const fresh = consoleProblems.slice(start);
  assert(fresh.length === 0, `console:\n  ${fresh.join('\n  ')}`);
}

/** The cells of the model terms table: `k[name][i]`, `time_lag_s`, `reference_yaw_deg`. */
async function modelTerms(page) {
  return page.$$eval('[data-testid=model-terms-table] td[data-param]', (cells) => Object.fromEntries(cells.map((c) => [c.dataset.param, Number(c.dataset.value)])));
}

async function candidateRows(page) {
  return page.$$eval('[data-testid=candidates-table] tbody tr[data-candidate]', (rows) => rows.map((r) => ({ id: r.dataset.candidate, verdict: r.dataset.verdict, highlighted: r.classList.contains('chosen') })));
}

function close(got, want, tolerance, what) {
  assert(Math.abs(got - want) <= tolerance, `${what}: page ${got}, expected ${want} ± ${tolerance}`);
}

/** Fits again with whatever step 4 now says and waits for the result. */
async function fitAgain(page) {
  const before = await fittedCount(page);
  await page.click('[data-testid=fit-button]');
  await waitFit(page, before);
}

/**
 * The time spans shaded on a time plot, read from its canvas: runs of pixel columns holding the
 * band colour, converted to the x axis through the plotting area's box and the data's time range.
 */
async function shadedSpans(page, testid, [t0, t1]) {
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

test('model: the demo shows the candidates, the chosen model and why, with the lag, current and crash of its truth', async (browser) => {
  const since = consoleProblems.length;
  const { demoCsv, demoTruth, demoReport } = modelFiles();
  const { page, context } = await newPage(browser, { origin: new URL(base).origin });
  await page.goto(base);
  await ready(page);
  const before = await fittedCount(page);
  await page.click('[data-testid=demo-button]');
  await waitFit(page, before);
  // The page simulated the same log as the CLI with DEMO_ARGS, so the CLI's truth is its truth.
  const [logDownload] = await Promise.all([page.waitForEvent('download'), page.click('[data-testid=log-download]')]);
  const logPath = path.join(work, 'page-demo.csv');
  await logDownload.saveAs(logPath);
  // Native and wasm sin and cos may differ in the last bits, so numbers agree to 1e-9 relative.
  const pageLines = readFileSync(logPath, 'utf8').trim().split('\n');
  const cliLines = readFileSync(demoCsv, 'utf8').trim().split('\n');
  const sameLog = pageLines.length === cliLines.length && pageLines[0] === cliLines[0] && pageLines.every((line, i) => {
    const a = line.split(',');
    const b = cliLines[i].split(',');
    return a.length === b.length && a.every((cell, j) => cell === b[j] || Math.abs(Number(cell) - Number(b[j])) <= 1e-9 * Math.max(1, Math.abs(Number(b[j]))));
  });
  assert(sameLog, 'the demo log differs from `magcomp simulate` with DEMO_ARGS: update DEMO_ARGS or DEMO in web/app.js');

  // The candidate table: the CLI's ladder, in its order, with the chosen row highlighted.
  const rows = await candidateRows(page);
  assert(rows.map((r) => r.id).join() === demoReport.candidates.map((c) => c.id).join(), `candidates ${rows.map((r) => r.id).join(', ')}; CLI ${demoReport.candidates.map((c) => c.id).join(', ')}`);
  const chosen = rows.filter((r) => r.verdict === 'chosen');
  assert(chosen.length === 1 && chosen[0].highlighted && rows.filter((r) => r.highlighted).length === 1, `chosen rows: ${JSON.stringify(chosen)}`);
  // The truth has a general A_sm (misalignment), a battery-current term and a lag: all three.
  assert(chosen[0].id === 'full+battery_current_a+lag', `the demo chose ${chosen[0].id}, not full+battery_current_a+lag`);
  const why = await page.textContent('[data-testid=chosen-reason]');
  assert(why.includes(demoReport.validation.rule), `the selection rule is not shown: ${why}`);
  assert((await page.textContent('[data-testid=chosen-model]')).includes('Validated vector error'), 'the chosen model has no validated error');
  const header = await page.textContent('[data-testid=candidates-table] thead');
  for (const word of ['unknowns', 'in-sample', 'validated', 'vector', '|B|', 'heading', 'verdict', 'reason']) assert(header.includes(word), `the candidate table has no ${word} column`);

  // The parameters: the CLI's to 1e-9, and the truth within what the noise allows.
  assertParamsEqualReport(await params(page), demoReport);
  const terms = await modelTerms(page);
  close(terms.time_lag_s, demoReport.model.time_lag_s, 1e-9, 'time lag against the CLI');
  // The issue's criterion: the lag to 1 ms on 10 Hz data.
  close(terms.time_lag_s, demoTruth.time_lag_s, 1e-3, 'time lag against the truth');
  demoTruth.current_k_nt_per_a.forEach((k, i) => {
    // 2 %: the issue's criterion for current coefficients with 20 A swings.
    close(terms[`k[battery_current_a][${i}]`], k, 0.02 * Math.abs(k), `K battery_current_a ${i} against the truth`);
  });
  assert(await page.$('[data-testid=model-terms-table] td[data-param=time_lag_s] [data-se]'), 'the lag has no standard error');
  assert((await page.textContent('[data-testid=summary-lag]')).includes('ms ±'), 'the summary does not give the lag with its standard error');

  // Heading error before and after, in-sample and validated, in the summary.
  const heading = await page.$eval('[data-testid=heading-metrics]', (el) => ({ ...el.dataset, text: el.textContent }));
  assert(heading.text.includes('validated') && heading.text.includes('in-sample'), `heading metrics: ${heading.text}`);
  close(Number(heading.validated), demoReport.heading.after_validated_rms_deg, 1e-9, 'validated heading error against the CLI');
  // 5 nT of noise in a 35 000 nT horizontal field is about 0.01°; the raw heading error is degrees.
  assert(Number(heading.validated) < 0.05 && Number(heading.before) > 1, `heading error ${heading.before}° → ${heading.validated}° validated`);
  assert(await page.isVisible('[data-testid=plot-heading] .uplot'), 'no heading error plot');

  // The crash (200 s for 5 s) is an excluded segment, listed and shaded.
  const segments = await page.$$eval('[data-testid=excluded-segments] tr[data-start]', (trs) => trs.map((tr) => ({ start: Number(tr.dataset.start), end: Number(tr.dataset.end), samples: Number(tr.dataset.samples) })));
  assert(segments.length === demoReport.excluded_segments.length, `${segments.length} segments listed, the CLI has ${demoReport.excluded_segments.length}`);
  // The first rows are listed with the result and the rest once the plots are drawn (a task of
  // their own); the demo has more than the first rows, so this is the later list.
  assert(segments.length > 12 && await page.getAttribute('[data-testid=excluded-segments]', 'data-listed') === 'all', `the excluded segments are listed ${await page.getAttribute('[data-testid=excluded-segments]', 'data-listed')}`);
  const [crashStart, crashLength] = [200, 5];
  const crash = segments.find((s) => s.samples >= 40);
  // Half a second: the crash's first and last samples may sit inside the robust threshold.
  assert(crash && Math.abs(crash.start - crashStart) <= 0.5 && Math.abs(crash.end - (crashStart + crashLength)) <= 0.5, `no excluded segment for the crash: ${JSON.stringify(segments.filter((s) => s.samples > 1))}`);
  assert(Number(await page.getAttribute('[data-testid=plot-x]', 'data-bands')) === segments.length, 'the time plot does not shade every segment');
  const spans = await shadedSpans(page, 'plot-x', [0, 299.9]);
  const widest = spans.reduce((a, s) => (s[1] - s[0] > a[1] - a[0] ? s : a), [0, 0]);
  // Two seconds: a pixel column of a ~600 px plot spans half a second of this 300 s log.
  assert(Math.abs(widest[0] - crashStart) <= 2 && Math.abs(widest[1] - (crashStart + crashLength)) <= 2, `the widest shaded span is ${widest.map((t) => t.toFixed(1)).join('–')} s, not the crash`);
  await page.waitForSelector('[data-testid=window-plot] .uplot');

  // The residual against the battery current, before and after its term.
  await page.waitForSelector('[data-testid=regressor-plot-battery_current_a] .uplot canvas');
  assert((await page.textContent('[data-testid=regressor-plot-battery_current_a]')).includes('before'), 'the regressor plot has no before/after legend');
  // The truth table names the lag and the current too.
  assert((await page.textContent('[data-testid=truth-current]')).includes('true [25, −15, 40]'), 'the truth of the current is not shown');

  await page.locator('#model').screenshot({ path: path.join(shots, 'model-ladder.png') });
  await page.locator('[data-testid=plot-x]').screenshot({ path: path.join(shots, 'excluded-shading.png') });
  await page.locator('[data-testid=regressor-plot-battery_current_a]').screenshot({ path: path.join(shots, 'regressor-plot.png') });
  await screenshot(page, 'model-demo-full', { fullPage: true });
  await context.close();
  assertNoConsoleProblemsSince(since);
});

test('model: the controls of step 4 force the model, lag, regressors and robust weights like the CLI flags', async (browser) => {
  const since = consoleProblems.length;
  const { demoCsv, demoReport, offsetsReport, plainReport, currentReport, yawReport } = modelFiles();
  const { page, context } = await newPage(browser, { origin: new URL(base).origin });
  await page.goto(base);
  await ready(page);
  const before = await openFile(page, demoCsv);
  await waitFit(page, before);
  assertParamsEqualReport(await params(page), demoReport);
  // Step 4 appears once the crate has described the file, which follows the first fit.
  await page.waitForSelector('[data-testid=model-select]', { state: 'visible', timeout: FIT_TIMEOUT });
  for (const id of ['model-select', 'regressor-select', 'time-lag-input', 'reference-yaw-select', 'robust-toggle', 'regressor-battery_current_a']) {
    assert(await page.isVisible(`[data-testid=${id}]`), `no visible data-testid=${id}`);
  }

  // --model offsets: A_sm is the identity and every candidate is an offsets one.
  await page.selectOption('[data-testid=model-select]', 'offsets');
  await fitAgain(page);
  assertParamsEqualReport(await params(page), offsetsReport);
  const offsets = await params(page);
  for (let i = 0; i < 3; i += 1) for (let j = 0; j < 3; j += 1) assert(offsets[`a_sm[${i}][${j}]`] === (i === j ? 1 : 0), `a_sm[${i}][${j}] = ${offsets[`a_sm[${i}][${j}]`]} in the offsets model`);
  const rows = await candidateRows(page);
  assert(rows.every((r) => r.id.startsWith('offsets')), `candidates of a forced offsets fit: ${rows.map((r) => r.id).join(', ')}`);
  const chosen = rows.find((r) => r.verdict === 'chosen');
  assert(chosen.id === offsetsReport.candidates.find((c) => c.verdict === 'chosen').id && chosen.id !== 'full+battery_current_a+lag', `chosen ${chosen.id}`);
  assert((await page.textContent('[data-testid=chosen-reason]')).includes('Forced by the fit settings: model offsets'), 'the forced model is not said');
  assert(await page.getAttribute('[data-testid=params-table]', 'data-kind') === 'offsets', 'the parameters table is not marked offsets');

  // --model full --time-lag 0 --regressor none --no-robust: plain least squares of the paper.
  await page.selectOption('[data-testid=model-select]', 'full');
  await page.fill('[data-testid=time-lag-input]', '0');
  await page.selectOption('[data-testid=regressor-select]', 'none');
  await page.uncheck('[data-testid=robust-toggle]');
  await fitAgain(page);
  assertParamsEqualReport(await params(page), plainReport);
  const plainTerms = await modelTerms(page);
  assert(plainTerms.time_lag_s === 0 && !Object.keys(plainTerms).some((k) => k.startsWith('k[')), `terms of the plain fit: ${JSON.stringify(plainTerms)}`);
  assert((await candidateRows(page)).map((r) => r.id).join() === plainReport.candidates.map((c) => c.id).join(), 'the plain fit has other candidates than the CLI');
  assert(await page.getAttribute('[data-testid=excluded-segments]', 'data-count') === '0', 'segments were excluded with robust weights off');
  assert((await page.textContent('[data-testid=robust-summary]')).includes('off'), 'the robust summary does not say it was off');
  assert(!(await page.$('[data-testid=regressor-plot-battery_current_a]')), 'a regressor plot without a regressor');
  assert((await page.textContent('[data-testid=summary-lag]')).includes('off'), 'the summary does not say the lag is off');

  // --regressor battery_current_a --time-lag 0.04: the ticked regressor and a fixed lag.
  await page.selectOption('[data-testid=model-select]', 'auto');
  await page.fill('[data-testid=time-lag-input]', '0.04');
  await page.selectOption('[data-testid=regressor-select]', 'chosen');
  await page.check('[data-testid=regressor-battery_current_a]');
  await page.check('[data-testid=robust-toggle]');
  await fitAgain(page);
  assertParamsEqualReport(await params(page), currentReport);
  const terms = await modelTerms(page);
  close(terms.time_lag_s, 0.04, 0, 'the fixed lag');
  currentReport.model.regressors[0].coefficients_nt.forEach((k, i) => close(terms[`k[battery_current_a][${i}]`], k, 1e-9 * Math.max(1, Math.abs(k)), `K ${i} against the CLI`));
  await page.locator('#step-fit').screenshot({ path: path.join(shots, 'model-controls.png') });

  // --reference-yaw auto: the rotation is offered as a candidate (the demo has none to find).
  await page.fill('[data-testid=time-lag-input]', 'auto');
  await page.selectOption('[data-testid=regressor-select]', 'auto');
  await page.selectOption('[data-testid=reference-yaw-select]', 'auto');
  await fitAgain(page);
  assertParamsEqualReport(await params(page), yawReport);
  assert((await candidateRows(page)).some((r) => r.id.endsWith('+yaw')), 'no candidate with the reference rotation');
  close((await modelTerms(page)).reference_yaw_deg, yawReport.model.reference_yaw_deg, 1e-9, 'reference rotation against the CLI');

  // A lag that is not a number is refused before anything is fitted, with what to type.
  await page.fill('[data-testid=time-lag-input]', 'soon');
  await page.click('[data-testid=fit-button]');
  await page.waitForFunction(() => document.querySelector('[data-testid=status]').dataset.state === 'error');
  assert((await page.textContent('[data-testid=status]')).includes('time lag'), 'the status does not name the time lag');
  await context.close();
  assertNoConsoleProblemsSince(since);
});

test('model: several logs of one vehicle, opened or dropped together, fit one model with a lag each', async (browser) => {
  const since = consoleProblems.length;
  const { flightA, flightB, multiReport } = modelFiles();
  const { page, context } = await newPage(browser, { origin: new URL(base).origin });
  await page.goto(base);
  await ready(page);
  let before = await fittedCount(page);
  await page.setInputFiles('[data-testid=file-input]', [flightA, flightB]);
  await waitFit(page, before);
  assert(multiReport.inputs.length === 2, 'the CLI did not fit two inputs');
  assertParamsEqualReport(await params(page), multiReport);
  const inputs = await page.$$eval('[data-testid=inputs-table] tbody tr', (trs) => trs.map((tr) => ({ name: tr.cells[0].textContent, lag: Number(tr.querySelector('[data-param^=time_lag_s]').dataset.value) })));
  assert(inputs.length === 2 && inputs[0].name === 'flight-a.csv' && inputs[1].name === 'flight-b.csv', `inputs: ${JSON.stringify(inputs)}`);
  inputs.forEach((input, i) => {
    close(input.lag, multiReport.inputs[i].time_lag_s, 1e-9, `lag of input ${i} against the CLI`);
    // Each flight's own simulated lag (20 and 60 ms), to the issue's 1 ms.
    close(input.lag, [0.02, 0.06][i], 1e-3, `lag of input ${i} against the truth`);
  });
  assert((await page.textContent('[data-testid=open-logs]')).includes('2 logs'), 'the open logs are not listed');
  assert((await page.textContent('[data-testid=summary]')).includes('flight-b.csv'), 'the summary does not name both files');
  // The plots show the first log, and the selector switches to the second.
  assert(await page.isVisible('[data-testid=input-select]'), 'no selector of the log shown');
  assert(await page.getAttribute('[data-testid=plots]', 'data-input') === '0', 'the plots do not show the first log');
  await page.selectOption('[data-testid=input-select]', '1');
  await page.waitForFunction(() => document.querySelector('[data-testid=plots]').dataset.input === '1' && document.querySelector('[data-testid=plot-x] .uplot'));
  await page.locator('#results').screenshot({ path: path.join(shots, 'multi-file.png') });
  // The compensated CSV is the shown log's, with its own lag.
  assert((await page.textContent('[data-testid=csv-download]')).includes('flight-b.csv'), 'the CSV button does not name the log shown');
  const [csvDownload] = await Promise.all([page.waitForEvent('download', { timeout: FIT_TIMEOUT }), page.click('[data-testid=csv-download]')]);
  assert(csvDownload.suggestedFilename() === 'flight-b-compensated.csv', `downloaded ${csvDownload.suggestedFilename()}`);
  const csvPath = path.join(work, 'multi-b-compensated.csv');
  await csvDownload.saveAs(csvPath);
  const lines = readFileSync(csvPath, 'utf8').trim().split('\n');
  const f = lines[0].split(',').indexOf('comp_f_nt');
  assert(lines.length === 1201 && f > 0, `${lines.length - 1} rows of flight-b, header ${lines[0]}`);
  // The lag takes the attitude from a neighbouring sample, so only the log's first or last sample
  // may lack a compensated magnitude; the rest are within 100 nT (20 σ of the 5 nT noise) of the
  // simulated 48 469 nT field.
  const bad = lines.slice(1).filter((line) => !(Math.abs(Number(line.split(',')[f]) - 48_469.4) < 100));
  assert(bad.length <= 1, `${bad.length} compensated magnitudes are not near the field, e.g. ${bad[0]}`);

  // Dropping both files does the same.
  before = await fittedCount(page);
  await page.evaluate((files) => {
    const transfer = new DataTransfer();
    for (const { text, name } of files) transfer.items.add(new File([text], name, { type: 'text/csv' }));
    const zone = document.querySelector('[data-testid=drop-zone]');
    zone.dispatchEvent(new DragEvent('drop', { dataTransfer: transfer, bubbles: true, cancelable: true }));
  }, [flightA, flightB].map((file) => ({ text: readFileSync(file, 'utf8'), name: path.basename(file) })));
  await waitFit(page, before);
  assertParamsEqualReport(await params(page), multiReport);
  assert((await page.$$('[data-testid=inputs-table] tbody tr')).length === 2, 'the dropped files are not two inputs');
  await context.close();
  assertNoConsoleProblemsSince(since);
});

// ---------------------------------------------------------------------------------------------
// The firmware export: the page's .param / .params files are the CLI's for the same report.

/** An ArduPilot `.param` file's `NAME,value` lines (comments skipped), as name → value text. */
function parseArduPilotParams(text) {
  const params = new Map();
  for (const line of text.split('\n')) {
    const trimmed = line.trim();
    if (!trimmed || trimmed.startsWith('#')) continue;
    const fields = trimmed.split(',');
    assert(fields.length === 2 && /^[A-Z0-9_]+$/.test(fields[0]) && Number.isFinite(Number(fields[1])), `not a NAME,value line: ${line}`);
    params.set(fields[0], fields[1]);
  }
  return params;
}

/** A QGroundControl `.params` file's rows `vehicle component name value type`, as name → row. */
function parseQgcParams(text) {
  const params = new Map();
  for (const line of text.split('\n')) {
    if (!line.trim() || line.startsWith('#')) continue;
    const fields = line.split('\t');
    assert(fields.length === 5 && /^\d+$/.test(fields[0]) && fields[1] === '1' && /^[A-Z0-9_]+$/.test(fields[2])
      && Number.isFinite(Number(fields[3])) && ['6', '9'].includes(fields[4]), `not a QGC parameter row: ${JSON.stringify(line)}`);
    params.set(fields[2], fields.slice(0, 2).concat(fields.slice(3)).join('\t'));
  }
  return params;
}

/** Clicks an export button and returns the downloaded file's name and text. */
async function downloadExport(page, testid) {
  const [download] = await Promise.all([page.waitForEvent('download', { timeout: FIT_TIMEOUT }), page.click(`[data-testid=${testid}]`)]);
  const file = path.join(work, `page-${download.suggestedFilename()}`);
  await download.saveAs(file);
  return { name: download.suggestedFilename(), text: readFileSync(file, 'utf8') };
}

function assertSameParams(page, cli, parse, what) {
  const [a, b] = [parse(page), parse(cli)];
  assert(a.size > 0, `${what}: the page's file has no parameters`);
  const differences = [...new Set([...a.keys(), ...b.keys()])].filter((k) => a.get(k) !== b.get(k)).map((k) => `${k}: page ${a.get(k)}, CLI ${b.get(k)}`);
  assert(differences.length === 0, `${what}: the page's parameters differ from \`magcomp export\`:\n  ${differences.join('\n  ')}`);
  assert(page === cli, `${what}: the page's file is not the CLI's text (the parameters agree, a header line differs)`);
}

test('real flights export ArduPilot and PX4 parameters equal to the CLI, with the loss and the existing calibration scored', async (browser) => {
  const since = consoleProblems.length;
  const flights = path.join(root, '..', 'shared', 'data', 'flights');
  const logs = [
    { file: path.join(flights, 'px4_190_fmuv3_esc_status.ulg'), firmware: 'px4', parse: parseQgcParams },
    { file: path.join(flights, 'ap437_uob_auto_2023-07-06.bin'), firmware: 'ardupilot', parse: parseArduPilotParams },
  ];
  const missing = logs.filter((l) => !existsSync(l.file));
  if (missing.length) throw new Skip(`no ${missing.map((l) => path.relative(root, l.file)).join(', ')} beside the project`);
  const { page, context } = await newPage(browser, { origin: new URL(base).origin });
  await page.goto(base);
  await ready(page);
  const numbers = [];
  for (const log of logs) {
    const label = path.basename(log.file);
    const before = await openFile(page, log.file);
    await waitFit(page, before);
    // The export runs in the worker: the main thread only draws two small tables meanwhile.
    await page.evaluate(() => {
      window.__longestTaskMs = 0;
      window.__exportStarted = performance.now();
      new PerformanceObserver((list) => {
        for (const entry of list.getEntries()) window.__longestTaskMs = Math.max(window.__longestTaskMs, entry.duration);
      }).observe({ type: 'longtask' });
    });
    // The log's own firmware is exported without a click: its loss and the comparison appear.
    await page.waitForSelector(`[data-testid=export-loss][data-firmware=${log.firmware}]:not([hidden])`, { timeout: FIT_TIMEOUT });
    const [reportDownload] = await Promise.all([page.waitForEvent('download'), page.click('[data-testid=report-download]')]);
    const reportFile = path.join(work, `page-${label}.report.json`);
    await reportDownload.saveAs(reportFile);
    for (const firmware of ['ardupilot', 'px4']) {
      const parse = firmware === 'px4' ? parseQgcParams : parseArduPilotParams;
      const got = await downloadExport(page, `export-${firmware}`);
      assert(got.name.endsWith(firmware === 'px4' ? '-px4.params' : '-ardupilot.param'), `${label}: downloaded ${got.name}`);
      const cli = run(['export', '--model', reportFile, '--firmware', firmware, log.file], { stdio: ['ignore', 'pipe', 'ignore'] }).toString();
      assertSameParams(got.text, cli, parse, `${label} ${firmware}`);
      // The loss beside the buttons is this firmware's, with all four numbers.
      const loss = await page.$eval('[data-testid=export-loss]', (el) => ({ ...el.dataset, text: el.textContent }));
      assert(loss.firmware === firmware && ['vectorNt', 'magnitudeNt', 'headingDeg', 'rotationDeg'].every((k) => Number.isFinite(Number(loss[k]))), `${label} ${firmware}: loss ${JSON.stringify(loss)}`);
      assert(/residual rotation .*vector .*magnitude .*heading/.test(loss.text), `${label} ${firmware}: the loss text says ${loss.text}`);
      // The comparison: the existing onboard calibration, the new fit and the firmware form.
      const rows = await page.$$eval('[data-testid=calibration-compare] tr[data-kind]', (trs) => Object.fromEntries(trs.map((tr) => [tr.dataset.kind, {
        vector: Number(tr.dataset.vectorNt), magnitude: Number(tr.dataset.magnitudeNt), heading: Number(tr.dataset.headingDeg), shown: tr.textContent,
      }])));
      for (const kind of ['existing', 'model', 'firmware']) {
        assert(rows[kind] && Number.isFinite(rows[kind].vector) && Number.isFinite(rows[kind].magnitude), `${label} ${firmware}: no ${kind} row in ${JSON.stringify(rows)}`);
      }
      numbers.push(`${label} ${firmware}: existing ${rows.existing.vector.toFixed(1)}/${rows.existing.magnitude.toFixed(1)} nT/${rows.existing.heading.toFixed(2)}°, new ${rows.model.vector.toFixed(1)}/${rows.model.magnitude.toFixed(1)}/${rows.model.heading.toFixed(2)}°, firmware ${rows.firmware.vector.toFixed(1)}/${rows.firmware.magnitude.toFixed(1)}/${rows.firmware.heading.toFixed(2)}°; loss ${Number(loss.vectorNt).toFixed(2)}/${Number(loss.magnitudeNt).toFixed(2)} nT/${Number(loss.headingDeg).toFixed(3)}°, rotation ${Number(loss.rotationDeg).toFixed(3)}°`);
    }
    // The log's firmware for the log's magnetometer writes its slot; another compass another one.
    await page.selectOption('[data-testid=export-compass]', '2');
    const other = await downloadExport(page, `export-${log.firmware}`);
    const otherCli = run(['export', '--model', reportFile, '--firmware', log.firmware, '--compass', log.firmware === 'px4' ? '1' : '2', log.file], { stdio: ['ignore', 'pipe', 'ignore'] }).toString();
    assertSameParams(other.text, otherCli, log.parse, `${label} ${log.firmware}, second compass`);
    const secondParam = log.firmware === 'px4' ? 'CAL_MAG1_XOFF' : 'COMPASS_OFS2_X';
    assert(log.parse(other.text).has(secondParam), `${label}: the second compass's file has no ${secondParam}`);
    assert(await page.$eval('[data-testid=export-loss]', (el) => el.dataset.compass) === '2', `${label}: the loss shown is not the second compass's`);
    // Back to the log's own compass: its export, made before, is shown again.
    await page.selectOption('[data-testid=export-compass]', 'auto');
    await page.waitForSelector(`[data-testid=export-loss][data-compass=auto][data-firmware=${log.firmware}]:not([hidden])`, { timeout: 5000 });
    if (log.firmware === 'ardupilot') {
      await page.selectOption('[data-testid=export-compass]', '4');
      assert(await page.$eval('[data-testid=export-ardupilot]', (b) => b.disabled) && !await page.$eval('[data-testid=export-px4]', (b) => b.disabled), 'a fourth compass does not disable only ArduPilot');
      await page.selectOption('[data-testid=export-compass]', 'auto');
    }
    const { longest, elapsed } = await page.evaluate(() => ({ longest: window.__longestTaskMs, elapsed: performance.now() - window.__exportStarted }));
    // 200 ms: four times the 50 ms a long task starts at, room for a loaded 2-core machine, and
    // well under the time of the export itself (a refit and scoring of the whole log).
    assert(longest < 200, `${label}: a ${longest.toFixed(0)} ms task blocked the page during the exports (${elapsed.toFixed(0)} ms in all)`);
    numbers.push(`${label}: exports took ${elapsed.toFixed(0)} ms, longest main-thread task ${longest.toFixed(0)} ms`);
    await page.locator('#export-title').scrollIntoViewIfNeeded();
    await page.locator('section:has(#export-title)').screenshot({ path: path.join(shots, `export-${log.firmware}.png`) });
  }
  console.log(`     ${numbers.join('\n     ')}`);
  await context.close();
  assertNoConsoleProblemsSince(since);
});

test('no page wrote an error or warning to the console', async () => {
  assert(consoleProblems.length === 0, `console:\n  ${consoleProblems.join('\n  ')}`);
});

test('no page made a request outside its own origin', async () => {
  assert(foreignRequests.length === 0, `requests:\n  ${foreignRequests.join('\n  ')}`);
});

// ---------------------------------------------------------------------------------------------

async function main() {
  const only = process.argv.slice(2);
  const selected = only.length ? tests.filter((t) => only.some((o) => t.name.includes(o))) : tests;
  magcomp = cli();
  setup();
  server = await serve({ root: web, port: 0 });
  base = server.url;
  const browser = await chromium.launch(LAUNCH);
  let passed = 0;
  let failed = 0;
  let skipped = 0;
  const flaky = [];
  // CI runs with CI=true and has ../shared: a test that cannot run there is a failure, not a skip.
  const inCi = !['', '0', 'false'].includes((process.env.CI || '').trim());
  for (const { name, fn } of selected) {
    const started = Date.now();
    // A test that fails is run once more, for the diagnosis only: one that then passes is
    // FLAKY, printed with its first failure, and counts as failed, because a race a loaded
    // machine can lose is a bug of the page or of the test.
    let firstFailure = null;
    for (let attempt = 1; attempt <= 2; attempt += 1) {
      try {
        await fn(browser);
        if (firstFailure) {
          failed += 1;
          flaky.push(name);
          console.log(`FLAKY ${name} (${Date.now() - started} ms): failed, then passed on the second attempt; first failure:\n     ${firstFailure.split('\n').join('\n     ')}`);
        } else {
          passed += 1;
          console.log(`ok   ${name} (${Date.now() - started} ms)`);
        }
        break;
      } catch (error) {
        if (error instanceof Skip && inCi) {
          failed += 1;
          console.log(`FAIL ${name}: skipped under CI, where it must run: ${error.message}`);
          break;
        }
        if (error instanceof Skip) {
          skipped += 1;
          console.log(`skip ${name}: ${error.message}`);
          break;
        }
        const message = String(error.message || error);
        if (attempt === 1 && !name.startsWith('no page')) {
          firstFailure = message;
          continue;
        }
        failed += 1;
        console.log(`FAIL ${name} (${Date.now() - started} ms)\n     ${message.split('\n').join('\n     ')}`);
        if (firstFailure) console.log(`     (first attempt: ${firstFailure.split('\n')[0]})`);
        break;
      }
    }
  }
  await browser.close();
  server.server.closeAllConnections();
  server.server.close();
  rmSync(work, { recursive: true, force: true });
  if (flaky.length) console.log(`FLAKY (counted as failed): ${flaky.join('; ')}`);
  console.log(`${passed} passed, ${failed} failed${skipped ? `, ${skipped} skipped` : ''}`);
  process.exit(failed ? 1 : 0);
}

main().catch((error) => {
  console.error(error);
  console.log('0 passed, 1 failed');
  process.exit(1);
});
