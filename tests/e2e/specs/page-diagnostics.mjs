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
  compass_not_read: ['compass', 'not in the file'],
  compass_not_fitted: ['compass', 'flown calibration'],
  joint_fit_log_disagrees: ['alone', 'on its own'],
  rows_dropped: ["left out", "step 2"],
  missing_values: ["missing value"],
  invalid_dates_dropped: ["date", "step 2"],
  no_time_column: ["time column", "step 2"],
  date_without_time: ["midnight", "step 3"],
  time_unit_guessed: ["time unit", "step 2"],
  time_backwards: ["clock", "time column"],
  delimiter_uncertain: ["columns", "step 2"],
  headerless_euler: ["no header", "roll, pitch, yaw"],
  headerless_quaternion: ["no header", "quaternion"],
  several_attitude_groups: ["attitude", "step 2"],
  quaternion_order_assumed: ["scalar", "quaternion order"],
  quaternion_not_unit: ["quaternion", "step 2"],
  mag_unit_ambiguous: ["magnetometer unit", "step 2"],
  mag_unit_unknown: ["magnetometer unit", "step 2"],
  mag_unit_names_disagree: ["unit", "step 2"],
  angle_unit_guessed: ["degrees or radians", "step 2"],
  position_out_of_range: ["latitude", "position columns"],
  impossible_formats: ["definitions", "copy it again"],
  damaged_regions_skipped: ["damaged", "copy the log again"],
  undecodable_messages: ["decoded", "copy the log again"],
  messages_refused: ["damaged", "copy the log again"],
  formats_unreadable: ["topics", "copy the log again"],
  logger_dropouts: ["lost data", "gaps"],
  samples_out_of_order: ["time stamps"],
  mag_implausible_dropped: ["damaged"],
  calibration_not_undone: ["already calibrated", "parameters"],
  calibration_matrix_singular: ["cannot be undone"],
  calibration_params_changed: ["changed", "range in step 4"],
  no_battery_current: ["battery current"],
  no_attitude_dropped: ["attitude"],
  position_held: ["GPS"],
  samples_skipped: ["left out", "step 2"],
  window_keeps_few: ["few samples", "step 4"],
  ranges_keep_few: ["few samples", "step 4"],
  reference_not_finite: ["reference", "step 3"],
  reference_magnitude_mismatch: ["total field", "nT"],
  position_invalid: ["position", "step 3"],
  utc_invalid: ["UTC", "date in step 3"],
  utc_clock_unset: ["clock", "step 4"],
  utc_before_gps: ["no fix", "site and date in step 3"],
  utc_out_of_range: ["date", "step 3"],
  igrf_extrapolated: ["2030", "step 3"],
  weak_excitation: ["pitch and roll", "step 4"],
  ill_conditioned: ["simpler model", "step 4"],
  no_degrees_of_freedom: ["too few samples", "step 4"],
  not_validated: ["cross-validate", "step 4"],
  misalignment_large: ["orientation", "before loading"],
  inclination_mismatch: ["inclination", "step 2"],
  left_handed_axes: ["inverted", "step 2"],
  firmware_form_unfitted: ["projected", "loss"],
  projection_exported: ["projected"],
  firmware_mismatch: ["another firmware"],
  compass_unknown: ["orientation", "before loading"],
  keep_flown_calibration: ["keep the calibration", "comparison"],
  compass_external_unknown: ["external"],
  custom_rotation_unknown: ["custom rotation"],
  no_custom_rotation: ["misalignment"],
  orientation_better: ["orientation", "calibrate again"],
  param_out_of_range: ["outside", "do not load"],
  offsets_exceed_max: ["arm", "do not load"],
  motct_shared: ["motor compensation"],
  pmot_enabled: ["per-motor"],
  px4_online_bias_unknown: ["online bias", "sensor_mag"],
  tl_unfiltered: ["band", "sample rate"],
  param_line_unreadable: ["skipped"],
  param_name_invalid: ["name"],
  param_value_invalid: ["not a number"],
  loadable_worse_than_flown: ["keep the calibration"],
  not_better_than_flown: ["keep the current calibration"],
  no_loadable_file: ["keep the current calibration"],
  beyond_arming_limit: ["arm", "do not load"],
  implausible_parameter: ["implausible", "do not load"],
  attitude_not_followed: ["orientation", "before loading"],
  heading_error_high: ["heading error"],
  loss_not_measured: ["not measured", "fit again"],
};

/** The text of every `.rs` file under crate/src (without `bin/` when `cli` is false), by path. */
function rustSources({ cli = true } = {}) {
  const found = [];
  const walk = (dir) => {
    for (const name of readdirSync(dir)) {
      const file = path.join(dir, name);
      if (statSync(file).isDirectory()) {
        if (cli || name !== 'bin') walk(file);
      } else if (name.endsWith('.rs')) {
        found.push({ file: path.relative(root, file), text: readFileSync(file, 'utf8') });
      }
    }
  };
  walk(path.join(root, 'crate', 'src'));
  return found;
}

/** Every string literal of crate/src outside the CLI that names a command-line option. */
function crateMessagesWithFlags() {
  const found = [];
  for (const { file, text } of rustSources({ cli: false })) {
    // String literals, joined over `\` line continuations.
    for (const match of text.replace(/\\\n\s*/g, '').matchAll(/"((?:[^"\\]|\\.)*)"/g)) {
      // Format placeholders (`{flag}`, `{}`) stand for a word at run time.
      if (/(^|[\s(`])--[a-z]/.test(match[1])) found.push({ file, text: match[1].replace(/\{[^}]*\}/g, 'mag_x') });
    }
  }
  return found;
}

/** The codes the crate gives: the first argument of each Warning or verdict reason constructor. */
function crateCodes() {
  const codes = new Set();
  for (const { text } of rustSources()) {
    for (const m of text.matchAll(/\b(?:info|caution|fault|reason)\(\s*"([a-z0-9_]+)"/g)) codes.add(m[1]);
  }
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
      // Every code the crate defines either has advice or is information that needs none; every
      // code with advice is one the crate gives (the verdict's reasons are issue 25's, which the
      // crate's firmware::verdict is bringing).
      const STANDS_ALONE = new Set(['apply_no_scores', 'compass_offsets_learned', 'hdf5_dataset_skipped', 'tl_short_segments_skipped', 'joint_fit_log_not_fitted_alone', 'survey_diurnal_column', 'survey_height_column', 'survey_reference_diurnal', 'survey_reference_total_field', 'survey_vector_fit_skipped', 'duplicate_column_name', 'duplicate_times', 'height_assumed_zero', 'mag_unit_assumed', 'naive_datetime_utc', 'orientation_current_best', 'param_repeated', 'px4_online_bias_recovered', 'tl_lambda_at_grid_floor']);
      const VERDICT_CODES = new Set(['loadable_worse_than_flown', 'not_better_than_flown', 'no_loadable_file', 'beyond_arming_limit', 'implausible_parameter', 'attitude_not_followed', 'heading_error_high', 'loss_not_measured']);
      const codes = crateCodes();
      assert(codes.length > 50, `only ${codes.length} codes found in crate/src: the search is broken`);
      for (const code of codes) if (!shown.items[code].advice && !STANDS_ALONE.has(code)) failures.push(`${code}: a crate code without advice on the page`);
      for (const code of shown.adviceCodes) if (!codes.includes(code) && !VERDICT_CODES.has(code)) failures.push(`${code}: advice for a code the crate does not give`);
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
