// The answer first (issue 27, item 1): per compass the crate's verdict with its grade, its
// reasons one sentence each, and flown → loadable, vector and heading; the colour follows the
// grade; a "do not load" file is written only after a second confirmation.
//
// The rendering is checked on fixtures of the verdict's shape (COMMON.md, issue 25) through the
// page's own module, so that every grade and several compasses are covered whatever the logs at
// hand grade; the real fits then check that the answer comes first.

import { assert, openPage, waitFit, fittedCount, screenshot } from '../helpers.mjs';

const scores = (vector, heading) => ({ vector_rms_nt: vector, magnitude_rms_nt: vector / 3, heading_rms_deg: heading, samples: 5000 });

/** One verdict of each grade, as `report.compasses` of a three-compass report. */
export const FIXTURE = {
  verdict: null,
  compasses: [
    {
      mag_instance: 0, label: 'compass 1 (MAG)',
      verdict: { grade: 'load', reasons: [{ code: 'better_than_flown', kind: 'info', message: 'The file lowers the heading error from 2.63° to 1.28° on the same samples.', values: {} }], flown: scores(2470, 2.63), loadable: scores(1200, 1.28), firmware: { name: 'ArduPilot', version: '4.3.7', decided_by: 'the log’s VER message' }, samples: '41 200 samples of the log, those the fit kept' },
    },
    {
      mag_instance: 1, label: 'compass 2 (MAG2)',
      verdict: { grade: 'review', reasons: [{ code: 'loss_not_measured', kind: 'caution', message: 'The loss of the firmware form is not measured.', values: {} }, { code: 'heading_error_large', kind: 'caution', message: 'The heading error stays above 3° after the fit.', values: {} }], flown: scores(3000, 4.1), loadable: scores(2800, 3.6), firmware: { name: 'ArduPilot', version: '4.3.7', decided_by: 'the log’s VER message' }, samples: '41 200 samples' },
    },
    {
      mag_instance: 2, label: 'compass 3 (MAG3)',
      verdict: { grade: 'do_not_load', reasons: [{ code: 'orientation_suspect', kind: 'fault', message: 'The magnetometer does not follow the attitude: give --mag-instance 2 a different orientation.', values: {} }], flown: scores(10039, 10.4), loadable: scores(18595, 13.6), firmware: null, samples: '41 200 samples' },
    },
  ],
};
FIXTURE.verdict = FIXTURE.compasses[0].verdict;

export default [
  {
    name: 'each grade gets its card, its own colour, its reasons one sentence each and flown → loadable',
    run: async (ctx) => {
      const { page, context } = await openPage(ctx, { viewport: { width: 1440, height: 900 } });
      const shown = await page.evaluate(async (fixture) => {
        const { renderAnswer, statusLevel } = await import('./verdict.js');
        const box = document.createElement('div');
        box.className = 'compasses';
        document.querySelector('#results').prepend(box);
        renderAnswer(box, fixture);
        const cards = [...box.querySelectorAll('[data-testid=verdict]')];
        const one = structuredClone(fixture);
        delete one.compasses;
        const single = document.createElement('div');
        renderAnswer(single, one);
        const none = document.createElement('div');
        renderAnswer(none, { warnings: [] });
        return {
          cards: cards.map((card) => ({
            grade: card.dataset.grade,
            background: getComputedStyle(card).backgroundColor,
            border: getComputedStyle(card).borderLeftColor,
            title: card.querySelector('.grade').textContent,
            reasons: [...card.querySelectorAll('[data-testid=verdict-reasons] li')].map((li) => li.textContent),
            cells: [...card.querySelectorAll('[data-testid=flown-loadable] td')].map((td) => td.dataset.value),
            text: card.textContent,
          })),
          sideBySide: cards.length > 1 && cards[0].getBoundingClientRect().top === cards[1].getBoundingClientRect().top,
          levels: [statusLevel(fixture), statusLevel(one), statusLevel({})],
          single: single.querySelectorAll('[data-testid=verdict]').length,
          none: Boolean(none.querySelector('[data-testid=no-verdict]')),
        };
      }, FIXTURE);
      assert(shown.cards.map((c) => c.grade).join() === 'load,review,do_not_load', `grades ${shown.cards.map((c) => c.grade)}`);
      assert(new Set(shown.cards.map((c) => c.background)).size === 3 && new Set(shown.cards.map((c) => c.border)).size === 3, `the three grades do not have three colours: ${JSON.stringify(shown.cards.map((c) => [c.background, c.border]))}`);
      assert(shown.cards[2].title.includes('Do not load') && shown.cards[0].title.includes('Load'), `titles ${shown.cards.map((c) => c.title)}`);
      FIXTURE.compasses.forEach((compass, i) => {
        const card = shown.cards[i];
        assert(card.reasons.length === compass.verdict.reasons.length, `${compass.label}: ${card.reasons.length} reasons shown`);
        // One sentence each: a full stop only at the end.
        for (const reason of card.reasons) {
          const plain = reason.replace(/\d+\.\d+/g, 'N').trim();
          assert(plain.endsWith('.') && !/[.;!?] /.test(plain), `not one sentence: ${reason}`);
        }
        const v = compass.verdict;
        const want = [v.flown.heading_rms_deg, v.loadable.heading_rms_deg, v.flown.vector_rms_nt, v.loadable.vector_rms_nt].map(String);
        assert(JSON.stringify(card.cells.slice(0, 4)) === JSON.stringify(want), `${compass.label}: flown → loadable cells ${card.cells} against ${want}`);
        assert(card.text.includes(compass.label), `${compass.label} is not named`);
      });
      // The crate's messages are reworded for the page: no command-line option.
      assert(!/--[a-z]/.test(shown.cards[2].text), `a command-line option in the answer: ${shown.cards[2].text}`);
      assert(shown.sideBySide, 'the compasses are not side by side at 1440 px');
      assert(shown.levels.join() === 'error,ok,info', `status levels ${shown.levels}`);
      assert(shown.single === 1, 'a single-compass report shows no verdict from report.verdict');
      assert(shown.none, 'a report without a verdict does not say so');
      await screenshot(page, 'answer-fixture-1440');
      await context.close();
    },
  },
  {
    name: 'after a fit the answer comes first, and the status colour is the grade’s, not “a fit ran”',
    run: async (ctx) => {
      const { page, context } = await openPage(ctx, { viewport: { width: 1280, height: 900 } });
      const before = await fittedCount(page);
      await page.click('[data-testid=demo-button]');
      await waitFit(page, before);
      const order = await page.evaluate(() => ['#answer-card', '#warnings-card', '#summary', '#plots', '#export-title', '#model-fold', '#params-fold', '#diagnostics-fold']
        .map((id) => document.querySelector(id).getBoundingClientRect().top));
      assert(order.every((top, i) => i === 0 || top > order[i - 1]), `the results are not in the order answer, warnings, figures, plots, export, details: ${order}`);
      const folded = await page.evaluate(() => ['#model-fold', '#params-fold', '#diagnostics-fold', '#compare-fold', '#decomposition-fold'].filter((id) => document.querySelector(id).open));
      assert(folded.length === 0, `details not folded: ${folded}`);
      const { state, grade } = await page.evaluate(() => ({
        state: document.querySelector('[data-testid=status]').dataset.state,
        grade: (document.querySelector('[data-testid=verdict]') || { dataset: {} }).dataset.grade || null,
      }));
      const want = { load: 'ok', review: 'warning', do_not_load: 'error' }[grade] || 'info';
      assert(state === want, `status ${state} for grade ${grade}`);
      await context.close();
    },
  },
];
