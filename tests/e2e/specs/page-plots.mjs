// Comparisons you can see and numbers that mean something (issue 27, items 3, 4 and 5): every
// result time plot zooms by dragging (all of them together) and resets on a double click, the
// compensated line is drawn over the reference, the figures are rounded to what they mean, and
// the results say when they no longer match the chosen range.

import path from 'node:path';
import { assert, fittedCount, openFile, openPage, requireFiles, shared, shots, waitFit, fitAgain, screenshot } from '../helpers.mjs';

const TIME_PLOTS = ['plot-x', 'plot-y', 'plot-z', 'plot-magnitude', 'plot-heading'];

/** The x range of each result time plot (uPlot keeps its chart on the plot element). */
async function xRanges(page) {
  return page.evaluate((ids) => ids.map((id) => {
    const chart = document.querySelector(`[data-testid=${id}] .plot`).__uplot;
    return [chart.scales.x.min, chart.scales.x.max];
  }), TIME_PLOTS);
}

async function demo(page) {
  const before = await fittedCount(page);
  await page.click('[data-testid=demo-button]');
  await waitFit(page, before);
}

export default [
  {
    name: 'dragging on a result plot zooms every time plot, a double click shows all again; the new model is drawn last',
    run: async (ctx) => {
      const { page, context } = await openPage(ctx, { viewport: { width: 1280, height: 900 } });
      await demo(page);
      for (const id of TIME_PLOTS) {
        const series = (await page.getAttribute(`[data-testid=${id}]`, 'data-series')).split('|');
        assert(series.includes('raw') && series[series.length - 1] === 'new model', `${id}: series ${series}: the new model must come last, over the others`);
        if (id.startsWith('plot-') && id.length === 6) assert(series[0] === 'reference', `${id}: the reference is not drawn first (under the rest): ${series}`);
      }
      const full = await xRanges(page);
      await page.locator('[data-testid=plot-x] .u-over').scrollIntoViewIfNeeded();
      const over = await page.$('[data-testid=plot-x] .u-over');
      const box = await over.boundingBox();
      await page.mouse.move(box.x + box.width * 0.25, box.y + box.height / 2);
      await page.mouse.down();
      await page.mouse.move(box.x + box.width * 0.5, box.y + box.height / 2, { steps: 8 });
      await page.mouse.up();
      await page.waitForTimeout(50);
      const zoomed = await xRanges(page);
      const span = (r) => r[1] - r[0];
      assert(span(zoomed[0]) < 0.4 * span(full[0]) && span(zoomed[0]) > 0.1 * span(full[0]), `plot-x spans ${span(zoomed[0])} s of ${span(full[0])} s after the drag`);
      zoomed.forEach((r, i) => assert(Math.abs(r[0] - zoomed[0][0]) < 1e-6 && Math.abs(r[1] - zoomed[0][1]) < 1e-6, `${TIME_PLOTS[i]} did not follow the zoom: ${r} against ${zoomed[0]}`));
      await screenshot(page, 'plots-zoomed');
      await over.dblclick({ position: { x: box.width / 2, y: box.height / 2 } });
      await page.waitForTimeout(50);
      const reset = await xRanges(page);
      reset.forEach((r, i) => assert(Math.abs(r[0] - full[i][0]) < 1e-6 && Math.abs(r[1] - full[i][1]) < 1e-6, `${TIME_PLOTS[i]} is not reset: ${r} against ${full[i]}`));
      await context.close();
    },
  },
  {
    name: 'no figure is floating-point noise: no −0.000…, no 10⁻¹⁶, and each quantity once in the summary',
    run: async (ctx) => {
      const { page, context } = await openPage(ctx);
      await demo(page);
      await page.evaluate(() => { for (const d of document.querySelectorAll('details')) d.open = true; });
      const text = await page.evaluate(() => document.querySelector('#results-body').innerText);
      const noise = text.match(/[−-]0\.0+(?![0-9])|× 10⁻(1[0-9]|[5-9])\b|e-1[0-9]/g);
      assert(!noise, `floating-point noise on the page: ${noise}`);
      const summary = await page.textContent('[data-testid=summary]');
      const vector = summary.match(/vector/g) || [];
      assert(vector.length === 1, `the summary names the vector error ${vector.length} times`);
      await context.close();
    },
  },
  {
    name: 'the range plot of a real flight shows its height and throttle beside the field, and is large enough to work on',
    run: async (ctx) => {
      const flight = path.join(shared, 'flights', 'px4_190_fmuv3_esc_status.ulg');
      requireFiles([flight]);
      const { page, context } = await openPage(ctx, { viewport: { width: 1280, height: 900 } });
      await waitFit(page, await openFile(page, flight));
      await page.waitForFunction(() => /height \(m\)/.test(document.querySelector('[data-testid=window-plot]').dataset.series || ''), null, { timeout: 60_000 });
      const series = (await page.getAttribute('[data-testid=window-plot]', 'data-series')).split('|');
      assert(series.includes('throttle') && series.includes('raw x'), `range plot series ${series}`);
      const box = await page.$eval('[data-testid=window-plot] .u-over', (el) => el.getBoundingClientRect().toJSON());
      assert(box.height >= 200 && box.width >= 900, `the range plot is ${Math.round(box.width)}×${Math.round(box.height)} px`);
      await page.locator('#step-fit').screenshot({ path: path.join(shots, 'range-plot-flight.png') });
      await context.close();
    },
  },
  {
    name: 'several ranges: two to fit and one to leave out are fitted as chosen, listed, and removable',
    run: async (ctx) => {
      const { page, context } = await openPage(ctx);
      await demo(page);
      const addRange = async (start, end, testid) => {
        await page.fill('#window-start', String(start));
        await page.fill('#window-end', String(end));
        await page.dispatchEvent('#window-end', 'change');
        await page.click(`[data-testid=${testid}]`);
      };
      await addRange(20, 120, 'range-include');
      await addRange(200, 250, 'range-include');
      await addRange(60, 70, 'range-exclude');
      const listed = await page.$$eval('[data-testid=ranges] li', (lis) => lis.map((li) => [li.dataset.include, Number(li.dataset.start), Number(li.dataset.end)]));
      assert(JSON.stringify(listed) === JSON.stringify([['true', 20, 120], ['true', 200, 250], ['false', 60, 70]]), `ranges listed ${JSON.stringify(listed)}`);
      assert(await page.isVisible('[data-testid=results-stale]'), 'the results do not say the ranges changed');
      await fitAgain(page);
      // 10 Hz: 100 s + 50 s − 10 s is 1400 samples, less those the reader skips (2 % of the
      // whole demo, more around the crash at 200 s, which the second range holds).
      const used = Number(await page.getAttribute('[data-testid=summary-samples]', 'data-samples-used'));
      assert(used > 1300 && used <= 1403, `${used} samples fitted in the ranges, expected about 1400`);
      await page.click('[data-testid=ranges] li:nth-child(3) button');
      assert((await page.$$('[data-testid=ranges] li')).length === 2, 'the range was not removed');
      await fitAgain(page);
      const again = Number(await page.getAttribute('[data-testid=summary-samples]', 'data-samples-used'));
      assert(again > used + 80, `${again} samples after removing the range to leave out (was ${used})`);
      await context.close();
    },
  },
  {
    name: 'a range chosen after a fit makes the results say they no longer match it, until fitted again',
    run: async (ctx) => {
      const { page, context } = await openPage(ctx);
      await demo(page);
      assert(await page.isHidden('[data-testid=results-stale]'), 'the results say they are stale right after the fit');
      await page.fill('#window-start', '20');
      await page.fill('#window-end', '120');
      await page.dispatchEvent('#window-end', 'change');
      await page.waitForSelector('[data-testid=results-stale]:not([hidden])', { timeout: 5000 });
      const note = await page.textContent('[data-testid=results-stale]');
      assert(note.includes('range') && note.includes('whole log'), `the note does not say the range changed: ${note}`);
      await fitAgain(page);
      assert(await page.isHidden('[data-testid=results-stale]'), 'the note stays after fitting the chosen range');
      // Back to the range the results came from: nothing is stale.
      await page.fill('#window-start', '');
      await page.fill('#window-end', '');
      await page.dispatchEvent('#window-end', 'change');
      await page.waitForSelector('[data-testid=results-stale]:not([hidden])', { timeout: 5000 });
      await page.fill('#window-start', '20');
      await page.fill('#window-end', '120');
      await page.dispatchEvent('#window-end', 'change');
      await page.waitForSelector('[data-testid=results-stale][hidden]', { state: 'attached', timeout: 5000 });
      await context.close();
    },
  },
  {
    name: 'on a real flight (ap437 .bin) the per-axis and heading plots draw raw, as flown, the new model and the file to load',
    run: async (ctx) => {
      const flight = path.join(shared, 'flights', 'ap437_uob_auto_2023-07-06.bin');
      requireFiles([flight]);
      const { page, context } = await openPage(ctx, { viewport: { width: 1280, height: 900 } });
      await waitFit(page, await openFile(page, flight));
      for (const id of ['plot-x', 'plot-y', 'plot-z', 'plot-magnitude', 'plot-heading']) {
        const series = (await page.getAttribute(`[data-testid=${id}]`, 'data-series')).split('|');
        for (const want of ['raw', 'as flown', 'file to load', 'new model']) assert(series.includes(want), `${id}: no “${want}” line in ${series}`);
        // Each line has points of its own, not a copy of another's.
        const drawn = await page.evaluate((testid) => {
          const chart = document.querySelector(`[data-testid=${testid}] .plot`).__uplot;
          return chart.series.slice(1).map((s, i) => [s.label, chart.data[i + 1].filter(Number.isFinite).length]);
        }, id);
        for (const [label, points] of drawn) assert(points > 100, `${id}: “${label}” has ${points} points`);
      }
      const lines = await page.evaluate(() => {
        const chart = document.querySelector('[data-testid=plot-heading] .plot').__uplot;
        const get = (label) => chart.data[chart.series.findIndex((s) => s.label === label)];
        const differ = (a, b) => a.some((v, k) => Number.isFinite(v) && Number.isFinite(b[k]) && Math.abs(v - b[k]) > 1e-6);
        return { flownIsRaw: !differ(get('as flown'), get('raw')), loadableIsModel: !differ(get('file to load'), get('new model')) };
      });
      // ap437 flew with a calibration, and its file is not the full model: each line is its own.
      assert(!lines.flownIsRaw && !lines.loadableIsModel, `flown equals raw or loadable equals the model: ${JSON.stringify(lines)}`);
      await page.locator('[data-testid=plot-heading]').screenshot({ path: path.join(shots, 'heading-flown-loadable-ap437.png') });
      await context.close();
    },
  },
];
