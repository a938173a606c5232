// The service worker that keeps the page usable offline after the first visit.
//
// `pkg/build-manifest.js` is written by scripts/build-web.mjs: it lists every file the page needs
// and a version derived from their contents. The browser compares this script and the scripts it
// imports byte for byte on each visit, so a rebuilt page installs a new cache under a new name and
// the old one is deleted when the new worker takes over. Requests are answered from the cache
// first; anything not cached goes to the network. Only files of the page's own folder are cached.

importScripts('./pkg/build-manifest.js');

const BUILD = self.MAGCOMP_BUILD;
const CACHE = `magcomp-${BUILD.version}`;

self.addEventListener('install', (event) => {
  event.waitUntil((async () => {
    const cache = await caches.open(CACHE);
    await cache.addAll(BUILD.files.map((file) => new Request(file, { cache: 'reload' })));
    await self.skipWaiting();
  })());
});

self.addEventListener('activate', (event) => {
  event.waitUntil((async () => {
    for (const name of await caches.keys()) {
      if (name.startsWith('magcomp-') && name !== CACHE) await caches.delete(name);
    }
    await self.clients.claim();
  })());
});

self.addEventListener('fetch', (event) => {
  const request = event.request;
  if (request.method !== 'GET' || new URL(request.url).origin !== self.location.origin) return;
  event.respondWith((async () => {
    const cache = await caches.open(CACHE);
    // The page's own query parameters (`?embed=1`, `?demo=1`) select a mode, not a file.
    const hit = await cache.match(request, { ignoreSearch: true });
    if (hit) return hit;
    try {
      return await fetch(request);
    } catch (error) {
      // Offline: a navigation to the folder itself (`./`) gets the cached page.
      if (request.mode === 'navigate') {
        const page = await cache.match('index.html');
        if (page) return page;
      }
      throw error;
    }
  })());
});
