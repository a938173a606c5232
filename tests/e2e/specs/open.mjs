// Opening logs: with the file input or by dropping them, long ones parsed by two workers, with a
// mapping the user overrides, survey logs that need a site, broken files, files changed on disk,
// and real autopilot logs. The parameters shown must equal the CLI's report on the same file.

import { readFileSync, statSync, writeFileSync } from 'node:fs';
import path from 'node:path';
import {
  FIT_TIMEOUT, assert, assertParamsEqualReport, cliError, files, fitAgain, fitReport, fittedCount, mark, openFile, openPage,
  params, ready, requireFiles, screenshot, settled, shared, shots, simulateFile, timedPage, waitFit, waitReleased, watch, work,
} from '../helpers.mjs';

export default [
  {
    name: 'a log opened with the file input gives the CLI parameters to 1e-9',
    run: async (ctx) => {
      const { page, context } = await timedPage(ctx);
      const before = await openFile(page, files.simCsv);
      await waitFit(page, before);
      assertParamsEqualReport(await params(page), files.cliReport);
      // The fit of delimited text describes the file from the rows it read: the mapping step shows
      // the file's columns with no request of its own, so the file was parsed once.
      await page.waitForFunction(() => {
        const summary = document.querySelector('[data-testid=file-summary]');
        return summary && !summary.hidden && /samples/.test(summary.textContent);
      }, null, { timeout: FIT_TIMEOUT });
      const ops = await page.evaluate(() => window.__timelines.map((t) => t.op));
      assert(!ops.includes('inspect'), `the requests after opening: ${JSON.stringify(ops)}`);
      assert((await page.locator('[data-testid=mapping-form] select').count()) > 0, 'the mapping step offers the columns');
      // Once the worker holds none of the file's bytes, fitting again reads the File again, to the
      // same result.
      await waitReleased(page);
      await fitAgain(page);
      assertParamsEqualReport(await params(page), files.cliReport);
      const fits = await page.evaluate(() => window.__timelines.filter((t) => t.op === 'fit').map((t) => t.stages));
      assert(fits.length === 2 && fits.every((stages) => stages.includes('file read')), `the fits' timelines: ${JSON.stringify(fits)}`);
      await context.close();
    },
  },
  {
    name: 'a long log is parsed by two workers and gives the CLI parameters to 1e-9',
    run: async (ctx) => {
      // About 10 MB: above the size from which the compute worker shares the parse with its helper
      // (web/parse-helper.js), in chunks of 8 MB (the first of 2 MB fixes the layout).
      const longCsv = simulateFile('long.csv', ['--seed', '13', '--samples', '70000']);
      assert(statSync(longCsv).size > 8 * 1024 * 1024, `long.csv is ${statSync(longCsv).size} bytes`);
      const longReport = fitReport('long.json', [longCsv]);
      const { page, context } = await timedPage(ctx);
      const before = await openFile(page, longCsv);
      await waitFit(page, before);
      assertParamsEqualReport(await params(page), longReport);
      const stages = await page.evaluate(() => window.__timelines.filter((t) => t.op === 'fit').flatMap((t) => t.stages));
      const parsed = stages.find((stage) => stage.startsWith('parsed in'));
      const [, chunks, byHelper] = (parsed || '').match(/parsed in (\d+) chunks, (\d+) by the helper/) || [];
      assert(Number(byHelper) >= 1 && Number(byHelper) < Number(chunks), `the parse: ${parsed}`);
      await context.close();
    },
  },
  {
    name: 'a log dropped on the page (synthetic drop event) fits the same',
    run: async (ctx) => {
      const { page, context } = await openPage(ctx);
      const before = await fittedCount(page);
      await page.evaluate(({ text, name }) => {
        const transfer = new DataTransfer();
        transfer.items.add(new File([text], name, { type: 'text/csv' }));
        const zone = document.querySelector('[data-testid=drop-zone]');
        zone.dispatchEvent(new DragEvent('dragover', { dataTransfer: transfer, bubbles: true, cancelable: true }));
        zone.dispatchEvent(new DragEvent('drop', { dataTransfer: transfer, bubbles: true, cancelable: true }));
      }, { text: readFileSync(files.simCsv, 'utf8'), name: 'sim.csv' });
      await waitFit(page, before);
      assertParamsEqualReport(await params(page), files.cliReport);
      await context.close();
    },
  },
  {
    name: 'a mapping overridden by the user is used, and remembered for the same columns',
    run: async (ctx) => {
      const { page, context } = await openPage(ctx);
      await page.setInputFiles('[data-testid=file-input]', files.renamedCsv);
      await page.waitForSelector('#map-mag_x');
      // Whatever the guess made of ch_a, ch_b, ch_c, set them explicitly.
      const columns = await page.$$eval('#map-mag_x option', (options) => options.map((o) => [o.value, o.textContent]));
      const value = (name) => columns.find(([, text]) => text === name)[0];
      await page.waitForFunction(() => document.querySelector('[data-testid=status]').dataset.state !== 'busy');
      for (const [role, name] of [['mag_x', 'ch_a'], ['mag_y', 'ch_b'], ['mag_z', 'ch_c']]) {
        await page.selectOption(`#map-${role}`, value(name));
      }
      await page.waitForFunction(() => document.querySelector('#map-mag_z').classList.contains('changed') && document.querySelector('[data-testid=status]').dataset.state !== 'busy' && document.querySelector('#sanity').dataset.level === 'ok');
      await page.locator('#step-mapping').screenshot({ path: path.join(shots, 'mapping-override.png') });
      await fitAgain(page);
      assertParamsEqualReport(await params(page), files.cliReport);

      // A wrong unit shows at once in the sanity line.
      await page.selectOption('#map-mag_unit', 'ut');
      await page.waitForFunction(() => document.querySelector('#sanity').dataset.level === 'error');
      assert((await page.textContent('#sanity')).includes('unit'), 'the sanity line does not point at the unit');
      await page.selectOption('#map-mag_unit', '');
      await page.waitForFunction(() => document.querySelector('#sanity').dataset.level === 'ok');

      // A second visit with a file of the same columns opens with the remembered mapping and fits.
      const second = await context.newPage();
      watch(second);
      await second.goto(ctx.base);
      await ready(second);
      const fits = await openFile(second, files.renamedCsv);
      await waitFit(second, fits);
      assertParamsEqualReport(await params(second), files.cliReport);
      await second.waitForFunction(() => document.querySelector('[data-testid=status]').dataset.state !== 'busy' && document.querySelector('#map-mag_x'));
      const status = await second.textContent('[data-testid=status]');
      assert(status.includes('last time'), `the remembered mapping was not announced: ${status}`);
      await context.close();
    },
  },
  {
    name: 'a survey log without position asks for the site and date, then fits against IGRF there',
    run: async (ctx) => {
      const { page, context } = await openPage(ctx);
      await mark(page);
      await page.setInputFiles('[data-testid=file-input]', files.surveyCsv);
      const status = await settled(page);
      assert(status.includes('site and date') && await page.$eval('[data-testid=status]', (el) => el.dataset.state === 'warning'), `status: ${status}`);
      assert(await page.isChecked('#ref-igrf_site'), 'IGRF at a site is not the selected reference');
      await page.fill('#ref-lat', '28.2');
      await page.fill('#ref-lon', '112.9');
      await page.fill('#ref-height', '50');
      await page.fill('#ref-time', '2015.0');
      await page.press('#ref-time', 'Tab');
      await page.waitForFunction(() => document.querySelector('#ref-igrf-value').textContent.includes('IGRF-14 there'));
      await fitAgain(page);
      assertParamsEqualReport(await params(page), files.surveyReport);
      await page.locator('#step-reference').screenshot({ path: path.join(shots, 'survey-reference.png') });
      await context.close();
    },
  },
  {
    name: 'a broken file shows the crate’s error in the status area',
    run: async (ctx) => {
      const { page, context } = await openPage(ctx);
      for (const file of [files.brokenCsv, files.brokenBin]) {
        await mark(page);
        await page.setInputFiles('[data-testid=file-input]', file);
        const text = await settled(page);
        assert(text.includes(path.basename(file)), `the status does not name the file: ${text}`);
        assert(await page.$eval('[data-testid=status]', (el) => el.dataset.state === 'error'), `not shown as an error: ${text}`);
        // The page says what `magcomp fit` says about the same file (its one stderr line, without
        // the `magcomp: error: ` prefix); the CLI runs beside the file, so both name it alike.
        const cli = cliError(['fit', path.basename(file)]);
        // The command-line options it names are worded as the page's controls (issue 27).
        const worded = await page.evaluate(async (message) => (await import('./diagnostics.js')).forPage(message), cli);
        assert(text.includes(worded), `the page's message differs from \`magcomp fit\`'s worded for the page:\n  page: ${text}\n  CLI:  ${cli}\n  worded: ${worded}`);
      }
      await screenshot(page, 'broken-file');
      await context.close();
    },
  },
  {
    name: 'a log changed on disk after it was opened says so, and fits again once opened again',
    run: async (ctx) => {
      const { page, context } = await openPage(ctx);
      // A copy of the simulated log, opened and fitted; the page reads the File for the worker.
      const file = path.join(work, 'changed.csv');
      writeFileSync(file, readFileSync(files.simCsv));
      await waitFit(page, await openFile(page, file));
      // Once the worker holds none of its bytes, a fit reads the File again; a File changed on
      // disk since it was chosen cannot be read any more.
      await waitReleased(page);
      writeFileSync(file, `${readFileSync(files.simCsv, 'utf8')}\n`);
      await mark(page);
      await page.click('[data-testid=fit-button]');
      const text = await settled(page);
      assert(await page.$eval('[data-testid=status]', (el) => el.dataset.state === 'error'), `not shown as an error: ${text}`);
      assert(/changed\.csv could not be read any more/.test(text) && /Open it again/.test(text), `the status does not say what to do: ${text}`);
      // Opened again, the same file fits.
      await waitFit(page, await openFile(page, file));
      assertParamsEqualReport(await params(page), files.cliReport);
      await context.close();
    },
  },
  {
    name: 'real autopilot logs open and fit the simplest model their motion determines',
    run: async (ctx) => {
      const ulog = path.join(shared, 'ulog', 'sample_log_small.ulg');
      const dataflash = path.join(shared, 'dataflash', 'sample_ac364.bin');
      requireFiles([ulog, dataflash]);
      const { page, context } = await openPage(ctx);
      for (const file of [ulog, dataflash]) {
        await mark(page);
        await page.setInputFiles('[data-testid=file-input]', file);
        // Both logs barely move: the data determine only the simplest models, and the page shows the
        // one chosen, with a validated error below the raw one.
        const status = await settled(page);
        assert(/^Fitted \d+ samples with the \S+ model\./.test(status) && await page.$eval('[data-testid=status]', (el) => el.dataset.state !== 'error'), `${path.basename(file)}: ${status}`);
        const vector = (row) => page.getAttribute(`[data-testid=candidates-table] tr.${row}`, 'data-validated-vector-nt').then(Number);
        const [validated, raw] = [await vector('chosen'), await vector('raw')];
        assert(validated < raw, `${path.basename(file)}: validated ${validated} nT, raw ${raw} nT`);
        assert(await page.$('#map-mag_instance'), 'no magnetometer choice for a binary log');
      }
      // The PX4 log's magnetometer mounting is wrong (its raw field dips about 109° away from
      // IGRF's): the sanity line says so with the crate's fault grade.
      await mark(page);
      await page.setInputFiles('[data-testid=file-input]', ulog);
      await settled(page);
      await page.waitForFunction(() => document.querySelector('#sanity').dataset.grade === 'fault' && document.querySelector('#sanity').dataset.level === 'error' && document.querySelector('#sanity').textContent.includes('inclination'), null, { timeout: FIT_TIMEOUT });
      await page.locator('#step-mapping').screenshot({ path: path.join(shots, 'ulog-mapping.png') });
      await context.close();
    },
  },
];
