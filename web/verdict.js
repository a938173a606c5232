// The answer a pilot needs, first: for each fitted compass the crate's verdict (`load`, `review`,
// `do_not_load`) with its reasons, then the calibration the vehicle flew with against the file
// they would load, vector and heading, on the same samples.
//
// The verdict is the crate's (`report.verdict`, `report.compasses[i].verdict`; see issue 25):
// `{ grade, reasons: [{ code, kind, message, values }], flown: Scores|null, loadable:
// Scores|null, firmware: { name, version, decided_by }|null, samples }` with `Scores = {
// vector_rms_nt, magnitude_rms_nt, heading_rms_deg, samples }`. This module only lays it out.

import { h, clear, fixed } from './ui.js';
import { forPage } from './diagnostics.js';

export const GRADES = {
  load: { title: 'Load this file', status: 'The file can be loaded', level: 'ok' },
  review: { title: 'Review before loading', status: 'Review the file before loading it', level: 'warning' },
  do_not_load: { title: 'Do not load this file', status: 'Do not load the file', level: 'error' },
};

/** A reason as a sentence: its first letter capital, a full stop at the end. */
function sentence(text) {
  const t = String(text).trim();
  if (!t) return t;
  return `${t[0].toUpperCase()}${t.slice(1)}${/[.!?]$/.test(t) ? '' : '.'}`;
}

/** The compasses of a report: `report.compasses`, else the one fitted magnetometer. */
export function compassesOf(report) {
  if (report && Array.isArray(report.compasses) && report.compasses.length) return report.compasses;
  if (report && report.verdict) return [{ mag_instance: null, label: null, verdict: report.verdict }];
  return [];
}

/** The status line's state for a report: the worst grade of its compasses, or neutral. */
export function statusLevel(report) {
  const grades = compassesOf(report).map((c) => c.verdict && c.verdict.grade);
  if (grades.includes('do_not_load')) return 'error';
  if (grades.includes('review')) return 'warning';
  if (grades.includes('load')) return 'ok';
  return 'info';
}

/** The grade of the compass whose file is written (the first, unless `instance` names one). */
export function gradeFor(report, instance = null) {
  const compasses = compassesOf(report);
  const compass = (instance !== null && compasses.find((c) => String(c.mag_instance) === String(instance))) || compasses[0];
  return compass && compass.verdict ? compass.verdict.grade : null;
}

function nt(value) {
  return value === null || value === undefined ? '–' : `${fixed(value, 0)} nT`;
}

function deg(value) {
  return value === null || value === undefined ? '–' : `${fixed(value, 1)}°`;
}

/** flown → loadable, vector and heading (and magnitude), as a small table. */
function scoresTable(flown, loadable, flownLabel) {
  const row = (label, pick, format) => h('tr', {},
    h('th', { scope: 'row' }, label),
    h('td', { class: 'num-cell', dataset: { value: flown ? String(pick(flown)) : '' } }, flown ? format(pick(flown)) : '–'),
    h('td', { class: 'num-cell', dataset: { value: loadable ? String(pick(loadable)) : '' } }, loadable ? format(pick(loadable)) : '–'));
  return h('div', { class: 'table-wrap' }, h('table', { class: 'flown-loadable', 'data-testid': 'flown-loadable' },
    h('thead', {}, h('tr', {}, h('th', { scope: 'col' }, 'RMS error'), h('th', { scope: 'col' }, flownLabel), h('th', { scope: 'col' }, 'the file to load'))),
    h('tbody', {},
      row('heading', (s) => s.heading_rms_deg, deg),
      row('vector', (s) => s.vector_rms_nt, nt),
      row('|B|', (s) => s.magnitude_rms_nt, nt))));
}

/** One compass's verdict card. */
function verdictCard(compass, { many }) {
  const v = compass.verdict;
  const grade = GRADES[v.grade] ? v.grade : 'review';
  const firmware = v.firmware;
  const title = many ? (compass.label || `compass ${compass.mag_instance}`) : (compass.label || 'The compass fitted');
  const flownLabel = firmware ? 'as flown' : 'raw';
  const card = h('article', { class: 'verdict-card', 'data-testid': 'verdict', dataset: { grade, instance: compass.mag_instance === null || compass.mag_instance === undefined ? '' : String(compass.mag_instance) } },
    h('h3', {}, title),
    h('span', { class: 'grade' }, GRADES[grade].title));
  const reasons = v.reasons || [];
  if (reasons.length) {
    card.append(h('ul', { class: 'reasons', 'data-testid': 'verdict-reasons' }, reasons.map((r) => h('li', { dataset: { code: r.code || '', kind: r.kind || '' } }, sentence(forPage(r.message))))));
  }
  if (v.flown || v.loadable) {
    card.append(scoresTable(v.flown, v.loadable, flownLabel));
    const headline = h('p', { 'data-testid': 'verdict-headline' },
      `Heading ${deg(v.flown && v.flown.heading_rms_deg)} → ${deg(v.loadable && v.loadable.heading_rms_deg)}, vector ${nt(v.flown && v.flown.vector_rms_nt)} → ${nt(v.loadable && v.loadable.vector_rms_nt)}`,
      firmware ? `: the calibration the vehicle flew with against the file as ${firmware.name} ${firmware.version || ''} loads it.` : ': the raw field against the compensated one (the log has no firmware calibration).');
    card.insertBefore(headline, card.querySelector('.table-wrap'));
  }
  const notes = [];
  if (v.samples) notes.push(`Over ${v.samples}.`);
  if (firmware && firmware.decided_by) notes.push(`Firmware ${firmware.name} ${firmware.version || ''}: ${forPage(firmware.decided_by)}.`);
  if (notes.length) card.append(h('p', { class: 'samples' }, notes.join(' ')));
  return card;
}

/** The answer: one verdict card per compass, or a note that the report has none. */
export function renderAnswer(container, report) {
  clear(container);
  const compasses = compassesOf(report).filter((c) => c.verdict);
  if (!compasses.length) {
    container.append(h('p', { class: 'answer-empty', 'data-testid': 'no-verdict' }, 'This result carries no verdict on the file to load. Read the figures below and the loss of the firmware form under “Export” before loading anything.'));
    return;
  }
  for (const compass of compasses) container.append(verdictCard(compass, { many: compasses.length > 1 }));
}
