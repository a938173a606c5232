// Choosing the data and finding the answer (issue 27, items 1, 5 and 6): after a fit the verdict
// is brought into view at every width; on the range plot a drag selects a span and a button zooms
// in on it; at 390 px the range plot keeps one compact y axis, so its plotting area is not
// squeezed between two gutters; with several logs open each has its own ranges, sent to the crate
// per input, and the results say which log's ranges no longer match.

import path from 'node:path';
import { assert, download, fitAgain, fittedCount, files, openFile, openPage, requireFiles, screenshot, shared, waitFit } from '../helpers.mjs';

const flight = path.join(shared, 'flights', 'px4_190_fmuv3_esc_status.ulg');

/** Fits the demo and waits until the range plot shows the crate's preview of the whole log. */
async function demo(page) {
  const before = await fittedCount(page);
  await page.click('[data-testid=demo-button]');
  await waitFit(page, before);
  await page.waitForSelector('[data-testid=window-plot][data-overview=preview] .u-over', { timeout: 60_000 });
}

/** The range plot's x scale. */
async function windowScale(page) {
  return page.evaluate(() => {
    const chart = document.querySelector('[data-testid=window-plot]').__uplot;
    return [chart.scales.x.min, chart.scales.x.max];
  });
}

/** Types a span into step 4's fields, as a user would. */
async function typeSpan(page, start, end) {
  await page.fill('[data-testid=window-start]', String(start));
  await page.fill('[data-testid=window-end]', String(end));
  await page.dispatchEvent('[data-testid=window-end]', 'change');
}

export default [
  {
    name: 'after a fit the verdict card is in view, at 1440, 1280 and 390 px',
    run: async (ctx) => {
      for (const width of [1440, 1280, 390]) {
        const { page, context } = await openPage(ctx, { viewport: { width, height: 900 } });
        await demo(page);
        const top = await page.$eval('[data-testid=verdict]', (el) => el.getBoundingClientRect().top);
        assert(top >= 0 && top < 450, `at ${width} px the verdict is at ${Math.round(top)} px of a 900 px window`);
        const first = await page.$eval('#results-body', (el) => [...el.children].find((c) => !c.hidden && c.getClientRects().length).id);
        assert(first === 'answer-card', `the first thing in the results is #${first}`);
        await screenshot(page, `answer-in-view-${width}`);
        await context.close();
      }
    },
  },
  {
    name: 'on the range plot a drag selects, “Zoom in on the span” zooms to it and “Zoom out” shows the whole log',
    run: async (ctx) => {
      const { page, context } = await openPage(ctx, { viewport: { width: 1280, height: 900 } });
      await demo(page);
      const full = await windowScale(page);
      assert(await page.isDisabled('[data-testid=window-zoom]'), 'zoom is offered before a span is chosen');
      // A drag selects (the span's fields fill in) and leaves the scale alone.
      await page.locator('[data-testid=window-plot] .u-over').scrollIntoViewIfNeeded();
      const box = await page.$eval('[data-testid=window-plot] .u-over', (el) => el.getBoundingClientRect().toJSON());
      await page.mouse.move(box.x + box.width * 0.2, box.y + box.height / 2);
      await page.mouse.down();
      await page.mouse.move(box.x + box.width * 0.4, box.y + box.height / 2, { steps: 8 });
      await page.mouse.up();
      const start = Number(await page.inputValue('[data-testid=window-start]'));
      const end = Number(await page.inputValue('[data-testid=window-end]'));
      assert(end > start && start > full[0], `the drag selected ${start}…${end}`);
      const after = await windowScale(page);
      assert(Math.abs(after[0] - full[0]) < 1e-9 && Math.abs(after[1] - full[1]) < 1e-9, `the drag zoomed the range plot to ${after}`);
      await typeSpan(page, 20, 120);
      await page.click('[data-testid=window-zoom]');
      const zoomed = await windowScale(page);
      assert(Math.abs(zoomed[0] - 20) < 1e-6 && Math.abs(zoomed[1] - 120) < 1e-6, `zoomed to ${zoomed}, not 20…120`);
      // The span can be added as a range while zoomed, and stays zoomed.
      await page.click('[data-testid=range-include]');
      assert((await page.$$('[data-testid=ranges] li')).length === 1, 'the range was not added');
      const still = await windowScale(page);
      assert(Math.abs(still[0] - 20) < 1e-6, `adding the range lost the zoom: ${still}`);
      await page.click('[data-testid=window-unzoom]');
      const back = await windowScale(page);
      assert(Math.abs(back[0] - full[0]) < 1e-9 && Math.abs(back[1] - full[1]) < 1e-9, `zoom out gave ${back}, not ${full}`);
      await context.close();
    },
  },
  {
    name: 'at 390 px the range plot of a real flight has one compact y axis and keeps its width',
    run: async (ctx) => {
      requireFiles([flight]);
      const { page, context } = await openPage(ctx, { viewport: { width: 390, height: 844 } });
      await waitFit(page, await openFile(page, flight));
      await page.waitForFunction(() => /height \(m\)/.test(document.querySelector('[data-testid=window-plot]').dataset.series || ''), null, { timeout: 60_000 });
      const plot = await page.$eval('[data-testid=window-plot]', (el) => ({
        narrow: el.dataset.narrow,
        box: el.getBoundingClientRect().width,
        over: el.querySelector('.u-over').getBoundingClientRect().width,
        axes: [...el.querySelectorAll('.u-axis')].filter((a) => a.getClientRects().length && a.getBoundingClientRect().width > 0 && getComputedStyle(a).display !== 'none').length,
      }));
      assert(plot.narrow === 'true', 'the range plot is not drawn narrow at 390 px');
      // x and one y axis; the two gutters of before left 206 px of a 326 px box.
      assert(plot.axes === 2, `${plot.axes} axes drawn at 390 px`);
      // One compact axis (38 px and a 14 px label) and an 8 px margin: about 60 px of gutter.
      assert(plot.over >= plot.box - 64, `the plotting area is ${Math.round(plot.over)} px of a ${Math.round(plot.box)} px box`);
      await page.locator('#step-fit').screenshot({ path: path.join(path.dirname(new URL(import.meta.url).pathname), '..', 'screenshots', 'range-plot-390.png') });
      await context.close();
    },
  },
  {
    name: 'with two logs open each has its own ranges: the second log’s range is fitted on it alone, and the note names it',
    run: async (ctx) => {
      const { page, context } = await openPage(ctx, { viewport: { width: 1280, height: 900 } });
      await waitFit(page, await openFile(page, [files.simCsv, files.otherCsv]));
      // Step 4 shows once the first log is described, which follows the fit of several logs.
      await page.waitForSelector('[data-testid=range-log]', { state: 'visible', timeout: 30_000 });
      assert((await page.$$('[data-testid=range-log] option')).length === 2, 'the log choice does not offer both logs');
      await page.selectOption('[data-testid=range-log]', '1');
      await page.waitForSelector('[data-testid=window-plot] .u-over', { timeout: 60_000 });
      // other.csv: 800 samples at 100 Hz, 0 to 7.99 s.
      await typeSpan(page, 2, 6);
      await page.click('[data-testid=range-include]');
      const listed = await page.$eval('[data-testid=ranges]', (ul) => [ul.dataset.log, ul.querySelectorAll('li').length]);
      assert(listed[0] === '1' && listed[1] === 1, `ranges listed for log ${listed[0]}: ${listed[1]}`);
      await page.waitForSelector('[data-testid=results-stale]:not([hidden])', { timeout: 5000 });
      const note = await page.textContent('[data-testid=results-stale]');
      assert(note.includes('other.csv') && !note.includes('the ranges of sim.csv'), `the note does not name the log whose ranges changed: ${note}`);
      // The first log keeps none.
      await page.selectOption('[data-testid=range-log]', '0');
      assert((await page.$$('[data-testid=ranges] li')).length === 0, 'the first log shows the second log’s range');
      await fitAgain(page);
      assert(await page.isHidden('[data-testid=results-stale]'), 'the note stays after fitting the chosen ranges');
      const report = JSON.parse((await download(page, 'report-download')).text);
      const [first, second] = report.inputs;
      assert(first.samples === 1500, `the first log was read with ${first.samples} samples, not all 1500`);
      assert(second.time_span_s[0] >= 2 - 1e-9 && second.time_span_s[1] <= 6 + 1e-9 && second.samples > 380 && second.samples <= 401, `the second log was read over ${second.time_span_s} with ${second.samples} samples, not its range 2…6 s`);
      await context.close();
    },
  },
];
