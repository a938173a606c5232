// The survey fit's other files and options in the page (issue 26), each against the CLI on the
// same file and flags: a file without attitude (Tolles–Lawson only, the crate saying why there is
// no vector model), non-default λ, band, trim and calibration window typed into step 4, and
// MagNav.jl's HDF5 layout.

import { readFileSync, writeFileSync } from 'node:fs';
import path from 'node:path';
import {
  SURVEY_MAIN_FIELD, assert, constantReference, fitAgain, fitReport, openFile, openPage, same, simulateFile, surveyOffered, work,
} from '../helpers.mjs';

/** The scalar magnetometers step 4 ticked. */
async function ticked(page) {
  return page.$$eval('[data-testid=survey-scalars] input', (boxes) => boxes.filter((b) => b.checked).map((b) => b.value));
}

/** The sensor cards' figures: `[{ scalar, fomBefore, fomAfter, improvementRatio }]` as numbers. */
async function cardFigures(page) {
  return page.$$eval('[data-testid=survey-sensor]', (list) => list.map((c) => ({
    scalar: c.dataset.scalar,
    fomBefore: c.dataset.fomBefore === 'null' ? null : Number(c.dataset.fomBefore),
    fomAfter: c.dataset.fomAfter === 'null' ? null : Number(c.dataset.fomAfter),
    improvementRatio: Number(c.dataset.improvementRatio),
  })));
}

/** Each card's figures equal the CLI entry's (FOM, when the CLI has one, and IR). */
function sameAsCli(cards, entries, label) {
  assert(cards.length === entries.length && entries.length > 0, `${label}: ${cards.length} sensor cards for ${entries.length} CLI entries`);
  entries.forEach((e, i) => {
    const c = cards[i];
    assert(c.scalar === e.scalar, `${label} card ${i}: ${c.scalar}, CLI ${e.scalar}`);
    if (e.before.fom_nt === null) assert(c.fomBefore === null && c.fomAfter === null, `${label} ${e.scalar}: the page shows a FOM the CLI has not`);
    else {
      same(c.fomBefore, e.before.fom_nt, `${label} ${e.scalar} FOM before`);
      same(c.fomAfter, e.after.fom_nt, `${label} ${e.scalar} FOM after`);
    }
    same(c.improvementRatio, e.improvement_ratio, `${label} ${e.scalar} IR`);
    const fom = e.after.fom_nt === null ? 'no FOM' : `FOM ${e.before.fom_nt.toFixed(2)} → ${e.after.fom_nt.toFixed(3)} nT`;
    console.log(`    ${label} ${e.scalar}: ${fom}, IR ${e.improvement_ratio.toFixed(1)} (page = CLI)`);
  });
}

const BOX = ['--trajectory', 'survey', '--seed', '26'];

export default [
  {
    name: 'a file without attitude: Tolles–Lawson only, the cards as the CLI, and why there is no vector model in the crate\'s words',
    run: async (ctx) => {
      // The simulated box as CSV without its three INS attitude columns.
      const full = readFileSync(simulateFile('box-att.csv', [...BOX, '--survey-format', 'csv']), 'utf8');
      const rows = full.trimEnd().split('\n').map((l) => l.split(','));
      const drop = new Set(['ins_roll', 'ins_pitch', 'ins_yaw'].map((n) => rows[0].indexOf(n)));
      assert(!drop.has(-1), `the simulated box has no INS attitude columns: ${rows[0]}`);
      const file = path.join(work, 'box-no-attitude.csv');
      writeFileSync(file, `${rows.map((r) => r.filter((_, i) => !drop.has(i)).join(',')).join('\n')}\n`);

      const { page, context } = await openPage(ctx);
      await openFile(page, file);
      await surveyOffered(page);
      // The file has a position but no UTC, so no reference: the page says on opening that the
      // Tolles–Lawson fit needs none, and fits without one, as the CLI does.
      const opened = await page.textContent('[data-testid=status]');
      assert(!/cannot be fitted/.test(opened) && opened.includes('Press Fit to compensate'), `a file Tolles–Lawson can fit is not offered its fit on opening: ${opened}`);
      await page.check('[data-testid="survey-line-1001.01"]');
      await fitAgain(page);
      const scalars = await ticked(page);
      const report = fitReport('box-no-attitude.json', [file], [
        ...scalars.flatMap((s) => ['--scalar', s]), '--lines', '1001.01',
      ]);
      assert(!report.model && typeof report.vector_fit === 'string', 'the CLI ran a vector fit on a file without attitude');
      sameAsCli(await cardFigures(page), report.tolles_lawson, 'no attitude');
      // The status says why there is no vector model, as the crate words it (up to the flags,
      // which the page names as its own controls).
      const status = await page.textContent('[data-testid=status]');
      const why = report.vector_fit.slice(0, report.vector_fit.indexOf(' (looked for'));
      assert(why.includes('no attitude columns were found'), `the CLI's reason: ${report.vector_fit}`);
      assert(status.includes(`no vector fit: ${why}`), `the page does not say why there is no vector model:\n  page: ${status}\n  CLI:  ${report.vector_fit}`);
      assert(status.includes('the Tolles–Lawson fit needs neither attitude nor reference'), `no word that Tolles–Lawson runs alone: ${status}`);
      assert(!/--[a-z]/.test(status), `a command-line flag in the page's words: ${status}`);
      await context.close();
    },
  },
  {
    name: 'a survey file without a reference: Tolles–Lawson fits without one, the cards as the CLI\'s, and the page says why there is no vector model',
    run: async (ctx) => {
      const file = simulateFile('box-no-reference.xyz', [...BOX, '--survey-format', 'xyz']);
      const { page, context } = await openPage(ctx);
      await openFile(page, file);
      await surveyOffered(page);
      const opened = await page.textContent('[data-testid=status]');
      assert(opened.includes('needs no reference'), `the opening status does not offer the Tolles–Lawson fit without a reference: ${opened}`);
      await page.check('[data-testid="survey-line-1001.01"]');
      await fitAgain(page);
      const scalars = await ticked(page);
      const report = fitReport('box-no-reference.json', [file], [...scalars.flatMap((s) => ['--scalar', s]), '--lines', '1001.01']);
      assert(!report.model && typeof report.vector_fit === 'string', 'the CLI ran a vector fit without a reference');
      sameAsCli(await cardFigures(page), report.tolles_lawson, 'no reference');
      const status = await page.textContent('[data-testid=status]');
      assert(status.includes('no vector fit:') && /reference/i.test(status), `the page does not say the vector fit lacked a reference: ${status}`);
      await context.close();
    },
  },
  {
    name: 'λ, band, trim and a calibration window typed into step 4 give the CLI\'s FOM and IR with the same flags',
    run: async (ctx) => {
      const file = simulateFile('box-options.xyz', [...BOX, '--survey-format', 'xyz']);
      const { page, context } = await openPage(ctx);
      await openFile(page, file);
      await surveyOffered(page);
      await constantReference(page, SURVEY_MAIN_FIELD);
      await page.fill('[data-testid=survey-lambda]', '0.01');
      await page.fill('[data-testid=survey-band]', '0.2,0.8');
      await page.fill('[data-testid=survey-trim]', '30');
      await page.fill('[data-testid=survey-windows]', '20,380');
      await fitAgain(page);
      const scalars = await ticked(page);
      const report = fitReport('box-options.json', [file], [
        ...scalars.flatMap((s) => ['--scalar', s]), '--tl-lambda', '0.01', '--tl-band', '0.2,0.8', '--tl-trim', '30', '--tl-window', '20,380',
        '--reference-ned', SURVEY_MAIN_FIELD.join(','),
      ]);
      const e = report.tolles_lawson[0];
      assert(e.lambda === 0.01 && e.lambda_chosen_by === 'given' && e.trim === 30 && JSON.stringify(e.band_hz) === '[0.2,0.8]', `the CLI did not take the flags: λ ${e.lambda} (${e.lambda_chosen_by}), trim ${e.trim}, band ${e.band_hz}`);
      assert(JSON.stringify(e.calibration.windows_s) === '[[20,380]]', `the CLI's calibration windows: ${JSON.stringify(e.calibration.windows_s)}`);
      sameAsCli(await cardFigures(page), report.tolles_lawson, 'options');
      await context.close();
    },
  },
  {
    name: 'an HDF5 survey file (MagNav.jl\'s layout) fits in the page with the CLI\'s numbers',
    run: async (ctx) => {
      const file = simulateFile('box.h5', [...BOX, '--survey-format', 'hdf5']);
      const { page, context } = await openPage(ctx);
      await openFile(page, file);
      await surveyOffered(page);
      await constantReference(page, SURVEY_MAIN_FIELD);
      await page.check('[data-testid="survey-line-1001.01"]');
      await page.selectOption('[data-testid=survey-terms]', '16');
      await fitAgain(page);
      const scalars = await ticked(page);
      assert(scalars.length >= 2, `step 4 proposes ${scalars} in the HDF5 file`);
      const report = fitReport('box-h5.json', [file], [
        ...scalars.flatMap((s) => ['--scalar', s]), '--lines', '1001.01', '--tl-terms', '16', '--reference-ned', SURVEY_MAIN_FIELD.join(','),
      ]);
      assert(report.model, 'the CLI ran no vector fit on the HDF5 box');
      sameAsCli(await cardFigures(page), report.tolles_lawson, 'HDF5');
      await context.close();
    },
  },
  {
    name: 'a current column ticked in step 4 adds its term: the CLI\'s FOM, IR and current coefficient',
    run: async (ctx) => {
      const file = simulateFile('box-currents.xyz', [...BOX, '--survey-currents', '--survey-format', 'xyz']);
      const { page, context } = await openPage(ctx);
      await openFile(page, file);
      await surveyOffered(page);
      const offered = await page.$$eval('[data-testid=survey-currents] input', (boxes) => boxes.map((b) => [b.value, b.checked]));
      assert(JSON.stringify(offered) === '[["CUR_STRB",false]]', `the currents offered (value, ticked): ${JSON.stringify(offered)}`);
      await constantReference(page, SURVEY_MAIN_FIELD);
      await page.check('[data-testid="survey-line-1001.01"]');
      await page.check('[data-testid=survey-current-CUR_STRB]');
      await fitAgain(page);
      const scalars = await ticked(page);
      const report = fitReport('box-currents.json', [file], [
        ...scalars.flatMap((s) => ['--scalar', s]), '--lines', '1001.01', '--tl-terms', '18,current:CUR_STRB', '--reference-ned', SURVEY_MAIN_FIELD.join(','),
      ]);
      sameAsCli(await cardFigures(page), report.tolles_lawson, 'currents');
      const shown = await page.$$eval('[data-testid=survey-sensor]', (list) => list.map((c) => [...c.querySelectorAll('[data-testid=survey-current-terms] li')].map((li) => ({ name: li.dataset.current, k: Number(li.dataset.coefficient), text: li.textContent }))));
      report.tolles_lawson.forEach((e, i) => {
        const j = e.terms.indexOf('current:CUR_STRB');
        assert(j >= 0, `${e.scalar}: the CLI's terms lack the current: ${e.terms}`);
        assert(shown[i].length === 1 && shown[i][0].name === 'CUR_STRB', `${e.scalar}: the card lists ${JSON.stringify(shown[i])}`);
        same(shown[i][0].k, e.coefficients[j], `${e.scalar} current coefficient`);
        assert(/nT per unit of CUR_STRB/.test(shown[i][0].text), `${e.scalar}: the coefficient's unit is not shown: ${shown[i][0].text}`);
        console.log(`    currents ${e.scalar}: k ${e.coefficients[j].toFixed(4)} nT per unit of CUR_STRB (page = CLI)`);
      });
      await context.close();
    },
  },
];
