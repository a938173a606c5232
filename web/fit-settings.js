// The model controls of step 4: the form of A_sm, the interference regressors, the time lag, the
// reference rotation and the robust weights. They become the `fit` part of a fit request (the
// crate's `FitSettings`, the same choices as `magcomp fit --model/--regressor/--time-lag/
// --reference-yaw/--no-robust`); the crate checks every value again.

import { h, $, clear } from './ui.js';

/** A time lag as typed: `auto`, `off` (or `0`), or seconds. Returns the request's text or null. */
export function parseLag(text) {
  const value = String(text || '').trim().toLowerCase();
  if (value === '' || value === 'auto') return 'auto';
  if (value === 'off' || value === 'none') return '0';
  const seconds = Number(value.replace(',', '.'));
  if (!Number.isFinite(seconds) || Math.abs(seconds) > 10) return null;
  return String(seconds);
}

export class FitSettingsStep {
  /** `onChange()` is called whenever a control changes (the shown fit is then out of date). */
  constructor(onChange) {
    this.onChange = onChange;
    this.model = $('#model-select');
    this.lag = $('#time-lag-input');
    this.yaw = $('#reference-yaw-select');
    this.yawAngle = $('#reference-yaw-input');
    this.yawLabel = $('#reference-yaw-label');
    this.regressorMode = $('#regressor-select');
    this.boxes = $('#regressor-boxes');
    this.robust = $('#robust-toggle');
    this.available = [];
    for (const control of [this.model, this.yaw, this.yawAngle, this.regressorMode, this.robust]) {
      control.addEventListener('change', () => this.changed());
    }
    this.lag.addEventListener('input', () => this.checkLag());
    this.lag.addEventListener('change', () => this.changed());
    this.setRegressors([]);
    this.changed({ quiet: true });
  }

  changed({ quiet = false } = {}) {
    this.yawLabel.hidden = this.yaw.value !== 'fixed';
    const chosen = this.regressorMode.value === 'chosen';
    for (const box of this.boxes.querySelectorAll('input[type=checkbox]')) box.disabled = !chosen;
    this.checkLag();
    if (!quiet) this.onChange();
  }

  checkLag() {
    const ok = parseLag(this.lag.value) !== null;
    this.lag.setAttribute('aria-invalid', ok ? 'false' : 'true');
    this.lag.classList.toggle('invalid', !ok);
    return ok;
  }

  /**
   * Offers the regressors a log carries (`names`) as checkboxes `regressor-<name>`; names ticked
   * before stay ticked, new names start ticked.
   */
  setRegressors(names) {
    const ticked = new Map([...this.boxes.querySelectorAll('input[type=checkbox]')].map((b) => [b.value, b.checked]));
    this.available = [...names];
    clear(this.boxes);
    if (!names.length) {
      this.boxes.append(h('p', { class: 'hint' }, 'This log carries no regressor. Battery current and throttle are read from autopilot logs, or from columns mapped to them in step 2.'));
    }
    for (const name of names) {
      const id = `regressor-${name}`;
      this.boxes.append(h('label', { class: 'check', for: id },
        h('input', { type: 'checkbox', id, value: name, 'data-testid': id, checked: ticked.has(name) ? ticked.get(name) : true, onchange: () => this.changed() }),
        ` ${name}`));
    }
    this.changed({ quiet: true });
  }

  /** The problem with the current values, in words, or null. */
  problem() {
    if (!this.checkLag()) return `The time lag “${this.lag.value}” is not auto, 0 (off) or a number of seconds within ±10 s; correct it in step 4.`;
    if (this.yaw.value === 'fixed' && !Number.isFinite(Number(this.yawAngle.value))) return 'The reference rotation is not a number of degrees; correct it in step 4.';
    return null;
  }

  /** The `fit` part of a request. */
  settings() {
    let regressors = ['auto'];
    if (this.regressorMode.value === 'none') regressors = ['none'];
    if (this.regressorMode.value === 'chosen') {
      const ticked = [...this.boxes.querySelectorAll('input[type=checkbox]')].filter((b) => b.checked).map((b) => b.value);
      regressors = ticked.length ? ticked : ['none'];
    }
    let referenceYaw = this.yaw.value;
    if (referenceYaw === 'fixed') referenceYaw = String(Number(this.yawAngle.value) || 0);
    return {
      model: this.model.value,
      regressors,
      time_lag: parseLag(this.lag.value) || 'auto',
      reference_yaw: referenceYaw,
      robust: this.robust.checked,
    };
  }
}

/**
 * The survey controls of step 4 (issue 26), shown when the file has scalar magnetometer columns
 * (the crate's `survey_columns`): which scalars to compensate by Tolles–Lawson, the fluxgate of
 * the direction cosines, the term set, λ, the band, the trim, the calibration lines or windows
 * and the cosine source, the choices of `magcomp fit --scalar … --tl-* --lines`. Left as they
 * start, they are the CLI's defaults (the crate's, passed with the candidates). They become the
 * `survey` part of a fit request, with only what differs from those defaults; the crate checks
 * every value again and refuses a wrong one in words.
 */
export class SurveySettings {
  constructor(onChange) {
    this.onChange = onChange;
    this.box = $('#survey-controls');
    this.scalars = $('#survey-scalars');
    this.fluxgate = $('#survey-fluxgate');
    this.terms = $('#survey-terms');
    this.lambda = $('#survey-lambda');
    this.band = $('#survey-band');
    this.trim = $('#survey-trim');
    this.lines = $('#survey-lines');
    this.windows = $('#survey-windows');
    this.cosines = $('#survey-cosines');
    this.currentsBox = $('#survey-currents-box');
    this.currents = $('#survey-currents');
    this.candidates = null;
    for (const control of [this.fluxgate, this.terms, this.lambda, this.band, this.trim, this.windows, this.cosines]) {
      control.addEventListener('change', () => this.onChange());
    }
    this.offer(null);
  }

  /** Offers a file's candidates (`survey_columns`), or hides the controls (null, or no scalar). */
  offer(candidates) {
    const survey = Boolean(candidates && candidates.scalars && candidates.scalars.length);
    this.candidates = survey ? candidates : null;
    this.box.hidden = !survey;
    clear(this.scalars);
    clear(this.lines);
    clear(this.fluxgate);
    clear(this.currents);
    this.currentsBox.hidden = true;
    if (!survey) return;
    // The file's current and voltage columns (the crate's `currents`), none ticked by default.
    const currents = candidates.currents || [];
    this.currentsBox.hidden = !currents.length;
    for (const name of currents) {
      const id = `survey-current-${name}`;
      this.currents.append(h('label', { class: 'check', for: id },
        h('input', { type: 'checkbox', id, value: name, 'data-testid': id, onchange: () => this.onChange() }), ` ${name}`));
    }
    for (const s of candidates.scalars) {
      const id = `survey-scalar-${s.column}`;
      this.scalars.append(h('label', { class: 'check', for: id },
        h('input', { type: 'checkbox', id, value: s.column, 'data-testid': id, checked: s.proposed, onchange: () => this.onChange() }),
        ` ${s.column}${s.compensated ? ' (compensated)' : ''}`));
    }
    for (const stem of candidates.fluxgates) this.fluxgate.append(h('option', { value: stem }, stem));
    if (candidates.proposed_fluxgate) this.fluxgate.value = candidates.proposed_fluxgate;
    if (!candidates.lines.length) this.lines.append(h('p', { class: 'hint' }, 'The file has no line numbers: the whole file, or the windows below, are the calibration data.'));
    for (const line of candidates.lines) {
      const id = `survey-line-${line}`;
      this.lines.append(h('label', { class: 'check', for: id },
        h('input', { type: 'checkbox', id, value: String(line), 'data-testid': id, onchange: () => this.onChange() }), ` ${line}`));
    }
    const d = candidates.defaults;
    this.defaults = { terms: d.terms, lambda: d.lambda, band: `${d.band_hz[0]},${d.band_hz[1]}`, trim: String(d.trim), cosines: d.cosines };
    this.terms.value = d.terms;
    this.lambda.value = d.lambda;
    this.band.value = this.defaults.band;
    this.trim.value = this.defaults.trim;
    this.windows.value = '';
    this.cosines.value = d.cosines;
  }

  /** The calibration windows typed (`T0,T1; T0,T1`), or null when one is not two numbers. */
  windowList() {
    const text = this.windows.value.trim();
    if (!text) return [];
    const windows = text.split(';').map((w) => w.split(',').map((v) => Number(v.trim())));
    return windows.every((w) => w.length === 2 && w.every(Number.isFinite)) ? windows : null;
  }

  /** The problem with the current values, in words, or null. */
  problem() {
    if (!this.candidates || !this.ticked().length) return null;
    if (!/^\d*$/.test(this.trim.value.trim())) return `The trim “${this.trim.value}” is not a whole number of samples; correct it in step 4.`;
    if (this.windowList() === null) return `The calibration windows “${this.windows.value}” are not T0,T1 pairs in seconds separated by “;”; correct them in step 4.`;
    return null;
  }

  ticked() {
    return [...this.scalars.querySelectorAll('input[type=checkbox]')].filter((b) => b.checked).map((b) => b.value);
  }

  /** The `survey` part of a fit request, or null when no scalar magnetometer is ticked. */
  request() {
    const scalars = this.ticked();
    if (!this.candidates || !scalars.length) return null;
    const survey = { scalars };
    const d = this.defaults;
    if (this.fluxgate.value && this.fluxgate.value !== this.candidates.proposed_fluxgate) survey.vectors = [this.fluxgate.value];
    // Each ticked current adds its term to the set chosen: `18,current:cur_strb`.
    const currents = [...this.currents.querySelectorAll('input[type=checkbox]')].filter((b) => b.checked).map((b) => `current:${b.value}`);
    const terms = [this.terms.value, ...currents].join(',');
    if (terms !== d.terms) survey.terms = terms;
    const lambda = this.lambda.value.trim();
    if (lambda && lambda !== d.lambda) survey.lambda = lambda;
    const band = this.band.value.replace(/\s+/g, '');
    if (band && band !== d.band) survey.band_hz = band;
    const trim = this.trim.value.trim();
    if (trim && trim !== d.trim) survey.trim = Number(trim);
    const lines = [...this.lines.querySelectorAll('input[type=checkbox]')].filter((b) => b.checked).map((b) => Number(b.value));
    if (lines.length) survey.lines = lines;
    const windows = this.windowList();
    if (windows && windows.length) survey.windows_s = windows;
    if (this.cosines.value !== d.cosines) survey.cosines = this.cosines.value;
    return survey;
  }
}
