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
