// A tiny static file server for the web page, with no dependencies beyond Node itself.
//
// Usage: node scripts/serve.mjs [--root DIR] [--port N] [--host H]
// It binds to the loopback address only, serves files under the root (web/ by default), and
// prints the URL it listens on as its first line of output. Port 0 picks a free port, which the
// tests use. Every response says `Cache-Control: no-cache` so that a rebuilt page and a new
// service worker are picked up on the next load.

import { createServer } from 'node:http';
import { createReadStream, promises as fs } from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const TYPES = {
  '.html': 'text/html; charset=utf-8',
  '.js': 'text/javascript; charset=utf-8',
  '.mjs': 'text/javascript; charset=utf-8',
  '.css': 'text/css; charset=utf-8',
  '.json': 'application/json; charset=utf-8',
  '.wasm': 'application/wasm',
  '.svg': 'image/svg+xml',
  '.png': 'image/png',
  '.ico': 'image/x-icon',
  '.txt': 'text/plain; charset=utf-8',
  '.csv': 'text/csv; charset=utf-8',
  '.webmanifest': 'application/manifest+json',
};

function parseArgs(argv) {
  const here = path.dirname(fileURLToPath(import.meta.url));
  const options = { root: path.join(here, '..', 'web'), port: 8080, host: '127.0.0.1' };
  for (let i = 0; i < argv.length; i += 1) {
    const flag = argv[i];
    const value = argv[i + 1];
    if (flag === '--root') options.root = path.resolve(value);
    else if (flag === '--port') options.port = Number(value);
    else if (flag === '--host') options.host = value;
    else throw new Error(`unknown option ${flag}; use --root DIR, --port N or --host H`);
    i += 1;
  }
  if (process.env.PORT && !argv.includes('--port')) options.port = Number(process.env.PORT);
  return options;
}

/** Starts the server and resolves to `{ server, url }` once it listens. */
export function serve({ root, port = 0, host = '127.0.0.1', quiet = true } = {}) {
  const absoluteRoot = path.resolve(root);
  const server = createServer(async (request, response) => {
    const started = Date.now();
    let status = 200;
    try {
      if (request.method !== 'GET' && request.method !== 'HEAD') {
        status = 405;
        response.writeHead(status, { Allow: 'GET, HEAD' }).end();
        return;
      }
      const pathname = decodeURIComponent(new URL(request.url, 'http://localhost').pathname);
      let file = path.join(absoluteRoot, pathname);
      // Refuse anything that resolves outside the root, such as `/../secret`.
      if (file !== absoluteRoot && !file.startsWith(absoluteRoot + path.sep)) {
        status = 403;
        response.writeHead(status).end();
        return;
      }
      let stat = await fs.stat(file).catch(() => null);
      if (stat && stat.isDirectory() && !pathname.endsWith('/')) {
        // The page's URLs are relative, so a folder must be addressed with its trailing slash.
        status = 301;
        const { search } = new URL(request.url, 'http://localhost');
        response.writeHead(status, { Location: `${encodeURI(pathname)}/${search}` }).end();
        return;
      }
      if (stat && stat.isDirectory()) {
        file = path.join(file, 'index.html');
        stat = await fs.stat(file).catch(() => null);
      }
      if (!stat || !stat.isFile()) {
        status = 404;
        response.writeHead(status, { 'Content-Type': 'text/plain; charset=utf-8' }).end('not found\n');
        return;
      }
      const type = TYPES[path.extname(file).toLowerCase()] || 'application/octet-stream';
      response.writeHead(status, {
        'Content-Type': type,
        'Content-Length': stat.size,
        'Cache-Control': 'no-cache',
        'X-Content-Type-Options': 'nosniff',
      });
      if (request.method === 'HEAD') {
        response.end();
        return;
      }
      createReadStream(file).pipe(response);
    } catch (error) {
      status = 500;
      if (!response.headersSent) response.writeHead(status);
      response.end();
    } finally {
      if (!quiet) console.log(`${request.method} ${request.url} ${status} ${Date.now() - started} ms`);
    }
  });
  return new Promise((resolve, reject) => {
    server.once('error', reject);
    server.listen(port, host, () => {
      const address = server.address();
      resolve({ server, url: `http://${host}:${address.port}/` });
    });
  });
}

const invokedDirectly = process.argv[1] && path.resolve(process.argv[1]) === fileURLToPath(import.meta.url);
if (invokedDirectly) {
  const options = parseArgs(process.argv.slice(2));
  try {
    const { url } = await serve({ ...options, quiet: !process.env.VERBOSE });
    console.log(url);
    console.log(`Serving ${options.root}. Open ${url} in a browser (the demo: ${url}?demo=1). Ctrl-C stops.`);
  } catch (error) {
    if (error.code === 'EADDRINUSE') {
      console.error(`port ${options.port} is in use; set another with PORT=8081 npm start or --port`);
    } else {
      console.error(String(error.message || error));
    }
    process.exit(1);
  }
}
