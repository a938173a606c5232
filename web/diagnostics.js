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
  // Reading delimited text.
  rows_dropped: 'Rows with a cell that is not a number were left out. If many were, check the rows named and the columns chosen in step 2.',
  missing_values: 'Rows with a missing value are kept and skipped by the fit; nothing to do unless many are.',
  invalid_dates_dropped: 'Rows without a valid date were left out: check the UTC date-time column in step 2.',
  no_time_column: 'No time column was found, so samples are numbered as seconds: choose the time column in step 2.',
  date_without_time: 'The rows have a date but no time of day, so UTC is taken as midnight: choose a date-time column in step 2 if there is one, or enter the site and date in step 3.',
  time_unit_guessed: 'The time unit was guessed from the values: if the log’s duration looks wrong, choose the time unit in step 2.',
  time_backwards: 'The log’s clock goes backwards and the samples were sorted: check in step 2 that the time column is the right one.',
  delimiter_uncertain: 'The columns may be split wrongly: check in step 2 that each role has a sensible column; if not, save the file as plain CSV.',
  headerless_euler: 'The file has no header, so the columns were read as magnetometer then roll, pitch, yaw: check the attitude convention and columns in step 2.',
  headerless_quaternion: 'The file has no header, so four columns were read as a quaternion: check the attitude convention and columns in step 2.',
  several_attitude_groups: 'The file has more than one set of attitude columns: choose the attitude convention in step 2 if the one used is wrong.',
  quaternion_order_assumed: 'The scalar part of the quaternion was taken to come first: if it comes last, choose the quaternion order in step 2.',
  quaternion_not_unit: 'Rows with a quaternion that is not a rotation were left out: check the quaternion columns and their order in step 2.',
  mag_unit_ambiguous: 'The magnetometer unit could not be told for sure: choose the magnetometer unit in step 2 (1 mG = 100 nT, 1 µT = 1000 nT, 1 G = 100 000 nT).',
  mag_unit_unknown: 'The magnetometer unit cannot be guessed: choose the magnetometer unit in step 2.',
  mag_unit_names_disagree: 'The column names and the values disagree on the unit: choose the magnetometer unit in step 2.',
  angle_unit_guessed: 'The angle unit was guessed from the values: if the attitude looks wrong, choose degrees or radians in step 2.',
  position_out_of_range: 'Rows with an impossible latitude or longitude were left out: check the position columns in step 2.',
  // Reading binary logs.
  impossible_formats: 'The log’s message definitions are damaged, so some records could not be decoded: use the log as the autopilot wrote it (copy it again from the SD card), not a converted or truncated copy.',
  damaged_regions_skipped: 'Damaged parts of the file were skipped: if much was lost, copy the log again from the vehicle.',
  undecodable_messages: 'Some messages could not be decoded and were skipped: if the magnetometer or attitude is among them, copy the log again from the vehicle.',
  messages_refused: 'Some messages were skipped as damaged: if much was lost, copy the log again from the vehicle.',
  formats_unreadable: 'Some topics could not be read and were skipped: if the magnetometer or attitude is among them, copy the log again from the vehicle.',
  logger_dropouts: 'The logger lost data during the flight, so the streams have gaps: prefer a log without dropouts (a faster SD card, fewer topics logged).',
  samples_out_of_order: 'Samples with damaged time stamps were left out: nothing to do unless many were.',
  mag_implausible_dropped: 'Samples no magnetometer could measure (damaged messages) were left out: nothing to do unless many were.',
  compass_not_read: 'One of the log’s compasses could not be read, so it has no verdict and is not in the file: its verdict card is missing above; the other compasses are fitted as usual.',
  compass_not_fitted: 'One of the log’s compasses could not be fitted, so it has no verdict and is not in the file: keep its flown calibration, or choose a longer range in step 4.',
  joint_fit_log_disagrees: 'One log fits worse together with the others than alone (a different calibration in force, lag or regressor): fit that log on its own, or remove it from the logs opened together.',
  px4_online_bias_unknown: 'The log holds only the corrected field, so the autopilot’s online bias is unknown and the offsets may be off by it: prefer a log that records sensor_mag.',
  calibration_not_undone: 'The log lacks the calibration parameters, so the fit sees the already calibrated field: the file is relative to that calibration. Prefer a log that records the parameters.',
  calibration_matrix_singular: 'The onboard calibration matrix cannot be undone: only its offsets were. Check the compass parameters on the vehicle.',
  calibration_params_changed: 'The compass calibration changed during the flight (in-flight learning or a new calibration): choose a range in step 4 where it did not change.',
  no_battery_current: 'The log has no battery current, so its interference cannot be removed: log the current sensor if the compass sits near power wiring.',
  // Aligning and checking the samples.
  no_attitude_dropped: 'Samples without an attitude nearby were left out; nothing to do unless many were.',
  position_held: 'A few samples outside the GPS fixes take the nearest fix’s position; nothing to do.',
  samples_skipped: 'Samples with a missing or impossible value were left out. If many were, check the magnetometer and attitude streams in step 2.',
  window_keeps_few: 'The range chosen keeps very few samples: choose a longer range in step 4.',
  ranges_keep_few: 'The ranges chosen keep very few samples: choose longer ranges in step 4.',
  // The reference.
  reference_not_finite: 'Samples without a reference value were left out: check the reference columns in step 2, or choose IGRF in step 3.',
  reference_magnitude_mismatch: 'The measured total field and the reference differ a lot: check that the total field in step 3 is in nT.',
  position_invalid: 'Samples without a valid position were left out: check the position columns in step 2, or enter the site in step 3.',
  utc_invalid: 'Samples without a valid UTC time were left out: check the UTC column in step 2, or enter the date in step 3.',
  utc_clock_unset: 'The receiver’s clock was not set at the start of the log: those samples were left out; choose a range in step 4 after the GPS fix if needed.',
  utc_before_gps: 'The log’s dates are before GPS time began, so the receiver had no fix: enter the site and date in step 3.',
  utc_out_of_range: 'Samples with an impossible date were left out: enter the site and date in step 3 if many were.',
  igrf_extrapolated: 'IGRF-14 is defined up to 2030; later dates are extrapolated. If you have a measured total field, enter it in step 3.',
  // The fit.
  weak_excitation: 'The vehicle turned mostly about one axis, so some parameters are poorly determined: include a part of the log with more pitch and roll in step 4 (turns, banked figure eights), or choose a simpler model form there.',
  ill_conditioned: 'The fit is poorly conditioned: choose a simpler model form in step 4 (offsets or scale), or include more varied motion.',
  no_degrees_of_freedom: 'Too few samples to estimate the errors: choose a longer range in step 4.',
  not_validated: 'Too few samples to cross-validate, so the model was chosen without a validated error: choose a longer range in step 4.',
  misalignment_large: 'The magnetometer’s mounting rotation probably does not match the attitude: check the compass orientation on the vehicle (the autopilot’s orientation parameter) and the attitude convention in step 2 before loading anything.',
  inclination_mismatch: 'The field’s inclination does not match the reference: the magnetometer axes or the attitude convention in step 2 probably do not match; check the compass orientation before loading anything.',
  left_handed_axes: 'One magnetometer axis is probably inverted: check the signs and order of the magnetometer axes in step 2 (or the compass orientation on the vehicle).',
  // The firmware file.
  firmware_form_unfitted: 'The firmware’s form could not be fitted on this log, so the file holds the projected model: look at the loss under “Export” before loading it.',
  projection_exported: 'The projected model fits better than the firmware form fitted on the log, so it was written; nothing to do.',
  firmware_mismatch: 'The file is for another firmware than the log’s: the compass is taken as internal with no rotation. Choose the firmware of this vehicle.',
  compass_unknown: 'Nothing is known of this compass’s orientation: check its orientation and internal/external setting on the vehicle before loading.',
  keep_flown_calibration: 'Keep the calibration the vehicle flew with: no file this firmware can hold is better on this log; the file is only for comparison.',
  compass_external_unknown: 'The log does not say whether the compass is external, so it is taken as internal: check this on the vehicle.',
  custom_rotation_unknown: 'The compass uses a custom rotation the log does not hold: check the compass orientation on the vehicle before loading.',
  no_custom_rotation: 'This firmware cannot hold the misalignment: it is left over, and measured under “Export”.',
  orientation_better: 'Another compass orientation fits the log clearly better: set that orientation on the vehicle and calibrate again before loading this file.',
  param_out_of_range: 'A parameter lies outside what the firmware accepts: do not load the file as it is; check the compass mounting and the log.',
  offsets_exceed_max: 'The offsets exceed the autopilot’s arming limit: the vehicle would refuse to arm. Do not load the file; move the compass away from magnets and steel.',
  motct_shared: 'The motor compensation type is shared by all compasses: check the other compasses’ motor compensation values after loading.',
  pmot_enabled: 'Per-motor compensation is enabled on the vehicle and replaces the exported motor compensation: disable it (COMPASS_PMOT_EN = 0) to use this file.',
  // The survey compensation.
  tl_unfiltered: 'The filter band lies outside what the sample rate allows, so the terms were fitted unfiltered: choose band edges between 0 and half the sample rate.',
  // Reading parameter files.
  param_line_unreadable: 'A line of the parameter file could not be read and was skipped: check the file.',
  param_name_invalid: 'A line of the parameter file has no valid name and was skipped: check the file.',
  param_value_invalid: 'A parameter’s value is not a number and was skipped: check the file.',
  // The verdict's reasons (the crate's `firmware::verdict`).
  loadable_worse_than_flown: 'Keep the calibration the vehicle flew with: the file would make the compass worse.',
  not_better_than_flown: 'The file is no better than the calibration the vehicle flew with: keep the current calibration.',
  no_loadable_file: 'No file the firmware can hold was made: keep the current calibration and check the log.',
  beyond_arming_limit: 'The vehicle would refuse to arm with this file: do not load it; check the compass mounting.',
  implausible_parameter: 'A parameter is physically implausible: do not load the file; check the compass orientation and the log.',
  attitude_not_followed: 'The magnetometer does not follow the attitude: check the compass orientation on the vehicle and the streams in step 2 before loading anything.',
  heading_error_high: 'The heading error stays large: do not rely on this compass; check its orientation and the interference around it.',
  loss_not_measured: 'The file was not measured on a log: open the log the report was fitted on and fit again before loading.',
};

/** Command-line options named by the crate's messages, and this page's control for each. */
const PAGE_WORDS = [
  [/\(magcomp fit LOG --mag-instance …\)/g, '(choose that compass’s magnetometer stream in step 2 and fit again)'],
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
  // The survey fit's options: the survey controls of step 4.
  [/(?:name (?:it|one) )?with --scalar(?: NAME)?|--scalar(?: NAME)?/g, 'tick it under “Scalar magnetometers” in step 4'],
  [/(?:name one )?with --tl-vector(?: STEM)?|--tl-vector(?: STEM)?/g, 'choose the fluxgate in step 4'],
  [/--tl-band LO,HI/g, 'the band LO,HI (Hz) in step 4'],
  [/--tl-band off/g, 'the band “off” in step 4'],
  [/--tl-band/g, 'the band in step 4'],
  [/use --tl-cosines (\w+)/g, 'choose the direction cosines from the $1 in step 4'],
  [/--tl-cosines/g, 'the direction cosines in step 4'],
  [/--tl-trim/g, 'the trim in step 4'],
  [/--tl-window T0,T1|--tl-window/g, 'the calibration windows in step 4'],
  [/--tl-terms/g, 'the terms in step 4'],
  [/--tl-lambda/g, 'the ridge λ in step 4'],
  [/--lines/g, 'the calibration lines in step 4'],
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
