// Warnings in three kinds (issue 27, item 2): the crate's coded diagnostics are grouped as
// information, caution and fault; the advice is chosen by `code` and fits its warning; nothing the
// page shows names a command-line option.

import { readdirSync, readFileSync, statSync } from 'node:fs';
import path from 'node:path';
import { assert, files, openFile, openPage, root, waitFit, fittedCount } from '../helpers.mjs';

/**
 * For each code with advice, the words its advice must contain to fit the warning: the control
 * of this page that deals with it, or the thing to do. Written apart from web/diagnostics.js.
 */
const FITS = {
  rows_skipped: ['left out', 'step 2'],
  samples_skipped: ['left out', 'step 2'],
  non_finite: ['left out', 'step 2'],
  fmt_damaged: ['definitions', 'copy it again'],
  truncated: ['ends', 'copy the log again'],
  time_not_monotonic: ['time column', 'step 2'],
  mag_unit_suspect: ['magnetometer unit', 'step 2'],
  mag_unit_guessed: ['unit', 'step 2'],
  angle_unit_guessed: ['degrees or radians', 'step 2'],
  time_unit_guessed: ['time unit', 'step 2'],
  column_guessed: ['column', 'step 2'],
  igrf_extrapolated: ['2030', 'step 3'],
  reference_mismatch: ['site and date', 'step 3'],
  no_position: ['site', 'step 3'],
  orientation_suspect: ['orientation', 'before loading'],
  inclination_mismatch: ['attitude convention', 'step 2'],
  large_misalignment: ['orientation', 'step 2'],
  reflection: ['inverted', 'step 2'],
  weak_excitation: ['pitch and roll', 'step 4'],
  insufficient_excitation: ['pitch and roll', 'simpler model'],
  ill_conditioned: ['simpler model', 'step 4'],
  many_rejected: ['shaded', 'range'],
  lag_at_limit: ['lag', 'step 4'],
  regressor_unused: ['regressor'],
  firmware_unknown: ['firmware version'],
  firmware_drops_parameter: ['does not have', 'left out'],
  parameter_out_of_range: ['do not load'],
  arming_limit: ['arm', 'do not load'],
  online_bias_unknown: ['online bias', 'sensor_mag'],
  not_better_than_flown: ['keep the current calibration'],
  heading_error_large: ['heading error'],
  loss_not_measured: ['not be measured', 'fit again'],
};

/** Every string literal of crate/src that names a command-line option (`--map`, `--site` …). */
function crateMessagesWithFlags() {
  const found = [];
  const walk = (dir) => {
    for (const name of readdirSync(dir)) {
      const file = path.join(dir, name);
      if (statSync(file).isDirectory()) {
        if (name !== 'bin') walk(file);
      } else if (name.endsWith('.rs')) {
        const text = readFileSync(file, 'utf8');
        // String literals, joined over `\` line continuations.
        for (const match of text.replace(/\\\n\s*/g, '').matchAll(/"((?:[^"\\]|\\.)*)"/g)) {
          // Format placeholders (`{flag}`, `{}`) stand for a word at run time.
          if (/(^|[\s(`])--[a-z]/.test(match[1])) found.push({ file: path.relative(root, file), text: match[1].replace(/\{[^}]*\}/g, 'mag_x') });
        }
      }
    }
  };
  walk(path.join(root, 'crate', 'src'));
  return found;
}

/** The codes the crate defines: each `code: "…"` or `.code("…")` of crate/src. */
function crateCodes() {
  const codes = new Set();
  const walk = (dir) => {
    for (const name of readdirSync(dir)) {
      const file = path.join(dir, name);
      if (statSync(file).isDirectory()) walk(file);
      else if (name.endsWith('.rs')) {
        for (const m of readFileSync(file, 'utf8').matchAll(/\bcode:\s*"([a-z0-9_]+)"|\.code\(\s*"([a-z0-9_]+)"|\b(?:info|caution|fault)\(\s*"([a-z0-9_]+)"/g)) codes.add(m[1] || m[2] || m[3]);
      }
    }
  };
  walk(path.join(root, 'crate', 'src'));
  return [...codes];
}

export default [
  {
    name: 'one check per code: its advice fits the warning, names the page’s control and no command-line option',
    run: async (ctx) => {
      const { page, context } = await openPage(ctx);
      const shown = await page.evaluate(async (codes) => {
        const { ADVICE, diagnosticItem } = await import('./diagnostics.js');
        const items = {};
        for (const code of new Set([...Object.keys(ADVICE), ...codes])) {
          const li = diagnosticItem({ code, kind: 'caution', message: `A warning coded ${code}.`, location: null, values: {} });
          const advice = li.querySelector('[data-testid=advice]');
          items[code] = { kind: li.dataset.kind, advice: advice ? advice.textContent : null };
        }
        return { items, adviceCodes: Object.keys(ADVICE) };
      }, crateCodes());
      const failures = [];
      for (const [code, words] of Object.entries(FITS)) {
        const item = shown.items[code];
        if (!item || !item.advice) { failures.push(`${code}: no advice`); continue; }
        for (const word of words) if (!item.advice.toLowerCase().includes(word.toLowerCase())) failures.push(`${code}: the advice does not mention “${word}”: ${item.advice}`);
        if (/--[a-z]/.test(item.advice)) failures.push(`${code}: the advice names a command-line option: ${item.advice}`);
      }
      for (const code of shown.adviceCodes) if (!FITS[code]) failures.push(`${code}: advice without a check here`);
      // Every code the crate defines either has advice or stands alone on purpose.
      const STANDS_ALONE = new Set(['firmware_version', 'regressors_found', 'unit_read', 'better_than_flown']);
      for (const code of crateCodes()) if (!shown.items[code].advice && !STANDS_ALONE.has(code)) failures.push(`${code}: a crate code without advice on the page`);
      assert(failures.length === 0, failures.join('\n'));
      await context.close();
    },
  },
  {
    name: 'diagnostics are grouped as faults, cautions and folded information, each in its own colour',
    run: async (ctx) => {
      const { page, context } = await openPage(ctx);
      const shown = await page.evaluate(async () => {
        const { diagnosticGroups } = await import('./diagnostics.js');
        const box = diagnosticGroups([
          { code: 'firmware_version', kind: 'info', message: 'ArduPilot 4.3.7.', location: null, values: {} },
          { code: 'orientation_suspect', kind: 'fault', message: 'The magnetometer does not follow the attitude.', location: 'MAG', values: {} },
          { code: 'rows_skipped', kind: 'caution', message: '1 row skipped.', location: 'line 17', values: {} },
          'a plain string from an older report',
        ]);
        document.querySelector('#results').prepend(box);
        return {
          groups: [...box.children].map((g) => ({ kind: g.dataset.kind, folded: g.tagName === 'DETAILS' && !g.open, n: g.querySelectorAll('li').length })),
          colours: [...box.querySelectorAll('li')].map((li) => [li.dataset.kind, getComputedStyle(li).borderLeftColor]),
        };
      });
      assert(JSON.stringify(shown.groups) === JSON.stringify([{ kind: 'fault', folded: false, n: 1 }, { kind: 'caution', folded: false, n: 2 }, { kind: 'info', folded: true, n: 1 }]), `groups ${JSON.stringify(shown.groups)}`);
      const byKind = Object.fromEntries(shown.colours);
      assert(new Set(Object.values(byKind)).size === 3, `the three kinds share a colour: ${JSON.stringify(byKind)}`);
      await context.close();
    },
  },
  {
    name: 'every crate message that names a command-line option is reworded as the page’s control',
    run: async (ctx) => {
      const messages = crateMessagesWithFlags();
      assert(messages.length > 10, `only ${messages.length} crate messages with a command-line option found: the search is broken`);
      const { page, context } = await openPage(ctx);
      const left = await page.evaluate(async (list) => {
        const { forPage } = await import('./diagnostics.js');
        // An option left to the last, generic rewording (“the … setting”) has no wording of its own.
        return list.map((m) => ({ ...m, page: forPage(m.text) })).filter((m) => /(^|[\s(`])--[a-z]|setting”/.test(m.page));
      }, messages);
      assert(left.length === 0, `messages that still name an option on the page:\n${left.map((m) => `${m.file}: ${m.page}`).join('\n')}`);
      await context.close();
    },
  },
  {
    name: 'a file whose magnetometer columns cannot be guessed says what to choose in step 2, without --map',
    run: async (ctx) => {
      const { page, context } = await openPage(ctx);
      const before = await openFile(page, files.renamedCsv);
      await page.waitForFunction(() => document.querySelector('[data-testid=status]').dataset.state === 'error', null, { timeout: 60_000 });
      const text = await page.evaluate(() => document.body.innerText);
      assert(!/--map|--[a-z]+-[a-z]+ /.test(text), `the page names a command-line option: ${text.match(/.{0,80}--[a-z].{0,40}/)}`);
      assert(/step 2/.test(await page.textContent('[data-testid=status]')), `the status does not point at step 2: ${await page.textContent('[data-testid=status]')}`);
      void before;
      await context.close();
    },
  },
];
