// The crate's coded diagnostics on the page: three kinds (information, caution, fault), each with
// advice chosen by its code and worded for this page (what to click or change here).
//
// A diagnostic is `{ code, kind, message, location, values }` (`crate::error::Warning`, the
// report's `diagnostics`). The advice is looked up by `code` only, never by the message's text.
// Older reports and readers give plain strings or `{ location, message }`; those are shown as
// cautions without advice. The crate's messages are written for the command line as well; the
// few command-line options they name are rewritten into the page's controls by `forPage`.

import { h } from './ui.js';

export const KINDS = {
  fault: { label: 'Fault', heading: 'Faults: the result cannot be trusted until these are fixed' },
  caution: { label: 'Caution', heading: 'Cautions: check these before you load the file' },
  info: { label: 'Information', heading: 'Information' },
};

/**
 * What to do about each code, on this page. Keyed by `Warning::code`; a code without an entry
 * gets no advice (its message stands alone). Each entry is tested against a warning of its code.
 */
export const ADVICE = {
  // Reading the file.
  rows_skipped: 'Rows that could not be read were left out. If many were, check the file near the rows named and the mapping in step 2.',
  samples_skipped: 'Samples without a finite value were left out. If many were, check the magnetometer and attitude columns in step 2.',
  non_finite: 'Samples without a finite value were left out. If many were, check the magnetometer and attitude columns in step 2.',
  fmt_damaged: 'The log’s message definitions are damaged, so some records could not be decoded. Use the log as the autopilot wrote it (copy it again from the SD card), not a converted or truncated copy.',
  truncated: 'The file ends in the middle of a record: the part before it was read. Copy the log again if you expected more.',
  time_not_monotonic: 'The log’s clock jumps back; the samples were put in time order. Check in step 2 that the time column is the right one.',
  mag_unit_suspect: 'The field strength does not match the earth’s: choose the magnetometer unit in step 2 (1 mG = 100 nT, 1 µT = 1000 nT, 1 G = 100 000 nT).',
  mag_unit_guessed: 'The magnetometer unit was guessed from the size of the field; if it is wrong, choose it in step 2.',
  angle_unit_guessed: 'The angle unit was guessed; if the attitude looks wrong, choose degrees or radians in step 2.',
  time_unit_guessed: 'The time unit was guessed; if the time span looks wrong, choose it in step 2.',
  column_guessed: 'A column’s role was guessed from its name; check it in step 2.',
  // The reference.
  igrf_extrapolated: 'IGRF-14 is defined up to 2030; later dates are extrapolated. If you have a measured total field, enter it in step 3.',
  reference_mismatch: 'The measured field does not match the reference: check the site and date in step 3, and the magnetometer unit in step 2.',
  no_position: 'The log has no position: enter the site in step 3 (paste coordinates in any common form).',
  // Orientation and attitude.
  orientation_suspect: 'The magnetometer does not follow the attitude: check the magnetometer orientation (the axes in step 2, or the autopilot’s compass orientation parameter) and the attitude convention in step 2 before loading anything.',
  inclination_mismatch: 'The field’s inclination differs from the reference: the attitude convention or the magnetometer axes in step 2 probably do not match.',
  large_misalignment: 'The fit needs a large rotation between the sensor and the attitude: check the compass orientation on the vehicle and the attitude convention in step 2.',
  reflection: 'One magnetometer axis looks inverted: check the signs of the axes in step 2.',
  // Excitation and the model.
  weak_excitation: 'The vehicle turned mostly about one axis, so some parameters are poorly determined: include a part of the log with more pitch and roll in step 4 (turns, banked figure eights), or record a calibration flight that does.',
  insufficient_excitation: 'The motion cannot determine the model: include a part of the log with more pitch and roll in step 4, or choose a simpler model form in step 4.',
  ill_conditioned: 'The fit is poorly conditioned: choose a simpler model form in step 4 (offsets or scale), or include more varied motion.',
  many_rejected: 'The robust fit set aside many samples: look at the shaded spans in the plot of step 4 and leave out take-off, landing or a crash by choosing the range to fit.',
  lag_at_limit: 'The time lag reached the edge of its search range: check the time columns, or fix the lag in step 4.',
  regressor_unused: 'A regressor did not help and was left out; nothing to do unless you expected its interference.',
  // The firmware file.
  firmware_unknown: 'The firmware version could not be read from the log; the file is written for the newest form. Check the parameters before loading.',
  firmware_drops_parameter: 'The firmware of this log does not have some parameters of the model; they are left out of the file, and what that costs is measured in the answer above.',
  parameter_out_of_range: 'A parameter is beyond what the firmware accepts or what is physically plausible: do not load the file; check the compass orientation and the log.',
  arming_limit: 'A parameter is beyond the autopilot’s arming check: the vehicle would refuse to arm with this file. Do not load it; check the compass mounting.',
  online_bias_unknown: 'The log holds only the corrected field, so the autopilot’s online bias is unknown and the offsets may be off by it: prefer a log that records sensor_mag.',
  not_better_than_flown: 'The file is no better than the calibration the vehicle flew with: keep the current calibration.',
  heading_error_large: 'The heading error stays large after the fit: do not rely on this compass; check its orientation and the interference around it.',
  loss_not_measured: 'The loss of the firmware form could not be measured on the log; open the log the report was fitted on and fit again.',
};

/** Command-line options named by the crate's messages, and this page's control for each. */
const PAGE_WORDS = [
  [/give it with --mag-unit|give --mag-unit to choose|--mag-unit/g, 'choose the magnetometer unit in step 2'],
  [/(?:map (?:it|one) with |with )?--map (\w+)=(?:NAME|#N)/g, (_, role) => `choose the column for ${role} in step 2`],
  [/--map roll=NAME --map pitch=NAME --map yaw=NAME \(or alpha\/beta\/gamma, qw\/qx\/qy\/qz\)/g, 'choose the attitude columns in step 2'],
  [/(?:map columns )?with --map ROLE=#N/g, 'choose the columns in step 2'],
  [/override with --map and --quat-order|--quat-order( xyzw)?/g, 'choose the attitude convention in step 2'],
  [/--convention/g, 'the attitude convention in step 2'],
  [/--angle-unit( deg)?/g, 'the angle unit in step 2'],
  [/--time-unit( \([^)]*\))?/g, 'the time unit in step 2'],
  [/--delimiter/g, 'a different file (the delimiter could not be recognised)'],
  [/--format/g, 'a log of a format magcomp reads'],
  [/give --window T0,T1 with T0 ≤ T1/g, 'choose a range with its start before its end in step 4'],
  [/--window/g, 'the range in step 4'],
  [/give (?:the [a-z ]+ )?with --site LAT,LON,HEIGHT_M --time T/g, 'enter the site and date in step 3'],
  [/--site LAT,LON,HEIGHT_M --time T/g, 'the site and date in step 3'],
  [/--site/g, 'the site in step 3'],
  [/--reference-intensity-nt|--reference-columns|--reference-enu/g, 'the reference in step 3'],
  [/--mag-instance (\S+):/g, 'compass $1:'],
  [/--mag-instance/g, 'the magnetometer stream of step 2'],
  [/choose one with --attitude-source/g, 'choose one as the attitude stream in step 2'],
  [/--attitude-source/g, 'the attitude stream of step 2'],
  [/--force/g, 'the confirmation'],
  [/`magcomp [^`]*`/g, 'this page'],
  [/--compass (\d)/g, 'compass $1'],
  [/give --position-unit deg|--position-unit( deg)?/g, 'choose the position unit in step 2'],
  [/;? ?on the command line [^)]*/g, ''],
  [/,? ?--(?:igrf-track|reference-ned [A-Z,]+|reference-enu [A-Z,]+|reference-columns)/g, ''],
  // Anything else: the option's words, as the name of the setting.
  [/--([a-z][a-z-]*)/g, (_, name) => `the “${name.replace(/-/g, ' ')}” setting`],
];

/** A crate message with the command-line options it names rewritten as this page's controls. */
export function forPage(message) {
  let text = String(message);
  for (const [pattern, words] of PAGE_WORDS) text = text.replace(pattern, words);
  return text;
}

/** A diagnostic of any of the forms the crate has given over time, as `{ code, kind, … }`. */
export function normalise(item) {
  if (typeof item === 'string') return { code: null, kind: 'caution', message: item, location: null, values: {} };
  return {
    code: item.code || null,
    kind: KINDS[item.kind] ? item.kind : 'caution',
    message: item.message || String(item),
    location: item.location || null,
    values: item.values || {},
  };
}

/** The report's diagnostics: `diagnostics` when the crate gives them, else the plain `warnings`. */
export function reportDiagnostics(report) {
  if (report && Array.isArray(report.diagnostics)) return report.diagnostics.map(normalise);
  return ((report && report.warnings) || []).map(normalise);
}

/** One diagnostic as a list item with its kind, location, message and advice. */
export function diagnosticItem(item) {
  const d = normalise(item);
  const advice = d.code ? ADVICE[d.code] : null;
  return h('li', { class: 'diagnostic', dataset: { kind: d.kind, code: d.code || '' } },
    h('span', { class: 'kind-label' }, `${KINDS[d.kind].label}:`),
    d.location ? h('span', { class: 'where' }, `${d.location}: `) : null,
    h('span', { class: 'message' }, forPage(d.message)),
    advice ? h('span', { class: 'advice', 'data-testid': 'advice' }, `What to do here: ${advice}`) : null);
}

/**
 * The diagnostics in three groups, faults first; information is folded. Returns null when
 * there are none.
 */
export function diagnosticGroups(items, { foldInfo = true } = {}) {
  const all = (items || []).map(normalise);
  if (!all.length) return null;
  const box = h('div', { class: 'diagnostics-groups' });
  for (const kind of ['fault', 'caution', 'info']) {
    const group = all.filter((d) => d.kind === kind);
    if (!group.length) continue;
    const list = h('ul', { class: 'diagnostics', dataset: { kind } }, group.map(diagnosticItem));
    if (kind === 'info' && foldInfo) {
      box.append(h('details', { class: 'diagnostics-group', dataset: { kind } }, h('summary', {}, `${KINDS.info.heading} (${group.length})`), list));
    } else {
      box.append(h('div', { class: 'diagnostics-group', dataset: { kind } }, h('h3', {}, `${KINDS[kind].heading} (${group.length})`), list));
    }
  }
  return box;
}
