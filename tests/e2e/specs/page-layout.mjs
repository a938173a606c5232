// Layout (issue 27, item 6): no sideways scroll at 390 px (wide tables scroll inside their own
// box), the results use the width at 1280–1440 px, and the page reads top to bottom in the order
// of the work. Checked on the demo and on a real flight.

import path from 'node:path';
import { assert, fittedCount, openFile, openPage, requireFiles, screenshot, shared, waitFit } from '../helpers.mjs';

const flight = path.join(shared, 'flights', 'px4_190_fmuv3_esc_status.ulg');

/** Opens every fold, so that its tables are laid out too. */
async function unfold(page) {
  await page.evaluate(() => { for (const d of document.querySelectorAll('details')) d.open = true; });
}

/** How far the page reaches beyond the window, and the elements that stick out. */
async function overflow(page) {
  return page.evaluate(() => {
    const width = document.documentElement.clientWidth;
    const out = [...document.querySelectorAll('body *')]
      .filter((e) => e.getClientRects().length && !e.closest('.table-wrap, .uplot'))
      .filter((e) => e.getBoundingClientRect().right > width + 1)
      .map((e) => `${e.tagName.toLowerCase()}${e.id ? `#${e.id}` : ''}${e.className && typeof e.className === 'string' ? `.${e.className.split(' ')[0]}` : ''} (${Math.round(e.getBoundingClientRect().right)} px)`);
    return { extra: document.documentElement.scrollWidth - width, out: out.slice(0, 8) };
  });
}

async function fitDemo(page) {
  const before = await fittedCount(page);
  await page.click('[data-testid=demo-button]');
  await waitFit(page, before);
}

/** The words of `selector`'s header cells that the layout split across lines. */
async function splitWords(page, selector) {
  return page.$$eval(selector, (cells) => cells.flatMap((cell) => {
    const split = [];
    const walker = document.createTreeWalker(cell, NodeFilter.SHOW_TEXT);
    for (let node = walker.nextNode(); node; node = walker.nextNode()) {
      for (const m of node.textContent.matchAll(/\S+/g)) {
        const range = document.createRange();
        range.setStart(node, m.index);
        range.setEnd(node, m.index + m[0].length);
        const lines = new Set([...range.getClientRects()].map((r) => Math.round(r.top)));
        if (lines.size > 1) split.push(m[0]);
      }
    }
    return split;
  }));
}

const ap437 = path.join(shared, 'flights', 'ap437_uob_auto_2023-07-06.bin');

export default [
  {
    name: 'at 390 px the calibration comparison keeps its header words whole and the page 390 px wide',
    run: async (ctx) => {
      requireFiles([ap437]);
      const { page, context } = await openPage(ctx, { viewport: { width: 390, height: 844 } });
      await waitFit(page, await openFile(page, ap437));
      await page.waitForSelector('[data-testid=calibration-table]', { state: 'visible', timeout: 120_000 });
      const split = await splitWords(page, '[data-testid=calibration-table] th');
      assert(split.length === 0, `header words broken across lines at 390 px: ${split.join(', ')}`);
      const fits = await page.$eval('[data-testid=calibration-table]', (t) => ({ table: Math.round(t.getBoundingClientRect().width), box: t.parentElement.clientWidth }));
      assert(fits.table <= fits.box, `the calibration table is ${fits.table} px in a ${fits.box} px box: its heading column scrolls out of view`);
      const o = await overflow(page);
      assert(o.extra <= 0, `the page is ${o.extra} px wider than 390 px`);
      await context.close();
    },
  },
  {
    name: 'at 390 px nothing scrolls sideways, on the demo and on a real flight, with every fold open',
    run: async (ctx) => {
      requireFiles([flight]);
      const { page, context } = await openPage(ctx, { viewport: { width: 390, height: 844 } });
      await fitDemo(page);
      await unfold(page);
      await page.waitForTimeout(100);
      let o = await overflow(page);
      assert(o.extra <= 0 && o.out.length === 0, `the demo is ${o.extra} px wider than 390 px: ${o.out.join(', ')}`);
      await screenshot(page, 'layout-demo-390', { fullPage: true });
      await waitFit(page, await openFile(page, flight));
      await unfold(page);
      await page.waitForTimeout(100);
      o = await overflow(page);
      assert(o.extra <= 0 && o.out.length === 0, `the flight is ${o.extra} px wider than 390 px: ${o.out.join(', ')}`);
      // Wide tables scroll inside their own box.
      const tables = await page.$$eval('table', (all) => all.filter((t) => t.getClientRects().length && !t.closest('.table-wrap') && t.scrollWidth > t.parentElement.clientWidth + 1).map((t) => t.dataset.testid || t.className || t.id));
      assert(tables.length === 0, `tables wider than their box outside a scroll box: ${tables}`);
      await screenshot(page, 'layout-flight-390', { fullPage: true });
      await context.close();
    },
  },
  {
    name: 'at 1280 and 1440 px the results use the width, after the steps, in the order of the work',
    run: async (ctx) => {
      for (const width of [1280, 1440]) {
        const { page, context } = await openPage(ctx, { viewport: { width, height: 900 } });
        await fitDemo(page);
        const box = await page.evaluate(() => {
          const rect = (s) => document.querySelector(s).getBoundingClientRect();
          return {
            results: rect('#results-body').width,
            steps: ['#step-open', '#step-mapping', '#step-reference', '#step-fit'].map((s) => rect(s).top),
            fitBottom: rect('#step-fit').bottom,
            answer: rect('#answer-card').top,
            windowPlot: rect('[data-testid=window-plot]').width,
            plotColumns: new Set([...document.querySelectorAll('#plots > figure')].map((f) => Math.round(f.getBoundingClientRect().left))).size,
          };
        });
        // The page is at most 1400 px wide with 16 px margins.
        assert(box.results >= Math.min(width, 1400) - 64, `at ${width} px the results are ${box.results} px wide`);
        assert(box.windowPlot >= Math.min(width, 1400) - 100, `at ${width} px the range plot is ${box.windowPlot} px wide`);
        assert(box.plotColumns >= 2, `at ${width} px the plots stand in ${box.plotColumns} column`);
        assert(box.steps[3] > box.steps[0] && box.answer > box.fitBottom, `at ${width} px the steps and results are out of order: ${JSON.stringify(box)}`);
        await screenshot(page, `layout-demo-${width}`, { fullPage: true });
        await context.close();
      }
    },
  },
];

