// Step 3: where the reference field H_n comes from.
//
// The choices are the crate's `ReferenceChoice` kinds: IGRF-14 along the track, IGRF-14 at one
// site and date, a constant vector (NED or the paper's ENU), the log's own reference columns, or
// "automatic" (columns, else IGRF along the track). A measured total field F can be added to any
// of them. The site and date are pre-filled from the log when it has them. The form only collects
// values; the crate resolves them (and says what is wrong with them).

import { h, clear, sig, fixed } from './ui.js';
import { forPage } from './diagnostics.js';

const CHOICES = [
  { kind: 'auto', label: 'Automatic: the log’s reference columns, else IGRF-14 along the track' },
  { kind: 'igrf_track', label: 'IGRF-14 at the log’s positions and times', needs: 'track' },
  { kind: 'igrf_site', label: 'IGRF-14 at one site and date' },
  { kind: 'constant', label: 'A constant vector I know' },
  { kind: 'columns', label: 'The log’s reference columns', needs: 'columns' },
];

function numberInput(id, label, attributes = {}) {
  const input = h('input', { type: 'number', id, step: 'any', inputmode: 'decimal', ...attributes });
  return { input, label: h('label', { for: id }, label, input) };
}

export class ReferenceStep {
  constructor(form, { onChange, igrf, coordinates }) {
    this.form = form;
    this.onChange = onChange;
    this.igrf = igrf;
    this.coordinates = coordinates;
    this.available = { track: false, columns: false, auto: false };
    this.build();
  }

  build() {
    const list = h('div', { class: 'radio-list', role: 'radiogroup', 'aria-label': 'Reference field source' });
    this.radios = new Map();
    for (const choice of CHOICES) {
      const radio = h('input', { type: 'radio', name: 'reference-kind', value: choice.kind, id: `ref-${choice.kind}` });
      radio.addEventListener('change', () => {
        this.userChose = true;
        this.changed();
      });
      this.radios.set(choice.kind, radio);
      list.append(h('label', { for: `ref-${choice.kind}` }, radio, h('span', {}, choice.label, h('span', { class: 'guess-note', id: `ref-${choice.kind}-note` }))));
    }
    const lat = numberInput('ref-lat', 'latitude (°, north +)', { min: '-90', max: '90' });
    const lon = numberInput('ref-lon', 'longitude (°, east +)', { min: '-180', max: '360' });
    const height = numberInput('ref-height', 'height above the ellipsoid (m)');
    const time = h('input', { type: 'text', id: 'ref-time', placeholder: '2026-05-01 or 2026.33', autocomplete: 'off' });
    this.site = { lat: lat.input, lon: lon.input, height: height.input, time };
    // Coordinates as they come from a map, a GPS receiver or a survey sheet, read by the crate.
    const paste = h('input', { type: 'text', id: 'ref-paste', 'data-testid': 'ref-paste', autocomplete: 'off', spellcheck: 'false', placeholder: '28.2, 112.9   or   28°12′N 112°54′E' });
    const pasteNote = h('p', { class: 'hint', id: 'ref-paste-note', 'data-testid': 'ref-paste-note', 'aria-live': 'polite' });
    let pasteGeneration = 0;
    paste.addEventListener('input', async () => {
      const generation = ++pasteGeneration;
      const text = paste.value.trim();
      if (!text) {
        pasteNote.textContent = '';
        return;
      }
      try {
        const c = await this.coordinates(text);
        if (generation !== pasteGeneration) return;
        lat.input.value = String(c.lat_deg);
        lon.input.value = String(c.lon_deg);
        if (c.height_m !== null && c.height_m !== undefined) height.input.value = String(c.height_m);
        delete pasteNote.dataset.state;
        pasteNote.textContent = `Read as latitude ${sig(c.lat_deg, 8)}°, longitude ${sig(c.lon_deg, 9)}°${c.height_m === null || c.height_m === undefined ? '' : `, height ${sig(c.height_m, 6)} m`}.`;
        this.changed();
      } catch (error) {
        if (generation !== pasteGeneration) return;
        pasteNote.dataset.state = 'error';
        pasteNote.textContent = forPage(error.message);
      }
    });
    this.siteBox = h('fieldset', { id: 'ref-site-fields' }, h('legend', {}, 'Site and date'),
      h('label', { for: 'ref-paste', class: 'paste-label' }, 'Paste the coordinates in any common form (decimal degrees, degrees-minutes-seconds, with N/S/E/W), or type them below', paste),
      pasteNote,
      h('div', { class: 'field-grid' }, lat.label, lon.label, height.label, h('label', { for: 'ref-time' }, 'date (UTC, ISO 8601 or decimal year)', time)),
      h('p', { class: 'hint', id: 'ref-igrf-value', 'aria-live': 'polite' }));

    const frame = h('select', { id: 'ref-frame' }, h('option', { value: 'ned' }, 'north, east, down (NED)'), h('option', { value: 'enu' }, 'east, north, up (ENU, the paper’s frame)'));
    const c1 = numberInput('ref-c1', 'north (nT)');
    const c2 = numberInput('ref-c2', 'east (nT)');
    const c3 = numberInput('ref-c3', 'down (nT)');
    frame.addEventListener('change', () => {
      const names = frame.value === 'ned' ? ['north', 'east', 'down'] : ['east', 'north', 'up'];
      [c1, c2, c3].forEach((c, i) => { c.label.firstChild.textContent = `${names[i]} (nT)`; });
      this.changed();
    });
    this.constant = { frame, values: [c1.input, c2.input, c3.input] };
    this.constantBox = h('fieldset', { id: 'ref-constant-fields' }, h('legend', {}, 'Constant reference vector'),
      h('label', { for: 'ref-frame' }, 'frame', frame), h('div', { class: 'field-grid' }, c1.label, c2.label, c3.label));

    const total = numberInput('ref-total', 'measured total field F (nT), optional', { min: '0' });
    this.total = total.input;
    const totalBox = h('fieldset', {}, h('legend', {}, 'Measured total field (optional)'),
      h('p', { class: 'hint' }, 'A proton or Overhauser reading on site: each reference vector keeps its direction and takes this magnitude. It fixes the scale error that IGRF (about 100 nT) would pass into the compensated magnitude unseen.'),
      total.label);

    for (const input of [lat.input, lon.input, height.input, time, c1.input, c2.input, c3.input, total.input]) {
      input.addEventListener('change', () => this.changed());
    }
    clear(this.form);
    this.form.append(list, this.siteBox, this.constantBox, totalBox);
    this.radios.get('auto').checked = true;
    this.showFields();
  }

  get kind() {
    for (const [kind, radio] of this.radios) if (radio.checked) return kind;
    return 'auto';
  }

  showFields() {
    this.siteBox.hidden = this.kind !== 'igrf_site';
    this.constantBox.hidden = this.kind !== 'constant';
  }

  changed() {
    this.showFields();
    this.refreshIgrf();
    this.onChange(this.spec());
  }

  /** The `ReferenceSpec` for the crate. Empty fields are sent as they are for the crate to judge. */
  spec() {
    const number = (input) => (input.value === '' ? NaN : Number(input.value));
    let spec;
    switch (this.kind) {
      case 'igrf_site':
        spec = { kind: 'igrf_site', lat_deg: number(this.site.lat), lon_deg: number(this.site.lon), height_m: this.site.height.value === '' ? 0 : number(this.site.height), time: this.site.time.value.trim() };
        break;
      case 'constant': {
        const values = this.constant.values.map(number);
        spec = this.constant.frame.value === 'ned' ? { kind: 'constant_ned', ned_nt: values } : { kind: 'constant_enu', enu_nt: values };
        break;
      }
      default:
        spec = { kind: this.kind };
    }
    if (this.total.value !== '') spec.total_field_nt = number(this.total);
    return spec;
  }

  /**
   * Whether a survey fit may go without a reference: none is complete and the user chose none
   * in step 3 (the page's own pick, e.g. a site it pre-filled without a date, is no choice).
   */
  optionalForSurvey() {
    return !this.userChose && !this.complete();
  }

  /** What is missing before a fit can start, as a sentence, or null. */
  missing() {
    if (this.complete()) return null;
    switch (this.kind) {
      case 'igrf_site': return 'Enter the latitude, longitude and date of the site in step 3 (or choose another reference).';
      case 'constant': return 'Enter all three components of the reference vector in step 3.';
      default: return 'The log has no reference columns, or no position and UTC time, for this choice: choose IGRF at a site and date, or a constant vector, in step 3.';
    }
  }

  /** Whether the spec has every value it needs (so a fit can start without asking). */
  complete() {
    const kind = this.kind;
    if (kind === 'igrf_site') return this.site.lat.value !== '' && this.site.lon.value !== '' && this.site.time.value.trim() !== '';
    if (kind === 'constant') return this.constant.values.every((input) => input.value !== '');
    if (kind === 'auto') return this.available.auto;
    if (kind === 'igrf_track') return this.available.track;
    if (kind === 'columns') return this.available.columns;
    return true;
  }

  /** Before a new log is read: the user's own choice stays, otherwise "automatic". */
  prepareForNewLog() {
    if (!this.userChose) {
      this.radios.get('auto').checked = true;
      this.showFields();
    }
  }

  /**
   * Adapts the choices to an inspected log and pre-fills the site and date from it. The user's
   * own choice stays while the log allows it; otherwise the best available one is selected.
   */
  adapt(inspection) {
    const keepChoice = this.userChose;
    const summary = inspection.log || {};
    const track = Boolean(summary.has_position && summary.has_utc);
    const columns = Boolean(summary.has_reference);
    this.available = { track, columns, auto: track || columns };
    const note = (kind, text) => { document.getElementById(`ref-${kind}-note`).textContent = text ? ` (${text})` : ''; };
    note('auto', columns ? 'uses the reference columns' : track ? 'uses IGRF-14 along the track' : 'not possible: the log has neither');
    note('igrf_track', track ? '' : `the log has ${summary.has_position ? 'no UTC time' : 'no position'}`);
    note('columns', columns ? '' : 'the log has none');
    this.radios.get('igrf_track').disabled = !track;
    this.radios.get('columns').disabled = !columns;
    this.radios.get('auto').disabled = !(track || columns);
    if (inspection.position) {
      if (!keepChoice || this.site.lat.value === '') {
        this.site.lat.value = String(inspection.position.lat_deg);
        this.site.lon.value = String(inspection.position.lon_deg);
        this.site.height.value = String(inspection.position.height_m);
      }
    }
    const utc = inspection.utc_start || summary.utc_start;
    if (utc && (!keepChoice || this.site.time.value === '')) this.site.time.value = utc;
    if (!keepChoice || this.radios.get(this.kind).disabled) {
      this.userChose = false;
      const kind = columns || track ? 'auto' : 'igrf_site';
      this.radios.get(kind).checked = true;
    }
    this.showFields();
    this.refreshIgrf();
  }

  /** Where and when IGRF can be evaluated for the sanity line: the site, or the log's start. */
  igrfRequest(inspection) {
    if (this.kind === 'igrf_site' && this.complete()) {
      const spec = this.spec();
      return { lat_deg: spec.lat_deg, lon_deg: spec.lon_deg, height_m: spec.height_m, time: spec.time };
    }
    const position = inspection && inspection.position;
    const utc = inspection && (inspection.utc_start || (inspection.log && inspection.log.utc_start));
    if (position && utc) return { lat_deg: position.lat_deg, lon_deg: position.lon_deg, height_m: position.height_m, time: utc };
    return null;
  }

  async refreshIgrf() {
    const line = document.getElementById('ref-igrf-value');
    const placed = this.site.lat.value !== '' && this.site.lon.value !== '';
    if (this.kind !== 'igrf_site' || !placed) {
      line.textContent = '';
      return;
    }
    const spec = this.spec();
    // Shown as soon as the place is known; without a date yet, for today, and said so.
    const dated = spec.time !== '';
    const time = dated ? spec.time : new Date().toISOString().slice(0, 10);
    try {
      const value = await this.igrf({ lat_deg: spec.lat_deg, lon_deg: spec.lon_deg, height_m: spec.height_m, time });
      const warnings = (value.warnings || []).map((w) => forPage(typeof w === 'string' ? w : w.message));
      line.dataset.testid = 'ref-igrf-value';
      line.textContent = `IGRF-14 there${dated ? '' : ' today (enter the flight’s date for the fit)'}: total field F = ${fixed(value.f_nt, 0)} nT, inclination ${fixed(value.inclination_deg, 2)}°, declination ${fixed(value.declination_deg, 2)}° (decimal year ${fixed(value.decimal_year, 2)}).${warnings.length ? ` ${warnings.join(' ')}` : ''}`;
    } catch (error) {
      line.textContent = forPage(error.message);
    }
  }
}
