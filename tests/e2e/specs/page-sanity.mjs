// The sanity line (issue 28, item 3): the verdict on the measured field (unit, inclination gap,
// field ratio) is the crate's, graded ok / caution / fault; the page only shows it. Before a fit
// it is the crate's judgement of the file's medians against IGRF at the site; after a fit it is
// the report's `inputs[i].sanity`, word for word, for the log the plots show.

import { readFileSync } from 'node:fs';
import { assert, download, files, fittedCount, openFile, openPage, waitFit } from '../helpers.mjs';

export default [
  {
    name: 'after a fit the sanity line is the report’s inputs[0].sanity, grade and message',
    run: async (ctx) => {
      const { page, context } = await openPage(ctx);
      await waitFit(page, await openFile(page, files.simCsv));
      await page.waitForFunction(() => document.querySelector('#sanity').dataset.grade);
      const report = JSON.parse((await download(page, 'report-download')).text);
      const sanity = report.inputs[0].sanity;
      assert(sanity && ['ok', 'caution', 'fault'].includes(sanity.grade), `the report's sanity: ${JSON.stringify(sanity)}`);
      assert(sanity.unit_ok === true && Number.isFinite(sanity.inclination_gap_deg) && Number.isFinite(sanity.field_ratio), `the simulated log's sanity: ${JSON.stringify(sanity)}`);
      const line = await page.$eval('#sanity', (el) => ({ grade: el.dataset.grade, level: el.dataset.level, text: el.textContent }));
      assert(line.grade === sanity.grade, `the line's grade ${line.grade}, the report's ${sanity.grade}`);
      assert(line.text.includes(sanity.message), `the line does not show the crate's message: ${line.text}`);
      assert(line.level === { ok: 'ok', caution: 'warning', fault: 'error' }[sanity.grade], `level ${line.level} for grade ${sanity.grade}`);
      await context.close();
    },
  },
  {
    name: 'a wrong unit chosen in step 2 turns the line into the crate’s fault on the unit, before any fit',
    run: async (ctx) => {
      const { page, context } = await openPage(ctx);
      await waitFit(page, await openFile(page, files.simCsv));
      await page.waitForFunction(() => document.querySelector('#sanity').dataset.grade === 'ok');
      await page.selectOption('#map-mag_unit', 'ut');
      await page.waitForFunction(() => document.querySelector('#sanity').dataset.grade === 'fault', null, { timeout: 30_000 });
      const text = await page.textContent('#sanity');
      assert(/unit is probably wrong/.test(text) && text.includes('µT'), `the line does not name the unit: ${text}`);
      await page.selectOption('#map-mag_unit', 'nt');
      await page.waitForFunction(() => document.querySelector('#sanity').dataset.grade === 'ok', null, { timeout: 30_000 });
      await context.close();
    },
  },
];
