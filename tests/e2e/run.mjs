// The browser end-to-end tests' runner: serves web/, launches Debian's Chromium through
// playwright-core, and runs every test of every file in tests/e2e/specs/.
//
// Run after `bash scripts/build-web.sh` (scripts/test.sh does both): `node tests/e2e/run.mjs`.
// Optional arguments are substrings of test names (or spec file names) to run only those.
//
// A spec file is one area of the page; it exports `default [{ name, run: async (ctx) => {…} }]`.
// `ctx` holds `browser` (one Chromium for the run), `base` (the served page's URL) and `files`
// (the CLI-made files of helpers.mjs `makeFiles`); the helpers (helpers.mjs) open pages, load
// files, wait for the page's state and compare with the CLI. Each test opens its own contexts.
//
// A test fails when it throws, when one of its pages wrote an error or a warning to the console,
// or asked for anything outside the origins it opened. A test that fails is run once more, for the
// diagnosis only: one that then passes is FLAKY and counts as failed, because a race a loaded
// machine can lose is a bug of the page or of the test. A test that cannot run here (no
// ../shared/data) is skipped, and fails under CI (CI=true). Screenshots of the main states go to
// tests/e2e/screenshots/ for people reviewing changes. The last line printed is
// `N passed, N failed`; the exit code is non-zero when any test failed.

import { chromium } from 'playwright-core';
import { readdirSync, rmSync } from 'node:fs';
import path from 'node:path';
import { fileURLToPath, pathToFileURL } from 'node:url';
import { serve } from '../../scripts/serve.mjs';
import { Skip, cli, consoleProblems, files, foreignRequests, makeFiles, web, work } from './helpers.mjs';

const LAUNCH = {
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking', '--disable-component-update', '--disable-sync'],
};

/** Every spec file's tests, in file name order, each named `area: name`. */
async function loadSpecs() {
  const dir = path.join(path.dirname(fileURLToPath(import.meta.url)), 'specs');
  const tests = [];
  for (const file of readdirSync(dir).filter((f) => f.endsWith('.mjs')).sort()) {
    const area = path.basename(file, '.mjs');
    const specs = (await import(pathToFileURL(path.join(dir, file)).href)).default;
    if (!Array.isArray(specs) || !specs.every((s) => typeof s.name === 'string' && typeof s.run === 'function')) {
      throw new Error(`tests/e2e/specs/${file} must export default [{ name, run }]`);
    }
    for (const spec of specs) tests.push({ area, name: `${area}: ${spec.name}`, run: spec.run });
  }
  return tests;
}

/**
 * Runs one test; throws when it failed, also when its pages wrote to the console or asked for
 * another origin. What the pages recorded is forgotten afterwards, so each test answers for its own.
 */
async function attempt(test, ctx) {
  try {
    await test.run(ctx);
    if (consoleProblems.length) throw new Error(`console:\n  ${consoleProblems.join('\n  ')}`);
    if (foreignRequests.length) throw new Error(`requests outside the page's origin:\n  ${foreignRequests.join('\n  ')}`);
  } finally {
    consoleProblems.length = 0;
    foreignRequests.length = 0;
  }
}

async function main() {
  const only = process.argv.slice(2);
  const all = await loadSpecs();
  const selected = only.length ? all.filter((t) => only.some((o) => t.name.includes(o))) : all;
  cli();
  makeFiles();
  const server = await serve({ root: web, port: 0 });
  const browser = await chromium.launch(LAUNCH);
  const ctx = { browser, base: server.url, files };
  let passed = 0;
  let failed = 0;
  let skipped = 0;
  const flaky = [];
  const inCi = !['', '0', 'false'].includes((process.env.CI || '').trim());
  for (const test of selected) {
    const started = Date.now();
    let firstFailure = null;
    for (let round = 1; round <= 2; round += 1) {
      try {
        await attempt(test, ctx);
        if (firstFailure) {
          failed += 1;
          flaky.push(test.name);
          console.log(`FLAKY ${test.name} (${Date.now() - started} ms): failed, then passed on the second attempt; first failure:\n     ${firstFailure.split('\n').join('\n     ')}`);
        } else {
          passed += 1;
          console.log(`ok   ${test.name} (${Date.now() - started} ms)`);
        }
        break;
      } catch (error) {
        if (error instanceof Skip) {
          if (inCi) {
            failed += 1;
            console.log(`FAIL ${test.name}: skipped under CI, where it must run: ${error.message}`);
          } else {
            skipped += 1;
            console.log(`skip ${test.name}: ${error.message}`);
          }
          break;
        }
        const message = String(error.message || error);
        if (round === 1) {
          firstFailure = message;
          continue;
        }
        failed += 1;
        console.log(`FAIL ${test.name} (${Date.now() - started} ms)\n     ${message.split('\n').join('\n     ')}`);
        console.log(`     (first attempt: ${firstFailure.split('\n')[0]})`);
        break;
      }
    }
  }
  await browser.close();
  server.server.closeAllConnections();
  server.server.close();
  // Anything a page wrote after the last test had ended still counts.
  if (consoleProblems.length || foreignRequests.length) {
    failed += 1;
    console.log(`FAIL pages after their tests ended:\n     ${[...consoleProblems, ...foreignRequests].join('\n     ')}`);
  }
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
