// The airborne survey in the page (issue 26): a Geosoft XYZ calibration box opened, its scalar
// magnetometers proposed, Tolles–Lawson fitted on the box line, the grades shown first, a plot per
// sensor, and the compensated `.xyz` written, each against the CLI on the same file and settings;
// the SGL sample (nine rows, no box) refused in the crate's words.

import { readFileSync } from 'node:fs';
import path from 'node:path';
import {
  SURVEY_MAIN_FIELD, SURVEY_SCALARS, assert, cliError, constantReference, download, fitAgain, openFile, openPage, requireFiles, same, screenshot, shared,
  surveyFiles, surveyOffered,
} from '../helpers.mjs';

export default [
  {
    name: 'the simulated box: grades first, FOM and IR as the CLI, a plot per sensor, the .xyz byte for byte',
    run: async (ctx) => {
      const box = surveyFiles();
      const { page, context } = await openPage(ctx);
      await openFile(page, box.boxXyz);
      await surveyOffered(page);
      // Proposed: the uncompensated sensors, not the compensated stinger (the truth column).
      const proposed = await page.$$eval('[data-testid=survey-scalars] input', (boxes) => boxes.filter((b) => b.checked).map((b) => b.value));
      assert(JSON.stringify(proposed) === JSON.stringify(SURVEY_SCALARS), `proposed ${proposed}, expected ${SURVEY_SCALARS}`);
      const lines = await page.$$eval('[data-testid=survey-lines] input', (boxes) => boxes.map((b) => b.value));
      assert(lines.includes('1001.01') && lines.length >= 3, `the lines offered: ${lines}`);
      await constantReference(page, SURVEY_MAIN_FIELD);
      await page.check('[data-testid="survey-line-1001.01"]');
      await page.selectOption('[data-testid=survey-terms]', '16');
      await fitAgain(page);

      // The grades come first: the survey answer opens the answer card, each card's grade before its figures.
      const first = await page.$eval('[data-testid=answer]', (a) => a.firstElementChild && a.firstElementChild.dataset.testid);
      assert(first === 'survey-answer', `the answer card opens with ${first}, not the survey sensors`);
      const cards = await page.$$eval('[data-testid=survey-sensor]', (list) => list.map((c) => ({
        ...c.dataset,
        order: [...c.children].map((e) => e.dataset.testid || e.tagName.toLowerCase()),
        plot: (() => {
          const p = c.querySelector('[data-testid=survey-plot]');
          return p ? { points: Number(p.dataset.points), canvas: Boolean(p.querySelector('canvas')), scalar: p.dataset.scalar } : null;
        })(),
      })));
      const entries = box.report.tolles_lawson;
      assert(cards.length === entries.length && entries.length === 3, `${cards.length} sensor cards for ${entries.length} CLI entries`);
      entries.forEach((e, i) => {
        const c = cards[i];
        assert(c.scalar === e.scalar, `card ${i}: ${c.scalar}, CLI ${e.scalar}`);
        assert(c.surveyGrade === e.grade, `${e.scalar}: grade ${c.surveyGrade}, CLI ${e.grade}`);
        assert(c.order.indexOf('survey-grade') < c.order.indexOf('survey-headline'), `${e.scalar}: the grade is not before the figures (${c.order})`);
        same(Number(c.fomBefore), e.before.fom_nt, `${e.scalar} FOM before`);
        same(Number(c.fomAfter), e.after.fom_nt, `${e.scalar} FOM after`);
        same(Number(c.improvementRatio), e.improvement_ratio, `${e.scalar} IR`);
        assert(c.plot && c.plot.scalar === e.scalar && c.plot.canvas && c.plot.points > 100, `${e.scalar}: no plot with points (${JSON.stringify(c.plot)})`);
        console.log(`    ${e.scalar}: FOM ${e.before.fom_nt.toFixed(2)} → ${e.after.fom_nt.toFixed(3)} nT, IR ${e.improvement_ratio.toFixed(0)}, grade ${e.grade} (page = CLI)`);
      });
      // The survey table carries the same figures.
      const rows = await page.$$eval('[data-testid=survey-row]', (list) => list.map((r) => r.dataset));
      assert(rows.length === 3, `${rows.length} survey table rows`);
      rows.forEach((r, i) => same(Number(r.fomAfter), entries[i].after.fom_nt, `${entries[i].scalar} FOM after in the table`));
      await screenshot(page, 'survey-1280', { fullPage: false });

      // The compensated .xyz is `magcomp apply --xyz-out`'s, byte for byte.
      const xyz = await download(page, 'survey-xyz-download');
      assert(xyz.name === 'box-compensated.xyz', `the .xyz is named ${xyz.name}`);
      const cli = readFileSync(box.xyzOut, 'utf8');
      assert(xyz.text === cli, `the page's .xyz differs from \`magcomp apply --xyz-out\` (${xyz.text.length} against ${cli.length} characters; first line ${xyz.text.split('\n')[1]} / ${cli.split('\n')[1]})`);
      const csv = await download(page, 'survey-csv-download');
      const header = csv.text.slice(0, csv.text.indexOf('\n'));
      assert(SURVEY_SCALARS.every((s) => header.includes(`${s}_comp_nt`)), `the CSV header lacks the compensated columns: ${header}`);
      await context.close();

      // At 390 px the sensor cards stack and the page stays 390 px wide.
      const narrow = await openPage(ctx, { viewport: { width: 390, height: 844 } });
      await openFile(narrow.page, box.boxXyz);
      await surveyOffered(narrow.page);
      await constantReference(narrow.page, SURVEY_MAIN_FIELD);
      await narrow.page.check('[data-testid="survey-line-1001.01"]');
      await narrow.page.selectOption('[data-testid=survey-terms]', '16');
      await fitAgain(narrow.page);
      const layout = await narrow.page.evaluate(() => ({
        width: document.documentElement.scrollWidth,
        lefts: [...document.querySelectorAll('[data-testid=survey-sensor]')].map((c) => Math.round(c.getBoundingClientRect().left)),
      }));
      assert(layout.width <= 390, `the page is ${layout.width} px wide at 390 px`);
      assert(new Set(layout.lefts).size === 1, `the sensor cards do not stack at 390 px: lefts ${layout.lefts}`);
      await narrow.page.$eval('[data-testid=survey-answer]', (s) => s.scrollIntoView());
      await screenshot(narrow.page, 'survey-390');
      await narrow.context.close();
    },
  },
  {
    name: 'the SGL sample (nine rows, no box) is refused in the crate\'s words, with its advice',
    run: async (ctx) => {
      const sgl = path.join(shared, 'survey', 'sgl2020_flt1003_sample.xyz');
      requireFiles([sgl]);
      const { page, context } = await openPage(ctx);
      await openFile(page, sgl);
      await surveyOffered(page);
      const ticked = await page.$$eval('[data-testid=survey-scalars] input', (boxes) => boxes.filter((b) => b.checked).map((b) => b.value));
      const want = cliError(['fit', sgl, ...ticked.flatMap((s) => ['--scalar', s])]);
      await page.click('[data-testid=fit-button]');
      await page.waitForFunction(() => document.querySelector('[data-testid=status]').dataset.state === 'error' && /fit failed/.test(document.querySelector('[data-testid=status]').textContent), null, { timeout: 60_000 });
      const status = await page.textContent('[data-testid=status]');
      // The crate's refusal, its numbers and its advice, as the CLI words it up to the flags
      // the page names as its own controls.
      const core = want.slice(0, want.search(/--|;/) > 0 ? want.search(/--|;/) : want.length);
      assert(status.includes(core.trim()), `the page does not show the crate's refusal:\n  page: ${status}\n  CLI:  ${want}`);
      assert(status.includes('the longest 9 samples'), `no sample count in: ${status}`);
      assert(!/\bat \S+ \(|wasm-function|RuntimeError|panicked|undefined/.test(status), `a stack trace or internal error in: ${status}`);
      assert(!/--[a-z]/.test(status), `a command-line flag in the page's words: ${status}`);
      await context.close();
    },
  },
];
