// The page as a whole: it starts ready with its automation hooks, its Content-Security-Policy
// refuses every remote origin, it works narrow and from the keyboard, embedded in a documentation
// column, as the single-file build from file://, and offline after one visit.

import { mkdtempSync, readFileSync, symlinkSync, writeFileSync } from 'node:fs';
import path from 'node:path';
import { pathToFileURL } from 'node:url';
import { serve } from '../../../scripts/serve.mjs';
import {
  FIT_TIMEOUT, assert, assertParamsEqualReport, files, fittedCount, forgetConsoleProblems, forgetForeignRequests, newPage,
  openFile, openPage, params, ready, root, screenshot, waitFit, web, work,
} from '../helpers.mjs';

const PROBE = 'http://example.invalid';
const PROBED = ['connect-src', 'script-src-elem', 'style-src-elem'];
/** How long the browser may take to report a refusal it has made (they arrive as tasks). */
const VIOLATION_TIMEOUT_MS = 10_000;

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
  const outcome = await page.evaluate(async ({ probe, probed, timeout }) => {
    const violations = [];
    let allSeen;
    const seen = new Promise((resolve) => { allSeen = resolve; });
    const listener = (event) => {
      violations.push(`${event.effectiveDirective} ${event.blockedURI}`);
      if (probed.every((d) => violations.some((v) => v.startsWith(d)))) allSeen();
    };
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
    // Violation events are queued as tasks: wait for the three, or fail with what came.
    await Promise.race([seen, new Promise((resolve) => setTimeout(resolve, timeout))]);
    document.removeEventListener('securitypolicyviolation', listener);
    return { fetched, loads, violations };
  }, { probe: PROBE, probed: PROBED, timeout: VIOLATION_TIMEOUT_MS });
  page.context().off('request', onRequest);
  page.context().off('requestfailed', onFailed);
  assert(outcome.fetched === 'rejected' && outcome.loads.every((l) => l === 'refused'), `${label}: a remote fetch ${outcome.fetched}, script and stylesheet ${outcome.loads.join(', ')}`);
  for (const directive of PROBED) {
    assert(outcome.violations.some((v) => v.startsWith(directive) && v.includes('example.invalid')), `${label}: no ${directive} violation; seen: ${outcome.violations.join('; ') || 'none'}`);
  }
  const unblocked = [...requests].filter(([, result]) => !['csp', 'net::ERR_BLOCKED_BY_CSP'].includes(result));
  assert(unblocked.length === 0, `${label}: requests to ${PROBE} not blocked by the policy: ${unblocked.map(([r, o]) => `${r.url()} (${o})`).join(', ')}`);
  return policy;
}

async function policyTest(ctx) {
  for (const [file, label] of [[path.join(web, 'index.html'), 'web/index.html'], [path.join(web, 'dist', 'magcomp.html'), 'web/dist/magcomp.html']]) {
    const tags = readFileSync(file, 'utf8').match(/<meta http-equiv="Content-Security-Policy" content="[^"]*">/g) || [];
    assert(tags.length === 1, `${label} has ${tags.length} Content-Security-Policy meta tags, not 1`);
  }
  // Served: the page (the service worker and the compute worker run beside it; the demo fits).
  {
    const { page, context } = await openPage(ctx);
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
    const { page, context } = await newPage(ctx);
    await page.goto(pathToFileURL(path.join(web, 'dist', 'magcomp.html')).href);
    await ready(page);
    await assertPolicyInForce(page, 'single-file build');
    const worker = page.workers()[0];
    assert(worker, 'the single-file build has no compute worker');
    const inWorker = await worker.evaluate(async ({ probe, timeout }) => {
      const violations = [];
      let seen;
      const violated = new Promise((resolve) => { seen = resolve; });
      self.addEventListener('securitypolicyviolation', (event) => {
        violations.push(`${event.effectiveDirective} ${event.blockedURI}`);
        if (event.effectiveDirective === 'connect-src') seen();
      });
      let fetched;
      try {
        await fetch(`${probe}/probe`);
        fetched = 'resolved';
      } catch (error) {
        fetched = 'rejected';
      }
      await Promise.race([violated, new Promise((resolve) => setTimeout(resolve, timeout))]);
      return { fetched, violations };
    }, { probe: PROBE, timeout: VIOLATION_TIMEOUT_MS });
    assert(inWorker.fetched === 'rejected' && inWorker.violations.some((v) => v.startsWith('connect-src')), `single-file worker: fetch ${inWorker.fetched}, violations: ${inWorker.violations.join('; ') || 'none'}`);
    const before = await fittedCount(page);
    await page.click('[data-testid=demo-button]');
    await waitFit(page, before);
    await context.close();
  }
}

export default [
  {
    name: 'the page starts ready, says the log stays local, and has the automation hooks',
    run: async (ctx) => {
      const { page, context } = await openPage(ctx);
      assert((await page.textContent('#privacy')).includes('never leaves this machine'), 'no privacy statement');
      for (const id of ['file-input', 'demo-button', 'fit-button', 'cancel-button', 'status', 'report-download', 'csv-download']) {
        assert(await page.$(`[data-testid=${id}]`), `no data-testid=${id}`);
      }
      await screenshot(page, 'start');
      await context.close();
    },
  },
  {
    name: 'the Content-Security-Policy refuses every remote origin, and the page still works under it',
    run: async (ctx) => {
      try {
        await policyTest(ctx);
      } finally {
        // The browser reports each refusal on the console, and the blocked element requests were
        // announced: checked above, not problems for the runner's checks.
        forgetConsoleProblems((line) => line.includes('example.invalid'));
        forgetForeignRequests((url) => url.startsWith(PROBE));
      }
    },
  },
  {
    name: 'the page works at 480 px wide and from the keyboard',
    run: async (ctx) => {
      const { page, context } = await openPage(ctx, { viewport: { width: 480, height: 900 } });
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
    },
  },
  {
    name: 'the embed snippet renders in a narrow documentation column',
    run: async (ctx) => {
      const docs = mkdtempSync(path.join(work, 'docs-'));
      symlinkSync(web, path.join(docs, 'magcomp'));
      const snippet = readFileSync(path.join(root, 'tests', 'e2e', 'embed-snippet.html'), 'utf8');
      writeFileSync(path.join(docs, 'index.html'), `<!doctype html><html lang="en"><head><meta charset="utf-8"><title>Docs</title><link rel="icon" href="data:,"></head>
<body style="font-family: sans-serif"><main style="width: 480px; margin: 0 auto"><h1>Calibrating the compass</h1><p>Try it here:</p>
${snippet}
</main></body></html>`);
      const docsServer = await serve({ root: docs, port: 0 });
      try {
        const { page, context } = await newPage(ctx, { origin: new URL(docsServer.url).origin });
        await page.goto(docsServer.url);
        const frameElement = await page.waitForSelector('iframe');
        const frame = await frameElement.contentFrame();
        await frame.waitForSelector('body.embed[data-ready="1"]', { timeout: 30_000 });
        const box = await frameElement.boundingBox();
        assert(box.width <= 480 && box.width > 300, `the embedded page is ${box.width} px wide`);
        const before = Number(await frame.evaluate(() => document.body.dataset.fitted || 0));
        await frame.click('[data-testid=demo-button]');
        await frame.waitForFunction((n) => Number(document.body.dataset.fitted || 0) > n, before, { timeout: FIT_TIMEOUT });
        // Charts follow their column's width one frame after it changes: wait for the layout.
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
    },
  },
  {
    name: 'the single-file build fits from file:// with no server',
    run: async (ctx) => {
      const { page, context } = await newPage(ctx);
      await page.goto(pathToFileURL(path.join(web, 'dist', 'magcomp.html')).href);
      await ready(page);
      let before = await fittedCount(page);
      await page.click('[data-testid=demo-button]');
      await waitFit(page, before);
      before = await openFile(page, files.simCsv);
      await waitFit(page, before);
      assertParamsEqualReport(await params(page), files.cliReport);
      await screenshot(page, 'single-file');
      await context.close();
    },
  },
  {
    name: 'after one visit the page reloads and fits with the server stopped',
    run: async (ctx) => {
      const offline = await serve({ root: web, port: 0 });
      const { page, context } = await openPage(ctx, { url: offline.url });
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
    },
  },
];
