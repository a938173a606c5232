// What the page gives back: the report and the compensated CSV of a fit, and a saved model
// applied to another log, each against the CLI's output for the same input.

import {
  assert, assertParamsEqualReport, assertSameCsv, download, files, openFile, openPage, params, run, shape, waitFit,
} from '../helpers.mjs';

/** `magcomp simulate`'s default noise: nT per magnetometer axis, and degrees per attitude angle. */
const SIM_NOISE_NT = 5;
const SIM_ATTITUDE_NOISE_DEG = 0.01;

/** A CSV text as its header and its rows of numbers. */
function table(text) {
  const [header, ...rows] = text.trim().split('\n').map((line) => line.split(','));
  const column = (name) => {
    const j = header.indexOf(name);
    assert(j >= 0, `no ${name} column in ${header.join(',')}`);
    return rows.map((row) => Number(row[j]));
  };
  return { header, rows, column };
}

export default [
  {
    name: 'the report and the compensated CSV download and parse',
    run: async (ctx) => {
      const { page, context } = await openPage(ctx);
      const before = await openFile(page, files.simCsv);
      await waitFit(page, before);
      const report = JSON.parse((await download(page, 'report-download')).text);
      // The CLI's report alone records where it read each log (`inputs[i].path`; the page has
      // no paths, so it writes null there); every other key and type is the same.
      const cliLayout = { ...files.cliReport, inputs: files.cliReport.inputs.map((i) => ({ ...i, path: null })) };
      assert(typeof files.cliReport.inputs[0].path === 'string' && report.inputs[0].path === null, 'inputs[0].path: the CLI writes a string, the page null');
      assert(JSON.stringify(shape(report)) === JSON.stringify(shape(cliLayout)), 'the page report does not have the CLI report layout');
      assertParamsEqualReport(await params(page), report, 0);
      assert(report.schema === files.cliReport.schema, 'schema differs');

      const csv = (await download(page, 'csv-download')).text;
      // The page's model is the CLI's (to 1e-9), so its compensated data are `magcomp apply`'s.
      const expected = run(['apply', '--model', files.cliReportPath, files.simCsv], { stdio: ['ignore', 'pipe', 'ignore'] }).toString();
      assertSameCsv(csv, expected, 'the compensated CSV against `magcomp apply`');
      // And they are the simulated field: the compensated NED vector against the log's own
      // reference columns (ENU), sample by sample. What separates them is the simulator's noise:
      // 5 nT per magnetometer axis, and 0.01° per attitude angle, which turns the field B by
      // δθ and moves component i by (δθ × B)_i, of variance σ_a² (|B|² − B_i²). Each component's
      // RMS must be that σ_i within 20 % (1 500 samples estimate an RMS to 2 %; the rest is room
      // for the fit's own error and the Euler angles' noise not being quite isotropic), and no
      // sample 6 σ_i off (probability 1e-5 over the 4 500 values). The magnitude does not see the
      // attitude: its error is the magnetometer noise along B alone.
      const got = table(csv);
      assert(got.rows.length === 1500, `${got.rows.length} data rows, not 1500`);
      const reference = { n: got.column('ref_n_nt'), e: got.column('ref_e_nt'), d: got.column('ref_u_nt').map((u) => -u) };
      const field = reference.n.map((n, k) => Math.hypot(n, reference.e[k], reference.d[k]));
      const attitude = SIM_ATTITUDE_NOISE_DEG * (Math.PI / 180);
      const check = (what, comp, want, sigma) => {
        const off = comp.map((value, k) => value - want[k]);
        assert(off.every(Number.isFinite), `a ${what} is not a number`);
        const rms = Math.sqrt(off.reduce((sum, x) => sum + x * x, 0) / off.length);
        const expected = Math.sqrt(sigma.reduce((sum, x) => sum + x * x, 0) / sigma.length);
        const worst = Math.max(...off.map((x, k) => Math.abs(x) / sigma[k]));
        assert(Math.abs(rms / expected - 1) < 0.2 && worst < 6, `${what} against the truth: RMS ${rms.toFixed(2)} nT where the noise gives ${expected.toFixed(2)} nT, worst ${worst.toFixed(1)} σ`);
      };
      for (const axis of ['n', 'e', 'd']) {
        const sigma = reference[axis].map((b, k) => Math.sqrt(SIM_NOISE_NT ** 2 + attitude ** 2 * (field[k] ** 2 - b ** 2)));
        check(`comp_${axis}_nt`, got.column(`comp_${axis}_nt`), reference[axis], sigma);
      }
      check('comp_f_nt', got.column('comp_f_nt'), field, field.map(() => SIM_NOISE_NT));
      await context.close();
    },
  },
  {
    name: 'a saved model applies to another log',
    run: async (ctx) => {
      const { page, context } = await openPage(ctx);
      await page.setInputFiles('[data-testid=apply-model]', files.cliReportPath);
      await page.setInputFiles('[data-testid=apply-log]', files.otherCsv);
      const got = await download(page, 'apply-button');
      const expected = run(['apply', '--model', files.cliReportPath, files.otherCsv], { stdio: ['ignore', 'pipe', 'ignore'] }).toString();
      assertSameCsv(got.text, expected, 'the applied CSV against `magcomp apply`');
      assert((await page.textContent('[data-testid=apply-summary]')).includes('nT RMS'), 'no before/after summary');
      await context.close();
    },
  },
];
