// Step 2: what the columns (or streams) of the file mean.
//
// The form is built once per file from the crate's inspection and shows the crate's guess for
// every role, with its confidence and reason. Whatever the user changes becomes an override in
// the `ReadOptions` sent to the crate; everything else stays a guess, so that changing the
// attitude convention lets the crate re-guess the attitude columns. After each change the page
// inspects the file again and calls `update()` with the new guess.
//
// The last overrides used for a header line are remembered in localStorage, so a second log from
// the same logger opens, and is fitted, with the same mapping. The key is the file's first line
// as it is, so the memory can be looked up before the crate has read the file.

import { h, clear } from './ui.js';

const STORAGE_PREFIX = 'magcomp.mapping.v2:';

const UNIT_CHOICES = {
  mag_unit: [['', 'guess'], ['nt', 'nT'], ['ut', 'µT'], ['mg', 'mG (milligauss)'], ['g', 'G (gauss)'], ['t', 'T (tesla)']],
  angle_unit: [['', 'guess'], ['deg', 'degrees'], ['rad', 'radians']],
  time_unit: [['', 'guess'], ['s', 'seconds'], ['ms', 'milliseconds'], ['us', 'microseconds'], ['ns', 'nanoseconds'], ['unix_s', 'Unix seconds (UTC)']],
};

const CONVENTIONS = [
  ['', 'guess from the columns'],
  ['aerospace', 'roll, pitch, yaw (NED earth, FRD body, yaw clockwise from north)'],
  ['paper', 'α, β, γ of the paper’s eq. 1 (ENU earth frame)'],
  ['quaternion', 'quaternion rotating body FRD into NED'],
];

/** Role groups in the order the form shows them. */
const GROUPS = [
  { legend: 'Time', roles: [['time', 'time'], ['time_utc', 'UTC date-time']] },
  { legend: 'Magnetometer', roles: [['mag_x', 'x'], ['mag_y', 'y'], ['mag_z', 'z']], units: ['mag_unit'] },
  { legend: 'Attitude', attitude: true },
  { legend: 'Position (for IGRF along the track)', roles: [['lat', 'latitude'], ['lon', 'longitude'], ['height', 'height']] },
  { legend: 'Reference field columns (optional)', roles: [['ref_n', 'north'], ['ref_e', 'east'], ['ref_d', 'down'], ['ref_u', 'up']] },
];

const ATTITUDE_ROLES = {
  aerospace: [['roll', 'roll'], ['pitch', 'pitch'], ['yaw', 'yaw']],
  paper: [['alpha', 'α'], ['beta', 'β'], ['gamma', 'γ']],
  quaternion: [['qw', 'w'], ['qx', 'x'], ['qy', 'y'], ['qz', 'z']],
};

/**
 * The memory key of a file: its first line, when the start of the file is text (a header line
 * of a delimited log); null for binary logs.
 */
export async function headerKey(blob) {
  const start = await blob.slice(0, 65536).text();
  const line = start.replace(/^\uFEFF/, '').split('\n', 1)[0].replace(/\r$/, '');
  if (!line.trim() || /[\u0000-\u0008\uFFFD]/.test(line)) return null;
  return STORAGE_PREFIX + line;
}

/** The overrides remembered for this key, or null. */
export function recallMapping(key) {
  if (!key) return null;
  try {
    const text = localStorage.getItem(key);
    return text ? JSON.parse(text) : null;
  } catch {
    return null;
  }
}

export function rememberMapping(key, overrides) {
  if (!key) return;
  try {
    const empty = Object.keys(overrides.columns || {}).length === 0 && Object.keys(overrides).every((k) => k === 'columns');
    if (empty) localStorage.removeItem(key);
    else localStorage.setItem(key, JSON.stringify(overrides));
  } catch {
    // Storage may be disabled (private windows, file:// in some browsers); the page works without it.
  }
}

function select(id, label, choices, onChange, describedBy) {
  const element = h('select', { id, 'aria-describedby': describedBy }, choices.map(([value, text]) => h('option', { value }, text)));
  element.addEventListener('change', () => onChange(element.value));
  return { label: h('label', { for: id }, label, element), element };
}

export class MappingStep {
  /**
   * `form` is the step's form element; `onChange(overrides)` is called after every user change.
   */
  constructor(form, onChange) {
    this.form = form;
    this.onChange = onChange;
    this.overrides = { columns: {} };
    this.selects = new Map();
    this.notes = new Map();
    this.names = [];
    this.kind = null;
  }

  /** The `ReadOptions` the user has set (only the overrides; the crate guesses the rest). */
  readOptions() {
    return structuredClone(this.overrides);
  }

  /** Starts a new file with these overrides (from `recallMapping`) before the form exists. */
  reset(overrides = null) {
    this.overrides = overrides ? structuredClone(overrides) : { columns: {} };
    if (!this.overrides.columns) this.overrides.columns = {};
  }

  /** Builds the form for a newly opened file, keeping the overrides set by `reset`. */
  build(inspection) {
    this.selects.clear();
    this.notes.clear();
    clear(this.form);
    const layout = inspection.layout;
    this.kind = layout ? 'delimited' : 'binary';
    if (layout) this.buildDelimited(layout);
    else this.buildBinary(inspection);
    this.buildAdvanced(inspection);
    this.update(inspection);
  }

  change(mutate) {
    mutate(this.overrides);
    this.onChange(this.readOptions());
  }

  setColumn(role, value) {
    this.change((o) => {
      o.columns[role] = value;
    });
  }

  setOption(name, value) {
    this.change((o) => {
      if (value === '' || value === null || value === undefined) delete o[name];
      else o[name] = value;
    });
  }

  columnSelect(role, text, columns) {
    const id = `map-${role}`;
    const choices = [['none', '(not used)'], ...columns.map((column) => [`#${column.index + 1}`, column.name])];
    const { label, element } = select(id, text, choices, (value) => this.setColumn(role, value), `${id}-note`);
    element.dataset.role = role;
    const note = h('span', { class: 'guess-note', id: `${id}-note` });
    label.append(note);
    this.selects.set(role, element);
    this.notes.set(role, note);
    return label;
  }

  buildDelimited(layout) {
    this.names = layout.dialect.names.slice();
    const columns = layout.columns;
    for (const group of GROUPS) {
      const fieldset = h('fieldset', {}, h('legend', {}, group.legend));
      const grid = h('div', { class: 'field-grid' });
      if (group.attitude) {
        const convention = select('map-convention', 'convention', CONVENTIONS, (value) => {
          this.change((o) => {
            if (value) o.convention = value;
            else delete o.convention;
            // The attitude columns of the old convention no longer apply.
            for (const roles of Object.values(ATTITUDE_ROLES)) for (const [role] of roles) delete o.columns[role];
          });
        });
        this.selects.set('convention', convention.element);
        fieldset.append(h('div', { class: 'field-grid wide' }, convention.label));
        this.attitudeGrid = grid;
        this.attitudeColumns = columns;
        const angle = select('map-angle_unit', 'angle unit', UNIT_CHOICES.angle_unit, (value) => this.setOption('angle_unit', value));
        const order = select('map-quat_order', 'quaternion order', [['', 'guess'], ['wxyz', 'w, x, y, z'], ['xyzw', 'x, y, z, w']], (value) => this.setOption('quat_order', value));
        this.selects.set('angle_unit', angle.element);
        this.selects.set('quat_order', order.element);
        this.attitudeExtras = { angle: angle.label, order: order.label };
      } else {
        for (const [role, text] of group.roles) grid.append(this.columnSelect(role, text, columns));
        for (const unit of group.units || []) {
          const { label, element } = select(`map-${unit}`, 'unit', UNIT_CHOICES[unit], (value) => this.setOption(unit, value));
          this.selects.set(unit, element);
          grid.append(label);
        }
        if (group.legend === 'Time') {
          const { label, element } = select('map-time_unit', 'time unit', UNIT_CHOICES.time_unit, (value) => this.setOption('time_unit', value));
          this.selects.set('time_unit', element);
          grid.append(label);
        }
      }
      fieldset.append(grid);
      this.form.append(fieldset);
    }
  }

  /** Shows the column selects of the attitude convention in effect. */
  showAttitude(convention) {
    const key = convention || 'aerospace';
    if (this.attitudeShown === key) return;
    this.attitudeShown = key;
    for (const roles of Object.values(ATTITUDE_ROLES)) for (const [role] of roles) { this.selects.delete(role); this.notes.delete(role); }
    clear(this.attitudeGrid);
    for (const [role, text] of ATTITUDE_ROLES[key]) this.attitudeGrid.append(this.columnSelect(role, text, this.attitudeColumns));
    this.attitudeGrid.append(key === 'quaternion' ? this.attitudeExtras.order : this.attitudeExtras.angle);
  }

  buildBinary(inspection) {
    this.names = [inspection.format, ...inspection.streams.map((stream) => stream.name)];
    const sources = (list, option, text) => {
      const choices = [['', 'as guessed'], ...list.map((source) => [source.id, `${source.id}: ${source.description} (${source.samples} samples${source.rate_hz ? `, ${source.rate_hz.toFixed(0)} Hz` : ''})`])];
      const { label, element } = select(`map-${option}`, text, choices, (value) => this.setOption(option, value));
      this.selects.set(option, element);
      return label;
    };
    const fieldset = h('fieldset', {}, h('legend', {}, 'Streams'),
      h('div', { class: 'field-grid wide' },
        sources(inspection.magnetometers || [], 'mag_instance', 'magnetometer'),
        sources(inspection.attitude_sources || [], 'attitude_source', 'attitude')));
    const keep = h('input', { type: 'checkbox', id: 'map-keep-cal' });
    keep.addEventListener('change', () => this.setOption('keep_onboard_calibration', keep.checked ? true : ''));
    this.selects.set('keep_onboard_calibration', keep);
    fieldset.append(h('label', { class: 'check' }, keep, ' keep the onboard calibration (fit the calibrated field instead of the raw one)'));
    this.form.append(fieldset);
  }

  buildAdvanced(inspection) {
    const details = h('details', { class: 'advanced' }, h('summary', {}, 'File format and reading options'));
    const grid = h('div', { class: 'field-grid' });
    const format = select('map-format', 'format', [['', 'guess'], ['delimited', 'CSV / text'], ['ulog', 'PX4 ULog'], ['dataflash', 'ArduPilot DataFlash']], (value) => this.setOption('format', value));
    this.selects.set('format', format.element);
    grid.append(format.label);
    if (inspection.layout) {
      const delimiter = select('map-delimiter', 'separator', [['', 'guess'], [',', 'comma'], ['\t', 'tab'], [';', 'semicolon'], ['|', 'bar'], [' ', 'whitespace']], (value) => this.setOption('delimiter', value));
      const header = select('map-header', 'first line', [['', 'guess'], ['true', 'is a header'], ['false', 'is data']], (value) => this.setOption('header', value === '' ? '' : value === 'true'));
      this.selects.set('delimiter', delimiter.element);
      this.selects.set('header', header.element);
      grid.append(delimiter.label, header.label);
    }
    const gap = h('input', { type: 'number', id: 'map-max-gap', min: '0', step: 'any', placeholder: 'default' });
    gap.addEventListener('change', () => this.setOption('max_gap_s', gap.value === '' ? '' : Number(gap.value)));
    this.selects.set('max_gap_s', gap);
    grid.append(h('label', { for: 'map-max-gap' }, 'longest attitude gap bridged (s)', gap));
    details.append(grid);
    const reset = h('button', { type: 'button', class: 'secondary', id: 'mapping-reset' }, 'Back to the guess');
    reset.addEventListener('click', () => {
      this.overrides = { columns: {} };
      this.onChange(this.readOptions());
    });
    this.form.append(details, h('div', { class: 'actions' }, reset));
  }

  /** Shows the crate's current mapping (after the overrides) in the form. */
  update(inspection) {
    const layout = inspection.layout;
    if (layout && this.kind === 'delimited') {
      const mapping = layout.mapping;
      this.showAttitude(this.overrides.convention || mapping.convention);
      const byRole = new Map(mapping.assignments.map((a) => [a.role, a]));
      for (const [role, element] of this.selects) {
        const note = this.notes.get(role);
        if (!note) continue;
        const assignment = byRole.get(role);
        const override = this.overrides.columns[role];
        element.value = assignment ? `#${assignment.column + 1}` : 'none';
        element.classList.toggle('changed', override !== undefined);
        clear(note);
        note.removeAttribute('title');
        if (override !== undefined) {
          note.textContent = 'set by you';
        } else if (assignment) {
          // The percentage is shown; the reason is in the tooltip and read out by screen readers.
          note.append(`guess ${Math.round(assignment.confidence * 100)}%`, h('span', { class: 'visually-hidden' }, `: ${assignment.reason}`));
          note.title = assignment.reason;
        }
      }
      const convention = this.selects.get('convention');
      convention.value = this.overrides.convention || '';
      if (!this.overrides.convention && mapping.convention) {
        convention.options[0].textContent = `guess: ${CONVENTIONS.find(([v]) => v === mapping.convention)?.[1] || mapping.convention}`;
      }
    }
    const selected = (list) => (list || []).find((source) => source.selected)?.id;
    const guesses = {
      ...(inspection.log || {}),
      format: inspection.format,
      mag_instance: selected(inspection.magnetometers),
      attitude_source: selected(inspection.attitude_sources),
    };
    for (const name of ['mag_unit', 'angle_unit', 'time_unit', 'quat_order', 'format', 'delimiter', 'mag_instance', 'attitude_source']) {
      const element = this.selects.get(name);
      if (!element) continue;
      const value = this.overrides[name];
      element.value = value === undefined ? '' : String(value);
      element.classList.toggle('changed', value !== undefined);
      const guessed = guesses[name];
      const chosen = (inspection.units || {})[name];
      if (chosen && chosen.source !== 'given' && element.options[0] && element.options[0].value === '') {
        // The unit the reader used and its evidence: "guess: nT (median |B| 48 200)".
        const match = [...element.options].find((option) => option.value === chosen.unit);
        const how = { guessed: 'guess', named: 'from the names', fixed: 'fixed' }[chosen.source] || chosen.source;
        element.options[0].textContent = `${how}: ${match ? match.textContent : chosen.symbol} (${chosen.evidence})`;
      } else if (guessed && element.options[0] && element.options[0].value === '') {
        const match = [...element.options].find((option) => option.value === guessed);
        element.options[0].textContent = `guess: ${match ? match.textContent : guessed}`;
      }
    }
    const header = this.selects.get('header');
    if (header) header.value = this.overrides.header === undefined ? '' : String(this.overrides.header);
    const keep = this.selects.get('keep_onboard_calibration');
    if (keep) keep.checked = Boolean(this.overrides.keep_onboard_calibration);
    const gap = this.selects.get('max_gap_s');
    if (gap) gap.value = this.overrides.max_gap_s ?? '';
  }
}
