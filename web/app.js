// The page: opens a log, maps it, chooses the reference and the window, fits in the compute
// worker, and shows and exports the result. Every computation happens in the crate (through the
// worker, see client.js); this module only moves data between the worker and the page.

import { ComputeClient } from './client.js';
import { h, $, clear, download, bytes, baseName, sig, seconds, timed, afterPaint } from './ui.js';
import { MappingStep, headerKey, recallMapping, rememberMapping } from './mapping.js';
import { ReferenceStep } from './reference.js';
import { FitSettingsStep, SurveySettings } from './fit-settings.js';
import { showSelection, destroyCharts, RANGE_FILLS } from './plots.js';
import {
  renderParams, renderCompare, renderSummary, renderDiagnostics, renderReportDiagnostics, renderDecomposition, renderTruth,
  renderModel, renderModelDetails, chosenCandidate, drawWindowPlot, drawPlots,
} from './results.js';
import { renderAnswer, statusLevel, gradeFor, GRADES } from './verdict.js';
import { renderSurvey, renderSurveyAnswer, drawSurveyPlots, surveyEntries, SURVEY_GRADES } from './survey.js';
import { diagnosticGroups, forPage } from './diagnostics.js';
import {
  FIRMWARES, buildCompassChoice, compassArgument, compassProblem, logFirmware, renderLoss, renderCalibrationCompare,
  fileCompasses, renderCompassPicks, pickedCompasses, doNotLoadAmong, renderCompassFiles,
} from './firmware.js';

const query = new URLSearchParams(location.search);
const embedded = query.has('embed') && query.get('embed') !== '0';
if (embedded) document.body.classList.add('embed');

// ---------------------------------------------------------------------------------------------
// Status: the one place where the page says what it is doing and what went wrong.

const statusBox = $('#status');
const progressRow = $('#progress-row');
const progressText = $('#progress-text');
const progressBar = $('#progress');

function setStatus(text, state = 'info') {
  statusBox.textContent = text;
  statusBox.dataset.state = state;
}

/** What to do after an error of each kind, added under the crate's own message. */
const HINTS = {
  format: 'magcomp reads CSV/TSV text with a header, PX4 .ulg and ArduPilot .bin logs.',
  too_few_samples: 'Choose a longer window in step 4, or check in step 2 that the magnetometer and attitude columns are the right ones.',
  insufficient_excitation: 'You can also fit only the part of the log with the most motion: drag across the plot in step 4, or choose a simpler model form there.',
  singular: 'Check the magnetometer columns and unit in step 2.',
  out_of_range: 'Check the date and the site of the reference in step 3.',
  crash: 'The compute engine stopped and has been restarted; an open log stays open, so you can try again.',
};

function showError(error, doing) {
  const kind = error && error.kind;
  if (kind === 'cancelled') {
    setStatus(`${doing} was cancelled. Change something and fit again when you are ready.`, 'warning');
    return;
  }
  const message = forPage(String((error && error.message) || error));
  const hint = HINTS[kind];
  setStatus(`${doing} failed: ${message}${hint && !message.includes(hint) ? `\n${hint}` : ''}`, 'error');
}

window.addEventListener('error', (event) => {
  // Chromium reports a layout that settles over two frames as this error; nothing is wrong.
  if (String(event.message).startsWith('ResizeObserver loop')) return;
  event.preventDefault();
  setStatus(`Something went wrong in the page: ${event.message}. Reload the page if it does not respond.`, 'error');
});
window.addEventListener('unhandledrejection', (event) => {
  event.preventDefault();
  const reason = event.reason;
  setStatus(`Something went wrong in the page: ${(reason && reason.message) || reason}. Reload the page if it does not respond.`, 'error');
});

// ---------------------------------------------------------------------------------------------
// The compute worker.

let busyCount = 0;
const client = new ComputeClient({
  onProgress: ({ quiet, message, fraction }) => {
    progressText.textContent = message;
    if (typeof fraction === 'number') progressBar.value = fraction;
    else progressBar.removeAttribute('value');
    // Background work (the preview, the description after a fit) leaves the status as it is.
    if (!quiet) setStatus(`${message}…`, 'busy');
  },
  onRestart: (kind) => {
    if (kind === 'crash') setStatus(`${HINTS.crash}`, 'warning');
  },
});

/** Runs one worker request with the busy indicators; rethrows errors for the caller. */
async function work(op, args, label, { quiet = false } = {}) {
  busyCount += 1;
  updateButtons();
  progressRow.hidden = false;
  progressBar.removeAttribute('value');
  progressText.textContent = label;
  if (!quiet) setStatus(`${label}…`, 'busy');
  try {
    return await client.call(op, args, { quiet });
  } finally {
    busyCount -= 1;
    if (busyCount === 0) progressRow.hidden = true;
    updateButtons();
  }
}

// ---------------------------------------------------------------------------------------------
// State.

const state = {
  log: null, // { key, blob, name, simulated }: the first (or only) log
  logs: [], // every open log, fitted together with one model; `logs[0]` is `log`
  shownInput: 0, // the log whose series the plots show
  inspection: null,
  truth: null,
  // Per open log (by index): the span dragged or typed on the range plot (`windowS`, the crate's
  // `window_s`) and the chosen ranges (`[{ start_s, end_s, include }]`, the crate's `ranges_s`).
  choices: [],
  rangeLog: 0, // the log the range plot of step 4 shows
  previewed: new Set(), // the logs whose preview (with height and throttle) has been asked for
  overviews: new Map(), // log key → { time_s, raw, height_m, activity }: the whole log for the range plot
  overviewStale: false,
  outcome: null,
  request: null,
  fitStale: false,
  exports: new Map(), // `exportChoice(…).key` (firmware, compass choice, force) → the crate's export of the shown fit (a promise)
  shownExport: null, // the firmware whose export is shown
};
let logCounter = 0;

const buttons = {
  demo: $('#demo-button'),
  fit: $('#fit-button'),
  cancel: $('#cancel-button'),
  report: $('#report-download'),
  csv: $('#csv-download'),
  logDownload: $('#log-download'),
  apply: $('#apply-button'),
  ardupilot: $('#export-ardupilot'),
  px4: $('#export-px4'),
};
const compassSelect = $('#export-compass');
buildCompassChoice(compassSelect);
const compassPicks = $('#export-compass-picks');

function updateButtons() {
  const busy = busyCount > 0;
  buttons.cancel.disabled = !busy;
  buttons.fit.disabled = busy || !state.log || !state.inspection;
  buttons.demo.disabled = busy;
  buttons.report.disabled = busy || !state.outcome;
  buttons.csv.disabled = busy || !state.outcome;
  for (const firmware of Object.keys(FIRMWARES)) {
    const problem = choiceProblem(firmware);
    buttons[firmware].disabled = busy || !state.outcome || Boolean(problem);
    buttons[firmware].title = problem || '';
  }
  buttons.apply.disabled = busy || !($('#apply-model').files.length && $('#apply-log').files.length);
  buttons.fit.textContent = state.fitStale && state.outcome ? 'Fit again' : 'Fit';
  const shown = state.logs.length > 1 && state.logs[state.shownInput];
  buttons.csv.textContent = shown ? `Download the compensated data of ${shown.name} (CSV)` : 'Download the compensated data (CSV)';
}

// ---------------------------------------------------------------------------------------------
// Steps 2 and 3.

const mapping = new MappingStep($('#mapping-form'), () => {
  markStale();
  scheduleInspect();
});
const fitSettings = new FitSettingsStep(() => markStale());
const surveySettings = new SurveySettings(() => markStale());
const reference = new ReferenceStep($('#reference-form'), {
  onChange: () => {
    markStale();
    updateSanity();
  },
  igrf: (request) => client.call('igrf', { request }),
  coordinates: (text) => client.call('coordinates', { text }),
});

/**
 * After any change of the controls: whether the shown result still matches them is derived by
 * comparing what a fit would now ask for with the request the result came from.
 */
function markStale() {
  state.fitStale = Boolean(state.outcome) && staleParts().length > 0;
  updateButtons();
  showStale();
}

/** What differs between the shown result's request and the controls now: words, or none. */
function staleParts() {
  if (!state.request) return [];
  const now = fitRequest();
  const was = state.request;
  const same = (a, b) => JSON.stringify(a === undefined ? null : a) === JSON.stringify(b === undefined ? null : b);
  const parts = [];
  state.logs.forEach((log, i) => {
    const a = chosenSpans(now, i);
    const b = chosenSpans(was, i);
    if (!same(a.window_s, b.window_s) || !same(a.ranges_s, b.ranges_s)) parts.push(state.logs.length > 1 ? `the ranges of ${log.name}` : 'the range of the log');
  });
  const readNow = { ...now.read, window_s: null, ranges_s: null };
  const readWas = { ...was.read, window_s: null, ranges_s: null };
  if (!same(readNow, readWas)) parts.push('the mapping of step 2');
  if (!same(now.reference, was.reference)) parts.push('the reference of step 3');
  if (!same(now.fit, was.fit)) parts.push('the model settings of step 4');
  if (!same(now.survey, was.survey)) parts.push('the scalar magnetometers or their settings in step 4');
  return parts;
}

/** The note over the results when they no longer match the chosen range or settings. */
function showStale() {
  const note = $('#results-stale');
  const parts = state.outcome ? staleParts() : [];
  note.hidden = parts.length === 0;
  if (!parts.length) return;
  const fitted = state.logs.map((log, i) => {
    const { window_s: was, ranges_s: wasRanges = [] } = chosenSpans(state.request, i);
    const of = state.logs.length > 1 ? log.name : 'the log';
    const ranges = wasRanges.length ? `${wasRanges.length} chosen range${wasRanges.length > 1 ? 's' : ''}` : '';
    if (was) return `${sig(was[0], 5)} s to ${sig(was[1], 5)} s of ${of}${ranges ? ` with ${ranges}` : ''}`;
    if (ranges) return `${of} with ${ranges}`;
    return state.logs.length > 1 ? `the whole of ${log.name}` : 'the whole log';
  });
  const ranged = parts.some((part) => part.startsWith('the range'));
  note.textContent = `These results no longer match what is chosen above: ${parts.join(', ')} changed since. ${ranged ? `They were fitted on ${fitted.join(', ')}. ` : ''}Press “Fit again” in step 4 to update them.`;
}

let inspectTimer = null;
let inspectGeneration = 0;
function scheduleInspect() {
  clearTimeout(inspectTimer);
  inspectTimer = setTimeout(() => reinspect(), 250);
}

async function reinspect() {
  if (!state.log) return;
  const generation = ++inspectGeneration;
  try {
    const result = await work('inspect', { log: state.log, read: mapping.readOptions() }, `Reading ${state.log.name} with the new mapping`);
    if (generation !== inspectGeneration) return;
    showInspection(result, { rebuild: false });
    state.overviewStale = true;
    if (result.inspection.format === 'delimited') rememberMapping(state.log.headerKey, mapping.readOptions());
    setStatus(result.inspection.log ? 'Mapping updated. Press Fit to fit with it.' : `With this mapping the file cannot be fitted: ${forPage(result.inspection.log_error)}`, result.inspection.log ? 'info' : 'error');
  } catch (error) {
    showError(error, 'Reading the file');
  }
}

function showInspection(result, options) {
  timed('inspection', () => renderInspection(result, options));
}

function renderInspection({ inspection, warnings }, { rebuild }) {
  state.inspection = inspection;
  if (rebuild) mapping.build(inspection);
  else mapping.update(inspection);
  reference.adapt(inspection);
  offerRegressors();
  $('#step-mapping').hidden = false;
  $('#step-reference').hidden = false;
  $('#step-fit').hidden = false;
  renderFileSummary(inspection);
  const box = clear($('#mapping-warnings'));
  const notes = [...(warnings || []), ...(inspection.notes || []).map((note) => ({ kind: 'info', message: note }))];
  if (inspection.log_error) notes.unshift({ kind: 'fault', location: 'cannot fit yet', message: inspection.log_error });
  const groups = diagnosticGroups(notes);
  if (groups) box.append(h('h3', {}, 'What reading the file found'), groups);
  updateSanity();
  updateButtons();
}

/**
 * Offers as regressor checkboxes what every open log carries: from the last fit's inputs when it
 * covered the open logs, else from the inspection of the first log.
 */
function offerRegressors() {
  const report = state.outcome && state.outcome.report;
  let names = (state.inspection && state.inspection.log && state.inspection.log.regressors) || [];
  if (report && report.inputs && report.inputs.length === state.logs.length) {
    names = report.inputs.map((input) => input.regressors).reduce((common, list) => common.filter((name) => list.includes(name)));
  }
  fitSettings.setRegressors(names);
}

function renderFileSummary(inspection) {
  const box = clear($('#file-summary'));
  box.hidden = false;
  const summary = inspection.log;
  const parts = [`${inspection.file_name}: ${formatName(inspection.format)}, ${bytes(inspection.size_bytes)}`];
  if (summary) parts.push(`${summary.samples} samples${summary.rate_hz ? ` at ${sig(summary.rate_hz, 3)} Hz` : ''}${summary.time_span_s ? ` over ${seconds(summary.time_span_s[1] - summary.time_span_s[0])}` : ''}`);
  if (summary && summary.regressors && summary.regressors.length) parts.push(`regressors ${summary.regressors.join(', ')}`);
  box.append(h('p', {}, parts.join('; '), '.'));
  if (state.logs.length > 1) {
    box.append(h('p', { 'data-testid': 'open-logs' }, `${state.logs.length} logs of one vehicle, fitted together with one model: `, state.logs.map((l) => l.name).join(', '), '. Steps 2 and 3 describe the first; each log is read with that mapping and gets its own reference and time lag.'));
  }
  if (summary && summary.provenance && summary.provenance.length) {
    box.append(h('details', {}, h('summary', {}, 'What the reader found'), h('ul', {}, summary.provenance.map((line) => h('li', {}, line)))));
  }
  if (state.simulatedNote) box.append(h('p', { class: 'hint' }, state.simulatedNote));
}

function formatName(format) {
  return { delimited: 'delimited text', ulog: 'PX4 ULog', dataflash: 'ArduPilot DataFlash' }[format] || format;
}

let sanityGeneration = 0;
/** The sanity line's level (its colour) for each grade of the crate's sanity verdict. */
const SANITY_LEVEL = { ok: 'ok', caution: 'warning', fault: 'error' };

/**
 * The sanity line: the crate's verdict on the measured field (`crate::sanity`), shown as it is.
 * After a fit it is the report's `inputs[i].sanity` of the shown log (against the reference the
 * fit used); before, the crate judges the inspection's medians against IGRF at the site.
 */
async function updateSanity() {
  const line = $('#sanity');
  const inspection = state.inspection;
  const summary = inspection && inspection.log;
  if (!summary) {
    line.textContent = '';
    return;
  }
  const generation = ++sanityGeneration;
  const unit = mapping.readOptions().mag_unit || summary.mag_unit;
  const read = `Median |B| ${unit ? `read as ${unitName(unit)}` : 'as read'}`;
  const input = !state.fitStale && state.outcome && (state.outcome.report.inputs || [])[state.shownInput];
  let sanity = input && input.sanity;
  let against = 'the reference of the fit';
  if (!sanity) {
    const request = reference.igrfRequest(inspection);
    let expected = null;
    if (request) {
      try {
        const igrf = await client.call('igrf', { request });
        expected = { intensity_nt: igrf.f_nt, inclination_deg: igrf.inclination_deg };
      } catch {
        expected = null;
      }
    }
    against = 'IGRF-14';
    const measured = { intensity_nt: summary.median_intensity_nt, inclination_deg: summary.median_inclination_deg };
    try {
      sanity = await client.call('sanity', { request: { measured, expected } });
    } catch {
      sanity = null;
    }
  }
  if (generation !== sanityGeneration) return;
  if (!sanity) {
    line.textContent = '';
    return;
  }
  line.dataset.level = SANITY_LEVEL[sanity.grade] || 'warning';
  line.dataset.grade = sanity.grade;
  const m = sanity.measured;
  const e = sanity.expected;
  const numbers = `${read}: ${sig(m.intensity_nt, 5)} nT, inclination ${sig(m.inclination_deg, 3)}°${e ? `; ${against} has ${sig(e.intensity_nt, 5)} nT, inclination ${sig(e.inclination_deg, 3)}°` : ''}.`;
  line.textContent = `${numbers} ${sanity.message}`;
}

function unitName(unit) {
  return { nt: 'nT', ut: 'µT', mg: 'mG', g: 'G', t: 'T' }[unit] || unit;
}

// ---------------------------------------------------------------------------------------------
// Step 1: opening a log.

/**
 * Opens a log: fits it straight away with the crate's guesses (or the mapping remembered for its
 * header line); the fit of delimited text also describes the file for the mapping step from the
 * rows it read, so the file is parsed once. A binary log, or a log the fit refused, is described
 * by a request of its own, which follows while the user reads.
 */
async function openLog(blob, name, { simulated = false, truth = null, others = [] } = {}) {
  logCounter += 1;
  const log = { key: `log-${logCounter}`, blob, name, simulated, headerKey: await headerKey(blob) };
  state.log = log;
  state.logs = [log, ...others.map((file, i) => ({ key: `log-${logCounter}-${i + 1}`, blob: file, name: file.name }))];
  state.shownInput = 0;
  if (others.length) name = `${name} and ${others.length} other log${others.length > 1 ? 's' : ''}`;
  state.truth = truth;
  state.inspection = null;
  state.choices = state.logs.map(() => ({ windowS: null, ranges: [] }));
  state.rangeLog = 0;
  state.overviews = new Map();
  renderRangeLogChoice();
  renderRanges();
  state.outcome = null;
  state.simulatedNote = simulated ? 'A simulated flight with known truth: the results below show the true parameters beside the fitted ones.' : null;
  buttons.logDownload.hidden = !simulated;
  $('#results-body').hidden = true;
  $('#results-empty').hidden = false;
  $('#to-results').hidden = true;
  $('#window-start').value = '';
  $('#window-end').value = '';
  clear($('#window-plot'));
  const recalled = recallMapping(log.headerKey);
  surveySettings.offer(null);
  mapping.reset(recalled);
  reference.prepareForNewLog();
  updateButtons();

  let fitError = null;
  let described = null;
  try {
    described = await runFit({ note: recalled ? 'Used the mapping you chose last time for files with this header.' : '', describe: true });
  } catch (error) {
    if (error.kind === 'cancelled' || state.log !== log) {
      if (state.log === log) showError(error, `Opening ${name}`);
      return;
    }
    fitError = error;
  }
  try {
    // The fit describes the file from the rows it read; a fit that failed, or a binary log,
    // leaves that to its own request.
    const result = described || await work('inspect', { log, read: mapping.readOptions() }, `Describing the columns of ${name}`, { quiet: !fitError });
    if (state.log !== log) return;
    showInspection(result, { rebuild: true });
    await offerSurvey(log, Boolean(fitError));
    if (!fitError) {
      // The fit ran before the file was described; the preview (height, throttle) follows now.
      if (state.overviewStale) loadPreview();
      return;
    }
    const surveyable = surveySettings.ticked().length > 0;
    if (!result.inspection.log && surveyable) {
      // A survey file the vector fit cannot read (no attitude) is still one Tolles–Lawson fits.
      setStatus(`${name} is an airborne survey file the fluxgate's vector fit cannot read as it is: ${forPage(result.inspection.log_error)}\nPress Fit to compensate the scalar magnetometers ticked in step 4 by Tolles–Lawson, which needs neither attitude nor reference; for the vector fit too, map the attitude in step 2 first.`, 'warning');
    } else if (!result.inspection.log) {
      const found = result.inspection.layout ? result.inspection.layout.columns.length > 1 : (result.inspection.magnetometers || []).length > 0;
      const advice = found ? 'Correct the mapping in step 2.' : 'Check that this is the log you meant: magcomp reads CSV/TSV text with magnetometer and attitude columns, PX4 .ulg and ArduPilot .bin logs.';
      setStatus(`${name} was opened, but it cannot be fitted as it is: ${forPage(result.inspection.log_error)}\n${advice}`, 'error');
    } else if (reference.missing() && surveyable) {
      setStatus(`${name} is an airborne survey file without a reference field, position or UTC time. Press Fit to compensate the scalar magnetometers ticked in step 4 by Tolles–Lawson, which needs no reference; for the fluxgate's vector fit too, enter the site and date in step 3 (or another reference) first.`, 'warning');
      loadPreview();
    } else if (reference.missing()) {
      setStatus(`${name} is open. The log has no reference field, position or UTC time: enter the site and date in step 3 (or another reference), then press Fit.`, 'warning');
      loadPreview();
    } else {
      showError(fitError, 'The fit');
      loadPreview();
    }
  } catch (error) {
    if (state.log === log) showError(fitError || error, `Opening ${name}`);
  }
}

/**
 * Asks the crate what the file offers a survey fit (its scalar magnetometers, fluxgates, line
 * numbers) and shows the survey controls of step 4 when it has scalars, proposing the
 * uncompensated ones; the shown fit is then out of date (it compensated none), which the stale
 * note says. With `quietly` (the fit failed), the status line stays the failure's.
 */
async function offerSurvey(log, quietly) {
  if (state.logs.length > 1) return;
  let candidates = null;
  try {
    candidates = (await work('survey_columns', { log, read: mapping.readOptions() }, `Looking for scalar magnetometers in ${log.name}`, { quiet: true })).candidates;
  } catch {
    candidates = null;
  }
  if (state.log !== log) return;
  surveySettings.offer(candidates);
  if (!surveySettings.candidates) return;
  markStale();
  const proposed = surveySettings.ticked();
  if (!quietly && proposed.length) setStatus(`${log.name} is an airborne survey file: ${proposed.join(', ')} ${proposed.length > 1 ? 'are' : 'is'} proposed for Tolles–Lawson compensation in step 4. Choose the calibration lines there and press “Fit again”.`, 'info');
}

/** Opens the chosen or dropped files: one log, or several fitted together with one model. */
function openFiles(files) {
  const list = [...files];
  if (list.length) openLog(list[0], list[0].name, { others: list.slice(1) });
}

$('#file-input').addEventListener('change', (event) => {
  openFiles(event.target.files);
  // Cleared, so that choosing the same file again (changed on disk since, say) opens it again:
  // the browser sends no `change` for a choice equal to the input's value.
  event.target.value = '';
});

const dropZone = $('#drop-zone');
document.addEventListener('dragover', (event) => {
  event.preventDefault();
  dropZone.classList.add('over');
});
document.addEventListener('dragleave', (event) => {
  if (event.target === document.documentElement || !event.relatedTarget) dropZone.classList.remove('over');
});
document.addEventListener('drop', (event) => {
  event.preventDefault();
  dropZone.classList.remove('over');
  const files = event.dataTransfer && event.dataTransfer.files;
  if (files && files.length) openFiles(files);
  else setStatus('Nothing to open was dropped: drop a log file (CSV, .ulg or .bin).', 'warning');
});

/**
 * The demo: a simulated 5-minute flight at 10 Hz that turns through every heading with ±20° of
 * tilt, with a 40 ms lag between magnetometer and attitude, battery-current interference, 1 % of
 * 3000 nT spikes and a 5 s crash at 200 s: everything the model ladder is for, with known truth.
 * `magcomp simulate --trajectory yaw_tilt --tilt-deg 20 --rate-hz 10 --samples 3000 --seed 3
 * --time-lag-s 0.04 --current-k-nt-per-a 25,-15,40 --spike-fraction 0.01 --spike-nt 3000
 * --crash-s 200,5` writes the same file.
 */
const DEMO = {
  trajectory: 'yaw_tilt',
  tilt_deg: 20,
  rate_hz: 10,
  samples: 3000,
  seed: 3,
  time_lag_s: 0.04,
  current_k_nt_per_a: [25, -15, 40],
  spike_fraction: 0.01,
  spike_nt: 3000,
  crash_s: [200, 5],
};

async function runDemo() {
  try {
    const simulation = await work('simulate', { request: DEMO }, 'Simulating a flight');
    await openLog(simulation.blob, simulation.file_name, { simulated: true, truth: simulation.truth });
  } catch (error) {
    showError(error, 'The simulation');
  }
}
buttons.demo.addEventListener('click', runDemo);

// ---------------------------------------------------------------------------------------------
// Step 4: the window and the fit.

/** What is chosen on the range plot for the log it shows. */
function choice() {
  if (!state.choices[state.rangeLog]) state.choices[state.rangeLog] = { windowS: null, ranges: [] };
  return state.choices[state.rangeLog];
}

/** The log the range plot shows, and its overview (null until its preview or fit came). */
function rangeLog() {
  return state.logs[state.rangeLog] || state.log;
}
function overview() {
  const log = rangeLog();
  return (log && state.overviews.get(log.key)) || null;
}

/** Input `i`'s span and ranges in a fit request: `read` for one log, `inputs[i]` for several. */
function chosenSpans(request, i) {
  if (!request) return {};
  if (request.inputs) return request.inputs[i] || {};
  return i === 0 ? { window_s: request.read.window_s, ranges_s: request.read.ranges_s } : {};
}

function windowChanged(range) {
  choice().windowS = range;
  renderRanges();
  $('#window-start').value = range ? String(Number(range[0].toPrecision(8))) : '';
  $('#window-end').value = range ? String(Number(range[1].toPrecision(8))) : '';
  markStale();
  const of = state.logs.length > 1 ? ` of ${rangeLog().name}` : '';
  setStatus(range ? `${sig(range[0], 6)} s to ${sig(range[1], 6)} s${of} selected. Press Fit to fit only that part, add it as a range, or zoom in on it.` : `The whole${of || ' log'} is selected. Press Fit to fit all of it.`, 'info');
}

let windowChart = null;
/** The x span the range plot is zoomed to (null: the whole log), per log key. */
const windowZoom = new Map();
function drawWindow() {
  const shown = overview();
  if (!shown) {
    clear($('#window-plot'));
    windowChart = null;
    return;
  }
  // For tests: where the drawn overview came from (`fit` series, then the crate's `preview`).
  $('#window-plot').dataset.overview = shown.source;
  windowChart = drawWindowPlot($('#window-plot'), shown, {
    selection: choice().windowS,
    bands: [...rangeBands(), ...excludedBands(state.rangeLog)],
    onSelect: (t0, t1) => windowChanged([t0, t1]),
    onReset: () => windowChanged(null),
  });
  const zoom = windowZoom.get(rangeLog().key);
  if (zoom) zoomWindow(zoom);
  updateZoomButtons();
}

/** Zooms the range plot's time axis to `[t0, t1]` (null: all of the log), keeping the brush. */
function zoomWindow(span) {
  if (!windowChart) return;
  const shown = overview();
  const all = [shown.time_s[0], shown.time_s[shown.time_s.length - 1]];
  const [min, max] = span || all;
  windowChart.setScale('x', { min, max });
  $('#window-plot').dataset.zoom = span ? `${min},${max}` : '';
  showSelection(windowChart, choice().windowS);
}

function updateZoomButtons() {
  $('#window-zoom').disabled = !windowChart || !choice().windowS;
  $('#window-unzoom').disabled = !windowChart || !windowZoom.get(rangeLog().key);
}

$('#window-zoom').addEventListener('click', () => {
  const span = choice().windowS;
  if (!span) return;
  windowZoom.set(rangeLog().key, span);
  zoomWindow(span);
  updateZoomButtons();
});
$('#window-unzoom').addEventListener('click', () => {
  windowZoom.delete(rangeLog().key);
  zoomWindow(null);
  updateZoomButtons();
});

for (const id of ['#window-start', '#window-end']) {
  $(id).addEventListener('change', () => {
    const start = $('#window-start').value;
    const end = $('#window-end').value;
    if (start === '' && end === '') {
      windowChanged(null);
    } else {
      const shown = overview();
      const span = shown ? [shown.time_s[0], shown.time_s[shown.time_s.length - 1]] : (state.rangeLog === 0 && state.inspection && state.inspection.time_span_s);
      const range = [start === '' ? (span ? span[0] : -Infinity) : Number(start), end === '' ? (span ? span[1] : Infinity) : Number(end)];
      choice().windowS = range;
      renderRanges();
      markStale();
    }
    if (windowChart) showSelection(windowChart, choice().windowS);
  });
}
$('#window-all').addEventListener('click', () => {
  choice().ranges = [];
  windowZoom.delete(rangeLog().key);
  renderRanges();
  windowChanged(null);
  drawWindow();
});

/** The choice of the log the range plot shows, when several are open. */
function renderRangeLogChoice() {
  const select = clear($('#range-log'));
  $('#range-log-row').hidden = state.logs.length < 2;
  state.logs.forEach((log, i) => select.append(h('option', { value: String(i) }, `${i + 1}: ${log.name}`)));
  select.value = String(state.rangeLog);
}
$('#range-log').addEventListener('change', (event) => {
  state.rangeLog = Number(event.target.value);
  const span = choice().windowS;
  $('#window-start').value = span ? String(Number(span[0].toPrecision(8))) : '';
  $('#window-end').value = span ? String(Number(span[1].toPrecision(8))) : '';
  renderRanges();
  drawWindow();
  if (!overview()) loadPreview(rangeLog());
});

/** The chosen ranges as bands of the range plot: blue to fit, grey to leave out. */
function rangeBands() {
  return choice().ranges.map((r) => [r.start_s, r.end_s, r.include ? RANGE_FILLS.include : RANGE_FILLS.exclude]);
}

/** The list of chosen ranges under the plot, each with a button that removes it. */
function renderRanges() {
  const list = clear($('#ranges'));
  const ranges = choice().ranges;
  list.hidden = ranges.length === 0;
  list.dataset.log = String(state.rangeLog);
  ranges.forEach((r, i) => {
    const remove = h('button', { type: 'button', class: 'secondary', 'aria-label': `Remove range ${i + 1}` }, '✕');
    remove.addEventListener('click', () => {
      ranges.splice(i, 1);
      renderRanges();
      drawWindow();
      markStale();
    });
    list.append(h('li', { dataset: { include: String(r.include), start: String(r.start_s), end: String(r.end_s) } },
      `${r.include ? 'fit' : 'leave out'} ${sig(r.start_s, 6)} s to ${sig(r.end_s, 6)} s`, remove));
  });
  for (const id of ['#range-include', '#range-exclude']) $(id).disabled = !choice().windowS;
  if (windowChart) updateZoomButtons();
}

/** Adds the span dragged or typed as a range to fit or to leave out, and clears the brush. */
function addRange(include) {
  const chosen = choice();
  if (!chosen.windowS) return;
  const [start_s, end_s] = chosen.windowS;
  chosen.ranges.push({ start_s, end_s, include });
  chosen.windowS = null;
  $('#window-start').value = '';
  $('#window-end').value = '';
  renderRanges();
  drawWindow();
  markStale();
  const kept = chosen.ranges.filter((r) => r.include).length;
  const of = state.logs.length > 1 ? ` for ${rangeLog().name}` : '';
  setStatus(`${chosen.ranges.length} range${chosen.ranges.length > 1 ? 's' : ''} chosen${of} (${kept} to fit, ${chosen.ranges.length - kept} to leave out). Add more, or press Fit.`, 'info');
}
$('#range-include').addEventListener('click', () => addRange(true));
$('#range-exclude').addEventListener('click', () => addRange(false));

/** Input `i`'s span and ranges as the crate's read options (`window_s`, `ranges_s`). */
function spansOf(i) {
  const c = state.choices[i] || { windowS: null, ranges: [] };
  const spans = {};
  if (c.windowS) spans.window_s = c.windowS;
  if (c.ranges.length) spans.ranges_s = c.ranges.map((r) => ({ ...r }));
  return spans;
}

/**
 * The fit request: with one log its span and ranges are in `read`; with several, each log's are
 * in `inputs[i]` (the crate reads log `i` with them).
 */
function fitRequest() {
  const read = mapping.readOptions();
  // A survey fit (one file): the crate's `SurveyRequest`, as `magcomp fit --scalar … --tl-*`.
  const survey = state.logs.length > 1 ? null : surveySettings.request();
  // Without a reference the survey fit asks for the log's own (`auto`, as the CLI without
  // reference flags), and the crate says why the fluxgate's vector fit was skipped.
  const spec = survey && reference.optionalForSurvey() ? { kind: 'auto' } : reference.spec();
  const request = { read, reference: spec, fit: fitSettings.settings(), plot_buckets: 1000 };
  if (state.logs.length > 1) request.inputs = state.logs.map((_, i) => spansOf(i));
  else Object.assign(read, spansOf(0));
  if (survey) request.survey = survey;
  return request;
}

/** The excluded segments of input `i` of the shown fit, as `[start_s, end_s]` pairs. */
function excludedBands(i) {
  const report = state.outcome && state.outcome.report;
  if (!report || !report.excluded_segments) return [];
  return report.excluded_segments.filter((s) => s.input === i).map((s) => [s.start_s, s.end_s]);
}

/**
 * Fits the open log (or logs) with the current mapping, reference, window and model settings.
 * With `describe` (a single log, no window), returns the worker's description of the file made
 * from the rows the fit read (the `inspect` result), or null.
 */
async function runFit({ note = '', describe = false } = {}) {
  const log = state.log;
  const logs = state.logs;
  const problem = fitSettings.problem() || surveySettings.problem();
  if (problem) throw Object.assign(new Error(problem), { kind: 'invalid_input' });
  const request = fitRequest();
  const outcome = logs.length > 1
    ? await work('fit_many', { logs, request }, `Fitting ${logs.length} logs together`)
    : await work('fit', { log, request, describe: describe && !request.read.window_s && !request.read.ranges_s }, `Fitting ${log.name}`);
  const whole = (i) => { const c = chosenSpans(request, i); return !c.window_s && !c.ranges_s; };
  if (state.log !== log) return null;
  const described = outcome.described || null;
  delete outcome.described;
  state.outcome = outcome;
  state.request = request;
  state.exports = new Map();
  $('#export-loss').hidden = true;
  $('#calibration-compare').hidden = true;
  offerCompassPicks(outcome.report);
  state.fitStale = false;
  state.shownInput = 0;
  showStale();
  logs.forEach((l, i) => {
    const series = (outcome.series_by_input && outcome.series_by_input[i]) || (i === 0 ? outcome.series : null);
    const had = state.overviews.get(l.key);
    if (!series || !series.time_s || !whole(i) || (had && had.height_m)) return;
    setOverview(l, series.time_s, series.raw_body_nt, { draw: false });
    // The preview adds the height and the throttle beside the field, once per log.
    if (i === state.rangeLog && !state.previewed.has(l.key)) {
      state.previewed.add(l.key);
      state.overviewStale = true;
    }
  });
  offerRegressors();
  await showResults(outcome);
  const report = outcome.report;
  if (tlOnly(report)) {
    setStatus(`Compensated ${surveyEntries(report).length} scalar magnetometer${surveyEntries(report).length > 1 ? 's' : ''} by Tolles–Lawson (no vector fit: ${forPage(report.vector_fit)}). ${surveyStatus(report)}`, surveyLevel(report));
    updateButtons();
    return described;
  }
  const chosen = chosenCandidate(report);
  const warned = report.warnings.length ? ` ${report.warnings.length} warning${report.warnings.length > 1 ? 's' : ''}: see “Warnings and what to do”.` : '';
  const what = logs.length > 1 ? ` of ${logs.length} logs` : '';
  const model = chosen ? ` with the ${chosen.id} model` : '';
  // Validated scores where there are any: they are what the model choice rests on, and they
  // leave out the samples the robust fit excluded.
  const raw = report.validation && report.validation.raw;
  const validated = chosen && chosen.validation;
  const grade = gradeFor(report);
  const answer = grade ? ` ${GRADES[grade].status}: see “The answer”.` : ' Read the answer below before loading anything.';
  const survey = surveyEntries(report).length ? ` ${surveyStatus(report)}` : '';
  setStatus(`Fitted ${report.samples_used} samples${what}${model}.${answer}${survey}${warned}${note ? ` ${note}` : ''}`, worstLevel(statusLevel(report), surveyEntries(report).length ? surveyLevel(report) : 'info'));
  if (state.overviewStale) loadPreview();
  // A log recorded with an onboard calibration gets it scored beside the new fit, and the loss
  // of its own firmware's parameters, without a click.
  const firmware = logFirmware(report);
  if (firmware) exportFirmware(firmware, { save: false });
  updateButtons();
  return described;
}

/** The Fit button: fits and reports any failure in the status area. */
async function fit() {
  if (!state.log) return;
  // A survey fit's Tolles–Lawson part needs no reference: when the log gives none, the crate
  // skips the fluxgate's vector fit and says why. Only a reference typed in step 3 and left
  // unfinished stops it.
  const missing = reference.missing();
  if (missing && !(surveySettings.request() && reference.optionalForSurvey())) {
    setStatus(missing, 'warning');
    return;
  }
  try {
    await runFit();
  } catch (error) {
    showError(error, 'The fit');
    // The window plot still helps: it shows which part of the log to fit instead.
    if (error.kind !== 'cancelled' && (!overview() || state.overviewStale)) loadPreview();
  } finally {
    updateButtons();
  }
}

function setOverview(log, time, raw, { draw = true, height_m = null, activity = null, source = 'fit' } = {}) {
  state.overviews.set(log.key, { time_s: time, raw, height_m, activity, source });
  if (log === rangeLog()) state.overviewStale = false;
  if (draw && log === rangeLog()) drawWindow();
}

/** Lets the browser run other tasks (input, painting) before going on. */
function nextTask() {
  return new Promise((resolve) => setTimeout(resolve, 0));
}

/** Draws the window plot from the crate's preview of the whole log, leaving the status alone. */
async function loadPreview(log = rangeLog()) {
  if (!log || !state.inspection || !state.inspection.log) return;
  const opened = state.log;
  try {
    const result = await work('preview', { log, read: mapping.readOptions(), buckets: 1000 }, `Drawing ${log.name}`, { quiet: true });
    const p = result.preview;
    if (state.log === opened) setOverview(log, p.time_s, p.mag_body_nt, { height_m: p.height_m || null, activity: p.activity || null, source: 'preview' });
  } catch {
    // Without a preview the window can still be typed in; the status already says what failed.
  }
}
buttons.fit.addEventListener('click', () => fit());
buttons.cancel.addEventListener('click', () => {
  if (client.cancel()) setStatus('Cancelled. The file is still open; change something and fit again when you are ready.', 'warning');
});

/** Whether a report is the Tolles–Lawson-only kind (a survey fit without a vector fit). */
function tlOnly(report) {
  return Boolean(report && report.schema === 'magcomp-report-tl/1');
}

/** The status line's words for the survey grades: each sensor's grade, as the crate gave it. */
function surveyStatus(report) {
  return `Tolles–Lawson: ${surveyEntries(report).map((e) => `${e.scalar} ${(SURVEY_GRADES[e.grade] || SURVEY_GRADES.review).title.toLowerCase()}`).join('; ')}; see “The answer”.`;
}

/** The status line's state for the survey grades: the worst sensor's. */
function surveyLevel(report) {
  const grades = surveyEntries(report).map((e) => e.grade);
  if (grades.includes('do_not_use')) return 'error';
  if (grades.includes('review')) return 'warning';
  return 'ok';
}

const LEVEL_ORDER = ['info', 'ok', 'warning', 'error'];
function worstLevel(a, b) {
  return LEVEL_ORDER.indexOf(a) >= LEVEL_ORDER.indexOf(b) ? a : b;
}

/** The survey downloads under the sensors' cards: the `.xyz` for a Geosoft XYZ input, and the CSV. */
function surveyDownloads() {
  const downloads = [];
  if (/\.xyz$/i.test(state.log.name)) downloads.push({ label: 'Download the compensated data (.xyz, the input’s layout)', testid: 'survey-xyz-download', onClick: () => downloadSurvey('xyz') });
  downloads.push({ label: 'Download the compensated data (CSV)', testid: 'survey-csv-download', onClick: () => downloadSurvey('csv') });
  return downloads;
}

/**
 * Writes the survey fit's compensated data for the whole flight, as `magcomp apply --model REPORT
 * [--xyz-out FILE]` does: every input column with each `<scalar>_comp_nt` added, as CSV or as
 * Geosoft XYZ in the input's own layout.
 */
async function downloadSurvey(kind) {
  if (!state.outcome) return;
  try {
    const request = structuredClone(state.request);
    delete request.read.window_s;
    delete request.read.ranges_s;
    delete request.survey;
    const log = state.log;
    const outcome = await work('apply', { log, model: state.outcome.report_json, request }, `Writing the compensated data of ${log.name}`);
    if (kind === 'xyz' && !outcome.xyzBlob) throw Object.assign(new Error(`${log.name} is not Geosoft XYZ (a “/” line naming the columns, whitespace-separated values), so there is no .xyz to write; download the CSV instead.`), { kind: 'invalid_input' });
    const [blob, name] = kind === 'xyz' ? [outcome.xyzBlob, outcome.xyz_file_name] : [outcome.blob, outcome.file_name];
    download(blob, name);
    const columns = surveyEntries(state.outcome.report).map((e) => `${e.scalar}_comp_nt`).join(', ');
    setStatus(`The compensated data was downloaded as ${name}: every input column, then ${columns}.`, 'ok');
  } catch (error) {
    showError(error, 'Writing the compensated data');
  }
}

/**
 * A Tolles–Lawson-only result (no attitude or reference for the vector fit): the sensors'
 * answer, the warnings and the survey table; the vector model's cards are emptied.
 */
async function showSurveyOnly(outcome) {
  const report = outcome.report;
  $('#results-empty').hidden = true;
  $('#results-body').hidden = false;
  $('#to-results').hidden = false;
  destroyCharts($('#answer'));
  const cards = renderSurveyAnswer($('#answer'), report, surveyDownloads());
  renderReportDiagnostics($('#report-diagnostics'), report);
  clear($('#summary'));
  renderSurvey($('#summary'), report);
  destroyCharts($('#plots'));
  for (const id of ['#params', '#model', '#diagnostics', '#compare', '#decomposition']) clear($(id));
  $('#truth-card').hidden = true;
  $('#input-choice').hidden = true;
  $('#compass-choice').hidden = true;
  showStale();
  $('#answer-card').scrollIntoView({ block: 'start' });
  await afterPaint();
  drawSurveyPlots(cards, outcome.series);
  document.body.dataset.plotsDone = String(performance.now());
  document.body.dataset.fitted = String(Number(document.body.dataset.fitted || 0) + 1);
}

async function showResults(outcome) {
  const report = outcome.report;
  if (tlOnly(report)) {
    await showSurveyOnly(outcome);
    return;
  }
  let surveyCards = null;
  $('#results-empty').hidden = true;
  $('#results-body').hidden = false;
  $('#to-results').hidden = false;
  // The result in pieces, each drawn before the next is made, so that no piece blocks the page
  // for long: the summary and the parameters first, then the candidate ladder with its details
  // and the diagnostics (together about 20 ms of script, so one task: a frame between each cost
  // the plots two frames, about 35 ms), then each plot, and last the excluded segments beyond the
  // first few (a long list, laid out with the rest of the result, made that frame too long).
  timed('summary', () => {
    destroyCharts($('#answer'));
    renderAnswer($('#answer'), report);
    // A survey fit's sensors come first, above the fluxgate's verdict.
    surveyCards = renderSurveyAnswer($('#answer'), report, surveyDownloads());
    renderReportDiagnostics($('#report-diagnostics'), report);
    renderSummary($('#summary'), report);
    renderSurvey($('#summary'), report);
    renderParams($('#params'), report);
    showStale();
    updateSanity();
  });
  // The answer first: after a fit the verdict card is what the pilot came for, so it is brought
  // into view (the steps stay above it, in the order of the work).
  $('#answer-card').scrollIntoView({ block: 'start' });
  await afterPaint();
  // For scripts/perf.mjs: the fitted parameters are on screen.
  document.body.dataset.resultShown = String(performance.now());
  timed('model', () => renderModel($('#model'), report));
  const moreSegments = timed('model details', () => renderModelDetails($('#model'), report));
  timed('diagnostics', () => {
    renderDiagnostics($('#diagnostics'), report);
    renderCompare($('#compare'), report);
    renderDecomposition($('#decomposition'), report);
    $('#truth-card').hidden = !state.truth;
    if (state.truth) renderTruth($('#truth'), state.truth, report);
    renderInputChoice(report);
    renderCompassChoice(outcome);
  });
  // Each chart is drawn in a task of its own, so that no single task blocks the page for long.
  await afterPaint();
  if (surveyCards) timed('survey plots', () => drawSurveyPlots(surveyCards, outcome.series));
  await drawInputPlots(outcome, 0, {
    onFirst: () => {
      document.body.dataset.firstPlot = String(performance.now());
    },
  });
  await afterPaint();
  timed('window plot', () => drawWindow());
  if (moreSegments) {
    await afterPaint();
    timed('excluded segments', moreSegments);
  }
  document.body.dataset.plotsDone = String(performance.now());
  document.body.dataset.fitted = String(Number(document.body.dataset.fitted || 0) + 1);
}

/**
 * The plots of input `i` of a fit; with several compasses fitted (`series_by_compass`, the first
 * input's series of each), those of compass `compass` of the first input.
 */
async function drawInputPlots(outcome, i, { onFirst, compass = 0 } = {}) {
  state.shownInput = i;
  const byCompass = outcome.series_by_compass || [];
  const series = (i === 0 && compass > 0 && byCompass[compass]) || (outcome.series_by_input && outcome.series_by_input[i]) || outcome.series;
  const plots = $('#plots');
  plots.dataset.input = String(i);
  plots.dataset.compass = String(i === 0 ? compass : 0);
  updateSanity();
  await drawPlots(plots, series, { onFirst, bands: excludedBands(i) });
  updateButtons();
}

let redrawGeneration = 0;

/**
 * The selector of the compass the plots show, when several were fitted at once: one verdict card
 * each stands at the top, and the plots show one compass at a time (a choice, not small multiples:
 * each compass has seven full-width plots, too many to repeat side by side at 1280 or 390 px).
 */
function renderCompassChoice(outcome) {
  const compasses = (outcome.report && outcome.report.compasses) || [];
  const several = (outcome.series_by_compass || []).length > 1 && compasses.length > 1;
  const select = clear($('#compass-select'));
  $('#compass-choice').hidden = !several;
  if (!several) return;
  compasses.forEach((c, i) => {
    const grade = c.verdict && GRADES[c.verdict.grade] ? `: ${GRADES[c.verdict.grade].title.toLowerCase()}` : '';
    select.append(h('option', { value: String(i) }, `${c.label || `compass ${c.mag_instance}`}${grade}`));
  });
  select.value = '0';
}

/**
 * Redraws the plots for the log and compass now chosen (the compass choice is the first log's),
 * once the choices have stopped changing for a task.
 */
async function redrawChosenPlots() {
  if (!state.outcome) return;
  const generation = ++redrawGeneration;
  await nextTask();
  if (generation !== redrawGeneration) return;
  const i = Number($('#input-select').value || 0);
  const compass = i === 0 ? Number($('#compass-select').value || 0) : 0;
  await drawInputPlots(state.outcome, i, { compass });
  document.body.dataset.plotsDone = String(performance.now());
}

$('#compass-select').addEventListener('change', () => {
  $('#input-select').value = '0';
  redrawChosenPlots();
});

/** The selector of the log the plots show, when several were fitted together. */
function renderInputChoice(report) {
  const inputs = report.inputs || [];
  const select = clear($('#input-select'));
  $('#input-choice').hidden = inputs.length < 2;
  inputs.forEach((input, i) => select.append(h('option', { value: String(i) }, `${i + 1}: ${input.file_name}`)));
  select.value = '0';
}

$('#input-select').addEventListener('change', () => redrawChosenPlots());

// ---------------------------------------------------------------------------------------------
// Export.

buttons.report.addEventListener('click', () => {
  if (!state.outcome) return;
  download(new Blob([state.outcome.report_json], { type: 'application/json' }), `${baseName(state.log.name)}.report.json`);
  setStatus('The report was downloaded. “Apply a saved model” below (and the command-line magcomp) read it back.', 'ok');
});

buttons.csv.addEventListener('click', async () => {
  if (!state.outcome) return;
  try {
    // The whole log is compensated, also when the model was fitted on a window or ranges of it.
    const request = structuredClone(state.request);
    delete request.read.window_s;
    delete request.read.ranges_s;
    // With several logs, the one the plots show is written, with its own lag.
    const i = state.shownInput < state.logs.length ? state.shownInput : 0;
    const log = state.logs[i] || state.log;
    const model = i === 0 ? state.outcome.report_json : JSON.stringify({ model: state.outcome.report.inputs[i].model });
    const outcome = await work('apply', { log, model, request }, `Writing the compensated data of ${log.name}`);
    download(outcome.blob, outcome.file_name);
    setStatus(`The compensated data was downloaded as ${outcome.file_name}: every input column, then comp_x_nt … comp_f_nt.`, 'ok');
  } catch (error) {
    showError(error, 'Writing the compensated data');
  }
});

/**
 * The compass choice of the export panel: for a report of several compasses one checkbox each
 * (the compass select, which picks one slot for a single compass, is hidden), else the select.
 */
function offerCompassPicks(report) {
  const compasses = fileCompasses(report);
  $('#export-compasses').hidden = compasses.length === 0;
  $('#export-compass-label').hidden = compasses.length > 0;
  renderCompassPicks(compassPicks, compasses);
  clear($('#confirm-export'));
}

/** Whether the shown fit is exported as several compasses, chosen with the checkboxes. */
function severalCompasses() {
  return fileCompasses(state.outcome && state.outcome.report).length > 0;
}

/** Why the export for `firmware` cannot be made with the present choice, or `null`. */
function choiceProblem(firmware) {
  if (!severalCompasses()) return compassProblem(firmware, compassSelect.value);
  return pickedCompasses(compassPicks).length ? null : 'Tick at least one compass for the file.';
}

/**
 * The export asked for: the compass argument and the request's `mag_instances` and `force`
 * (`ExportRequest` of crate/src/wasm.rs), and the cache key of `state.exports`, which holds all
 * three. With several compasses the ticked ones are named, or none when every compass is ticked
 * (the crate's default: every compass, as `magcomp export` without `--mag-instance`); `force`
 * writes the ticked `do_not_load` compasses too and is sent only after the second confirmation.
 */
function exportChoice(firmware, force) {
  if (!severalCompasses()) {
    const choice = compassSelect.value;
    return { choice, compass: compassArgument(firmware, choice), picked: [], magInstances: [], force, key: `${firmware}:${choice}:${force ? 'force' : ''}` };
  }
  const picked = pickedCompasses(compassPicks);
  const all = fileCompasses(state.outcome.report).length === picked.length;
  const magInstances = all ? [] : picked;
  return { choice: picked.join(','), compass: null, picked, magInstances, force, key: `${firmware}:[${picked.join(',')}]:${force ? 'force' : ''}` };
}

/** The export of the shown fit for `choice` (made once, kept in `state.exports`). */
function exportFor(firmware, choice, save) {
  // The promise is kept, so a click during the automatic export waits for it.
  let pending = state.exports.get(choice.key);
  if (!pending) {
    const log = state.logs[0] || state.log;
    const request = { ...state.request, mag_instances: choice.magInstances, force: choice.force };
    pending = work('export', {
      log,
      report: state.outcome.report_json,
      firmware,
      compass: choice.compass,
      request,
    }, `Writing the ${FIRMWARES[firmware].name} parameters and measuring them on ${log.name}`, { quiet: !save });
    state.exports.set(choice.key, pending);
    pending.catch(() => { if (state.exports.get(choice.key) === pending) state.exports.delete(choice.key); });
  }
  return pending;
}

/**
 * Exports the shown fit for `firmware` with the chosen compass or compasses (once per fit,
 * firmware, choice and force), shows what it loses and the calibration comparison, and with
 * `save` downloads it. The automatic export after a fit (`save: false`) leaves the status line
 * alone. A `do_not_load` compass is written only after a second, explicit confirmation
 * (`confirmed`, which sends `force`); `leaveOut` is the answer "leave it out" to that question.
 */
async function exportFirmware(firmware, { save, confirmed = false, leaveOut = false }) {
  const outcome = state.outcome;
  if (!outcome) return;
  const several = severalCompasses();
  const report = outcome.report;
  if (save && !confirmed && !leaveOut) {
    // Asked before any work when the report's verdict already says so.
    const refused = several ? doNotLoadAmong(pickedCompasses(compassPicks), report) : (gradeFor(report) === 'do_not_load' ? [{}] : []);
    if (refused.length) {
      askToConfirm(firmware, several ? refused : null);
      return;
    }
  }
  clear($('#confirm-export'));
  const problem = choiceProblem(firmware);
  if (problem) {
    setStatus(problem, 'warning');
    return;
  }
  const choice = exportChoice(firmware, confirmed);
  const lossBox = $('#export-loss');
  const name = FIRMWARES[firmware].name;
  try {
    const output = await exportFor(firmware, choice, save);
    if (state.outcome !== outcome) return;
    if (exportChoice(firmware, confirmed).key === choice.key) showExport(firmware, choice, output);
    if (!save) return;
    // The crate's own export may grade a ticked compass do_not_load where the report did not
    // (another firmware's file): the same question, on the export's verdict.
    const refused = several && !confirmed && !leaveOut ? doNotLoadAmong(choice.picked, report, output) : [];
    if (refused.length) {
      askToConfirm(firmware, refused);
      return;
    }
    download(output.blob, output.file_name);
    const lost = output.loss ? ` Against the full model it loses ${sig(output.loss.vector_rms_nt, 3)} nT RMS (vector).` : '';
    const warned = exportWarnings(output).length ? ' Read the warnings beside the buttons before loading it.' : '';
    if (!several) {
      setStatus(`The ${name} parameters were downloaded as ${output.file_name} (${output.compass}).${lost}${warned}`, warned ? 'warning' : 'ok');
      return;
    }
    const entries = output.compasses || [];
    const inside = entries.filter((e) => e.included).map((e) => e.label);
    const left = entries.filter((e) => !e.included).map((e) => `${e.label} (${forPage(e.why)})`);
    const forced = confirmed && entries.some((e) => e.included && e.export && e.export.verdict && e.export.verdict.grade === 'do_not_load');
    setStatus(`The ${name} parameters were downloaded as ${output.file_name}: ${inside.join(' and ')} in the file.${left.length ? ` Left out: ${left.join('; ')}.` : ''}${forced ? ' It holds a compass graded do not load, forced in: do not load it.' : lost}${warned}`,
      forced ? 'error' : warned || left.length ? 'warning' : 'ok');
  } catch (error) {
    if (state.outcome !== outcome) return;
    if (error.kind === 'cancelled') {
      lossBox.hidden = true;
      return;
    }
    $('#calibration-compare').hidden = true;
    lossBox.hidden = false;
    lossBox.dataset.state = 'error';
    clear(lossBox).append(h('p', {}, `The ${name} export failed: ${forPage(error.message)}`));
    // The firmware asked for stays the one shown: choosing another compass shows its export.
    state.shownExport = firmware;
    if (save) showError(error, `The ${name} export`);
  }
}

/**
 * The second, explicit confirmation before writing a file graded "do not load" (`refused` null),
 * or a file with compasses graded so (`refused`: each `{ label, reasons }`, from the crate's
 * verdict). Leaving them out writes the file without them, or nothing when none is left.
 */
function askToConfirm(firmware, refused) {
  const box = clear($('#confirm-export'));
  const name = FIRMWARES[firmware].name;
  const several = Boolean(refused);
  const names = several ? refused.map((r) => r.label).join(' and ') : '';
  const rest = several && pickedCompasses(compassPicks).length > refused.length;
  const write = h('button', { type: 'button', class: 'danger', 'data-testid': 'confirm-do-not-load' }, several ? `Write ${names} in anyway` : `Write the ${name} file anyway`);
  const keep = h('button', { type: 'button', class: 'secondary', 'data-testid': 'confirm-leave-out' }, rest ? `Leave ${names} out` : 'Do not write it');
  write.addEventListener('click', () => exportFirmware(firmware, { save: true, confirmed: true }));
  keep.addEventListener('click', () => {
    clear(box);
    if (rest) {
      exportFirmware(firmware, { save: true, leaveOut: true });
      return;
    }
    setStatus('Nothing was written. Keep the calibration the vehicle flew with.', 'info');
  });
  const why = several
    ? [h('p', {}, h('strong', {}, `${names} ${refused.length > 1 ? 'are' : 'is'} graded “do not load”. `),
      'Loading it would most likely make that compass worse than the calibration the vehicle flew with, or the autopilot would refuse it. Write it into the file anyway, only to inspect it?'),
    h('ul', { class: 'reasons' }, refused.flatMap((r) => r.reasons.map((reason) => h('li', {}, `${r.label}: ${forPage(reason.message)}`))))]
    : [h('p', {}, h('strong', {}, 'The answer for this compass is “do not load”. '), 'Loading this file would most likely make the compass worse than the calibration the vehicle flew with, or the autopilot would refuse it; the reasons are in “The answer” above. Write it only to inspect it.')];
  box.append(h('div', { class: 'confirm-box', role: 'alertdialog', 'aria-label': 'Confirm writing a file graded do not load' },
    why, h('div', { class: 'actions' }, write, keep)));
  setStatus(several
    ? `${names} ${refused.length > 1 ? 'are' : 'is'} graded “do not load”: confirm below the export buttons to write ${refused.length > 1 ? 'them' : 'it'} into the ${name} file anyway, or leave ${refused.length > 1 ? 'them' : 'it'} out.`
    : `The ${name} file is graded “do not load”: confirm below the export buttons if you want it written anyway.`, 'error');
  write.focus();
}

/** An export's own warnings: those of reading the log again, which the fit showed, left out. */
function exportWarnings(output) {
  const text = (w) => (typeof w === 'string' ? w : w.message);
  const shown = new Set(((state.outcome && state.outcome.warnings) || []).map(text));
  return (output.warnings || []).filter((w) => !shown.has(text(w)));
}

/** Shows one export's loss and comparison, and with several compasses what the file holds. */
function showExport(firmware, choice, output) {
  const lossBox = $('#export-loss');
  const warnings = exportWarnings(output);
  const report = state.outcome && state.outcome.report;
  lossBox.hidden = false;
  delete lossBox.dataset.state;
  lossBox.dataset.compass = choice.choice;
  lossBox.dataset.force = choice.force ? '1' : '0';
  renderLoss(lossBox, firmware, { ...output, warnings });
  const grade = severalCompasses() ? renderCompassFiles(lossBox, report, output, choice.picked).fileGrade : gradeFor(report);
  if (grade) lossBox.dataset.grade = grade;
  else delete lossBox.dataset.grade;
  renderCalibrationCompare($('#calibration-compare'), firmware, output);
  state.shownExport = firmware;
}

for (const firmware of Object.keys(FIRMWARES)) {
  buttons[firmware].addEventListener('click', () => exportFirmware(firmware, { save: true }));
}

/** The loss shown is always the present choice's: the one already made for it, or none yet. */
async function showChosenExport() {
  updateButtons();
  clear($('#confirm-export'));
  const firmware = state.shownExport;
  const choice = firmware && exportChoice(firmware, false);
  const pending = choice && state.exports.get(choice.key);
  $('#export-loss').hidden = true;
  $('#calibration-compare').hidden = true;
  if (!pending) return;
  const outcome = state.outcome;
  const output = await pending.catch(() => null);
  if (output && state.outcome === outcome && exportChoice(firmware, false).key === choice.key) showExport(firmware, choice, output);
}
compassSelect.addEventListener('change', showChosenExport);
compassPicks.addEventListener('change', showChosenExport);

buttons.logDownload.addEventListener('click', () => {
  if (state.log && state.log.simulated) download(state.log.blob, state.log.name);
});

for (const id of ['#apply-model', '#apply-log']) $(id).addEventListener('change', updateButtons);
buttons.apply.addEventListener('click', async () => {
  const modelFile = $('#apply-model').files[0];
  const logFile = $('#apply-log').files[0];
  if (!modelFile || !logFile) return;
  const box = clear($('#apply-result'));
  try {
    const model = await modelFile.text();
    logCounter += 1;
    const log = { key: `apply-${logCounter}`, blob: logFile, name: logFile.name };
    const request = { read: await mappingFor(logFile), reference: reference.spec(), fit: {} };
    const outcome = await work('apply', { log, model, request }, `Applying ${modelFile.name} to ${logFile.name}`);
    download(outcome.blob, outcome.file_name);
    const m = outcome.metrics;
    box.append(h('p', { 'data-testid': 'apply-summary' }, m
      ? `Downloaded ${outcome.file_name}. Vector error ${sig(m.before.vector_rms, 4)} → ${sig(m.after.vector_rms, 3)} nT RMS, magnitude ${sig(m.before.magnitude.rms, 4)} → ${sig(m.after.magnitude.rms, 3)} nT RMS.`
      : `Downloaded ${outcome.file_name}.`));
    const groups = diagnosticGroups(outcome.warnings);
    if (groups) box.append(groups);
    setStatus(`Applied the model to ${logFile.name}.`, 'ok');
  } catch (error) {
    showError(error, 'Applying the model');
  }
});

/**
 * How to read the other log: the mapping of step 2 when it has the same header line as the open
 * log, else the mapping remembered for its own header line, else the crate's guesses.
 */
async function mappingFor(file) {
  const key = await headerKey(file);
  if (key && state.log && key === state.log.headerKey) return mapping.readOptions();
  return recallMapping(key) || {};
}

// ---------------------------------------------------------------------------------------------
// Start-up.

function reportHeight() {
  if (!embedded || window.parent === window) return;
  window.parent.postMessage({ type: 'magcomp:height', height: document.documentElement.scrollHeight }, '*');
}
if (embedded) new ResizeObserver(reportHeight).observe(document.body);

const inline = Boolean(document.getElementById('magcomp-worker'));
if ('serviceWorker' in navigator && location.protocol.startsWith('http') && !inline) {
  const hadController = Boolean(navigator.serviceWorker.controller);
  navigator.serviceWorker.addEventListener('controllerchange', () => {
    // A rebuilt page has installed itself; this tab still runs the version it loaded.
    if (hadController) $('#build-info').textContent = 'A new version of magcomp was installed for offline use; reload the page to use it.';
  });
  navigator.serviceWorker.register('sw.js').catch((error) => {
    $('#build-info').textContent = `Offline use is not available here: ${error.message}`;
  });
}

(async () => {
  try {
    const ready = await client.ready;
    const build = document.querySelector('meta[name="magcomp-build"]').content;
    $('#build-info').textContent = `magcomp ${ready.version || ''} · build ${build}${inline ? '' : ' · served'}`;
    document.body.dataset.ready = '1';
    if (!state.log) setStatus('Ready. Open a log, or try a simulated flight.', 'info');
    updateButtons();
    if (query.get('demo') === '1') runDemo();
  } catch (error) {
    showError(error, 'Starting the compute engine');
  }
})();
