// Checks README.md's code map against the files git tracks: every tracked file has a row, and
// every path a row names is a tracked file (or, for a path ending in `/`, a folder of them; with
// `*`, a pattern that matches some). Run by scripts/test.sh; `node scripts/check-code-map.mjs`.
//
// A row's first cell names its files in backticks: `crate/src/fit.rs`, or several, where a name
// without a folder is in the folder of the one before it (`crate/src/log/delimited/rows.rs`,
// `clock.rs`). Source files (`.rs`, `.js`, `.mjs`) each need a row of their own or a shared row
// naming them; only data, vendored code and fuzz inputs may be covered by a folder row.

import { execFileSync } from 'node:child_process';
import { readFileSync } from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const root = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '..');
const tracked = execFileSync('git', ['ls-files'], { cwd: root, encoding: 'utf8' }).split('\n').filter(Boolean);
const readme = readFileSync(path.join(root, 'README.md'), 'utf8');
const section = readme.split(/^## Code map$/m)[1]?.split(/^## /m)[0];
if (!section) {
  console.error('README.md has no "## Code map" section');
  process.exit(1);
}

/** The paths a row names, each resolved against the folder of the one before it. */
function rowPaths(cell) {
  const names = [...cell.matchAll(/`([^`]+)`/g)].map((m) => m[1]);
  const paths = [];
  let folder = '';
  for (const name of names) {
    const full = name.includes('/') && !name.startsWith('./') ? name : folder + name;
    paths.push(full);
    folder = full.endsWith('/') ? full : full.slice(0, full.lastIndexOf('/') + 1);
  }
  return paths;
}

const glob = (pattern) => new RegExp(`^${pattern.split('*').map((part) => part.replace(/[.+?^${}()|[\]\\]/g, '\\$&')).join('[^/]*')}$`);
const rows = section.split('\n').filter((line) => line.startsWith('| `')).map((line) => line.split('|')[1]);
const covered = new Set();
const problems = [];
for (const cell of rows) {
  for (const p of rowPaths(cell)) {
    let matched;
    if (p.endsWith('/')) matched = tracked.filter((f) => f.startsWith(p) && !/\.(rs|js|mjs)$/.test(f));
    else if (p.includes('*')) matched = tracked.filter((f) => glob(p).test(f));
    else matched = tracked.filter((f) => f === p);
    if (!matched.length) problems.push(`the code map names ${p}, which git does not track${p.endsWith('/') ? ' (or holds only source files, which need rows of their own)' : ''}`);
    for (const f of matched) covered.add(f);
  }
}
for (const f of tracked) if (!covered.has(f)) problems.push(`${f} has no row in the code map`);
if (problems.length) {
  console.error(`README.md code map:\n  ${problems.join('\n  ')}`);
  process.exit(1);
}
console.log(`README.md code map: ${tracked.length} tracked files, every one with a row, every row a file`);
