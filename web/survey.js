// The survey view: every scalar magnetometer a report's Tolles–Lawson entries compensate, side by
// side (issue 26 item 5). Reads `report.tolles_lawson` as COMMON.md's contract gives it
// (`{scalar, vector, cosine_source, terms, coefficients, lambda, lambda_chosen_by, band_hz, trim,
// calibration: {lines, windows_s, samples}, manoeuvres, before: {fom_nt, noise_nt, std_nt},
// after: {…}, improvement_ratio, per_line: [{line, samples, std_before_nt, std_after_nt}]}`) and
// derives nothing: every number shown is the crate's, only formatted here.

import { h, sig } from './ui.js';

/** `a → b` for a before/after pair of numbers (nT), `–` for a missing one. */
function beforeAfter(before, after, digits = 4) {
  return `${sig(before, digits)} → ${sig(after, digits)}`;
}

/** What the calibration data were: the lines, else the time windows, and the sample count. */
function calibrationText(calibration) {
  if (!calibration) return '–';
  const parts = [];
  if (Array.isArray(calibration.lines) && calibration.lines.length) parts.push(`lines ${calibration.lines.join(', ')}`);
  if (Array.isArray(calibration.windows_s) && calibration.windows_s.length) {
    parts.push(`windows ${calibration.windows_s.map(([a, b]) => `${sig(a, 6)}–${sig(b, 6)} s`).join(', ')}`);
  }
  if (!parts.length) parts.push('whole file');
  if (Number.isFinite(calibration.samples)) parts.push(`${calibration.samples} samples`);
  return parts.join('; ');
}

/** The manoeuvres found, as counts per kind (`roll 4, pitch 4, yaw 4`). */
function manoeuvresText(manoeuvres) {
  if (!Array.isArray(manoeuvres) || !manoeuvres.length) return 'none found';
  const counts = new Map();
  for (const m of manoeuvres) {
    const kind = (m && (m.kind || m.axis)) || 'manoeuvre';
    counts.set(kind, (counts.get(kind) || 0) + 1);
  }
  return [...counts].map(([kind, n]) => `${kind} ${n}`).join(', ');
}

/** Per-line standard deviations after compensation (`1002.01: 0.05 nT`). */
function perLineText(perLine) {
  if (!Array.isArray(perLine) || !perLine.length) return '–';
  return perLine.map((l) => `${l.line}: ${sig(l.std_before_nt, 3)} → ${sig(l.std_after_nt, 3)} nT`).join('; ');
}

/**
 * One row per Tolles–Lawson entry, as the texts the table shows (pure: no DOM, so Node tests
 * it). Columns in the order of `SURVEY_COLUMNS`.
 */
export function surveyRows(report) {
  const entries = (report && Array.isArray(report.tolles_lawson) && report.tolles_lawson) || [];
  return entries.map((e) => ({
    scalar: e.scalar,
    vector: `${e.vector || '–'} (${e.cosine_source || '–'})`,
    fom: beforeAfter(e.before && e.before.fom_nt, e.after && e.after.fom_nt),
    improvement: sig(e.improvement_ratio, 4),
    noise: beforeAfter(e.before && e.before.noise_nt, e.after && e.after.noise_nt, 3),
    perLine: perLineText(e.per_line),
    lambda: `${sig(e.lambda, 3)} (${e.lambda_chosen_by === 'validation' ? 'by validation' : 'given'})`,
    band: Array.isArray(e.band_hz) ? `${sig(e.band_hz[0], 3)}–${sig(e.band_hz[1], 3)} Hz` : 'none',
    calibration: calibrationText(e.calibration),
    manoeuvres: manoeuvresText(e.manoeuvres),
    // Kept as numbers for the page's own checks (the e2e test compares them).
    fomBefore: e.before ? e.before.fom_nt : null,
    fomAfter: e.after ? e.after.fom_nt : null,
  }));
}

/** The table's columns: heading and the row field shown. */
export const SURVEY_COLUMNS = [
  ['sensor', 'scalar'],
  ['direction cosines', 'vector'],
  ['FOM before → after, nT', 'fom'],
  ['improvement ratio', 'improvement'],
  ['4th-difference noise, nT', 'noise'],
  ['per line std, nT', 'perLine'],
  ['λ', 'lambda'],
  ['band', 'band'],
  ['calibration', 'calibration'],
  ['manoeuvres', 'manoeuvres'],
];

/**
 * Appends the survey table to `container` when the report has Tolles–Lawson entries; nothing
 * otherwise. Returns the section, or null.
 */
export function renderSurvey(container, report) {
  const rows = surveyRows(report);
  if (!container || !rows.length) return null;
  const table = h('table', { class: 'survey-table', 'data-testid': 'survey-table' },
    h('thead', {}, h('tr', {}, SURVEY_COLUMNS.map(([heading]) => h('th', { scope: 'col' }, heading)))),
    h('tbody', {}, rows.map((row) => h('tr', {
      'data-testid': 'survey-row',
      dataset: { scalar: row.scalar, fomBefore: String(row.fomBefore), fomAfter: String(row.fomAfter) },
    }, SURVEY_COLUMNS.map(([, key]) => h('td', {}, row[key]))))));
  const section = h('section', { class: 'survey', 'data-testid': 'survey' },
    h('h3', {}, `Scalar magnetometers (Tolles–Lawson): ${rows.length}`), table);
  container.append(section);
  return section;
}
