// The compasses side by side (issue 27 item 4, issue 25 item 4): a log with two magnetometers is
// fitted on both by default, each compass has its own verdict card at the top, and the plots show
// the compass chosen beside them, drawn from that compass's own series.

import path from 'node:path';
import { assert, openFile, openPage, requireFiles, shared, waitFit } from '../helpers.mjs';

/** The first finite points of plot-x's "raw" line, to tell one compass's plot from another's. */
async function rawX(page) {
  return page.evaluate(() => {
    const chart = document.querySelector('[data-testid=plot-x] .plot').__uplot;
    const k = chart.series.findIndex((s) => s.label === 'raw');
    return chart.data[k].filter(Number.isFinite).slice(0, 50);
  });
}

export default [
  {
    name: 'ap437 (.bin, two compasses): one verdict card per compass, and the compass choice redraws the plots from that compass',
    run: async (ctx) => {
      const flight = path.join(shared, 'flights', 'ap437_uob_auto_2023-07-06.bin');
      requireFiles([flight]);
      const { page, context } = await openPage(ctx, { viewport: { width: 1280, height: 900 } });
      await waitFit(page, await openFile(page, flight));
      const cards = await page.$$eval('[data-testid=verdict]', (els) => els.map((e) => ({ grade: e.dataset.grade, instance: e.dataset.instance })));
      assert(cards.length === 2, `${cards.length} verdict cards for ap437's two compasses: ${JSON.stringify(cards)}`);
      for (const c of cards) assert(['load', 'review', 'do_not_load'].includes(c.grade), `a card without a grade: ${JSON.stringify(c)}`);
      assert(cards[0].instance !== cards[1].instance, `both cards name the same compass: ${JSON.stringify(cards)}`);
      // The report's compasses, as the page holds them, agree with the cards.
      const grades = await page.evaluate(() => [...document.querySelectorAll('#compass-select option')].map((o) => o.textContent));
      assert(!(await page.isHidden('#compass-choice')) && grades.length === 2, `the compass choice is hidden or has ${grades.length} options: ${grades}`);
      const first = await rawX(page);
      assert((await page.getAttribute('[data-testid=plots]', 'data-compass')) === '0', 'the plots do not start on the first compass');
      const done = await page.getAttribute('body', 'data-plots-done');
      await page.selectOption('[data-testid=compass-select]', '1');
      await page.waitForFunction((d) => document.body.dataset.plotsDone !== d, done);
      assert((await page.getAttribute('[data-testid=plots]', 'data-compass')) === '1', 'the plots do not say they show the second compass');
      const second = await rawX(page);
      assert(second.length > 10 && second.some((v, k) => Math.abs(v - first[k]) > 1), `the second compass's raw x is the first's: ${first.slice(0, 3)} against ${second.slice(0, 3)}`);
      await context.close();
    },
  },
];
