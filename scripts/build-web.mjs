// The second half of the web build (scripts/build-web.sh runs wasm-pack first):
//
// 1. vendors uPlot from the pinned npm package into web/vendor/uplot/;
// 2. writes web/pkg/build-manifest.js, the file list and content version the service worker
//    caches for offline use;
// 3. writes web/dist/magcomp.html, the single-file build: every stylesheet, module, the worker and
//    the wasm inlined, so that the file works double-clicked from file:// with no server.
//
// Inlining follows the facts of Chromium from file://: module scripts loaded by `src` and module
// workers from `blob:` URLs are refused, while an inline module script, `data:` URL imports and a
// module worker from a `data:` URL work. So each module of the page becomes a `data:` URL with its
// own relative imports rewritten the same way, the entry module is inlined in a `<script
// type="module">`, the worker module is stored as base64 text for the page to start from a `data:`
// URL, and the wasm is stored as base64 text that the page decodes by fetching a `data:` URL.
// The page's Content-Security-Policy is rewritten for what this build is made of (singleFilePolicy).

import { createHash } from 'node:crypto';
import { existsSync, mkdirSync, readdirSync, readFileSync, statSync, writeFileSync, copyFileSync } from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const root = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '..');
const web = path.join(root, 'web');

function vendorUplot() {
  const source = path.join(root, 'node_modules', 'uplot');
  const target = path.join(web, 'vendor', 'uplot');
  if (!existsSync(source)) {
    // The committed copy is used as it is; `npm ci` brings the package back for a refresh.
    console.log('[build-web] node_modules/uplot is missing; keeping the committed web/vendor/uplot');
    return;
  }
  mkdirSync(target, { recursive: true });
  for (const [from, to] of [['dist/uPlot.esm.js', 'uPlot.esm.js'], ['dist/uPlot.min.css', 'uPlot.min.css'], ['LICENSE', 'LICENSE']]) {
    copyFileSync(path.join(source, from), path.join(target, to));
  }
  const version = JSON.parse(readFileSync(path.join(source, 'package.json'), 'utf8')).version;
  console.log(`[build-web] vendored uPlot ${version}`);
}

/** Files of web/ that the page loads at run time, relative to web/, in a stable order. */
function pageFiles() {
  const skip = new Set(['sw.js', 'pkg/build-manifest.js', 'pkg/package.json', 'pkg/.gitignore', 'pkg/README.md']);
  const files = [];
  const walk = (dir) => {
    for (const entry of readdirSync(path.join(web, dir), { withFileTypes: true })) {
      const relative = dir ? `${dir}/${entry.name}` : entry.name;
      if (entry.isDirectory()) {
        if (relative !== 'dist') walk(relative);
      } else if (!skip.has(relative) && !relative.endsWith('.d.ts') && !entry.name.startsWith('.') && entry.name !== 'LICENSE') {
        files.push(relative);
      }
    }
  };
  walk('');
  return files.sort();
}

function writeManifest(files) {
  const hash = createHash('sha256');
  for (const file of files) {
    hash.update(file);
    hash.update(readFileSync(path.join(web, file)));
  }
  const version = hash.digest('hex').slice(0, 16);
  const text = `// Written by scripts/build-web.mjs; read by sw.js. Do not edit.\nself.MAGCOMP_BUILD = ${JSON.stringify({ version, files }, null, 2)};\n`;
  writeFileSync(path.join(web, 'pkg', 'build-manifest.js'), text);
  console.log(`[build-web] service worker manifest: ${files.length} files, version ${version}`);
  return version;
}

const IMPORT = /(\bimport\s*(?:[\w$*{}\s,]+\s*from\s*)?|\bexport\s*[\w$*{}\s,]+\s*from\s*)(['"])(\.{1,2}\/[^'"]+)\2/g;

/** Returns a module's source with every relative import replaced by a `data:` URL. */
function inlineModule(file, seen = new Map()) {
  if (seen.has(file)) return seen.get(file);
  const source = readFileSync(file, 'utf8');
  const rewritten = source.replace(IMPORT, (match, head, quote, specifier) => {
    const target = path.resolve(path.dirname(file), specifier);
    return `${head}${quote}${dataUrl(inlineModule(target, seen))}${quote}`;
  });
  seen.set(file, rewritten);
  return rewritten;
}

function dataUrl(source) {
  return `data:text/javascript;base64,${Buffer.from(source).toString('base64')}`;
}

function safeForScript(text, what) {
  if (/<\/script/i.test(text)) throw new Error(`${what} contains "</script"; it cannot be inlined as is`);
  return text;
}

const POLICY = /<meta http-equiv="Content-Security-Policy" content="[^"]*">/g;

/** The CSP hash source of an inline element's text, exactly as it stands between its tags. */
function hashSource(text) {
  return `'sha256-${createHash('sha256').update(text, 'utf8').digest('base64')}'`;
}

/**
 * Replaces the served page's Content-Security-Policy with the one the single-file build needs.
 * Still no remote origin, but what this build is made of must be allowed: its inline styles and
 * its one inline module script by their hashes (no 'unsafe-inline'); the modules that script
 * imports as `data:` URLs (script-src data:; a bundler could remove this, the build has none); the
 * compute worker started from a `data:` URL (worker-src data:), which inherits this policy and
 * therefore needs 'wasm-unsafe-eval' to compile the wasm; the wasm bytes, fetched from a `data:`
 * URL (connect-src data:); and the inlined icon (img-src data:).
 */
function singleFilePolicy(html) {
  if ((html.match(POLICY) || []).length !== 1) throw new Error('index.html must have exactly one Content-Security-Policy meta tag');
  const styles = [...html.matchAll(/<style>([\s\S]*?)<\/style>/g)].map((m) => hashSource(m[1]));
  const scripts = [...html.matchAll(/<script type="module">([\s\S]*?)<\/script>/g)].map((m) => hashSource(m[1]));
  const policy = [
    "default-src 'self'",
    `script-src ${scripts.join(' ')} data: 'wasm-unsafe-eval'`,
    `style-src ${styles.join(' ')}`,
    'img-src data:',
    "connect-src 'self' data:",
    'worker-src data:',
    "object-src 'none'",
    "base-uri 'none'",
    "form-action 'none'",
  ].join('; ');
  return html.replace(POLICY, () => `<meta http-equiv="Content-Security-Policy" content="${policy}">`);
}

function singleFile(version) {
  let html = readFileSync(path.join(web, 'index.html'), 'utf8');
  html = html.replace(/<link rel="stylesheet" href="([^"]+)">/g, (match, href) => {
    const css = readFileSync(path.join(web, href), 'utf8');
    return `<style>\n${css}\n</style>`;
  });
  html = html.replace(/<link rel="icon" href="([^"]+)"([^>]*)>/g, (match, href, rest) => {
    const svg = readFileSync(path.join(web, href));
    return `<link rel="icon" href="data:image/svg+xml;base64,${svg.toString('base64')}"${rest}>`;
  });
  const worker = Buffer.from(inlineModule(path.join(web, 'worker.js'))).toString('base64');
  const wasm = readFileSync(path.join(web, 'pkg', 'magcomp_bg.wasm')).toString('base64');
  let entries = 0;
  html = html.replace(/<script type="module" src="([^"]+)"><\/script>/g, (match, src) => {
    entries += 1;
    const code = safeForScript(inlineModule(path.join(web, src)), src);
    return [
      `<script type="text/plain" id="magcomp-worker">${worker}</script>`,
      `<script type="application/octet-stream" id="magcomp-wasm">${wasm}</script>`,
      `<script type="module">\n${code}\n</script>`,
    ].join('\n');
  });
  if (entries !== 1) throw new Error(`index.html must load exactly one module script by src; found ${entries}`);
  html = singleFilePolicy(html);
  html = html.replace('<meta name="magcomp-build" content="dev">', `<meta name="magcomp-build" content="${version} single-file">`);
  mkdirSync(path.join(web, 'dist'), { recursive: true });
  const out = path.join(web, 'dist', 'magcomp.html');
  writeFileSync(out, html);
  console.log(`[build-web] single-file build: ${path.relative(root, out)} (${(statSync(out).size / 1024 / 1024).toFixed(1)} MB)`);
}

if (!existsSync(path.join(web, 'pkg', 'magcomp_bg.wasm'))) {
  console.error('[build-web] web/pkg/magcomp_bg.wasm is missing: run bash scripts/build-web.sh, which runs wasm-pack first');
  process.exit(1);
}
vendorUplot();
const version = writeManifest(pageFiles());
singleFile(version);
