// The firmware export on the page: the compass choice, what the ArduPilot or PX4 parameters lose
// against the full model, and the onboard calibration scored beside the new fit.
//
// Every number comes from the crate (`firmware::compasses::export_bytes`, through the worker's
// `export` operation); this module only draws them. An export is made for one fit, one firmware
// and one compass choice: for a report of one compass the compass select, for a report of several
// (`report.compasses`) the set of compasses ticked for the file and whether `do_not_load` ones
// were forced in after the second confirmation. The page keeps the results of the current fit so
// that a download after the automatic export of the log's own firmware needs no second
// computation.

import { h, clear, fixed } from './ui.js';
import { diagnosticGroups, forPage } from './diagnostics.js';
import { GRADES } from './verdict.js';

export const FIRMWARES = {
  ardupilot: { name: 'ArduPilot', file: '.param' },
  px4: { name: 'PX4', file: '.params' },
};

/**
 * The compass choice: `auto` (the one the log's magnetometer is) or the n-th compass, which is
 * ArduPilot compass n (`COMPASS_`, `COMPASS_*2`, `COMPASS_*3`) and PX4 calibration slot n − 1
 * (`CAL_MAG0_` …); PX4 has a fourth slot that ArduPilot does not.
 */
export const COMPASS_CHOICES = [
  { value: 'auto', label: 'the log’s magnetometer' },
  { value: '1', label: 'first: ArduPilot compass 1 (COMPASS_OFS_*), PX4 slot 0 (CAL_MAG0_*)' },
  { value: '2', label: 'second: ArduPilot compass 2 (COMPASS_OFS2_*), PX4 slot 1 (CAL_MAG1_*)' },
  { value: '3', label: 'third: ArduPilot compass 3 (COMPASS_OFS3_*), PX4 slot 2 (CAL_MAG2_*)' },
  { value: '4', label: 'fourth: PX4 slot 3 (CAL_MAG3_*) only' },
];

/** The crate's `compass` argument for a choice: ArduPilot 1–3, PX4 slot 0–3, or `null`. */
export function compassArgument(firmware, choice) {
  if (choice === 'auto') return null;
  const n = Number(choice);
  return firmware === 'px4' ? n - 1 : n;
}

/** Why a firmware cannot take a compass choice, or `null` when it can. */
export function compassProblem(firmware, choice) {
  if (firmware === 'ardupilot' && choice === '4') return 'ArduPilot calibrates three compasses; choose the first, second or third for ArduPilot.';
  return null;
}

/** The firmware of the onboard calibration the fitted log carries (`ardupilot`, `px4`), if any. */
export function logFirmware(report) {
  const inputs = (report && report.inputs) || [];
  const onboard = (inputs[0] && inputs[0].onboard_calibration) || (report && report.input && report.input.onboard_calibration);
  if (!onboard || !onboard.firmware) return null;
  const name = String(onboard.firmware).toLowerCase().replace(/[^a-z0-9]/g, '');
  return name in FIRMWARES ? name : null;
}

function degrees(value, digits = 3) {
  return value === null || value === undefined ? '–' : `${fixed(value, digits)}°`;
}

function ntValue(value, digits = 1) {
  return value === null || value === undefined ? '–' : `${fixed(value, digits)} nT`;
}

const METHODS = {
  exact: 'exact: the model fits the firmware’s form, so the parameters reproduce it to float32',
  refit: 'fitted on the log: the best form the firmware can hold (symmetric at most, one regressor, no lag)',
  projection: 'projected from the model: the firmware’s form nearest to the model, computed from the model alone (not refitted on the log), so its loss is only estimated',
  // With a log, the crate scored the projection and the refit on it and kept the better one.
  projection_measured: 'projected from the model: the firmware’s form nearest to the model, which measured better on this log than a refit',
};

/** Describes one export: what was written, what it loses, and the warnings about limits. */
export function renderLoss(container, firmware, output) {
  clear(container);
  const loss = output.loss;
  container.dataset.firmware = firmware;
  container.dataset.method = output.method;
  container.dataset.rotationDeg = String(output.residual_rotation_deg);
  if (loss) {
    container.dataset.vectorNt = String(loss.vector_rms_nt);
    container.dataset.magnitudeNt = String(loss.magnitude_rms_nt);
    container.dataset.headingDeg = String(loss.heading_rms_deg);
  } else {
    for (const key of ['vectorNt', 'magnitudeNt', 'headingDeg']) delete container.dataset[key];
  }
  const what = `${FIRMWARES[firmware].name}, ${output.compass}: ${output.rung} form${output.regressor ? ` with ${output.regressor}` : ''}, ${METHODS[output.method === 'projection' && loss ? 'projection_measured' : output.method] || output.method}.`;
  container.append(h('p', {}, h('strong', {}, 'Written: '), what, ' ', h('code', {}, output.file_name)));
  container.append(h('p', { 'data-testid': 'export-loss-numbers' },
    h('strong', {}, 'Lost against the full model: '),
    loss
      ? `residual rotation ${degrees(output.residual_rotation_deg)}; vector ${ntValue(loss.vector_rms_nt, 2)}, magnitude ${ntValue(loss.magnitude_rms_nt, 2)}, heading ${degrees(loss.heading_rms_deg)} RMS over ${loss.samples} samples of the log.`
      : `residual rotation ${degrees(output.residual_rotation_deg)} (no log to measure the rest on).`));
  if (output.not_representable && output.not_representable.length) {
    container.append(h('p', { class: 'hint' }, 'What the firmware cannot hold:'), h('ul', { class: 'dropped' }, output.not_representable.map((d) => h('li', {}, forPage(d)))));
  }
  if (output.orientation_check && output.orientation_check.verdict) {
    container.append(h('p', { class: 'hint' }, `Orientation check: ${forPage(output.orientation_check.verdict)}`));
  }
  const groups = diagnosticGroups(output.warnings);
  if (groups) container.append(h('div', { 'data-testid': 'export-warnings' }, groups));
}

const ROW_LABELS = {
  raw: 'raw magnetometer',
  existing: 'existing onboard calibration',
  model: 'new fit (full model)',
  firmware: 'firmware form (the exported parameters)',
};

/** The score rows of an export as the comparison table: raw, existing, new fit, firmware form. */
export function renderCalibrationCompare(container, firmware, output) {
  clear(container);
  const rows = output.rows || [];
  container.hidden = rows.length === 0;
  if (!rows.length) return;
  const existing = rows.some((r) => r.kind === 'existing');
  container.dataset.firmware = firmware;
  container.append(
    h('p', { class: 'hint' }, existing
      ? `The calibration the log was recorded with, the new fit and the ${FIRMWARES[firmware].name} parameters, each applied to the raw log and compared with the reference (RMS; heading in degrees).`
      : `The new fit and the ${FIRMWARES[firmware].name} parameters against the reference (RMS; heading in degrees). The log carries no onboard calibration to compare with.`,
    ' The firmware form is scored as the autopilot runs it: at the magnetometer’s time stamp and against the unrotated reference; what the model’s time lag or reference rotation gains is the difference between the last two rows (the loss above compares the two corrected fields sample by sample).'),
    h('div', { class: 'table-wrap' }, h('table', { 'data-testid': 'calibration-table' },
      h('thead', {}, h('tr', {}, h('th', { scope: 'col' }, ''), h('th', { scope: 'col' }, 'vector'), h('th', { scope: 'col' }, '|B|'), h('th', { scope: 'col' }, 'heading'))),
      h('tbody', {}, rows.map((r) => h('tr', {
        class: r.kind,
        dataset: { kind: r.kind, vectorNt: String(r.vector_rms_nt), magnitudeNt: String(r.magnitude_rms_nt), headingDeg: String(r.heading_rms_deg), samples: String(r.samples) },
      },
      h('th', { scope: 'row', title: r.label }, ROW_LABELS[r.kind] || r.label),
      h('td', {}, ntValue(r.vector_rms_nt)),
      h('td', {}, ntValue(r.magnitude_rms_nt)),
      h('td', {}, degrees(r.heading_rms_deg, 2))))))));
}

/** Fills the compass choice once. */
export function buildCompassChoice(select) {
  if (select.options.length) return;
  for (const { value, label } of COMPASS_CHOICES) select.append(h('option', { value }, label));
  select.value = 'auto';
}

// ---------------------------------------------------------------------------------------------
// Several compasses in one file (issue 25 item 4).

/** A grade in a few words, for the compass list and the file's own grade. */
const GRADE_WORDS = { load: 'load', review: 'review', do_not_load: 'do not load' };

/**
 * The compasses a file of this report can hold several of: `report.compasses` when the fit ran on
 * more than one magnetometer, else none (a single compass is chosen with the compass select).
 */
export function fileCompasses(report) {
  const compasses = (report && Array.isArray(report.compasses) && report.compasses) || [];
  return compasses.length > 1 ? compasses : [];
}

function compassName(c) {
  return c.label || `compass ${c.mag_instance}`;
}

/** `flown → loadable` vector and heading of a verdict, as the crate measured them. */
function flownToLoadable(verdict) {
  const f = verdict && verdict.flown;
  const l = verdict && verdict.loadable;
  if (!f || !l) return 'flown → loadable not measured';
  return `flown → loadable ${fixed(f.vector_rms_nt, 0)} → ${fixed(l.vector_rms_nt, 0)} nT, ${fixed(f.heading_rms_deg, 1)}° → ${fixed(l.heading_rms_deg, 1)}°`;
}

/**
 * One checkbox per compass of the report: its name and magnetometer, its verdict's grade and
 * flown → loadable. Ticked by default unless the crate graded it `do_not_load`.
 */
export function renderCompassPicks(container, compasses) {
  clear(container);
  for (const c of compasses) {
    const grade = c.verdict && GRADES[c.verdict.grade] ? c.verdict.grade : null;
    const instance = String(c.mag_instance);
    const box = h('input', {
      type: 'checkbox', value: instance, 'data-testid': 'export-compass-pick', checked: grade !== 'do_not_load', dataset: { instance, grade: grade || '' },
    });
    container.append(h('label', { class: 'check compass-pick', dataset: { instance, grade: grade || '' } },
      box,
      h('span', {}, h('strong', {}, compassName(c)), ' ',
        h('span', { class: 'grade-word', dataset: { grade: grade || '' } }, grade ? GRADE_WORDS[grade] : 'no verdict'),
        ' ', h('span', { class: 'hint' }, flownToLoadable(c.verdict)))));
  }
}

/** The magnetometers ticked for the file, in the report's order. */
export function pickedCompasses(container) {
  return [...container.querySelectorAll('input[type=checkbox]:checked')].map((box) => box.value);
}

/**
 * The compasses of `names` that cannot go into a file unforced, each `{ label, reasons }`: by
 * the crate's export when there is one (its entry left out with a `do_not_load` verdict), else by
 * the report's verdict.
 */
export function doNotLoadAmong(names, report, output = null) {
  const entries = (output && output.compasses) || [];
  return compassesOfNames(names, report).flatMap((c) => {
    const entry = entries.find((e) => String(e.mag_instance) === String(c.mag_instance));
    const verdict = entry ? entry.export && entry.export.verdict : c.verdict;
    const left = entry ? !entry.included : true;
    return left && verdict && verdict.grade === 'do_not_load' ? [{ label: compassName(c), reasons: verdict.reasons || [] }] : [];
  });
}

function compassesOfNames(names, report) {
  return ((report && report.compasses) || []).filter((c) => names.includes(String(c.mag_instance)));
}

/**
 * What the file holds, per compass of the report: in or left out and the crate's reason (a
 * compass not ticked was not asked for), then the file's grade (the crate's `file_grade`: the worst
 * of the compasses in it).
 */
export function renderCompassFiles(container, report, output, picked) {
  const entries = output.compasses || [];
  const inside = entries.filter((e) => e.included);
  // The crate grades the whole file: the worst of the compasses in it.
  const fileGrade = GRADE_WORDS[output.file_grade] ? output.file_grade : null;
  const forced = inside.filter((e) => e.export && e.export.verdict && e.export.verdict.grade === 'do_not_load');
  const list = h('ul', { class: 'compass-files' }, ((report && report.compasses) || []).map((c) => {
    const instance = String(c.mag_instance);
    const entry = entries.find((e) => String(e.mag_instance) === instance);
    const grade = entry && entry.export && entry.export.verdict ? entry.export.verdict.grade : '';
    const slot = entry && entry.export ? ` → ${entry.export.compass}` : '';
    const state = entry ? (entry.included ? 'in the file' : 'left out') : 'not ticked';
    const why = entry ? forPage(entry.why) : 'left out: not ticked above; the vehicle keeps its present calibration for it';
    return h('li', { dataset: { instance, included: entry && entry.included ? '1' : '0', chosen: picked.includes(instance) ? '1' : '0', grade } },
      h('strong', {}, `${compassName(c)}${slot}: ${state}`), ` (${why})`);
  }));
  const box = h('div', { class: 'compass-files-box', 'data-testid': 'export-compass-files', dataset: { fileGrade: fileGrade || '', included: inside.map((e) => e.mag_instance).join(','), forced: forced.length ? '1' : '0' } },
    h('p', {}, h('strong', {}, `The file holds ${inside.length} of ${(report && report.compasses || []).length} compasses`),
      fileGrade ? `, graded ${GRADE_WORDS[fileGrade]} (the worst grade of the compasses in it):` : ':'),
    list);
  if (forced.length) {
    box.append(h('p', { class: 'forced', 'data-testid': 'export-forced' },
      h('strong', {}, 'Forced: '),
      `${forced.map((e) => e.label).join(' and ')} ${forced.length > 1 ? 'are' : 'is'} graded do not load and ${forced.length > 1 ? 'were' : 'was'} written only because you confirmed it; the file’s header says so. Do not load this file into a vehicle.`));
  }
  container.append(box);
  return { fileGrade, forced: forced.length > 0 };
}
