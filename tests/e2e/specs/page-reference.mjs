// Gaps (issue 27, item 7): a log without position gets help for its site: coordinates pasted in
// any common form are read by the crate, and the place's IGRF is shown at once.

import { assert, files, openFile, openPage } from '../helpers.mjs';

export default [
  {
    name: 'a log without position takes pasted coordinates in any form and shows the place’s IGRF at once',
    run: async (ctx) => {
      const { page, context } = await openPage(ctx);
      await openFile(page, files.surveyCsv);
      await page.waitForSelector('[data-testid=ref-paste]', { state: 'visible', timeout: 60_000 });
      for (const text of ['28.2, 112.9', '28°12′N 112°54′E', 'N 28° 12.000\' E 112° 54.000\'', '112.9E 28.2N']) {
        await page.fill('[data-testid=ref-paste]', '');
        await page.fill('[data-testid=ref-paste]', text);
        await page.waitForFunction(() => /Read as/.test(document.querySelector('[data-testid=ref-paste-note]').textContent), null, { timeout: 5000 });
        const lat = Number(await page.inputValue('#ref-lat'));
        const lon = Number(await page.inputValue('#ref-lon'));
        assert(Math.abs(lat - 28.2) < 1e-9 && Math.abs(lon - 112.9) < 1e-9, `“${text}” read as ${lat}, ${lon}`);
      }
      // The IGRF there, before any date is typed (today's, said so), about 45 000 nT in Hunan.
      await page.waitForFunction(() => /IGRF-14 there/.test(document.querySelector('#ref-igrf-value').textContent), null, { timeout: 5000 });
      const igrf = await page.textContent('#ref-igrf-value');
      const f = Number((igrf.match(/F = ([\d.]+) nT/) || [])[1]);
      assert(f > 40000 && f < 52000, `IGRF there: ${igrf}`);
      // Text that names two latitudes is refused, with what is wrong.
      await page.fill('[data-testid=ref-paste]', '28.2N 112.9N');
      await page.waitForFunction(() => document.querySelector('[data-testid=ref-paste-note]').dataset.state === 'error', null, { timeout: 5000 });
      assert((await page.textContent('[data-testid=ref-paste-note]')).includes('N/S'), 'the refusal does not say what is wrong');
      await context.close();
    },
  },
];
