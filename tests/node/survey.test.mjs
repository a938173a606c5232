// The survey view's rows (web/survey.js) from a hand-made report in COMMON.md's
// `tolles_lawson` shape: every sensor listed, side by side, with the crate's numbers as given.
// `node --test tests/node/` (scripts/test.sh runs it).

import assert from 'node:assert/strict';
import test from 'node:test';
import { surveyRows, SURVEY_COLUMNS } from '../../web/survey.js';

const entry = (scalar, fomBefore, fomAfter) => ({
  scalar,
  vector: 'flux_b',
  cosine_source: 'compensated_fluxgate',
  terms: ['u_x', 'u_y', 'u_z'],
  coefficients: [1, 2, 3],
  lambda: 0.00012,
  lambda_chosen_by: 'validation',
  band_hz: [0.1, 0.9],
  trim: 20,
  calibration: { lines: [1001.01], windows_s: null, samples: 4100 },
  manoeuvres: [{ kind: 'roll' }, { kind: 'roll' }, { kind: 'pitch' }, { kind: 'yaw' }],
  before: { fom_nt: fomBefore, noise_nt: 0.0899, std_nt: 12 },
  after: { fom_nt: fomAfter, noise_nt: 0.0257, std_nt: 0.1 },
  improvement_ratio: 1235,
  per_line: [{ line: 1002.01, samples: 1500, std_before_nt: 3.2, std_after_nt: 0.05 }],
});

test('every Tolles–Lawson entry is a row with its figures', () => {
  const rows = surveyRows({ tolles_lawson: [entry('mag_4_uc', 939.74, 1.132), entry('mag_5_uc', 471.73, null)] });
  assert.equal(rows.length, 2);
  assert.deepEqual(rows.map((r) => r.scalar), ['mag_4_uc', 'mag_5_uc']);
  assert.equal(rows[0].fom, '939.7 → 1.132');
  assert.equal(rows[1].fom, '471.7 → –', 'a FOM without manoeuvres is shown as missing');
  assert.equal(rows[0].lambda, '0.00012 (by validation)');
  assert.equal(rows[0].band, '0.1–0.9 Hz');
  assert.equal(rows[0].calibration, 'lines 1001.01; 4100 samples');
  assert.equal(rows[0].manoeuvres, 'roll 2, pitch 1, yaw 1');
  assert.equal(rows[0].perLine, '1002.01: 3.2 → 0.05 nT');
  assert.equal(rows[0].vector, 'flux_b (compensated_fluxgate)');
  assert.ok(rows[0].fomAfter < rows[0].fomBefore);
  for (const [, key] of SURVEY_COLUMNS) assert.ok(key in rows[0], key);
});

test('a file with a diurnal shows the diurnal-corrected spread of each line beside the compensated one', () => {
  const e = entry('mag_4_uc', 939.74, 1.132);
  e.diurnal_column = 'DIURNAL';
  e.per_line = [{ line: 1002.01, samples: 1500, std_before_nt: 0.91, std_after_nt: 0.91, std_after_dc_nt: 0.231 }];
  assert.equal(surveyRows({ tolles_lawson: [e] })[0].perLine, '1002.01: 0.91 → 0.91 nT (0.231 nT with DIURNAL subtracted)');
  // An older report (no diurnal_column) reads as before.
  e.diurnal_column = null;
  assert.equal(surveyRows({ tolles_lawson: [e] })[0].perLine, '1002.01: 0.91 → 0.91 nT');
});

test('a report without Tolles–Lawson entries has no survey rows', () => {
  assert.deepEqual(surveyRows({}), []);
  assert.deepEqual(surveyRows({ tolles_lawson: [] }), []);
  assert.deepEqual(surveyRows(null), []);
});
