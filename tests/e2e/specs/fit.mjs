// Fitting: the simulated flight against its truth, a window dragged on the time plot, cancelling
// a fit under way, and a compute worker that dies.

import {
  assert, assertParamsEqualReport, files, fitAgain, fittedCount, forgetConsoleProblems, openFile, openPage, params,
  screenshot, waitFit,
} from '../helpers.mjs';

export default [
  {
    name: 'the simulated flight fits and shows its truth beside the result',
    run: async (ctx) => {
      const { page, context } = await openPage(ctx);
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
      // The decomposition is folded below the answer; opened, it states its assumption.
      await page.click('#decomposition-fold > summary');
      assert(await page.isVisible('[data-testid=assumption]'), 'the decomposition assumption is not shown');
      assert((await page.$$('[data-testid=plots] .uplot')).length >= 6, 'the result plots are missing');
      assert(await page.isVisible('[data-testid=window-plot] .uplot'), 'the window plot is missing');
      await screenshot(page, 'demo-1280x800');
      await screenshot(page, 'demo-full', { fullPage: true });
      await context.close();
    },
  },
  {
    name: 'dragging across the time plot fits only that window',
    run: async (ctx) => {
      const { page, context } = await openPage(ctx);
      const before = await openFile(page, files.simCsv);
      await waitFit(page, before);
      // The plot is drawn from the fit's series, then again from the crate's preview (height,
      // throttle): drag on the second, or the handle may be replaced under the mouse.
      await page.waitForSelector('[data-testid=window-plot][data-overview=preview] .u-over', { timeout: 60_000 });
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
      await fitAgain(page);
      const used = Number(await page.getAttribute('[data-testid=summary-samples]', 'data-samples-used'));
      assert(used > 600 && used < 900, `${used} samples fitted in the window, expected about 750`);
      // The whole log again, typed rather than dragged.
      await page.click('#window-all');
      await fitAgain(page);
      assertParamsEqualReport(await params(page), files.cliReport);
      await screenshot(page, 'window');
      await context.close();
    },
  },
  {
    name: 'cancel stops a fit under way and the next fit works',
    run: async (ctx) => {
      const { page, context } = await openPage(ctx);
      // The page's reads of the log for the worker are held back (helpers.mjs `newPage`), so the
      // fit is still under way when Cancel is pressed, however fast the machine is.
      await page.evaluate(() => { window.__holdReads = true; });
      const before = await openFile(page, files.simCsv);
      await page.waitForFunction(() => window.__heldReads > 0 && !document.querySelector('[data-testid=cancel-button]').disabled);
      await page.click('[data-testid=cancel-button]');
      await page.waitForFunction(() => document.querySelector('[data-testid=status]').textContent.toLowerCase().includes('cancelled'));
      assert(await page.$eval('[data-testid=cancel-button]', (b) => b.disabled), 'cancel is still enabled after cancelling');
      assert(await fittedCount(page) === before, 'a fit was shown although it was cancelled');
      await screenshot(page, 'cancelled');
      // A fresh worker takes over: the file, opened again with its reads let through, fits.
      await page.evaluate(() => { window.__holdReads = false; });
      await waitFit(page, await openFile(page, files.simCsv));
      assertParamsEqualReport(await params(page), files.cliReport);
      await context.close();
    },
  },
  {
    name: 'a compute worker that dies is replaced and the next fit works',
    run: async (ctx) => {
      const { page, context } = await openPage(ctx);
      const worker = page.workers()[0];
      assert(worker, 'no compute worker');
      // An uncaught error inside the worker stands in for a worker that crashed.
      await worker.evaluate(() => setTimeout(() => { throw new Error('simulated crash'); }, 0));
      await page.waitForFunction(() => document.querySelector('[data-testid=status]').textContent.includes('restarted'), null, { timeout: 10_000 });
      // That error is expected here; the runner's console check must not count it.
      forgetConsoleProblems((line) => line.includes('simulated crash'));
      const before = await openFile(page, files.simCsv);
      await waitFit(page, before);
      assertParamsEqualReport(await params(page), files.cliReport);
      await context.close();
    },
  },
];
