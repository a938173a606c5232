// The results: the chosen model with the candidate ladder, excluded segments and inputs, the
// parameters with standard errors, diagnostics, the before/after and baseline comparison, the
// decomposition, the simulation's truth and the plots. Everything shown is a
// field of the crate's report or series; this module only lays it out.

import { h, clear, sig, fixed, rounded, ntRms, degRms, timed, afterPaint } from './ui.js';
import { diagnosticGroups, reportDiagnostics } from './diagnostics.js';
import { COLORS, lineChart, histogramChart, scatterChart, plotBox, destroyCharts } from './plots.js';

const AXES = ['x', 'y', 'z'];

/**
 * A table cell holding a number rounded to what its standard error leaves meaningful (at most
 * `decimals` decimals), with the full-precision value in `data-value` for scripts.
 */
function valueCell(value, se, { decimals = 5, unit = '' } = {}) {
  return h('td', { class: 'num-cell', dataset: { value: String(value) } },
    h('span', { class: 'param-value' }, `${rounded(value, se, decimals)}${unit}`),
    se === undefined || se === null ? null : h('span', { class: 'param-se', dataset: { se: String(se) } }, `± ${sig(se, 2)}${unit}`));
}

/** Which entries of `A_sm` a rung estimates: `free`, `fixed` (identity or zero) or `mirror`. */
function aSmRole(kind, row, column) {
  if (kind === 'offsets') return 'fixed';
  if (kind === 'scale') return row === column ? 'free' : 'fixed';
  if (kind === 'symmetric') return column < row ? 'mirror' : 'free';
  return 'free';
}

const RUNG_TEXT = {
  offsets: 'offsets: A_sm = I, only the hard iron H_p (3 parameters)',
  scale: 'scale: a diagonal A_sm and H_p (6 parameters)',
  symmetric: 'symmetric: a symmetric A_sm and H_p (9 parameters), the form autopilot firmware holds',
  full: 'full: a general A_sm and H_p (12 parameters), the paper’s model',
};

/** The chosen candidate of a report (`null` for a report of schema /1). */
export function chosenCandidate(report) {
  return (report.candidates || []).find((c) => c.verdict === 'chosen') || null;
}

export function renderParams(container, report) {
  clear(container);
  const se = report.std_errors;
  // The crate's model, as the fit produced it (every report has one).
  const model = report.model;
  const kind = model.kind;
  const matrix = h('table', { 'data-testid': 'params-table', id: 'params-table', dataset: { kind } },
    h('caption', { class: 'visually-hidden' }, 'A_sm and H_p with one standard error each'),
    h('thead', {}, h('tr', {}, h('th', { scope: 'col' }, ''), h('th', { scope: 'col' }, 'A_sm · x'), h('th', { scope: 'col' }, 'A_sm · y'), h('th', { scope: 'col' }, 'A_sm · z'), h('th', { scope: 'col' }, 'H_p (nT)'))),
    h('tbody', {}, AXES.map((axis, row) => h('tr', { dataset: { row: String(row) } },
      h('th', { scope: 'row' }, `row ${axis}`),
      report.a_sm[row].map((value, column) => {
        const role = aSmRole(kind, row, column);
        let cell;
        if (role === 'fixed') {
          cell = h('td', { class: 'num-cell fixed', dataset: { value: String(value) } }, h('span', { class: 'param-value' }, sig(value, 7)), h('span', { class: 'param-se' }, 'fixed'));
        } else if (role === 'mirror') {
          cell = h('td', { class: 'num-cell mirror', dataset: { value: String(value) } }, h('span', { class: 'param-value' }, rounded(value, se ? se.a_sm[column][row] : null, 5)), h('span', { class: 'param-se' }, `= row ${AXES[column]}`));
        } else {
          cell = valueCell(value, se ? se.a_sm[row][column] : null);
        }
        cell.dataset.param = `a_sm[${row}][${column}]`;
        return cell;
      }),
      (() => {
        const cell = valueCell(report.h_p[row], se ? se.h_p[row] : null, { decimals: 1 });
        cell.dataset.param = `h_p[${row}]`;
        return cell;
      })()))));
  container.append(
    h('p', { class: 'model-kind', dataset: { testid: 'model-kind' } }, h('strong', {}, 'Model: '), RUNG_TEXT[kind] || kind, '.'),
    h('div', { class: 'table-wrap' }, matrix));
  container.append(termsTable(report, model, se));
  if (!se) container.append(h('p', { class: 'hint' }, 'No standard errors: the fit has no degrees of freedom left to estimate the noise (too few samples).'));
}

/** The regressor coefficients K_j, the time lag and the reference rotation of the model. */
function termsTable(report, model, se) {
  const chosen = chosenCandidate(report);
  const rows = [];
  (model.regressors || []).forEach((term, j) => {
    const errors = se && se.regressors_nt ? se.regressors_nt[j] : null;
    rows.push(h('tr', { dataset: { regressor: term.name } },
      h('th', { scope: 'row' }, `K ${term.name} (nT per ${term.unit === '1' ? 'unit' : term.unit})`),
      term.coefficients_nt.map((value, i) => {
        const cell = valueCell(value, errors ? errors[i] : null, { decimals: 2 });
        cell.dataset.param = `k[${term.name}][${i}]`;
        return cell;
      })));
  });
  const lagEstimated = chosen ? chosen.time_lag : false;
  const lagSe = se && se.time_lags_s && se.time_lags_s.length ? se.time_lags_s[0] : null;
  const lagCell = lagEstimated
    ? valueCell(model.time_lag_s * 1000, lagSe === null ? null : lagSe * 1000, { decimals: 1, unit: ' ms' })
    : h('td', { class: 'num-cell fixed' }, h('span', { class: 'param-value' }, `${sig(model.time_lag_s * 1000, 4)} ms`), h('span', { class: 'param-se' }, model.time_lag_s === 0 ? 'off' : 'fixed'));
  lagCell.dataset.param = 'time_lag_s';
  lagCell.dataset.value = String(model.time_lag_s);
  lagCell.colSpan = 3;
  const many = (report.inputs || []).length > 1;
  rows.push(h('tr', {}, h('th', { scope: 'row' }, many ? 'time lag τ of the first log (the others under “Inputs”)' : 'time lag τ (attitude at t + τ)'), lagCell));
  const yawEstimated = chosen ? chosen.reference_yaw : false;
  const yaw = model.reference_yaw_deg || 0;
  const yawCell = yawEstimated
    ? valueCell(yaw, se ? se.reference_yaw_deg : null, { decimals: 2, unit: '°' })
    : h('td', { class: 'num-cell fixed' }, h('span', { class: 'param-value' }, `${sig(yaw, 4)}°`), h('span', { class: 'param-se' }, yaw === 0 ? 'off' : 'fixed'));
  yawCell.dataset.param = 'reference_yaw_deg';
  yawCell.dataset.value = String(yaw);
  yawCell.colSpan = 3;
  rows.push(h('tr', {}, h('th', { scope: 'row' }, 'reference rotation ψ about down'), yawCell));
  return h('div', { class: 'table-wrap' }, h('table', { 'data-testid': 'model-terms-table', id: 'model-terms-table' },
    h('caption', { class: 'visually-hidden' }, 'Interference coefficients, time lag and reference rotation'),
    h('thead', {}, h('tr', {}, h('th', { scope: 'col' }, 'term'), h('th', { scope: 'col' }, 'x'), h('th', { scope: 'col' }, 'y'), h('th', { scope: 'col' }, 'z'))),
    h('tbody', {}, rows)));
}

/** A candidate id that may wrap after each `+`. */
function breakable(id) {
  return id.split('+').flatMap((part, i) => (i ? [h('wbr'), `+${part}`] : [part]));
}

const VERDICT_TEXT = {
  chosen: 'chosen',
  determined: 'determined',
  not_validated: 'not validated',
  not_determined: 'not determined',
};

/** Describes a candidate's parts in words: `symmetric + battery_current_a + time lag`. */
function candidateWords(c) {
  const parts = [c.kind, ...c.regressors];
  if (c.time_lag) parts.push('time lag');
  if (c.reference_yaw) parts.push('reference rotation');
  return parts.join(' + ');
}

function scoreCells(scores) {
  if (!scores) return [h('td', { class: 'num-cell muted', colspan: '3' }, '–')];
  return [
    h('td', { class: 'num-cell', dataset: { value: String(scores.vector_rms_nt) } }, fixed(scores.vector_rms_nt, 2)),
    h('td', { class: 'num-cell', dataset: { value: String(scores.magnitude_rms_nt) } }, fixed(scores.magnitude_rms_nt, 2)),
    h('td', { class: 'num-cell', dataset: { value: String(scores.heading_rms_deg) } }, scores.heading_rms_deg === null ? '–' : fixed(scores.heading_rms_deg, 3)),
  ];
}

/** The chosen model and why, and the candidate ladder (`renderModelDetails` adds the rest). */
export function renderModel(container, report) {
  clear(container);
  const chosen = chosenCandidate(report);
  const validation = report.validation;
  const options = report.options || {};
  if (!chosen || !validation) {
    container.append(h('p', {}, 'This report has no candidate ladder (an older schema).'));
    return;
  }
  const forced = [];
  if (options.model && options.model !== 'auto') forced.push(`model ${options.model}`);
  if (options.regressors && options.regressors.length && options.regressors[0] !== 'auto') forced.push(`regressors ${options.regressors.join(', ')}`);
  if (options.time_lag && options.time_lag !== 'auto') forced.push(options.time_lag === '0' ? 'no time lag' : `time lag ${options.time_lag} s`);
  if (options.reference_yaw && options.reference_yaw !== 'off') forced.push(`reference rotation ${options.reference_yaw}`);
  if (options.robust === false) forced.push('no robust weights');
  const validated = chosen.validation;
  const raw = validation.raw;
  container.append(h('p', { class: 'verdict', dataset: { level: 'ok', testid: 'chosen-model' } },
    h('strong', {}, `Chosen: ${candidateWords(chosen)}`), ` (${chosen.unknowns} unknowns, candidate ${chosen.id}). `,
    validated
      ? `Validated vector error ${fixed(validated.vector_rms_nt, 2)} nT RMS (raw ${fixed(raw.vector_rms_nt, 1)} nT), magnitude ${fixed(validated.magnitude_rms_nt, 2)} nT, heading ${validated.heading_rms_deg === null ? '–' : `${fixed(validated.heading_rms_deg, 3)}°`}.`
      : 'It could not be cross-validated, so it was chosen as the simplest determined candidate.'));
  const best = report.candidates.filter((c) => c.validation).reduce((a, c) => (!a || c.validation.vector_rms_nt < a.validation.vector_rms_nt ? c : a), null);
  const why = [`Why: ${validation.rule}, scored by ${validation.method}.`];
  if (best && best.id !== chosen.id) why.push(`The lowest validated error, ${fixed(best.validation.vector_rms_nt, 2)} nT, is ${best.id}'s; it is not enough lower to justify its ${best.unknowns - chosen.unknowns > 0 ? `${best.unknowns - chosen.unknowns} more unknowns` : 'extra terms'}.`);
  why.push(`This candidate: ${chosen.reason}.`);
  if (forced.length) why.push(`Forced by the fit settings: ${forced.join('; ')}.`);
  container.append(h('p', { dataset: { testid: 'chosen-reason' } }, why.join(' ')));

  const header = h('thead', {},
    h('tr', {}, h('th', { scope: 'col', rowspan: '2' }, 'candidate'), h('th', { scope: 'col', rowspan: '2' }, 'unknowns'),
      h('th', { scope: 'colgroup', colspan: '3', class: 'group' }, 'in-sample RMS'), h('th', { scope: 'colgroup', colspan: '3', class: 'group' }, 'validated RMS'),
      h('th', { scope: 'col', rowspan: '2', class: 'verdict-cell' }, 'verdict and reason')),
    h('tr', {}, ['vector nT', '|B| nT', 'heading °', 'vector nT', '|B| nT', 'heading °'].map((t) => h('th', { scope: 'col' }, t))));
  const rows = report.candidates.map((c) => {
    const muted = c.verdict === 'not_determined' ? 'muted' : null;
    const row = h('tr', {
      class: c.verdict === 'chosen' ? 'chosen' : muted,
      dataset: { candidate: c.id, verdict: c.verdict, validatedVectorNt: c.validation ? String(c.validation.vector_rms_nt) : '' },
      'aria-current': c.verdict === 'chosen' ? 'true' : null,
    },
    h('td', { class: 'label' }, h('span', { class: 'mono candidate-id' }, breakable(c.id))),
    h('td', { class: 'num-cell' }, String(c.unknowns)),
    scoreCells(c.fit), scoreCells(c.validation),
    h('td', { class: 'label verdict-cell', title: c.reason }, VERDICT_TEXT[c.verdict] || c.verdict));
    // "determined and validated" only repeats the verdict and the scores; any other reason gets a
    // line of its own under the candidate, across the table.
    if (!c.reason || c.reason === 'determined and validated') return row;
    return [row, h('tr', { class: `reason-row ${c.verdict === 'chosen' ? 'chosen' : muted || ''}`.trim() }, h('td', { colspan: '9', class: 'label reason' }, c.reason))];
  });
  const rawRow = h('tr', { class: 'raw', dataset: { validatedVectorNt: String(raw.vector_rms_nt) } }, h('td', { class: 'label' }, 'raw magnetometer, for comparison'), h('td', { class: 'num-cell' }, '0'),
    h('td', { class: 'num-cell muted', colspan: '3' }, ''), scoreCells(raw), h('td', { class: 'label' }, ''));
  container.append(
    h('h3', {}, 'Every candidate'),
    h('div', { class: 'table-wrap' }, h('table', { 'data-testid': 'candidates-table', id: 'candidates-table', class: 'candidates' }, header, h('tbody', {}, rows, rawRow))),
    h('p', { class: 'hint' }, `Validated scores come from ${validation.blocks} contiguous time blocks, each predicted by a fit to the others; a richer candidate must lower the validated vector error by more than ${fixed(100 * validation.margin, 0)} %. Candidates the data cannot determine are listed greyed, with the reason.`));
}

/** The excluded segments listed at once, about what the scroll box shows; the rest come later. */
const FIRST_SEGMENT_ROWS = 12;

/**
 * The rest of the model card, after `renderModel`: the robust weights with the excluded segments
 * and the inputs with their lags. A separate step, so that the page can draw it in a task of its
 * own. Of the excluded segments (a long flight has a hundred or more) only the first rows are
 * listed here; the function returned, if any, lists the rest, for the page to call in a task of
 * its own once the plots are drawn (the whole list made and laid out with the rest of the result
 * made that frame too long).
 */
export function renderModelDetails(container, report) {
  if (!chosenCandidate(report) || !report.validation) return null;
  const rest = renderRobust(container, report);
  renderInputs(container, report);
  return rest;
}

function renderRobust(container, report) {
  const robust = report.robust;
  const segments = report.excluded_segments || [];
  container.append(h('h3', {}, 'Robust weights and excluded segments'));
  if (!robust || !robust.enabled) {
    container.append(h('p', { dataset: { testid: 'robust-summary' } }, 'Robust weights were off: every sample counts fully (plain least squares).'));
  } else {
    container.append(h('p', { dataset: { testid: 'robust-summary' } },
      `${robust.method}. ${robust.rejected_samples} sample${robust.rejected_samples === 1 ? '' : 's'} rejected`,
      robust.threshold_nt !== null ? ` (residual above ${fixed(robust.threshold_nt, 1)} nT; robust scale ${fixed(robust.scale_nt, 2)} nT)` : '',
      `, after ${robust.iterations} iteration${robust.iterations === 1 ? '' : 's'}.`));
  }
  const many = (report.inputs || []).length > 1;
  let rest = null;
  const box = h('div', { 'data-testid': 'excluded-segments', id: 'excluded-segments', dataset: { count: String(segments.length), total: String(report.excluded_segments_total || 0) } });
  if (segments.length === 0) {
    box.append(h('p', {}, robust && robust.enabled ? 'No contiguous run of rejected samples.' : 'None.'));
  } else {
    const more = (report.excluded_segments_total || 0) > segments.length ? ` The ${segments.length} longest of ${report.excluded_segments_total} are listed.` : '';
    const single = segments.filter((s) => s.samples === 1).length;
    const longer = segments.length - single;
    const counts = single ? ` Of these, ${longer} span${longer === 1 ? 's' : ''} more than one sample and ${single} ${single === 1 ? 'is a single-sample spike' : 'are single-sample spikes'}.` : '';
    const row = (s) => h('tr', { dataset: { input: String(s.input), start: String(s.start_s), end: String(s.end_s), samples: String(s.samples) } },
      many ? h('td', { class: 'label' }, report.inputs[s.input] ? report.inputs[s.input].file_name : String(s.input)) : null,
      h('td', { class: 'num-cell' }, fixed(s.start_s, 2)),
      h('td', { class: 'num-cell' }, fixed(s.end_s, 2)),
      h('td', { class: 'num-cell' }, String(s.samples)),
      h('td', { class: 'num-cell' }, fixed(s.median_residual_nt, 1)),
      h('td', { class: 'label reason-col' }, s.reason));
    const body = h('tbody', {}, segments.slice(0, FIRST_SEGMENT_ROWS).map(row));
    if (segments.length > FIRST_SEGMENT_ROWS) {
      box.dataset.listed = 'partly';
      rest = () => {
        // A later fit may have replaced the list meanwhile.
        if (!body.isConnected) return;
        body.append(...segments.slice(FIRST_SEGMENT_ROWS).map(row));
        box.dataset.listed = 'all';
      };
    } else {
      box.dataset.listed = 'all';
    }
    box.append(h('p', { class: 'hint' }, `Runs of rejected samples, on the log’s clock; they are shaded on the time plots.${counts}${more}`),
      h('div', { class: 'table-wrap scroll-box' }, h('table', {},
        h('thead', {}, h('tr', {}, many ? h('th', { scope: 'col' }, 'log') : null, h('th', { scope: 'col' }, 'from (s)'), h('th', { scope: 'col' }, 'to (s)'), h('th', { scope: 'col' }, 'samples'), h('th', { scope: 'col' }, 'median residual (nT)'), h('th', { scope: 'col', class: 'reason-col' }, 'reason'))),
        body)));
  }
  container.append(box);
  return rest;
}

function renderInputs(container, report) {
  const inputs = report.inputs || [];
  if (!inputs.length) return;
  const se = report.std_errors;
  const chosen = chosenCandidate(report);
  container.append(h('h3', {}, inputs.length > 1 ? `Inputs: ${inputs.length} logs, one model` : 'Input'));
  container.append(h('div', { class: 'table-wrap' }, h('table', { 'data-testid': 'inputs-table', id: 'inputs-table' },
    h('thead', {}, h('tr', {}, h('th', { scope: 'col' }, 'log'), h('th', { scope: 'col' }, 'samples'), h('th', { scope: 'col' }, 'time span (s)'), h('th', { scope: 'col' }, 'time lag τ'), h('th', { scope: 'col' }, 'regressors'))),
    h('tbody', {}, inputs.map((input, i) => {
      const lagSe = se && se.time_lags_s ? se.time_lags_s[i] : null;
      const lag = chosen && chosen.time_lag
        ? valueCell(input.time_lag_s * 1000, lagSe === null || lagSe === undefined ? null : lagSe * 1000, { decimals: 1, unit: ' ms' })
        : h('td', { class: 'num-cell' }, `${sig(input.time_lag_s * 1000, 4)} ms`, h('span', { class: 'param-se' }, input.time_lag_s === 0 ? 'off' : 'fixed'));
      lag.dataset.param = `time_lag_s[${i}]`;
      lag.dataset.value = String(input.time_lag_s);
      return h('tr', { dataset: { input: String(i) } },
        h('td', { class: 'label' }, input.file_name),
        h('td', { class: 'num-cell' }, String(input.samples)),
        h('td', { class: 'num-cell' }, input.time_span_s ? `${fixed(input.time_span_s[0], 1)} – ${fixed(input.time_span_s[1], 1)}` : '–'),
        lag,
        h('td', { class: 'label' }, input.regressors.length ? input.regressors.join(', ') : 'none'));
    })))));
}

function metricRow(label, metrics, extra = {}) {
  if (!metrics) return h('tr', {}, h('td', { class: 'label' }, label), h('td', { colspan: '6' }, extra.missing || 'not available'));
  const heading = metrics.heading_deg;
  return h('tr', { dataset: extra.testid ? { testid: extra.testid } : undefined },
    h('td', { class: 'label' }, label),
    h('td', { class: 'num-cell' }, fixed(metrics.vector_rms, 2)),
    h('td', { class: 'num-cell' }, fixed(metrics.x.rms, 2)),
    h('td', { class: 'num-cell' }, fixed(metrics.y.rms, 2)),
    h('td', { class: 'num-cell' }, fixed(metrics.z.rms, 2)),
    h('td', { class: 'num-cell' }, fixed(metrics.magnitude.rms, 2)),
    h('td', { class: 'num-cell' }, heading ? fixed(heading.rms, 3) : '–'));
}

/** A row of the comparison from a candidate's scores (vector, |B| and heading only). */
function scoresRow(label, scores) {
  if (!scores) return null;
  return h('tr', {},
    h('td', { class: 'label' }, label),
    h('td', { class: 'num-cell' }, fixed(scores.vector_rms_nt, 2)),
    h('td', { class: 'num-cell muted', colspan: '3' }, ''),
    h('td', { class: 'num-cell' }, fixed(scores.magnitude_rms_nt, 2)),
    h('td', { class: 'num-cell' }, scores.heading_rms_deg === null ? '–' : fixed(scores.heading_rms_deg, 3)));
}

/**
 * The scores the model choice rests on, on the samples the robust fit kept: the raw magnetometer
 * and the chosen model in-sample (only when samples were excluded; otherwise the rows above are
 * the same), and the chosen model cross-validated.
 */
function keptRows(report) {
  const chosen = chosenCandidate(report);
  if (!chosen || !report.validation) return null;
  const excluded = report.robust && report.robust.rejected_samples > 0;
  const heading = excluded ? `on the ${chosen.fit ? chosen.fit.samples : ''} samples kept` : 'cross-validated';
  return [
    h('tr', { class: 'group-row' }, h('th', { scope: 'rowgroup', colspan: '7' }, heading)),
    excluded ? scoresRow('raw magnetometer', report.validation.raw) : null,
    excluded ? scoresRow('this fit, in-sample', chosen.fit) : null,
    scoresRow('this fit, validated', chosen.validation),
  ];
}

/** How a long log's baseline was scored: on an even subsample (see `scoring::BASELINE_SAMPLES`). */
function baselineSubsample(report) {
  const baseline = report.baseline || {};
  return baseline.metrics && baseline.scored_every > 1 ? ` On this long log the baseline is scored on one sample in ${baseline.scored_every} (${baseline.metrics.samples} samples).` : '';
}

export function renderCompare(container, report) {
  clear(container);
  const baseline = report.baseline || {};
  container.append(
    h('p', { class: 'hint' }, `RMS error against the reference over the ${report.metrics.after.samples} fitted samples${report.robust && report.robust.rejected_samples ? `, including the ${report.robust.rejected_samples} the robust fit excluded` : ''}, nT (heading in degrees: the direction of the horizontal field against the reference’s declination). “vector” is the RMS length of the error vector. The ellipsoid baseline is what a scalar (magnitude-only) calibration such as MATLAB’s magcal, Magneto or MotionCal gets: the magnitude comes out right, the vector keeps a rotation it cannot see.${baselineSubsample(report)}`),
    h('div', { class: 'table-wrap' }, h('table', { 'data-testid': 'metrics-table' },
      h('thead', {}, h('tr', {}, h('th', { scope: 'col' }, ''), h('th', { scope: 'col' }, 'vector'), h('th', { scope: 'col' }, 'x'), h('th', { scope: 'col' }, 'y'), h('th', { scope: 'col' }, 'z'), h('th', { scope: 'col' }, '|B|'), h('th', { scope: 'col' }, 'heading °'))),
      h('tbody', {},
        metricRow('raw magnetometer', report.metrics.before),
        metricRow('vector compensation (this fit)', report.metrics.after),
        metricRow('ellipsoid baseline', baseline.metrics, { missing: baseline.error ? `not fitted: ${baseline.error}` : 'not fitted' }),
        baseline.rotated_metrics ? metricRow('ellipsoid + best rotation', baseline.rotated_metrics) : null,
        keptRows(report)))));
  if (baseline.rotation_angle_deg !== null && baseline.rotation_angle_deg !== undefined) {
    container.append(h('p', { class: 'hint' }, `The ellipsoid leaves a rotation of ${fixed(baseline.rotation_angle_deg, 3)}° between the sensor and the attitude axes; only an attitude reference can remove it.`));
  }
}

/** `before° → after°` with the units and digits a heading error is read in. */
function degrees(value, digits = 3) {
  return value === null || value === undefined ? '–' : `${fixed(value, digits)}°`;
}

/**
 * The new model's own figures, each quantity once: raw and the new model on the samples the fit
 * kept (all fitted samples when none was excluded), in-sample and validated, with the samples
 * they cover said once. The scores over every sample, with the excluded ones, are in the folded
 * comparison below.
 */
export function renderSummary(container, report) {
  clear(container);
  const before = report.metrics.before;
  const after = report.metrics.after;
  const chosen = chosenCandidate(report);
  const fit = chosen ? chosen.fit : null;
  const validated = chosen ? chosen.validation : null;
  const raw = report.validation ? report.validation.raw : null;
  const heading = report.heading;
  const inputs = report.inputs || [];
  const segments = report.excluded_segments_total || 0;
  const rejected = report.robust ? report.robust.rejected_samples : 0;
  const model = report.model;
  const lagSe = report.std_errors && report.std_errors.time_lags_s ? report.std_errors.time_lags_s[0] : null;
  let lag = '–';
  if (model) {
    if (chosen && chosen.time_lag) lag = `${fixed(model.time_lag_s * 1000, 1)} ms${lagSe === null || lagSe === undefined ? '' : ` ± ${sig(lagSe * 1000, 2)} ms`} (estimated${inputs.length > 1 ? '; first log, the others under “The model the data chose”' : ''})`;
    else lag = model.time_lag_s === 0 ? 'off (not estimated)' : `${fixed(model.time_lag_s * 1000, 1)} ms (fixed)`;
  }
  // With samples excluded, scores over all samples are dominated by what was excluded; the
  // figures are then those on the samples the fit kept (the crate's candidate scores).
  const kept = rejected > 0 && raw && fit;
  const rawScores = kept ? raw : { vector_rms_nt: before.vector_rms, magnitude_rms_nt: before.magnitude.rms, heading_rms_deg: heading ? heading.before_rms_deg : null };
  const fitScores = kept ? fit : { vector_rms_nt: after.vector_rms, magnitude_rms_nt: after.magnitude.rms, heading_rms_deg: heading ? heading.after_rms_deg : null };
  const covers = kept
    ? `Figures over the samples the fit kept: of the ${report.samples_used} fitted, ${rejected} were set aside as spikes, crashes or transients (shaded on the plots).`
    : `Figures over the ${report.samples_used} samples fitted.`;
  const headingData = heading ? {
    testid: 'heading-metrics',
    before: String(rawScores.heading_rms_deg),
    after: String(fitScores.heading_rms_deg),
    validated: String(heading.after_validated_rms_deg === null ? '' : heading.after_validated_rms_deg),
    beforeAll: String(heading.before_rms_deg),
    afterAll: String(heading.after_rms_deg),
  } : { testid: 'heading-metrics' };
  const cell = (value, format) => h('td', { class: 'num-cell', dataset: { value: value === null || value === undefined ? '' : String(value) } }, format(value));
  const row = (label, pick, format) => h('tr', {}, h('th', { scope: 'row' }, label),
    cell(pick(rawScores), format), cell(pick(fitScores), format), cell(validated ? pick(validated) : null, format));
  container.append(
    h('p', { class: 'covers', dataset: { testid: 'summary-samples', samplesUsed: String(report.samples_used), samplesKept: String(report.samples_used - rejected) } }, covers, ' “Validated” predicts each stretch of the log from a fit to the rest, so it shows how the model does on data it has not seen.'),
    h('div', { class: 'table-wrap' }, h('table', { class: 'summary-table', dataset: headingData },
      h('caption', { class: 'visually-hidden' }, 'RMS errors of the raw field and of the new model, in-sample and validated'),
      h('thead', {}, h('tr', {}, h('th', { scope: 'col' }, 'RMS error'), h('th', { scope: 'col' }, 'raw'), h('th', { scope: 'col' }, 'new model, in-sample'), h('th', { scope: 'col' }, 'new model, validated'))),
      h('tbody', {},
        heading ? row('heading', (s) => s.heading_rms_deg, degRms) : null,
        row('vector', (s) => s.vector_rms_nt, ntRms),
        row('|B|', (s) => s.magnitude_rms_nt, ntRms)))),
    h('dl', { class: 'kv' },
      h('dt', {}, inputs.length > 1 ? 'files' : 'file'), h('dd', {}, inputs.length > 1 ? inputs.map((i) => i.file_name).join(', ') : report.input.file_name),
      h('dt', {}, 'model'), h('dd', { dataset: { testid: 'summary-model' } }, chosen ? `${candidateWords(chosen)} (${chosen.unknowns} unknowns)` : (model ? model.kind : 'full')),
      h('dt', {}, 'time lag τ'), h('dd', { dataset: { testid: 'summary-lag' } }, lag),
      h('dt', {}, 'set aside'), h('dd', {}, report.robust && !report.robust.enabled ? 'nothing: robust weights off' : `${rejected} samples in ${segments} segment${segments === 1 ? '' : 's'} (listed under “The model the data chose”)`),
      h('dt', {}, 'samples fitted / skipped'), h('dd', {}, `${report.samples_used} / ${report.samples_skipped}`),
      h('dt', {}, 'reference'), h('dd', {}, (report.reference && report.reference.description) || '–')));
}

/** λ_min and the condition number, in plain words. The warnings have a card of their own. */
export function renderDiagnostics(container, report) {
  clear(container);
  const ex = report.excitation;
  const verdicts = { good: 'enough', weak: 'weak', insufficient: 'too little' };
  container.append(
    h('p', {}, 'A magnetometer can only be calibrated along directions the vehicle turned through. Two numbers say how well this log’s motion does that.'),
    h('dl', { class: 'kv' },
      h('dt', {}, 'excitation λ_min'), h('dd', { dataset: { testid: 'excitation' } }, `${sig(ex.lambda_min, 2)}: ${verdicts[ex.verdict] || ex.verdict} (a warning below ${sig(ex.warn_below, 2)}, refused below ${sig(ex.reject_below, 2)})`),
      h('dt', {}, 'least turned direction (body axes)'), h('dd', {}, `[${ex.weakest_direction_body.map((v) => fixed(v, 2)).join(', ')}]`),
      h('dt', {}, 'condition number'), h('dd', { dataset: { testid: 'condition-number' } }, report.condition_number === null ? 'infinite' : sig(report.condition_number, 2))),
    h('p', { class: 'hint' }, 'λ_min (“lambda min”) measures how much the earth field’s direction, seen from the sensor, varied in its least varied direction: near zero when the vehicle only turned about one axis, which leaves some parameters undetermined (about ½(tilt·H/F)² for a tilt of that many radians). The condition number says how much the noise in the data is magnified in the parameters (after scaling each parameter to a common size): below about 100 is comfortable, thousands mean some parameters are barely determined.'));
}

/** The report's diagnostics in three kinds with advice, into the warnings card. */
export function renderReportDiagnostics(container, report) {
  clear(container);
  const groups = diagnosticGroups(reportDiagnostics(report));
  container.append(groups || h('p', { 'data-testid': 'no-warnings' }, 'No warnings.'));
}

function matrixTable(matrix, { digits = 5, label }) {
  return h('table', { 'aria-label': label }, h('tbody', {}, matrix.map((row) => h('tr', {}, row.map((value) => h('td', { class: 'num-cell', dataset: { value: String(value) } }, fixed(value, digits)))))));
}

export function renderDecomposition(container, report) {
  clear(container);
  const d = report.decomposition;
  if (!d) {
    container.append(h('p', {}, 'The polar split is not available for this fit (A_sm is not invertible into a rotation and a symmetric positive definite part).'));
    return;
  }
  const m = d.misalignment_deg;
  container.append(
    h('p', { class: 'assumption', dataset: { testid: 'assumption' } }, h('strong', {}, 'Assumption: '), /^assumes\b/.test(d.assumption) ? `this split ${d.assumption}` : d.assumption, '. Compensation never needs the split; it is shown to read the result in terms of the paper’s soft iron A_s and misalignment A_m.'),
    h('div', { class: 'params' },
      h('div', {}, h('h3', {}, 'Soft iron A_s'), matrixTable(d.a_s, { label: 'A_s' })),
      h('div', {}, h('h3', {}, 'Misalignment A_m'), matrixTable(d.a_m, { label: 'A_m' }))),
    h('p', {}, `Misalignment angles of eq. 2: α₀ = ${fixed(m.alpha0, 4)}°, β₀ = ${fixed(m.beta0, 4)}°, γ₀ = ${fixed(m.gamma0, 4)}°; total rotation ${fixed(d.misalignment_angle_deg, 4)}°.${d.proper_rotation ? '' : ' The orthogonal part is a reflection, not a rotation: an axis of the magnetometer is probably inverted.'}`));
}

export function renderTruth(container, truth, report) {
  clear(container);
  const rows = [];
  for (let row = 0; row < 3; row += 1) {
    rows.push(h('tr', {}, h('th', { scope: 'row' }, `row ${AXES[row]}`),
      truth.a_sm[row].map((value, column) => h('td', { class: 'num-cell' }, sig(value, 7), h('span', { class: 'param-se' }, `fit ${fixed(report.a_sm[row][column], 5)}`))),
      h('td', { class: 'num-cell' }, sig(truth.h_p[row], 7), h('span', { class: 'param-se' }, `fit ${fixed(report.h_p[row], 1)}`))));
  }
  container.append(
    h('p', { class: 'hint' }, `Simulated with trajectory ${truth.trajectory}, ${truth.samples} samples at ${sig(truth.rate_hz, 3)} Hz, ${sig(truth.mag_noise_nt, 3)} nT magnetometer noise and ${sig(truth.attitude_noise_deg, 3)}° attitude noise (seed ${truth.seed}). True values, with the fit under each:`),
    h('div', { class: 'table-wrap' }, h('table', { 'data-testid': 'truth-table' },
      h('thead', {}, h('tr', {}, h('th', {}, ''), h('th', {}, 'A_sm · x'), h('th', {}, 'A_sm · y'), h('th', {}, 'A_sm · z'), h('th', {}, 'H_p (nT)'))),
      h('tbody', {}, rows))),
    h('p', {}, `True misalignment (α₀, β₀, γ₀) = (${truth.misalignment_deg.map((v) => fixed(v, 3)).join(', ')})°.`));
  const terms = [];
  const model = report.model;
  if (truth.time_lag_s || (model && model.time_lag_s)) {
    terms.push(h('li', { dataset: { testid: 'truth-lag' } }, `Time lag: true ${sig(truth.time_lag_s * 1000, 4)} ms, fitted ${model ? sig(model.time_lag_s * 1000, 4) : '–'} ms.`));
  }
  if (truth.current_k_nt_per_a) {
    const term = model && (model.regressors || []).find((r) => r.name === 'battery_current_a');
    terms.push(h('li', { dataset: { testid: 'truth-current' } }, `Battery current K: true [${truth.current_k_nt_per_a.map((v) => sig(v, 4)).join(', ')}] nT/A, fitted ${term ? `[${term.coefficients_nt.map((v) => sig(v, 4)).join(', ')}] nT/A` : 'not in the chosen model'}.`));
  }
  if (terms.length) container.append(h('ul', {}, terms));
}

/**
 * The time plot of step 4 with the brush. `overview` is `{ time_s, raw }`: the raw body x, y, z
 * of the whole log, from the crate's preview or the series of an unwindowed fit; `bands` are the
 * excluded segments of the last fit.
 */
export function drawWindowPlot(container, overview, { onSelect, onReset, selection, bands = [] }) {
  destroyCharts(container);
  // The height and the throttle (or battery current), when the log has them, beside the field,
  // each on a scale of its own: where the vehicle took off, flew and landed.
  const lines = AXES.map((axis, i) => ({ label: `raw ${axis}`, values: overview.raw[i], color: [COLORS.before, COLORS.after, COLORS.extra][i] }));
  const extraAxes = [];
  if (overview.height_m) {
    lines.push({ label: 'height (m)', values: overview.height_m, color: COLORS.reference, width: 1.75, scale: 'm' });
    extraAxes.push({ scale: 'm', label: 'height (m)' });
  }
  if (overview.activity) {
    lines.push({ label: overview.activity.name, values: overview.activity.values, color: 'rgba(138, 92, 184, 0.55)', width: 1, scale: 'activity' });
    extraAxes.push({ scale: 'activity', label: overview.activity.name, show: !overview.height_m });
  }
  container.dataset.series = lines.map((line) => line.label).join('|');
  return lineChart(container, {
    x: overview.time_s,
    lines,
    yLabel: 'nT',
    // Large enough to find take-off, landing and the manoeuvres in.
    height: 300,
    liveLegend: false,
    bands,
    onSelect,
    onReset,
    selection,
    extraAxes,
  });
}

/** `[min, max]` widened by 5 % on each side (a flat range by one unit), or null without data. */
function padded(min, max) {
  if (!(min <= max)) return null;
  const pad = max > min ? 0.05 * (max - min) : 1;
  return [min - pad, max + pad];
}

/**
 * The y range of a time plot over the samples outside the excluded segments, so that a crash
 * (shaded) does not squash what the fit kept; null when nothing is excluded. `bands` are sorted.
 */
function keptRange(time, arrays, bands) {
  if (!bands.length) return null;
  let min = Infinity;
  let max = -Infinity;
  let b = 0;
  for (let k = 0; k < time.length; k += 1) {
    const t = time[k];
    while (b < bands.length && bands[b][1] < t) b += 1;
    if (b < bands.length && bands[b][0] <= t) continue;
    for (const values of arrays) {
      const v = values[k];
      if (v < min) min = v;
      if (v > max) max = v;
    }
  }
  return padded(min, max);
}

/**
 * The y range of a scatter that leaves out its most extreme points: the 2nd to the 98th
 * percentile of all its points, widened by half that width on each side, so that the excluded
 * samples (hundreds of times the residual of the others) do not flatten the rest.
 */
function centralRange(arrays) {
  const all = arrays.flat().filter(Number.isFinite).sort((a, b) => a - b);
  if (all.length < 20) return null;
  const lo = all[Math.floor(0.02 * (all.length - 1))];
  const hi = all[Math.ceil(0.98 * (all.length - 1))];
  const half = hi > lo ? 0.5 * (hi - lo) : 1;
  return [Math.max(all[0], lo - half), Math.min(all[all.length - 1], hi + half)];
}

/**
 * Draws the result plots one per task, so that no single task blocks the page for long. `bands`
 * are the excluded segments of this log (`[[start_s, end_s], …]`), shaded on the time plots.
 */
export async function drawPlots(container, series, { onFirst, bands = [] } = {}) {
  destroyCharts(container);
  const note = series.decimated ? `Drawn from ${series.time_s.length} points (min/max per column) of ${series.samples} samples; the fit used all of them.` : `${series.samples} samples.`;
  const shaded = bands.length ? ` Shaded: the ${bands.length} excluded segment${bands.length > 1 ? 's' : ''}; the y axis covers the samples kept.` : '';
  const timeBox = (title, caption, testid) => {
    const made = plotBox(title, caption + shaded, testid);
    made.box.dataset.bands = String(bands.length);
    return made;
  };
  const tasks = [];
  // Optional series of the calibration the vehicle flew with and of the loadable file as the
  // firmware applies it, when the crate gives them (issue 25's flown and loadable).
  const flown = series.flown_body_nt || null;
  const loadable = series.loadable_body_nt || null;
  AXES.forEach((axis, i) => {
    tasks.push(() => {
      const { box, plot } = timeBox(`Body ${axis}: the field against the reference`, `${note} Drag across the plot to zoom in on a span of time (every time plot follows), double-click to see all of it again.`, `plot-${axis}`);
      container.append(box);
      // The reference first and the compensated field last, so that the compensated line is
      // drawn over the reference it should match, not hidden under it.
      const lines = [
        { label: 'reference', values: series.reference_body_nt[i], color: COLORS.reference, width: 1 },
        { label: 'raw', values: series.raw_body_nt[i], color: COLORS.before },
        flown ? { label: 'as flown', values: flown[i], color: COLORS.baseline } : null,
        loadable ? { label: 'file to load', values: loadable[i], color: COLORS.extra } : null,
        // Solid: a dashed line through 2000 min/max points costs a software-rasterised canvas
        // about 100 ms to draw (measured in headless Chromium), a solid one about 20 ms.
        { label: 'new model', values: series.compensated_body_nt[i], color: COLORS.after, width: 1.75 },
      ].filter(Boolean);
      box.dataset.series = lines.map((line) => line.label).join('|');
      lineChart(plot, {
        x: series.time_s,
        lines,
        yLabel: 'nT',
        bands,
        zoomGroup: 'results',
        yRange: keptRange(series.time_s, lines.map((line) => line.values), bands),
      });
    });
  });
  // An error plot: raw, as flown and the file to load (when the series carry them), and the new
  // model last, over the others; every time plot zooms with the others.
  const errorPlot = (title, caption, testid, yLabel, [raw, flownErr, loadableErr, after]) => () => {
    const { box, plot } = timeBox(title, caption, testid);
    container.append(box);
    const lines = [
      { label: 'raw', values: raw, color: COLORS.before },
      flownErr ? { label: 'as flown', values: flownErr, color: COLORS.baseline } : null,
      loadableErr ? { label: 'file to load', values: loadableErr, color: COLORS.extra } : null,
      { label: 'new model', values: after, color: COLORS.after, width: 1.5 },
    ].filter(Boolean);
    box.dataset.series = lines.map((line) => line.label).join('|');
    lineChart(plot, { x: series.time_s, lines, yLabel, bands, zoomGroup: 'results', yRange: keptRange(series.time_s, lines.map((line) => line.values), bands) });
  };
  tasks.push(errorPlot('Magnitude error before and after', '|B| measured minus |B| of the reference, nT.', 'plot-magnitude', 'nT',
    [series.magnitude_error_before_nt, series.magnitude_error_flown_nt, series.magnitude_error_loadable_nt, series.magnitude_error_after_nt]));
  if (series.heading_error_before_deg) {
    tasks.push(errorPlot('Heading error', 'What a compass heading is off by, degrees: the direction of the horizontal field against the reference’s declination.', 'plot-heading', '°',
      [series.heading_error_before_deg, series.heading_error_flown_deg, series.heading_error_loadable_deg, series.heading_error_after_deg]));
  }
  for (const regressor of series.regressors || []) {
    tasks.push(() => {
      const unit = regressor.unit === '1' ? '' : ` (${regressor.unit})`;
      const yRange = centralRange([regressor.before_nt, regressor.after_nt]);
      const { box, plot } = plotBox(`Residual against ${regressor.name}`, `The residual along the direction in which ${regressor.name} acts, nT, for an even subsample: before leaves its term K·${regressor.name} out of the compensation, after is the whole model. A slope before that is gone after is interference the model removes.${yRange ? ' The y axis leaves out the most extreme points (excluded samples).' : ''}`, `regressor-plot-${regressor.name}`);
      container.append(box);
      scatterChart(plot, {
        yRange: yRange || undefined,
        xLabel: `${regressor.name}${unit}`, yLabel: 'residual (nT)',
        sets: [
          { label: 'before (without its term)', x: regressor.value, y: regressor.before_nt, color: COLORS.before },
          { label: 'after', x: regressor.value, y: regressor.after_nt, color: COLORS.after },
        ],
      });
    });
  }
  tasks.push(() => {
    const hist = series.histogram;
    const { box, plot } = plotBox('Residuals after compensation', 'Compensated minus reference, per body axis and of the magnitude, over all samples.', 'plot-histogram');
    container.append(box);
    const close = (counts) => [...counts, counts.length ? counts[counts.length - 1] : 0];
    histogramChart(plot, {
      x: hist.edges_nt,
      xLabel: 'error (nT)',
      groups: [
        { label: 'x', values: close(hist.x), color: COLORS.before },
        { label: 'y', values: close(hist.y), color: COLORS.after },
        { label: 'z', values: close(hist.z), color: COLORS.extra },
        { label: '|B|', values: close(hist.magnitude), color: COLORS.reference },
      ],
    });
  });
  tasks.push(() => {
    const c = series.coverage;
    const { box, plot } = plotBox('Attitude coverage', 'Pitch and roll against heading for an even subsample. Points spread over both axes make every parameter observable; a flat band (heading only) does not.', 'plot-coverage');
    container.append(box);
    scatterChart(plot, {
      xLabel: 'yaw (°)', yLabel: 'pitch, roll (°)', xRange: [-180, 180],
      sets: [
        { label: 'pitch', x: c.yaw_deg, y: c.pitch_deg, color: COLORS.after },
        { label: 'roll', x: c.yaw_deg, y: c.roll_deg, color: COLORS.before },
      ],
    });
  });
  tasks.push(() => {
    const c = series.coverage;
    const { box, plot } = plotBox('Reference direction in the body frame', 'Where the earth field pointed in the sensor’s axes (unit vector, x against y). The more of the sphere is covered, the better conditioned the fit.', 'plot-direction');
    container.append(box);
    scatterChart(plot, {
      xLabel: 'x', yLabel: 'y', xRange: [-1, 1], yRange: [-1, 1],
      sets: [{ label: 'direction', x: c.direction_body[0], y: c.direction_body[1], color: COLORS.extra }],
    });
  });
  for (let i = 0; i < tasks.length; i += 1) {
    timed(`plot ${i + 1}`, tasks[i]);
    if (i === 0 && onFirst) onFirst();
    // Let the browser draw each chart before the next is made.
    await afterPaint();
  }
}

