// Choosing the compasses of the firmware file (issue 25 items 4 and 6): on a log whose every
// compass was fitted, the export panel has one checkbox per compass with the crate's grade and
// flown → loadable; a compass graded do_not_load starts unticked, and ticked it goes into the file
// only after a second, explicit confirmation, which sends `force`. Each file is the CLI's for the
// same report and the same choice.

import { readFileSync } from 'node:fs';
import path from 'node:path';
import { FIT_TIMEOUT, assert, download, openFile, openPage, requireFiles, run, shared, shots, waitFit } from '../helpers.mjs';

const FLIGHT = path.join(shared, 'flights', 'ap437_uob_auto_2023-07-06.bin');

/** The checkboxes of the export panel: `{ instance, grade, checked, text }` each. */
async function picks(page) {
  return page.$$eval('[data-testid=export-compass-pick]', (boxes) => boxes.map((b) => ({
    instance: b.value, grade: b.dataset.grade, checked: b.checked, text: b.closest('label').textContent,
  })));
}

/** What the result panel says of each compass: `instance → { included, chosen, grade, text }`. */
async function compassFiles(page) {
  return page.$eval('[data-testid=export-compass-files]', (box) => ({
    ...box.dataset,
    compasses: Object.fromEntries([...box.querySelectorAll('li')].map((li) => [li.dataset.instance, { ...li.dataset, text: li.textContent }])),
  }));
}

/** The `NAME` of every `NAME,value` line of an ArduPilot file. */
function names(text) {
  return new Set(text.split('\n').filter((l) => l && !l.startsWith('#')).map((l) => l.split(',')[0]));
}

function cliExport(reportFile, flags) {
  return run(['export', '--model', reportFile, '--firmware', 'ardupilot', ...flags, FLIGHT], { stdio: ['ignore', 'pipe', 'ignore'] }).toString();
}

function assertSameText(page, cli, what) {
  if (page === cli) return;
  const a = page.split('\n');
  const b = cli.split('\n');
  const k = a.findIndex((line, i) => line !== b[i]);
  throw new Error(`${what}: the page's file differs from the CLI's at line ${k + 1}:\n  page: ${a[k]}\n  CLI:  ${b[k]}`);
}

export default [
  {
    name: 'ap437 (two compasses, the second do_not_load): ticked by grade, the second only after the confirmation, each file the CLI’s',
    run: async (ctx) => {
      requireFiles([FLIGHT]);
      const { page, context } = await openPage(ctx, { viewport: { width: 1280, height: 900 } });
      let downloads = 0;
      page.on('download', () => { downloads += 1; });
      await waitFit(page, await openFile(page, FLIGHT));
      // The log's own firmware is exported without a click, for the compasses ticked by default.
      await page.waitForSelector('[data-testid=export-loss][data-firmware=ardupilot]:not([hidden]) [data-testid=export-compass-files]', { timeout: FIT_TIMEOUT });
      const reportFile = (await download(page, 'report-download', { prefix: 'page-ap437-' })).file;
      const report = JSON.parse(readFileSync(reportFile, 'utf8'));
      const [one, two] = report.compasses;
      assert(report.compasses.length === 2 && one.verdict.grade !== 'do_not_load' && two.verdict.grade === 'do_not_load',
        `ap437's report no longer has a loadable first and a do_not_load second compass: ${report.compasses.map((c) => c.verdict.grade)}`);

      // 1. One checkbox per compass, with the report's grade and numbers; do_not_load unticked.
      const shown = await picks(page);
      assert(shown.length === 2, `${shown.length} compass checkboxes, not 2`);
      assert(await page.isHidden('#export-compass-label'), 'the single-compass select is shown beside the checkboxes');
      report.compasses.forEach((c, k) => {
        const p = shown[k];
        const v = c.verdict;
        assert(p.instance === String(c.mag_instance) && p.grade === v.grade, `checkbox ${k + 1}: ${JSON.stringify(p)} for ${c.mag_instance} graded ${v.grade}`);
        assert(p.checked === (v.grade !== 'do_not_load'), `checkbox ${k + 1} (${v.grade}) is ${p.checked ? '' : 'not '}ticked`);
        const numbers = [v.flown.vector_rms_nt.toFixed(0), v.loadable.vector_rms_nt.toFixed(0), v.flown.heading_rms_deg.toFixed(1), v.loadable.heading_rms_deg.toFixed(1)];
        for (const want of [c.label, ...numbers]) assert(p.text.includes(want), `checkbox ${k + 1} says “${p.text}”, without ${want}`);
      });

      // 2. The default file: the first compass only, as `magcomp export --mag-instance MAG`.
      const first = await download(page, 'export-ardupilot', { prefix: 'page-default-' });
      assert(await page.$('[data-testid=confirm-do-not-load]') === null, 'a confirmation was asked for a file without a do_not_load compass');
      assert(names(first.text).has('COMPASS_OFS_X') && !names(first.text).has('COMPASS_OFS2_X'), `the default file's parameters: ${[...names(first.text)]}`);
      assertSameText(first.text, cliExport(reportFile, ['--mag-instance', String(one.mag_instance)]), 'the default file');
      let files = await compassFiles(page);
      assert(files.compasses[one.mag_instance].included === '1' && files.compasses[two.mag_instance].included === '0' && files.compasses[two.mag_instance].chosen === '0',
        `the result panel after the default export: ${JSON.stringify(files)}`);

      // 3. Ticking the second asks first, with the crate's reasons, and writes nothing yet.
      await page.check(`[data-testid=export-compass-pick][value="${two.mag_instance}"]`);
      downloads = 0;
      await page.click('[data-testid=export-ardupilot]');
      await page.waitForSelector('[data-testid=confirm-do-not-load]', { timeout: FIT_TIMEOUT });
      const asked = await page.textContent('[data-testid=confirm-export]');
      assert(asked.includes(two.label) && two.verdict.reasons.every((r) => asked.includes(r.message)), `the confirmation says “${asked}”, not ${two.label} with its reasons`);
      assert(downloads === 0, `${downloads} files were downloaded before the confirmation`);

      // Leaving it out writes the file without it: the crate's default, `magcomp export` unforced.
      const without = await download(page, 'confirm-leave-out', { prefix: 'page-left-out-' });
      assert(names(without.text).has('COMPASS_OFS_X') && !names(without.text).has('COMPASS_OFS2_X'), `left out, the file still has: ${[...names(without.text)]}`);
      assertSameText(without.text, cliExport(reportFile, []), 'the file with the second compass left out');
      files = await compassFiles(page);
      const left = files.compasses[two.mag_instance];
      assert(left.chosen === '1' && left.included === '0' && left.text.includes('do_not_load'), `the result panel does not say why the ticked second compass was left out: ${JSON.stringify(left)}`);
      const status = await page.textContent('[data-testid=status]');
      assert(status.includes('Left out') && status.includes(two.label), `the status does not say the second compass was left out: ${status}`);

      // Confirming writes it, forced: the header says so, and it is `magcomp export --force`.
      await page.click('[data-testid=export-ardupilot]');
      await page.waitForSelector('[data-testid=confirm-do-not-load]', { timeout: FIT_TIMEOUT });
      const forced = await download(page, 'confirm-do-not-load', { prefix: 'page-forced-' });
      assert(names(forced.text).has('COMPASS_OFS_X') && names(forced.text).has('COMPASS_OFS2_X') && names(forced.text).has('COMPASS_OFS2_Z'), `the forced file's parameters: ${[...names(forced.text)]}`);
      assert(/FORCED/.test(forced.text) && /DO NOT LOAD/.test(forced.text), 'the forced file\'s header does not say it was forced and must not be loaded');
      assertSameText(forced.text, cliExport(reportFile, ['--force']), 'the forced file');
      files = await compassFiles(page);
      assert(files.forced === '1' && files.fileGrade === 'do_not_load' && files.compasses[two.mag_instance].included === '1', `the result panel after the forced export: ${JSON.stringify(files)}`);
      assert(await page.getAttribute('[data-testid=status]', 'data-state') === 'error', 'the status of a forced file is not an error');

      // Only the do_not_load compass ticked: nothing is left without it, so nothing is written.
      await page.uncheck(`[data-testid=export-compass-pick][value="${one.mag_instance}"]`);
      const before = downloads;
      await page.click('[data-testid=export-ardupilot]');
      await page.waitForSelector('[data-testid=confirm-leave-out]', { timeout: FIT_TIMEOUT });
      assert((await page.textContent('[data-testid=confirm-leave-out]')).includes('Do not write'), 'with only the do_not_load compass ticked, the answer “no” is not “do not write it”');
      await page.click('[data-testid=confirm-leave-out]');
      await page.waitForFunction(() => document.querySelector('[data-testid=status]').textContent.startsWith('Nothing was written'));
      assert(downloads === before, 'a file was written though the only compass ticked is do_not_load and the confirmation was refused');
      // No compass ticked: nothing to export.
      await page.uncheck(`[data-testid=export-compass-pick][value="${two.mag_instance}"]`);
      assert(await page.$eval('[data-testid=export-ardupilot]', (b) => b.disabled), 'the export is possible with no compass ticked');
      await page.check(`[data-testid=export-compass-pick][value="${one.mag_instance}"]`);

      // 4. The panel at 1280 and 390 px; nothing in it is wider than the phone's screen.
      await page.locator('section:has(#export-title)').screenshot({ path: path.join(shots, 'export-compasses-1280.png') });
      await page.setViewportSize({ width: 390, height: 900 });
      await page.locator('#export-title').scrollIntoViewIfNeeded();
      const wide = await page.$$eval('section:has(#export-title) *', (els) => els.filter((e) => e.offsetParent !== null && e.getBoundingClientRect().right > 390.5)
        .map((e) => `${e.tagName.toLowerCase()}${e.id ? `#${e.id}` : ''}${e.dataset.testid ? `[${e.dataset.testid}]` : ''} right ${Math.round(e.getBoundingClientRect().right)} px`));
      assert(wide.length === 0, `wider than 390 px:\n  ${wide.slice(0, 10).join('\n  ')}`);
      await page.locator('section:has(#export-title)').screenshot({ path: path.join(shots, 'export-compasses-390.png') });
      await context.close();
    },
  },
];
