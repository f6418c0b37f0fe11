// Shared by the dashboard's browser test (e2e.mjs) and benchmark (scripts/bench_frontend.mjs):
// Debian's Chromium through playwright-core, the dashboard served next to a real `alec serve`,
// and small helpers around the REST API.
import { createRequire } from 'node:module';
import { createServer, request as httpRequest } from 'node:http';
import { existsSync, mkdirSync, mkdtempSync, readFileSync, rmSync, statSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { dirname, extname, join, normalize, resolve } from 'node:path';
import { fileURLToPath } from 'node:url';

export const repoDir = resolve(dirname(fileURLToPath(import.meta.url)), '..', '..');
export const frontendDir = join(repoDir, 'frontend');
export const distDir = join(frontendDir, 'dist');

/**
 * What a browser script is given: $ALEC_URL (a running `alec serve`), $ALEC_TOKEN (a submit
 * token) and $ALEC_SCREENSHOTS (made if missing; default artifacts/screenshots). Without the
 * first two it prints `usage` and exits with 2.
 */
export function scriptEnv(usage = 'set ALEC_URL (a running `alec serve`) and ALEC_TOKEN (a submit token)') {
  const api = process.env.ALEC_URL;
  const token = process.env.ALEC_TOKEN;
  if (!api || !token) {
    console.error(usage);
    process.exit(2);
  }
  const shots = resolve(repoDir, process.env.ALEC_SCREENSHOTS ?? 'artifacts/screenshots');
  mkdirSync(shots, { recursive: true });
  return { API: api, TOKEN: token, SHOTS: shots };
}

/** A timestamped `log`, and `check(ok, what)` that logs ok/FAIL and collects the `failures`. */
export function checks() {
  const t0 = Date.now();
  const log = (...a) => console.log(`[${((Date.now() - t0) / 1000).toFixed(1).padStart(5)} s]`, ...a);
  const failures = [];
  const check = (ok, what) => {
    log(ok ? 'ok  ' : 'FAIL', what);
    if (!ok) failures.push(what);
  };
  return { log, check, failures };
}

// playwright-core lives in frontend/node_modules (pinned in frontend/package-lock.json).
const require = createRequire(join(frontendDir, 'package.json'));
const { chromium } = require('playwright-core');

export const CHROMIUM = process.env.ALEC_CHROMIUM ?? '/usr/bin/chromium';
const ARGS = [
  '--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
  '--disable-background-networking', '--disable-component-update', '--disable-sync',
  '--disable-dev-shm-usage', '--hide-scrollbars', '--mute-audio',
];

/** Chromium with a fresh profile; `close()` removes the profile too. */
export async function launch() {
  if (!existsSync(CHROMIUM)) throw new Error(`no Chromium at ${CHROMIUM} (apt-get install -y chromium)`);
  const profile = mkdtempSync(join(tmpdir(), 'alec-chromium-'));
  const context = await chromium.launchPersistentContext(profile, {
    executablePath: CHROMIUM,
    headless: true,
    args: ARGS,
    viewport: { width: 1440, height: 1000 },
    deviceScaleFactor: 1,
  });
  return {
    context,
    async close() {
      await context.close().catch(() => {});
      rmSync(profile, { recursive: true, force: true });
    },
  };
}

const TYPES = {
  '.html': 'text/html; charset=utf-8', '.js': 'text/javascript', '.css': 'text/css',
  '.svg': 'image/svg+xml', '.png': 'image/png', '.json': 'application/json', '.ico': 'image/x-icon',
};

/**
 * Where the dashboard is: the API server itself when it serves frontend/dist at `/` (the
 * intended deployment), else a small static server for frontend/dist on a free port that
 * forwards /api, /live, /healthz and /openapi.json to the API (same origin, SSE streamed).
 */
export async function dashboardOrigin(api) {
  const probe = await fetch(new URL('/', api)).then((r) => (r.ok ? r.text() : ''), () => '');
  if (probe.includes('name="alec-dashboard"')) return { url: api, served: 'backend', close: async () => {} };
  if (!existsSync(join(distDir, 'index.html'))) throw new Error(`no build at ${distDir} (npm --prefix frontend run build)`);
  const target = new URL(api);
  const server = createServer((req, res) => {
    const path = (req.url ?? '/').split('?')[0];
    if (/^\/(api|live|healthz|openapi\.json|metrics)(\/|$)/.test(path)) {
      const up = httpRequest(
        { host: target.hostname, port: target.port, method: req.method, path: req.url, headers: { ...req.headers, host: target.host } },
        (r) => {
          res.writeHead(r.statusCode ?? 502, r.headers);
          res.flushHeaders();
          r.pipe(res);
        },
      );
      up.on('error', (e) => {
        res.writeHead(502).end(String(e));
      });
      req.pipe(up);
      res.on('close', () => up.destroy());
      return;
    }
    let file = normalize(join(distDir, decodeURIComponent(path)));
    if (!file.startsWith(distDir) || !existsSync(file) || statSync(file).isDirectory()) file = join(distDir, 'index.html');
    res.writeHead(200, { 'content-type': TYPES[extname(file)] ?? 'application/octet-stream' });
    res.end(readFileSync(file));
  });
  await new Promise((ok) => server.listen(0, '127.0.0.1', ok));
  const { port } = server.address();
  return {
    url: `http://127.0.0.1:${port}`,
    served: 'static proxy (the API does not serve frontend/dist at /)',
    close: () => new Promise((ok) => { server.closeAllConnections?.(); server.close(() => ok()); }),
  };
}

export async function apiJson(api, path, { method = 'GET', body, token } = {}) {
  const headers = { accept: 'application/json' };
  if (body !== undefined) headers['content-type'] = 'application/json';
  if (token) headers.authorization = `Bearer ${token}`;
  const res = await fetch(new URL(path, api), { method, headers, body: body === undefined ? undefined : JSON.stringify(body) });
  const text = await res.text();
  const data = text ? JSON.parse(text) : null;
  if (!res.ok) throw new Error(`${method} ${path}: ${res.status} ${text}`);
  return data;
}

/** Wait until every experiment in `ids` is terminal (the API's own status; polling is fine here). */
export async function waitDone(api, ids, timeoutMs = 120_000) {
  const t0 = Date.now();
  for (;;) {
    const all = await Promise.all(ids.map((id) => apiJson(api, `/api/experiments/${id}`)));
    if (all.every((e) => ['completed', 'failed', 'cancelled'].includes(e.status))) return all;
    if (Date.now() - t0 > timeoutMs) throw new Error(`experiments not done after ${timeoutMs} ms: ${all.map((e) => `${e.id}:${e.status}`).join(' ')}`);
    await new Promise((r) => setTimeout(r, 250));
  }
}

/** The render marks the page has recorded (src/perf.ts). */
export const renders = (page) => page.evaluate(() => window.__alec?.renders ?? []);

/** Wait for the next render mark of `name` after `since` marks. */
export async function waitRender(page, name, since = 0, timeout = 30_000) {
  await page.waitForFunction(
    ([n, s]) => (window.__alec?.renders ?? []).slice(s).some((m) => m.page === n),
    [name, since], { timeout },
  );
  const all = await renders(page);
  return all.slice(since).find((m) => m.page === name);
}

/**
 * Per chart (by indicator): pixels drawn at all, a checksum of them (to see a redraw change the
 * picture), and pixels in each of `colours` (hex, ±24 per channel, nearly opaque) — a curve of
 * that controller's colour is on the canvas.
 */
export function chartInk(page, colours = []) {
  return page.evaluate((hexes) => {
    const rgb = hexes.map((h) => [1, 3, 5].map((i) => parseInt(h.slice(i, i + 2), 16)));
    const out = {};
    for (const fig of document.querySelectorAll('figure.chart')) {
      const c = fig.querySelector('canvas');
      const ctx = c?.getContext('2d');
      const row = { ink: 0, sum: 0, colours: Object.fromEntries(hexes.map((h) => [h, 0])) };
      out[fig.dataset.indicator] = row;
      if (!c || !ctx || !c.width || !c.height) continue;
      const d = ctx.getImageData(0, 0, c.width, c.height).data;
      for (let i = 0; i < d.length; i += 4) {
        if (d[i + 3] === 0) continue;
        row.ink++;
        row.sum = (row.sum + d[i] * 3 + d[i + 1] * 5 + d[i + 2] * 7 + d[i + 3] * 11 + (i % 97)) % 2147483647;
        if (d[i + 3] < 230) continue;
        rgb.forEach((q, j) => {
          if (Math.abs(d[i] - q[0]) <= 24 && Math.abs(d[i + 1] - q[1]) <= 24 && Math.abs(d[i + 2] - q[2]) <= 24) row.colours[hexes[j]]++;
        });
      }
    }
    return out;
  }, colours);
}

/** The colour lab/report.py gives a preset (from the dashboard's generated paper.json). */
export function presetColour(name) {
  const lab = JSON.parse(readFileSync(join(frontendDir, 'src', 'generated', 'paper.json'), 'utf8'));
  return lab.preset_colors[name];
}
