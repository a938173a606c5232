// The firmware export: the page's .param / .params files are the CLI's for the same report, on
// real flights, with the loss of the firmware form and the existing onboard calibration scored.

import path from 'node:path';
import {
  FIT_TIMEOUT, assert, cliError, download, downloadFirmware, openFile, requireFiles, run, shared, shots, timedPage, waitFit,
} from '../helpers.mjs';

/** An ArduPilot `.param` file's `NAME,value` lines (comments skipped), as name → value text. */
function parseArduPilotParams(text) {
  const params = new Map();
  for (const line of text.split('\n')) {
    const trimmed = line.trim();
    if (!trimmed || trimmed.startsWith('#')) continue;
    const fields = trimmed.split(',');
    assert(fields.length === 2 && /^[A-Z0-9_]+$/.test(fields[0]) && Number.isFinite(Number(fields[1])), `not a NAME,value line: ${line}`);
    params.set(fields[0], fields[1]);
  }
  return params;
}

/** A QGroundControl `.params` file's rows `vehicle component name value type`, as name → row. */
function parseQgcParams(text) {
  const params = new Map();
  for (const line of text.split('\n')) {
    if (!line.trim() || line.startsWith('#')) continue;
    const fields = line.split('\t');
    assert(fields.length === 5 && /^\d+$/.test(fields[0]) && fields[1] === '1' && /^[A-Z0-9_]+$/.test(fields[2])
      && Number.isFinite(Number(fields[3])) && ['6', '9'].includes(fields[4]), `not a QGC parameter row: ${JSON.stringify(line)}`);
    params.set(fields[2], fields.slice(0, 2).concat(fields.slice(3)).join('\t'));
  }
  return params;
}

function assertSameParams(page, cli, parse, what) {
  const [a, b] = [parse(page), parse(cli)];
  assert(a.size > 0, `${what}: the page's file has no parameters`);
  const differences = [...new Set([...a.keys(), ...b.keys()])].filter((k) => a.get(k) !== b.get(k)).map((k) => `${k}: page ${a.get(k)}, CLI ${b.get(k)}`);
  assert(differences.length === 0, `${what}: the page's parameters differ from \`magcomp export\`:\n  ${differences.join('\n  ')}`);
  assert(page === cli, `${what}: the page's file is not the CLI's text (the parameters agree, a header line differs)`);
}

export default [
  {
    name: 'real flights export ArduPilot and PX4 parameters equal to the CLI, with the loss and the existing calibration scored',
    run: async (ctx) => {
      const flights = path.join(shared, 'flights');
      const logs = [
        { file: path.join(flights, 'px4_190_fmuv3_esc_status.ulg'), firmware: 'px4', parse: parseQgcParams },
        { file: path.join(flights, 'ap437_uob_auto_2023-07-06.bin'), firmware: 'ardupilot', parse: parseArduPilotParams },
      ];
      requireFiles(logs.map((l) => l.file));
      const { page, context } = await timedPage(ctx);
      const numbers = [];
      for (const log of logs) {
        const label = path.basename(log.file);
        const before = await openFile(page, log.file);
        await waitFit(page, before);
        // The export runs in the worker: the main thread only draws two small tables meanwhile
        // (the longest main-thread task is printed, not judged: a loaded machine stretches it).
        await page.evaluate(() => {
          window.__timelines.length = 0;
          window.__longestTaskMs = 0;
          window.__exportStarted = performance.now();
          new PerformanceObserver((list) => {
            for (const entry of list.getEntries()) window.__longestTaskMs = Math.max(window.__longestTaskMs, entry.duration);
          }).observe({ type: 'longtask' });
        });
        // The log's own firmware is exported without a click: its loss and the comparison appear.
        await page.waitForSelector(`[data-testid=export-loss][data-firmware=${log.firmware}]:not([hidden])`, { timeout: FIT_TIMEOUT });
        const reportFile = (await download(page, 'report-download', { prefix: `page-${label}-` })).file;
        // A report of several compasses (ap437) is exported for those ticked in the export panel,
        // by default every one not graded do_not_load (tests/e2e/specs/export-compasses.mjs).
        const ticked = await page.$$eval('[data-testid=export-compass-pick]:checked', (boxes) => boxes.map((b) => b.value));
        const several = (await page.$$('[data-testid=export-compass-pick]')).length > 0;
        const chosen = several ? ['--mag-instance', ticked.join(',')] : [];
        for (const firmware of ['ardupilot', 'px4']) {
          const parse = firmware === 'px4' ? parseQgcParams : parseArduPilotParams;
          const got = await downloadFirmware(page, `export-${firmware}`);
          // The page asks for a second confirmation exactly when its answer is "do not load".
          const grade = await page.getAttribute('[data-testid=verdict]', 'data-grade');
          assert(got.confirmed === (grade === 'do_not_load'), `${label} ${firmware}: graded ${grade}, confirmation ${got.confirmed ? '' : 'not '}asked`);
          assert(got.name.endsWith(firmware === 'px4' ? '-px4.params' : '-ardupilot.param'), `${label}: downloaded ${got.name}`);
          const cli = run(['export', '--model', reportFile, '--firmware', firmware, ...chosen, log.file], { stdio: ['ignore', 'pipe', 'ignore'] }).toString();
          assertSameParams(got.text, cli, parse, `${label} ${firmware}`);
          // The loss beside the buttons is this firmware's, with all four numbers.
          const loss = await page.$eval('[data-testid=export-loss]', (el) => ({ ...el.dataset, text: el.textContent }));
          assert(loss.firmware === firmware && ['vectorNt', 'magnitudeNt', 'headingDeg', 'rotationDeg'].every((k) => Number.isFinite(Number(loss[k]))), `${label} ${firmware}: loss ${JSON.stringify(loss)}`);
          assert(/residual rotation .*vector .*magnitude .*heading/.test(loss.text), `${label} ${firmware}: the loss text says ${loss.text}`);
          // The comparison: the existing onboard calibration, the new fit and the firmware form.
          const rows = await page.$$eval('[data-testid=calibration-compare] tr[data-kind]', (trs) => Object.fromEntries(trs.map((tr) => [tr.dataset.kind, {
            vector: Number(tr.dataset.vectorNt), magnitude: Number(tr.dataset.magnitudeNt), heading: Number(tr.dataset.headingDeg), shown: tr.textContent,
          }])));
          for (const kind of ['existing', 'model', 'firmware']) {
            assert(rows[kind] && Number.isFinite(rows[kind].vector) && Number.isFinite(rows[kind].magnitude), `${label} ${firmware}: no ${kind} row in ${JSON.stringify(rows)}`);
          }
          numbers.push(`${label} ${firmware}: existing ${rows.existing.vector.toFixed(1)}/${rows.existing.magnitude.toFixed(1)} nT/${rows.existing.heading.toFixed(2)}°, new ${rows.model.vector.toFixed(1)}/${rows.model.magnitude.toFixed(1)}/${rows.model.heading.toFixed(2)}°, firmware ${rows.firmware.vector.toFixed(1)}/${rows.firmware.magnitude.toFixed(1)}/${rows.firmware.heading.toFixed(2)}°; loss ${Number(loss.vectorNt).toFixed(2)}/${Number(loss.magnitudeNt).toFixed(2)} nT/${Number(loss.headingDeg).toFixed(3)}°, rotation ${Number(loss.rotationDeg).toFixed(3)}°`);
        }
        // A file for another compass than the fitted one needs a fit of that compass's data: the
        // page refuses it in words, as the CLI does, and writes nothing. (ap437's two compasses
        // were both fitted, and are chosen with their checkboxes, see export-compasses.mjs.)
        if (!several) {
          await page.selectOption('[data-testid=export-compass]', '2');
          await page.click(`[data-testid=export-${log.firmware}]`);
          await page.waitForSelector('[data-testid=export-loss][data-state=error]:not([hidden])', { timeout: FIT_TIMEOUT });
          const refusal = await page.textContent('[data-testid=export-loss]');
          const secondSlot = log.firmware === 'px4' ? 'CAL_MAG1_' : 'compass 2';
          assert(refusal.includes('was fitted on') && refusal.includes(secondSlot) && refusal.includes('fit again'), `${label}: the second compass's export says ${refusal}`);
          assert(!refusal.includes('--'), `${label}: the refusal quotes command-line options: ${refusal}`);
          const cliRefusal = cliError(['export', '--model', reportFile, '--firmware', log.firmware, '--compass', log.firmware === 'px4' ? '1' : '2', log.file]);
          assert(cliRefusal.includes(secondSlot), `${label}: the CLI's refusal names another compass: ${cliRefusal}`);
          // Back to the log's own compass: its export, made before, is shown again.
          await page.selectOption('[data-testid=export-compass]', 'auto');
          await page.waitForSelector(`[data-testid=export-loss][data-compass=auto][data-firmware=${log.firmware}]:not([hidden])`, { timeout: 5000 });
          // ArduPilot has three compasses, PX4 four calibration slots.
          await page.selectOption('[data-testid=export-compass]', '4');
          assert(await page.$eval('[data-testid=export-ardupilot]', (b) => b.disabled) && !await page.$eval('[data-testid=export-px4]', (b) => b.disabled), 'a fourth compass does not disable only ArduPilot');
          await page.selectOption('[data-testid=export-compass]', 'auto');
        }
        const { longest, elapsed, exports } = await page.evaluate(() => ({
          longest: window.__longestTaskMs,
          elapsed: performance.now() - window.__exportStarted,
          exports: window.__timelines.filter((t) => t.op === 'export' && t.stages.includes('exporting')).length,
        }));
        // The other firmware's export, at least, was made after the clear above, fitting and
        // scoring the firmware form on the log in the compute worker.
        assert(exports >= 1, `${label}: ${exports} exports fitted on the log in the compute worker, not at least 1`);
        numbers.push(`${label}: exports took ${elapsed.toFixed(0)} ms, longest main-thread task ${longest.toFixed(0)} ms`);
        await page.locator('#export-title').scrollIntoViewIfNeeded();
        await page.locator('section:has(#export-title)').screenshot({ path: path.join(shots, `export-${log.firmware}.png`) });
      }
      console.log(`     ${numbers.join('\n     ')}`);
      await context.close();
    },
  },];
