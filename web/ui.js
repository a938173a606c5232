// Small DOM and formatting helpers shared by the page's modules. Formatting only: every number
// shown comes from the crate.

/** Creates an element: `h('td', { class: 'x', dataset: { value: '1' } }, 'text', child)`. */
export function h(tag, attributes = {}, ...children) {
  const element = document.createElement(tag);
  for (const [name, value] of Object.entries(attributes || {})) {
    if (value === undefined || value === null || value === false) continue;
    if (name === 'class') element.className = value;
    else if (name === 'dataset') Object.assign(element.dataset, value);
    else if (name.startsWith('on') && typeof value === 'function') element.addEventListener(name.slice(2), value);
    else if (value === true) element.setAttribute(name, '');
    else element.setAttribute(name, String(value));
  }
  append(element, children);
  return element;
}

function append(element, children) {
  for (const child of children) {
    if (child === undefined || child === null || child === false) continue;
    if (Array.isArray(child)) append(element, child);
    else element.append(child instanceof Node ? child : document.createTextNode(String(child)));
  }
}

export function clear(element) {
  while (element.firstChild) element.firstChild.remove();
  return element;
}

export const $ = (selector, root = document) => root.querySelector(selector);

/** A number with `digits` significant digits, without exponent for ordinary magnitudes. */
export function sig(value, digits = 4) {
  if (value === null || value === undefined) return '–';
  if (typeof value !== 'number') return String(value);
  if (!Number.isFinite(value)) return Number.isNaN(value) ? 'not a number' : value > 0 ? '∞' : '−∞';
  if (value === 0) return '0';
  const magnitude = Math.abs(value);
  // Below 1e-12 a value of this page (nT, degrees, matrix entries near 1) is rounding noise.
  if (magnitude < 1e-12) return '0';
  if (magnitude >= 1e6 || magnitude < 1e-4) return scientific(value, digits);
  const text = value.toPrecision(digits);
  // Below a million, whole numbers are written out rather than as `1.1e+2`.
  if (text.includes('e')) return minus(value.toFixed(0));
  return minus(text.replace(/(\.\d*?)0+$/, '$1').replace(/\.$/, ''));
}

/** A number with a fixed number of decimals; a value that rounds to zero is `0`, never `−0.00`. */
export function fixed(value, decimals = 1) {
  if (value === null || value === undefined) return '–';
  if (typeof value !== 'number' || !Number.isFinite(value)) return sig(value);
  return minus(value.toFixed(decimals));
}

/**
 * A value rounded to what its standard error `se` leaves meaningful: the decimals of the error's
 * second significant digit (`1.00234 ± 0.0012` → `1.0023`), at most `maxDecimals`. Without an
 * error, `maxDecimals` decimals. Floating-point noise (`−1.1 × 10⁻¹⁶`) becomes `0`.
 */
export function rounded(value, se, maxDecimals = 4) {
  if (typeof value !== 'number' || !Number.isFinite(value)) return sig(value);
  let decimals = maxDecimals;
  if (typeof se === 'number' && Number.isFinite(se) && se > 0) decimals = Math.min(maxDecimals, Math.max(0, 1 - Math.floor(Math.log10(se))));
  return fixed(value, decimals);
}

/**
 * An RMS error in nT or degrees with the decimals it means: a few of them where the figure is
 * small, none where it is large (`0.84 nT`, `12.3 nT`, `7 838 nT`; `0.012°`, `1.40°`, `18.5°`).
 */
export function ntRms(value) {
  if (value === null || value === undefined || !Number.isFinite(value)) return '–';
  const a = Math.abs(value);
  return `${fixed(value, a < 10 ? 2 : a < 1000 ? 1 : 0)} nT`;
}

export function degRms(value) {
  if (value === null || value === undefined || !Number.isFinite(value)) return '–';
  const a = Math.abs(value);
  return `${fixed(value, a < 0.1 ? 3 : a < 10 ? 2 : 1)}°`;
}

/** A field value in nT, rounded to what the instrument can mean. */
export function nt(value, decimals = 1) {
  return value === null || value === undefined ? '–' : `${fixed(value, decimals)} nT`;
}

const SUPERSCRIPT = { '-': '⁻', 0: '⁰', 1: '¹', 2: '²', 3: '³', 4: '⁴', 5: '⁵', 6: '⁶', 7: '⁷', 8: '⁸', 9: '⁹' };

/** `1.2 × 10⁻⁴`: readable where `1.2e-4` is easily misread. */
function scientific(value, digits) {
  const [mantissa, exponent] = value.toExponential(digits - 1).split('e');
  const power = String(Number(exponent)).split('').map((c) => SUPERSCRIPT[c]).join('');
  return `${minus(mantissa.replace(/(\.\d*?)0+$/, '$1').replace(/\.$/, ''))} × 10${power}`;
}

/** A typographic minus; `-0`, `-0.000` (a tiny negative rounded away) lose their sign. */
function minus(text) {
  if (/^-[0.]*$/.test(text)) return text.slice(1);
  return text.replace(/^-/, '−');
}

export function bytes(size) {
  if (size < 1024) return `${size} B`;
  if (size < 1024 * 1024) return `${(size / 1024).toFixed(1)} kB`;
  return `${(size / 1024 / 1024).toFixed(1)} MB`;
}

export function seconds(value) {
  if (value === null || value === undefined || !Number.isFinite(value)) return '–';
  if (Math.abs(value) < 120) return `${fixed(value, 1)} s`;
  if (Math.abs(value) < 7200) return `${fixed(value / 60, 1)} min`;
  return `${fixed(value / 3600, 2)} h`;
}

/** Offers `blob` as a download named `name` through a temporary link. */
export function download(blob, name) {
  const url = URL.createObjectURL(blob);
  const link = h('a', { href: url, download: name, hidden: true });
  document.body.append(link);
  link.click();
  link.remove();
  // The browser has taken its own reference by the time the click handler returns.
  setTimeout(() => URL.revokeObjectURL(url), 60_000);
}

export function baseName(name) {
  return String(name || 'log').replace(/\.[^.]*$/, '') || 'log';
}

/**
 * Runs `work()` and records how long it took as the user-timing measure `magcomp:name`, which
 * `npm run perf` (scripts/perf.mjs) reads to say where the page's own time goes.
 */
export function timed(name, work) {
  const start = performance.now();
  try {
    return work();
  } finally {
    performance.measure(`magcomp:${name}`, { start });
  }
}

/**
 * Waits until the browser has drawn what was added so far (the next animation frame, then a task
 * after it), so that work split with it is laid out and painted piece by piece instead of in one
 * long task. A hidden page draws no frames; it only waits for a task.
 */
export function afterPaint() {
  return new Promise((resolve) => {
    if (document.hidden) {
      setTimeout(resolve, 0);
      return;
    }
    let done = false;
    const finish = () => {
      if (!done) {
        done = true;
        resolve();
      }
    };
    requestAnimationFrame(() => setTimeout(finish, 0));
    // A page hidden meanwhile draws no frame.
    setTimeout(finish, 200);
  });
}
