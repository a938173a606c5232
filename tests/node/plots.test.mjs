// The page's compact y-axis ticks (web/plots.js), under node: each tick of an axis must read
// apart from its neighbours, in as few characters as that allows.
import assert from 'node:assert/strict';
import test from 'node:test';
import { compactTicks } from '../../web/plots.js';

test('compact ticks keep thousands short and never repeat a label on one axis', () => {
  assert.deepEqual(compactTicks([40000, 45000, 50000]), ['40k', '45k', '50k']);
  assert.deepEqual(compactTicks([-2500, 0, 2500, null]), ['-2.5k', '0', '2.5k', '']);
  // Ten nT apart on a 54 µT field: three significant digits would print "54.4k" three times.
  const close = compactTicks([54400, 54410, 54420, 54430]);
  assert.equal(new Set(close).size, 4, close.join(' '));
  assert.deepEqual(close.slice(1), ['54.41k', '54.42k', '54.43k']);
  assert.deepEqual(compactTicks([0.0105, 0.011, 0.0115]), ['0.0105', '0.011', '0.0115']);
});
