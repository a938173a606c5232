// The results: parameters with standard errors, diagnostics, the before/after and baseline
// comparison, the decomposition, the simulation's truth and the plots. Everything shown is a
// field of the crate's report or series; this module only lays it out.

import { h, clear, sig, fixed } from './ui.js';
import { COLORS, lineChart, histogramChart, scatterChart, plotBox, destroyCharts } from './plots.js';

const AXES = ['x', 'y', 'z'];

/** A table cell holding a number, with the full-precision value in `data-value` for scripts. */
function valueCell(value, se, { digits = 7, unit = '' } = {}) {
  return h('td', { class: 'num-cell', dataset: { value: String(value) } },
    h('span', { class: 'param-value' }, `${sig(value, digits)}${unit}`),
    se === undefined || se === null ? null : h('span', { class: 'param-se', dataset: { se: String(se) } }, `± ${sig(se, 2)}${unit}`));
}

export function renderParams(container, report) {
  clear(container);
  const se = report.std_errors;
  const matrix = h('table', { 'data-testid': 'params-table', id: 'params-table' },
    h('caption', { class: 'visually-hidden' }, 'A_sm and H_p with one standard error each'),
    h('thead', {}, h('tr', {}, h('th', { scope: 'col' }, ''), h('th', { scope: 'col' }, 'A_sm · x'), h('th', { scope: 'col' }, 'A_sm · y'), h('th', { scope: 'col' }, 'A_sm · z'), h('th', { scope: 'col' }, 'H_p (nT)'))),
    h('tbody', {}, AXES.map((axis, row) => h('tr', { dataset: { row: String(row) } },
      h('th', { scope: 'row' }, `row ${axis}`),
      report.a_sm[row].map((value, column) => {
        const cell = valueCell(value, se ? se.a_sm[row][column] : null);
        cell.dataset.param = `a_sm[${row}][${column}]`;
        return cell;
      }),
      (() => {
        const cell = valueCell(report.h_p[row], se ? se.h_p[row] : null, { digits: 7 });
        cell.dataset.param = `h_p[${row}]`;
        return cell;
      })()))));
  container.append(h('div', { class: 'table-wrap' }, matrix));
  if (!se) container.append(h('p', { class: 'hint' }, 'No standard errors: the fit has no degrees of freedom left to estimate the noise (too few samples).'));
}

function metricRow(label, metrics, extra = {}) {
  if (!metrics) return h('tr', {}, h('td', { class: 'label' }, label), h('td', { colspan: '5' }, extra.missing || 'not available'));
  return h('tr', { dataset: extra.testid ? { testid: extra.testid } : undefined },
    h('td', { class: 'label' }, label),
    h('td', { class: 'num-cell' }, fixed(metrics.vector_rms, 2)),
    h('td', { class: 'num-cell' }, fixed(metrics.x.rms, 2)),
    h('td', { class: 'num-cell' }, fixed(metrics.y.rms, 2)),
    h('td', { class: 'num-cell' }, fixed(metrics.z.rms, 2)),
    h('td', { class: 'num-cell' }, fixed(metrics.magnitude.rms, 2)));
}

export function renderCompare(container, report) {
  clear(container);
  const baseline = report.baseline || {};
  container.append(
    h('p', { class: 'hint' }, `RMS error against the reference over the ${report.metrics.after.samples} fitted samples, nT. “vector” is the RMS length of the error vector. The ellipsoid baseline is what a scalar (magnitude-only) calibration such as MATLAB’s magcal, Magneto or MotionCal gets: the magnitude comes out right, the vector keeps a rotation it cannot see.`),
    h('div', { class: 'table-wrap' }, h('table', { 'data-testid': 'metrics-table' },
      h('thead', {}, h('tr', {}, h('th', { scope: 'col' }, ''), h('th', { scope: 'col' }, 'vector'), h('th', { scope: 'col' }, 'x'), h('th', { scope: 'col' }, 'y'), h('th', { scope: 'col' }, 'z'), h('th', { scope: 'col' }, '|B|'))),
      h('tbody', {},
        metricRow('raw magnetometer', report.metrics.before),
        metricRow('vector compensation (this fit)', report.metrics.after),
        metricRow('ellipsoid baseline', baseline.metrics, { missing: baseline.error ? `not fitted: ${baseline.error}` : 'not fitted' }),
        baseline.rotated_metrics ? metricRow('ellipsoid + best rotation', baseline.rotated_metrics) : null))));
  if (baseline.rotation_angle_deg !== null && baseline.rotation_angle_deg !== undefined) {
    container.append(h('p', { class: 'hint' }, `The ellipsoid leaves a rotation of ${fixed(baseline.rotation_angle_deg, 3)}° between the sensor and the attitude axes; only an attitude reference can remove it.`));
  }
}

export function renderSummary(container, report) {
  clear(container);
  const before = report.metrics.before;
  const after = report.metrics.after;
  const weak = report.excitation.verdict !== 'good';
  const level = weak || report.warnings.length ? 'warning' : 'ok';
  container.append(
    h('p', { class: 'verdict', dataset: { level } },
      `Vector error ${fixed(before.vector_rms, 1)} nT → ${fixed(after.vector_rms, 2)} nT RMS; magnitude error ${fixed(before.magnitude.rms, 1)} nT → ${fixed(after.magnitude.rms, 2)} nT RMS, over ${report.samples_used} samples.`,
      report.warnings.length ? ` ${report.warnings.length} warning${report.warnings.length > 1 ? 's' : ''} below.` : ''),
    h('dl', { class: 'kv' },
      h('dt', {}, 'file'), h('dd', {}, report.input.file_name),
      h('dt', {}, 'samples used / skipped'), h('dd', {}, `${report.samples_used} / ${report.samples_skipped}`),
      h('dt', {}, 'reference'), h('dd', {}, (report.reference && report.reference.description) || '–'),
      h('dt', {}, 'residual RMS x, y, z, |B|'), h('dd', {}, `${fixed(report.residual_rms_nt.x, 2)}, ${fixed(report.residual_rms_nt.y, 2)}, ${fixed(report.residual_rms_nt.z, 2)}, ${fixed(report.residual_rms_nt.magnitude, 2)} nT`)));
}

/** Advice for each kind of warning the crate gives, matched on words of its text. */
const ADVICE = [
  [/excitation|tilt|single axis|yaw only|yaw-only/i, 'Include a part of the log with more pitch and roll (turns, banked figure eights, a tilt table), or record a calibration run with rotation about more than one axis.'],
  [/inclination|orientation|mounting|axis order/i, 'Check the magnetometer orientation and the attitude convention in step 2; a wrong one shows as a large misalignment.'],
  [/skipp|non-finite|not finite/i, 'Samples with missing values were left out; check the file near the named rows if many were.'],
  [/extrapolat|2030/i, 'IGRF-14 is defined to 2030; later dates are extrapolated. Prefer a measured total field when you have one.'],
  [/reference|total field/i, 'Check the reference field in step 3.'],
];

function adviceFor(text) {
  for (const [pattern, advice] of ADVICE) if (pattern.test(text)) return advice;
  return null;
}

export function renderDiagnostics(container, report) {
  clear(container);
  const ex = report.excitation;
  container.append(h('dl', { class: 'kv' },
    h('dt', {}, 'excitation λ_min'), h('dd', { dataset: { testid: 'excitation' } }, `${sig(ex.lambda_min, 3)} (${ex.verdict}; warn below ${sig(ex.warn_below, 2)}, refused below ${sig(ex.reject_below, 2)})`),
    h('dt', {}, 'weakest direction (body)'), h('dd', {}, `[${ex.weakest_direction_body.map((v) => fixed(v, 3)).join(', ')}]`),
    h('dt', {}, 'condition number (scaled)'), h('dd', { dataset: { testid: 'condition-number' } }, report.condition_number === null ? 'infinite' : sig(report.condition_number, 3)),
  ));
  container.append(h('p', { class: 'hint' }, 'λ_min is the smallest eigenvalue of the covariance of the reference direction seen in the body frame: near zero when the vehicle only turns about one axis, which leaves some parameters unobservable (about ½(tilt·H/F)² for a tilt amplitude in radians). The condition number grows as the tilt gets smaller.'));
  if (report.warnings.length === 0) {
    container.append(h('p', { class: 'verdict', dataset: { level: 'ok' } }, 'No warnings.'));
    return;
  }
  container.append(h('h3', {}, 'Warnings and what to do'));
  container.append(h('ul', { class: 'warnings-list', 'data-testid': 'report-warnings' }, report.warnings.map((text) => {
    const advice = adviceFor(text);
    return h('li', {}, h('span', {}, text), advice ? h('span', { class: 'advice' }, ` What to do: ${advice}`) : null);
  })));
}

function matrixTable(matrix, { digits = 6, label }) {
  return h('table', { 'aria-label': label }, h('tbody', {}, matrix.map((row) => h('tr', {}, row.map((value) => h('td', { class: 'num-cell', dataset: { value: String(value) } }, sig(value, digits)))))));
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
      truth.a_sm[row].map((value, column) => h('td', { class: 'num-cell' }, sig(value, 7), h('span', { class: 'param-se' }, `fit ${sig(report.a_sm[row][column], 7)}`))),
      h('td', { class: 'num-cell' }, sig(truth.h_p[row], 7), h('span', { class: 'param-se' }, `fit ${sig(report.h_p[row], 7)}`))));
  }
  container.append(
    h('p', { class: 'hint' }, `Simulated with trajectory ${truth.trajectory}, ${truth.samples} samples at ${sig(truth.rate_hz, 3)} Hz, ${sig(truth.mag_noise_nt, 3)} nT magnetometer noise and ${sig(truth.attitude_noise_deg, 3)}° attitude noise (seed ${truth.seed}). True values, with the fit under each:`),
    h('div', { class: 'table-wrap' }, h('table', { 'data-testid': 'truth-table' },
      h('thead', {}, h('tr', {}, h('th', {}, ''), h('th', {}, 'A_sm · x'), h('th', {}, 'A_sm · y'), h('th', {}, 'A_sm · z'), h('th', {}, 'H_p (nT)'))),
      h('tbody', {}, rows))),
    h('p', {}, `True misalignment (α₀, β₀, γ₀) = (${truth.misalignment_deg.map((v) => fixed(v, 3)).join(', ')})°.`));
}

/**
 * The time plot of step 4 with the brush. `overview` is `{ time_s, raw }`: the raw body x, y, z
 * of the whole log, from the crate's preview or the series of an unwindowed fit.
 */
export function drawWindowPlot(container, overview, { onSelect, onReset, selection }) {
  destroyCharts(container);
  return lineChart(container, {
    x: overview.time_s,
    lines: AXES.map((axis, i) => ({ label: `raw ${axis}`, values: overview.raw[i], color: [COLORS.before, COLORS.after, COLORS.extra][i] })),
    yLabel: 'nT',
    height: 180,
    liveLegend: false,
    onSelect,
    onReset,
    selection,
  });
}

/** Draws the result plots one per task, so that no single task blocks the page for long. */
export async function drawPlots(container, series, { onFirst } = {}) {
  destroyCharts(container);
  const note = series.decimated ? `Drawn from ${series.time_s.length} points (min/max per column) of ${series.samples} samples; the fit used all of them.` : `${series.samples} samples.`;
  const tasks = [];
  AXES.forEach((axis, i) => {
    tasks.push(() => {
      const { box, plot } = plotBox(`Body ${axis}: raw and compensated against the reference`, note, `plot-${axis}`);
      container.append(box);
      lineChart(plot, {
        x: series.time_s,
        lines: [
          { label: 'raw', values: series.raw_body_nt[i], color: COLORS.before },
          { label: 'compensated', values: series.compensated_body_nt[i], color: COLORS.after },
          { label: 'reference', values: series.reference_body_nt[i], color: COLORS.reference, dash: [5, 4] },
        ],
        yLabel: 'nT',
      });
    });
  });
  tasks.push(() => {
    const { box, plot } = plotBox('Magnitude error before and after', '|B| measured minus |B| of the reference, nT.', 'plot-magnitude');
    container.append(box);
    lineChart(plot, {
      x: series.time_s,
      lines: [
        { label: 'before', values: series.magnitude_error_before_nt, color: COLORS.before },
        { label: 'after', values: series.magnitude_error_after_nt, color: COLORS.after },
      ],
      yLabel: 'nT',
    });
  });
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
    tasks[i]();
    if (i === 0 && onFirst) onFirst();
    // Yield to the browser between charts.
    await new Promise((resolve) => setTimeout(resolve, 0));
  }
}

