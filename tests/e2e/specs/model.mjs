// The model ladder on the page (issue 8): the candidate table, the controls of step 4, excluded
// segments, the lag, the regressor plot, heading metrics, and several logs fitted together, each
// against the CLI's fit of the same files and the simulation's truth.

import { readFileSync } from 'node:fs';
import path from 'node:path';
import {
  FIT_TIMEOUT, assert, assertParamsEqualReport, assertSameCsv, candidateRows, close, download, fitAgain, fittedCount, modelFiles, modelTerms, openFile,
  openPage, params, screenshot, shadedSpans, shots, waitFit,
} from '../helpers.mjs';

export default [
  {
    name: 'model: the demo shows the candidates, the chosen model and why, with the lag, current and crash of its truth',
    run: async (ctx) => {
      const { demoCsv, demoTruth, demoReport } = modelFiles();
      const { page, context } = await openPage(ctx);
      const before = await fittedCount(page);
      await page.click('[data-testid=demo-button]');
      await waitFit(page, before);
      // The page simulated the same log as the CLI with DEMO_ARGS, so the CLI's truth is its truth.
      const demoLog = (await download(page, 'log-download')).text;
      assertSameCsv(demoLog.trim(), readFileSync(demoCsv, 'utf8').trim(), 'the demo log against `magcomp simulate` with DEMO_ARGS (update DEMO_ARGS or DEMO in web/app.js)');

      // The candidate table: the CLI's ladder, in its order, with the chosen row highlighted.
      const rows = await candidateRows(page);
      assert(rows.map((r) => r.id).join() === demoReport.candidates.map((c) => c.id).join(), `candidates ${rows.map((r) => r.id).join(', ')}; CLI ${demoReport.candidates.map((c) => c.id).join(', ')}`);
      const chosen = rows.filter((r) => r.verdict === 'chosen');
      assert(chosen.length === 1 && chosen[0].highlighted && rows.filter((r) => r.highlighted).length === 1, `chosen rows: ${JSON.stringify(chosen)}`);
      // The truth has a general A_sm (misalignment), a battery-current term and a lag: all three.
      assert(chosen[0].id === 'full+battery_current_a+lag', `the demo chose ${chosen[0].id}, not full+battery_current_a+lag`);
      const why = await page.textContent('[data-testid=chosen-reason]');
      assert(why.includes(demoReport.validation.rule), `the selection rule is not shown: ${why}`);
      assert((await page.textContent('[data-testid=chosen-model]')).includes('Validated vector error'), 'the chosen model has no validated error');
      const header = await page.textContent('[data-testid=candidates-table] thead');
      for (const word of ['unknowns', 'in-sample', 'validated', 'vector', '|B|', 'heading', 'verdict', 'reason']) assert(header.includes(word), `the candidate table has no ${word} column`);

      // The parameters: the CLI's to 1e-9, and the truth within what the noise allows.
      assertParamsEqualReport(await params(page), demoReport);
      const terms = await modelTerms(page);
      close(terms.time_lag_s, demoReport.model.time_lag_s, 1e-9, 'time lag against the CLI');
      // The issue's criterion: the lag to 1 ms on 10 Hz data.
      close(terms.time_lag_s, demoTruth.time_lag_s, 1e-3, 'time lag against the truth');
      demoTruth.current_k_nt_per_a.forEach((k, i) => {
        // 2 %: the issue's criterion for current coefficients with 20 A swings.
        close(terms[`k[battery_current_a][${i}]`], k, 0.02 * Math.abs(k), `K battery_current_a ${i} against the truth`);
      });
      assert(await page.$('[data-testid=model-terms-table] td[data-param=time_lag_s] [data-se]'), 'the lag has no standard error');
      assert((await page.textContent('[data-testid=summary-lag]')).includes('ms ±'), 'the summary does not give the lag with its standard error');

      // Heading error before and after, in-sample and validated, in the summary.
      const heading = await page.$eval('[data-testid=heading-metrics]', (el) => ({ ...el.dataset, text: el.textContent }));
      assert(heading.text.includes('validated') && heading.text.includes('in-sample'), `heading metrics: ${heading.text}`);
      close(Number(heading.validated), demoReport.heading.after_validated_rms_deg, 1e-9, 'validated heading error against the CLI');
      // 5 nT of noise in a 35 000 nT horizontal field is about 0.01°; the raw heading error is degrees.
      assert(Number(heading.validated) < 0.05 && Number(heading.before) > 1, `heading error ${heading.before}° → ${heading.validated}° validated`);
      assert(await page.isVisible('[data-testid=plot-heading] .uplot'), 'no heading error plot');

      // The crash (200 s for 5 s) is an excluded segment, listed and shaded.
      const segments = await page.$$eval('[data-testid=excluded-segments] tr[data-start]', (trs) => trs.map((tr) => ({ start: Number(tr.dataset.start), end: Number(tr.dataset.end), samples: Number(tr.dataset.samples) })));
      assert(segments.length === demoReport.excluded_segments.length, `${segments.length} segments listed, the CLI has ${demoReport.excluded_segments.length}`);
      // The first rows are listed with the result and the rest once the plots are drawn (a task of
      // their own); the demo has more than the first rows, so this is the later list.
      assert(segments.length > 12 && await page.getAttribute('[data-testid=excluded-segments]', 'data-listed') === 'all', `the excluded segments are listed ${await page.getAttribute('[data-testid=excluded-segments]', 'data-listed')}`);
      const [crashStart, crashLength] = [200, 5];
      const crash = segments.find((s) => s.samples >= 40);
      // Half a second: the crash's first and last samples may sit inside the robust threshold.
      assert(crash && Math.abs(crash.start - crashStart) <= 0.5 && Math.abs(crash.end - (crashStart + crashLength)) <= 0.5, `no excluded segment for the crash: ${JSON.stringify(segments.filter((s) => s.samples > 1))}`);
      assert(Number(await page.getAttribute('[data-testid=plot-x]', 'data-bands')) === segments.length, 'the time plot does not shade every segment');
      const spans = await shadedSpans(page, 'plot-x', [0, 299.9]);
      const widest = spans.reduce((a, s) => (s[1] - s[0] > a[1] - a[0] ? s : a), [0, 0]);
      // Two seconds: a pixel column of a ~600 px plot spans half a second of this 300 s log.
      assert(Math.abs(widest[0] - crashStart) <= 2 && Math.abs(widest[1] - (crashStart + crashLength)) <= 2, `the widest shaded span is ${widest.map((t) => t.toFixed(1)).join('–')} s, not the crash`);
      await page.waitForSelector('[data-testid=window-plot] .uplot');

      // The residual against the battery current, before and after its term.
      await page.waitForSelector('[data-testid=regressor-plot-battery_current_a] .uplot canvas');
      assert((await page.textContent('[data-testid=regressor-plot-battery_current_a]')).includes('before'), 'the regressor plot has no before/after legend');
      // The truth table names the lag and the current too.
      assert((await page.textContent('[data-testid=truth-current]')).includes('true [25, −15, 40]'), 'the truth of the current is not shown');

      // The candidate ladder is folded below the answer.
      await page.evaluate(() => { document.querySelector('#model-fold').open = true; });
      await page.locator('#model').screenshot({ path: path.join(shots, 'model-ladder.png') });
      await page.locator('[data-testid=plot-x]').screenshot({ path: path.join(shots, 'excluded-shading.png') });
      await page.locator('[data-testid=regressor-plot-battery_current_a]').screenshot({ path: path.join(shots, 'regressor-plot.png') });
      await screenshot(page, 'model-demo-full', { fullPage: true });
      await context.close();
    },
  },
  {
    name: 'model: the controls of step 4 force the model, lag, regressors and robust weights like the CLI flags',
    run: async (ctx) => {
      const { demoCsv, demoReport, offsetsReport, plainReport, currentReport, yawReport } = modelFiles();
      const { page, context } = await openPage(ctx);
      const before = await openFile(page, demoCsv);
      await waitFit(page, before);
      assertParamsEqualReport(await params(page), demoReport);
      // Step 4 appears once the crate has described the file, which follows the first fit.
      await page.waitForSelector('[data-testid=model-select]', { state: 'visible', timeout: FIT_TIMEOUT });
      for (const id of ['model-select', 'regressor-select', 'time-lag-input', 'reference-yaw-select', 'robust-toggle', 'regressor-battery_current_a']) {
        assert(await page.isVisible(`[data-testid=${id}]`), `no visible data-testid=${id}`);
      }

      // --model offsets: A_sm is the identity and every candidate is an offsets one.
      await page.selectOption('[data-testid=model-select]', 'offsets');
      await fitAgain(page);
      assertParamsEqualReport(await params(page), offsetsReport);
      const offsets = await params(page);
      for (let i = 0; i < 3; i += 1) for (let j = 0; j < 3; j += 1) assert(offsets[`a_sm[${i}][${j}]`] === (i === j ? 1 : 0), `a_sm[${i}][${j}] = ${offsets[`a_sm[${i}][${j}]`]} in the offsets model`);
      const rows = await candidateRows(page);
      assert(rows.every((r) => r.id.startsWith('offsets')), `candidates of a forced offsets fit: ${rows.map((r) => r.id).join(', ')}`);
      const chosen = rows.find((r) => r.verdict === 'chosen');
      assert(chosen.id === offsetsReport.candidates.find((c) => c.verdict === 'chosen').id && chosen.id !== 'full+battery_current_a+lag', `chosen ${chosen.id}`);
      assert((await page.textContent('[data-testid=chosen-reason]')).includes('Forced by the fit settings: model offsets'), 'the forced model is not said');
      assert(await page.getAttribute('[data-testid=params-table]', 'data-kind') === 'offsets', 'the parameters table is not marked offsets');

      // --model full --time-lag 0 --regressor none --no-robust: plain least squares of the paper.
      await page.selectOption('[data-testid=model-select]', 'full');
      await page.fill('[data-testid=time-lag-input]', '0');
      await page.selectOption('[data-testid=regressor-select]', 'none');
      await page.uncheck('[data-testid=robust-toggle]');
      await fitAgain(page);
      assertParamsEqualReport(await params(page), plainReport);
      const plainTerms = await modelTerms(page);
      assert(plainTerms.time_lag_s === 0 && !Object.keys(plainTerms).some((k) => k.startsWith('k[')), `terms of the plain fit: ${JSON.stringify(plainTerms)}`);
      assert((await candidateRows(page)).map((r) => r.id).join() === plainReport.candidates.map((c) => c.id).join(), 'the plain fit has other candidates than the CLI');
      assert(await page.getAttribute('[data-testid=excluded-segments]', 'data-count') === '0', 'segments were excluded with robust weights off');
      assert((await page.textContent('[data-testid=robust-summary]')).includes('off'), 'the robust summary does not say it was off');
      assert(!(await page.$('[data-testid=regressor-plot-battery_current_a]')), 'a regressor plot without a regressor');
      assert((await page.textContent('[data-testid=summary-lag]')).includes('off'), 'the summary does not say the lag is off');

      // --regressor battery_current_a --time-lag 0.04: the ticked regressor and a fixed lag.
      await page.selectOption('[data-testid=model-select]', 'auto');
      await page.fill('[data-testid=time-lag-input]', '0.04');
      await page.selectOption('[data-testid=regressor-select]', 'chosen');
      await page.check('[data-testid=regressor-battery_current_a]');
      await page.check('[data-testid=robust-toggle]');
      await fitAgain(page);
      assertParamsEqualReport(await params(page), currentReport);
      const terms = await modelTerms(page);
      close(terms.time_lag_s, 0.04, 0, 'the fixed lag');
      currentReport.model.regressors[0].coefficients_nt.forEach((k, i) => close(terms[`k[battery_current_a][${i}]`], k, 1e-9 * Math.max(1, Math.abs(k)), `K ${i} against the CLI`));
      await page.locator('#step-fit').screenshot({ path: path.join(shots, 'model-controls.png') });

      // --reference-yaw auto: the rotation is offered as a candidate (the demo has none to find).
      await page.fill('[data-testid=time-lag-input]', 'auto');
      await page.selectOption('[data-testid=regressor-select]', 'auto');
      await page.selectOption('[data-testid=reference-yaw-select]', 'auto');
      await fitAgain(page);
      assertParamsEqualReport(await params(page), yawReport);
      assert((await candidateRows(page)).some((r) => r.id.endsWith('+yaw')), 'no candidate with the reference rotation');
      close((await modelTerms(page)).reference_yaw_deg, yawReport.model.reference_yaw_deg, 1e-9, 'reference rotation against the CLI');

      // A lag that is not a number is refused before anything is fitted, with what to type.
      await page.fill('[data-testid=time-lag-input]', 'soon');
      await page.click('[data-testid=fit-button]');
      await page.waitForFunction(() => document.querySelector('[data-testid=status]').dataset.state === 'error');
      assert((await page.textContent('[data-testid=status]')).includes('time lag'), 'the status does not name the time lag');
      await context.close();
    },
  },
  {
    name: 'model: several logs of one vehicle, opened or dropped together, fit one model with a lag each',
    run: async (ctx) => {
      const { flightA, flightB, multiReport } = modelFiles();
      const { page, context } = await openPage(ctx);
      let before = await fittedCount(page);
      await page.setInputFiles('[data-testid=file-input]', [flightA, flightB]);
      await waitFit(page, before);
      assert(multiReport.inputs.length === 2, 'the CLI did not fit two inputs');
      assertParamsEqualReport(await params(page), multiReport);
      const inputs = await page.$$eval('[data-testid=inputs-table] tbody tr', (trs) => trs.map((tr) => ({ name: tr.cells[0].textContent, lag: Number(tr.querySelector('[data-param^=time_lag_s]').dataset.value) })));
      assert(inputs.length === 2 && inputs[0].name === 'flight-a.csv' && inputs[1].name === 'flight-b.csv', `inputs: ${JSON.stringify(inputs)}`);
      inputs.forEach((input, i) => {
        close(input.lag, multiReport.inputs[i].time_lag_s, 1e-9, `lag of input ${i} against the CLI`);
        // Each flight's own simulated lag (20 and 60 ms), to the issue's 1 ms.
        close(input.lag, [0.02, 0.06][i], 1e-3, `lag of input ${i} against the truth`);
      });
      assert((await page.textContent('[data-testid=open-logs]')).includes('2 logs'), 'the open logs are not listed');
      assert((await page.textContent('[data-testid=summary]')).includes('flight-b.csv'), 'the summary does not name both files');
      // The plots show the first log, and the selector switches to the second.
      assert(await page.isVisible('[data-testid=input-select]'), 'no selector of the log shown');
      assert(await page.getAttribute('[data-testid=plots]', 'data-input') === '0', 'the plots do not show the first log');
      await page.selectOption('[data-testid=input-select]', '1');
      await page.waitForFunction(() => document.querySelector('[data-testid=plots]').dataset.input === '1' && document.querySelector('[data-testid=plot-x] .uplot'));
      await page.locator('#results').screenshot({ path: path.join(shots, 'multi-file.png') });
      // The compensated CSV is the shown log's, with its own lag.
      assert((await page.textContent('[data-testid=csv-download]')).includes('flight-b.csv'), 'the CSV button does not name the log shown');
      const csvDownload = await download(page, 'csv-download');
      assert(csvDownload.name === 'flight-b-compensated.csv', `downloaded ${csvDownload.name}`);
      const lines = csvDownload.text.trim().split('\n');
      const f = lines[0].split(',').indexOf('comp_f_nt');
      assert(lines.length === 1201 && f > 0, `${lines.length - 1} rows of flight-b, header ${lines[0]}`);
      // The lag takes the attitude from a neighbouring sample, so only the log's first or last sample
      // may lack a compensated magnitude; the rest are within 100 nT (20 σ of the 5 nT noise) of the
      // simulated 48 469 nT field.
      const bad = lines.slice(1).filter((line) => !(Math.abs(Number(line.split(',')[f]) - 48_469.4) < 100));
      assert(bad.length <= 1, `${bad.length} compensated magnitudes are not near the field, e.g. ${bad[0]}`);

      // Dropping both files does the same.
      before = await fittedCount(page);
      await page.evaluate((files) => {
        const transfer = new DataTransfer();
        for (const { text, name } of files) transfer.items.add(new File([text], name, { type: 'text/csv' }));
        const zone = document.querySelector('[data-testid=drop-zone]');
        zone.dispatchEvent(new DragEvent('drop', { dataTransfer: transfer, bubbles: true, cancelable: true }));
      }, [flightA, flightB].map((file) => ({ text: readFileSync(file, 'utf8'), name: path.basename(file) })));
      await waitFit(page, before);
      assertParamsEqualReport(await params(page), multiReport);
      assert((await page.$$('[data-testid=inputs-table] tbody tr')).length === 2, 'the dropped files are not two inputs');
      await context.close();
    },
  },
];
