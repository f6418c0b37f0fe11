// The dashboard end to end, in Debian's headless Chromium against a real `alec serve`.
//
//   ALEC_URL=http://127.0.0.1:PORT ALEC_TOKEN=… node tests/frontend/e2e.mjs
//
// tests/frontend/test_dashboard_e2e.py starts the server (temp database, submit token) and runs
// this. It submits through the form (first an invalid one: trials = 0 must be reported next to
// the field), watches progress reach 100 % by server-sent events, checks the curves are drawn
// (canvas pixels) from at most one point per period, toggles the individual trials, browses a
// rule set, compares the two experiments and exports a PNG and a CSV. Screenshots of every page
// go to $ALEC_SCREENSHOTS (default artifacts/screenshots). Exit status 0 = pass.
import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import { chartInk, checks, dashboardOrigin, launch, presetColour, scriptEnv, waitRender } from './lib.mjs';

const { API, TOKEN, SHOTS } = scriptEnv();
const PROTOCOL = { trials: '2', steps: '2000', period: '500' };
const MAX_POINTS = 60;
const GREY = presetColour('random'); // lab/report.py's colours
const RED = presetColour('alec-ii');
const INDICATORS = ['reinforcement', 'energy', 'distance', 'collisions'];

const { log, check, failures } = checks();

const browser = await launch();
const dash = await dashboardOrigin(API);
log(`dashboard at ${dash.url} (${dash.served})`);
const page = await browser.context.newPage();
const errors = [];
page.on('pageerror', (e) => errors.push(`pageerror: ${e.message}`));
page.on('console', (m) => m.type() === 'error' && !/status of 4\d\d/.test(m.text()) && errors.push(`console: ${m.text()}`));

// Every response the dashboard receives, to assert on payloads and on how progress arrives.
const seen = [];
page.on('request', (r) => {
  const u = new URL(r.url());
  if (u.pathname.startsWith('/api/')) seen.push({ path: u.pathname, search: u.search, type: r.resourceType(), method: r.method(), at: Date.now() });
});
const curvePayloads = [];
page.on('response', async (r) => {
  const u = new URL(r.url());
  if (!/\/api\/experiments\/\d+\/curves$/.test(u.pathname) || r.status() !== 200) return;
  try {
    const body = await r.json();
    const points = Math.max(0, ...Object.values(body.indicators).map((s) => s.mean.length));
    curvePayloads.push({ url: u.pathname + u.search, points, trials: body.trials !== null, bytes: (await r.body()).length });
  } catch { /* navigation raced the body */ }
});

const shot = async (name) => {
  // Full-page screenshots from the top: the sticky header then stays at the top of the image.
  await page.evaluate(() => window.scrollTo(0, 0));
  await page.screenshot({ path: join(SHOTS, name), fullPage: true });
  log(`screenshot ${join(SHOTS, name)}`);
};

async function fillForm({ preset, name, trials, steps, period }) {
  await page.selectOption('[name="preset"]', preset);
  await page.fill('[name="name"]', name);
  await page.fill('[name="trials"]', trials);
  await page.fill('[name="steps"]', steps);
  await page.fill('[name="period"]', period);
}

async function submitAndGetId() {
  await page.click('form.submit-form button[type=submit]');
  const link = page.locator('.form-done a');
  await link.waitFor({ timeout: 15_000 });
  return Number((await link.getAttribute('href')).split('/').pop());
}

try {
  // -- experiments page, token -----------------------------------------------------------------
  await page.goto(`${dash.url}/#/`);
  await page.locator('form.submit-form [name="preset"] option[value="random"]').waitFor({ state: 'attached', timeout: 15_000 });
  await page.fill('#token', TOKEN);
  await page.dispatchEvent('#token', 'change');
  check((await page.evaluate(() => localStorage.getItem('alec.token'))) === TOKEN, 'token stored in localStorage');

  // -- a validation error next to its field ------------------------------------------------------
  await fillForm({ preset: 'random', name: 'e2e invalid', ...PROTOCOL, trials: '0' });
  await page.click('form.submit-form button[type=submit]');
  const trialsError = page.locator('[data-error-for="trials"]');
  await page.waitForFunction(() => document.querySelector('[data-error-for="trials"]')?.textContent?.length > 0, null, { timeout: 10_000 });
  const msg = await trialsError.textContent();
  check(/greater than or equal to 1/.test(msg), `422 for trials = 0 shown next to the field: "${msg}"`);
  check((await page.getAttribute('[name="trials"]', 'aria-invalid')) === 'true', 'the trials input is marked invalid');
  const errorBox = await trialsError.boundingBox();
  const inputBox = await page.locator('[name="trials"]').boundingBox();
  check(errorBox && inputBox && Math.abs(errorBox.x - inputBox.x) < 5 && errorBox.y > inputBox.y && errorBox.y - inputBox.y < 60, 'the message sits right under the input');
  await shot('experiments-validation-error.png');

  // -- submit two experiments through the form and watch them finish by SSE --------------------
  await fillForm({ preset: 'random', name: 'e2e random', ...PROTOCOL });
  const idRandom = await submitAndGetId();
  check(Number.isInteger(idRandom) && (await trialsError.textContent()) === '', `queued experiment ${idRandom} (random) and cleared the error`);
  await fillForm({ preset: 'alec-ii', name: 'e2e alec-ii', ...PROTOCOL });
  const idAlec = await submitAndGetId();
  check(Number.isInteger(idAlec), `queued experiment ${idAlec} (alec-ii)`);

  const listFetchesBefore = seen.filter((r) => r.path === '/api/experiments' && r.method === 'GET').length;
  for (const id of [idRandom, idAlec]) {
    await page.locator(`tr[data-id="${id}"]`).waitFor({ timeout: 10_000 });
    await page.waitForFunction(
      (i) => document.querySelector(`tr[data-id="${i}"] .progress`)?.getAttribute('data-progress') === '100' &&
        document.querySelector(`tr[data-id="${i}"]`)?.getAttribute('data-status') === 'completed',
      id, { timeout: 60_000, polling: 100 },
    );
  }
  const row = page.locator(`tr[data-id="${idRandom}"]`);
  check(/100 %/.test(await row.locator('.progress').textContent()) && /2\/2 trials/.test(await row.textContent()), 'the row shows 100 % and 2/2 trials');
  const sse = seen.filter((r) => r.type === 'eventsource');
  check(sse.some((r) => r.path === '/api/events'), `progress arrives by EventSource (${sse.map((r) => r.path).join(', ')})`);
  const listFetches = seen.filter((r) => r.path === '/api/experiments' && r.method === 'GET').length - listFetchesBefore;
  const singleFetches = seen.filter((r) => /^\/api\/experiments\/\d+$/.test(r.path)).length;
  check(listFetches <= 3 && singleFetches === 0, `no polling while running (${listFetches} list reloads after 'created' events, ${singleFetches} experiment GETs)`);
  await shot('experiments.png');

  // -- the experiment page ---------------------------------------------------------------------
  let n = (await page.evaluate(() => window.__alec.renders.length));
  await page.goto(`${dash.url}/#/experiments/${idRandom}`);
  const r1 = await waitRender(page, 'experiment', n);
  log(`experiment page rendered in ${r1.ms.toFixed(1)} ms`);
  const ink = await chartInk(page, [GREY]);
  check(INDICATORS.every((k) => ink[k]?.colours[GREY] > 100), `all four curves drawn in random's colour ${GREY} (pixels: ${INDICATORS.map((k) => `${k} ${ink[k]?.colours[GREY]}`).join(', ')})`);
  check((await page.locator('figure.chart .u-axis, figure.chart canvas').count()) >= 4, 'charts are canvases');
  check((await page.locator('[data-testid="summary"] tbody tr').count()) === 4, 'summary table has the four indicators');
  check(/Paper, Table 3/.test(await page.locator('[data-testid="summary"] thead').textContent()) && (await page.locator('[data-testid="summary"] td.paper').count()) === 3, 'summary shows the paper’s Random row (Table 3) alongside');
  check((await page.locator('[data-testid="trials-table"] tbody tr').count()) === 2, 'trial list has 2 trials');
  const live = await page.getAttribute('[data-testid="trials-table"] tbody tr[data-trial="1"] a[data-action="live"]', 'href');
  check(live === `/live/?experiment=${idRandom}&trial=1`, `live view link ${live}`);
  const beforeToggle = curvePayloads.length;
  check(curvePayloads.every((c) => !c.trials), 'no per-trial series fetched before the toggle');
  n = await page.evaluate(() => window.__alec.renders.length);
  await page.check('[data-action="toggle-trials"]');
  await waitRender(page, 'experiment:trials', n);
  await page.waitForTimeout(100);
  check(curvePayloads.slice(beforeToggle).some((c) => c.trials), 'toggling fetches ?trials=true once');
  const inkTrials = await chartInk(page);
  const lines = await page.$$eval('figure.chart', (fs) => fs.map((f) => Number(f.dataset.trialLines)));
  check(lines.length === 4 && lines.every((x) => x === 2) && INDICATORS.every((k) => inkTrials[k].sum !== ink[k].sum), `2 trial lines drawn under each mean (canvases changed: ${INDICATORS.map((k) => inkTrials[k].sum !== ink[k].sum).join(', ')})`);
  // PNG export of a chart.
  const [png] = await Promise.all([page.waitForEvent('download'), page.click('figure.chart[data-indicator="energy"] [data-action="png"]')]);
  const pngBytes = readFileSync(await png.path());
  check(pngBytes.subarray(1, 4).toString() === 'PNG' && pngBytes.length > 5000, `PNG export ${png.suggestedFilename()} (${pngBytes.length} bytes)`);
  // CSV export of the summary.
  const [csv] = await Promise.all([page.waitForEvent('download'), page.click('[data-testid="summary"] [data-action="csv"]')]);
  const csvText = readFileSync(await csv.path(), 'utf8');
  check(csvText.startsWith('Indicator,mean,ci95,SD,n,paper mean,paper ci95') && csvText.split('\r\n').length >= 5, `CSV export ${csv.suggestedFilename()}: ${csvText.split('\r\n')[0]}`);
  await page.uncheck('[data-action="toggle-trials"]');
  await shot('experiment.png');

  // -- a cognitive controller: the rule-set browser --------------------------------------------
  n = await page.evaluate(() => window.__alec.renders.length);
  await page.goto(`${dash.url}/#/experiments/${idAlec}`);
  await waitRender(page, 'experiment', n);
  await page.locator('[data-testid="rules-table"]').waitFor({ timeout: 15_000 });
  const rules = await page.locator('[data-testid="rules-table"] tbody tr').count();
  check(rules >= 1, `rule browser lists ${rules} rules`);
  check((await page.locator('[data-testid="rules-table"] thead th').allTextContents()).join(' ').includes('availability'), 'rule table shows each input’s condition');
  await shot('experiment-rules.png');

  // -- compare ---------------------------------------------------------------------------------
  n = await page.evaluate(() => window.__alec.renders.length);
  await page.goto(`${dash.url}/#/compare?ids=${idAlec},${idRandom}`);
  const rc = await waitRender(page, 'compare', n);
  const rt = await waitRender(page, 'compare:tests', n, 60_000);
  log(`compare page rendered in ${rc.ms.toFixed(1)} ms; tests table in ${rt.ms.toFixed(1)} ms`);
  const inkC = await chartInk(page, [GREY, RED]);
  check(INDICATORS.every((k) => inkC[k]?.colours[GREY] > 50 && inkC[k]?.colours[RED] > 50), `compare: both controllers drawn on all four charts in their colours (${INDICATORS.map((k) => `${k} ${inkC[k]?.colours[RED]}/${inkC[k]?.colours[GREY]}`).join(', ')})`);
  const tables = await page.locator('[data-testid="paper-tables"] h3').allTextContents();
  check(tables.some((t) => t.startsWith('Table 3')) && tables.some((t) => t.startsWith('Table 5')), `compare: paper tables ${tables.join(' | ')}`);
  const paperCells = await page.locator('[data-testid="paper-tables"] td.paper').count();
  check(paperCells >= 6, `compare: ${paperCells} paper cells beside ours`);
  const verdicts = await page.locator('[data-testid="verdicts"] tbody td[data-indicator]').count();
  const verdictText = await page.locator('[data-testid="verdicts"] .verdict').allTextContents();
  check(verdicts === 4 && verdictText.every((v) => ['same', 'different', 'inconclusive', 'too few trials'].includes(v)), `compare: a RANOVA verdict per indicator (${verdictText.join(', ')})`);
  await shot('compare.png');
  // Legend entries hide and show a series on every chart.
  await page.click('.legend button.legend-item >> nth=0');
  const afterHide = await page.$$eval('figure.chart', (fs) => fs.map((f) => f.dataset.curves).join(''));
  await page.click('.legend button.legend-item >> nth=0');
  const afterShow = await page.$$eval('figure.chart', (fs) => fs.map((f) => f.dataset.curves).join(''));
  check(afterHide === '1111' && afterShow === '2222', `legend toggles a series on all charts (${afterHide} → ${afterShow})`);

  // -- payload: at most one point per period, ≤ 60 per indicator unless trials are on ----------
  const plain = curvePayloads.filter((c) => !c.trials);
  check(plain.length > 0 && plain.every((c) => c.points <= MAX_POINTS), `curve payloads without trials: max ${Math.max(...plain.map((c) => c.points))} points per indicator (≤ ${MAX_POINTS})`);

  check(errors.length === 0, `no page errors${errors.length ? `: ${errors.join(' | ')}` : ''}`);
} catch (err) {
  failures.push(String(err?.stack ?? err));
  console.error(err);
  await shot('failure.png').catch(() => {});
} finally {
  await browser.close();
  await dash.close();
}
log(failures.length ? `${failures.length} FAILED:\n  ${failures.join('\n  ')}` : 'all checks passed');
process.exit(failures.length ? 1 : 0);
