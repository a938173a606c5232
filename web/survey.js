// The survey view: every scalar magnetometer a report's Tolles–Lawson entries compensate, side by
// side (issue 26 item 5). Reads `report.tolles_lawson` as COMMON.md's contract gives it
// (`{scalar, vector, cosine_source, terms, coefficients, lambda, lambda_chosen_by, band_hz, trim,
// calibration: {lines, windows_s, samples}, manoeuvres, before: {fom_nt, noise_nt, std_nt},
// after: {…}, improvement_ratio, diurnal_column, per_line: [{line, samples, std_before_nt, std_after_nt,
// std_after_dc_nt}]}`) and
// derives nothing: every number shown is the crate's, only formatted here.
//
// The answer comes first, as for a pilot: one card per sensor with the crate's grade (`use`,
// `review`, `do_not_use`) and its reasons (`grade_reasons`), FOM and IR, and a raw against
// compensated time plot of `series.tolles_lawson` (the crate's decimated series, drawn as they
// are); the table of every figure follows in “The new model’s own figures”.

import { h, sig } from './ui.js';
import { lineChart, plotBox, COLORS } from './plots.js';

/** The crate's grades of a Tolles–Lawson compensation, with the verdict card colour each takes. */
export const SURVEY_GRADES = {
  use: { title: 'Use this compensation', card: 'load' },
  review: { title: 'Review before using it', card: 'review' },
  do_not_use: { title: 'Do not use this compensation', card: 'do_not_load' },
};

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

/**
 * Per-line standard deviations before → after compensation (`1002.01: 1.2 → 0.05 nT`), with the
 * diurnal-corrected one when the file has a diurnal (`diurnal_column`, `std_after_dc_nt`).
 */
function perLineText(perLine, diurnalColumn) {
  if (!Array.isArray(perLine) || !perLine.length) return '–';
  return perLine.map((l) => {
    const dc = diurnalColumn && Number.isFinite(l.std_after_dc_nt) ? ` (${sig(l.std_after_dc_nt, 3)} nT with ${diurnalColumn} subtracted)` : '';
    return `${l.line}: ${sig(l.std_before_nt, 3)} → ${sig(l.std_after_nt, 3)} nT${dc}`;
  }).join('; ');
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
    perLine: perLineText(e.per_line, e.diurnal_column),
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
    h('h3', {}, `Scalar magnetometers (Tolles–Lawson): ${rows.length}`), h('div', { class: 'table-wrap' }, table));
  container.append(section);
  return section;
}

/** The Tolles–Lawson entries of a report (none for a report without a survey fit). */
export function surveyEntries(report) {
  return (report && Array.isArray(report.tolles_lawson) && report.tolles_lawson) || [];
}

/** One sensor's answer card: the grade and its reasons first, the headline figures, the plot box. */
function sensorCard(entry) {
  const grade = SURVEY_GRADES[entry.grade] ? entry.grade : 'review';
  const fomBefore = entry.before && entry.before.fom_nt;
  const fomAfter = entry.after && entry.after.fom_nt;
  const card = h('article', {
    class: 'verdict-card survey-card',
    'data-testid': 'survey-sensor',
    dataset: {
      scalar: entry.scalar,
      grade: SURVEY_GRADES[grade].card,
      surveyGrade: grade,
      fomBefore: String(fomBefore),
      fomAfter: String(fomAfter),
      improvementRatio: String(entry.improvement_ratio),
    },
  },
  h('h3', {}, `${entry.scalar}${entry.column && entry.column !== entry.scalar ? ` (${entry.column})` : ''}`),
  h('span', { class: 'grade', 'data-testid': 'survey-grade' }, SURVEY_GRADES[grade].title));
  const reasons = entry.grade_reasons || [];
  if (reasons.length) card.append(h('ul', { class: 'reasons' }, reasons.map((r) => h('li', {}, r))));
  card.append(h('p', { 'data-testid': 'survey-headline' },
    `Figure of merit ${sig(fomBefore, 4)} → ${sig(fomAfter, 4)} nT, improvement ratio ${sig(entry.improvement_ratio, 4)}, `,
    `4th-difference noise ${sig(entry.before && entry.before.noise_nt, 3)} → ${sig(entry.after && entry.after.noise_nt, 3)} nT.`));
  // A current term's coefficient is in nT per unit of its column (nT/A for a current in A).
  const currents = (entry.terms || []).map((t, i) => [t, (entry.coefficients || [])[i]]).filter(([t]) => String(t).startsWith('current:'));
  if (currents.length) {
    card.append(h('ul', { class: 'survey-currents', 'data-testid': 'survey-current-terms' }, currents.map(([t, k]) => {
      const name = t.slice('current:'.length);
      return h('li', { dataset: { current: name, coefficient: String(k) } }, `current ${name}: ${sig(k, 4)} nT per unit of ${name} (nT/A for a current in A)`);
    })));
  }
  return card;
}

/**
 * The survey answer, before the vector verdicts in `container`: one card per scalar
 * magnetometer, side by side where there is room (stacked on a phone), and the download buttons
 * `downloads` (`[{ label, testid, onClick }]`) under them. Returns the cards by scalar, for the
 * plots, or null when the report has no Tolles–Lawson entries.
 */
export function renderSurveyAnswer(container, report, downloads = []) {
  const entries = surveyEntries(report);
  if (!container || !entries.length) return null;
  const grid = h('div', { class: 'compasses survey-cards' });
  const cards = new Map();
  for (const entry of entries) {
    const card = sensorCard(entry);
    cards.set(entry.scalar, card);
    grid.append(card);
  }
  const section = h('section', { class: 'survey-answer', 'data-testid': 'survey-answer' },
    h('h3', {}, `Scalar magnetometers compensated by Tolles–Lawson: ${entries.length}`), grid);
  if (downloads.length) {
    section.append(h('div', { class: 'actions' }, downloads.map((d) => h('button', { type: 'button', 'data-testid': d.testid, onclick: d.onClick }, d.label))));
  }
  container.prepend(section);
  return cards;
}

/**
 * Draws each sensor's raw and compensated field over time (`series.tolles_lawson`, decimated by
 * the crate) into its card.
 */
export function drawSurveyPlots(cards, series) {
  if (!cards) return;
  for (const s of (series && series.tolles_lawson) || []) {
    const card = cards.get(s.scalar);
    if (!card) continue;
    const old = card.querySelector('.plot-box');
    if (old) old.remove();
    const { box, plot } = plotBox(`${s.scalar}: measured and compensated`, `Drawn from ${s.t_s.length} points (min/max per column). Drag to zoom, double-click to see all.`, 'survey-plot');
    box.dataset.scalar = s.scalar;
    box.dataset.points = String(s.t_s.length);
    card.append(box);
    lineChart(plot, {
      x: s.t_s,
      lines: [
        { label: 'measured', values: s.raw_nt, color: COLORS.before },
        { label: 'compensated', values: s.comp_nt, color: COLORS.after, width: 1.5 },
      ],
      yLabel: 'nT',
      height: 200,
    });
  }
}
