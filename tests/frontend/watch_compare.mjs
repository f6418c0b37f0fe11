// Issue 18 ("Watch and compare"), the dashboard half, in Debian's headless Chromium against a
// real `alec serve` that imported the committed reproduction (20 experiments × 20 trials × 60
// periods):
//
//   ALEC_URL=http://127.0.0.1:PORT ALEC_TOKEN=… node tests/frontend/watch_compare.mjs
//
// tests/frontend/test_watch_compare.py starts the server and runs this. Every request the
// browser makes to anything but loopback is blocked and counted (the service must work
// offline). Each check reads what the page shows. Screenshots of every page at 1280×800 and
// 1920×1080 go to $ALEC_SCREENSHOTS (default artifacts/screenshots). Exit status 0 = pass.
import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import { apiJson, chartInk, checks, dashboardOrigin, launch, repoDir, scriptEnv, waitDone, waitRender } from './lib.mjs';

const { API, TOKEN, SHOTS } = scriptEnv('set ALEC_URL (a running `alec serve` with the reproduction imported) and ALEC_TOKEN');
const SIZES = [[1280, 800], [1920, 1080]];
const RANGES = JSON.parse(readFileSync(join(repoDir, 'frontend', 'src', 'generated', 'paper.json'), 'utf8')).indicator_ranges;

const { log, check, failures } = checks();

const browser = await launch();
const dash = await dashboardOrigin(API);
const page = await browser.context.newPage();
const errors = [];
page.on('pageerror', (e) => errors.push(`pageerror: ${e.message}`));
page.on('console', (m) => m.type() === 'error' && !/status of 4\d\d/.test(m.text()) && errors.push(`console: ${m.text()}`));
// Offline: anything but loopback is blocked, and remembered.
const external = [];
await browser.context.route('**/*', (route) => {
  const host = new URL(route.request().url()).hostname;
  if (['127.0.0.1', 'localhost', '[::1]'].includes(host) || route.request().url().startsWith('data:') || route.request().url().startsWith('blob:')) return route.continue();
  external.push(route.request().url());
  return route.abort('internetdisconnected');
});

const shot = async (name) => {
  await page.evaluate(() => window.scrollTo(0, 0));
  await page.screenshot({ path: join(SHOTS, name), fullPage: true });
};
const renderCount = () => page.evaluate(() => window.__alec?.renders.length ?? 0);
/** Go to a page (a hash change keeps the document, so render marks accumulate) and wait for
 * its render mark, and then for `then` (e.g. the tests table) if given. */
async function visit(hash, mark, then = null, timeout = 60_000) {
  const n = await renderCount();
  await page.goto(`${dash.url}/${hash}`);
  if (!mark) return null;
  const first = await waitRender(page, mark, n, timeout);
  return then ? waitRender(page, then, n, timeout) : first;
}
async function download(selector) {
  const [d] = await Promise.all([page.waitForEvent('download'), page.click(selector)]);
  return readFileSync(await d.path(), 'utf8');
}
const csvRows = (text) => text.trim().split('\r\n').map((r) => r.split(','));

/** No table container scrolls sideways and the page itself does not either, at every size. */
async function noOverflow(name) {
  for (const [w, hgt] of SIZES) {
    await page.setViewportSize({ width: w, height: hgt });
    await page.waitForTimeout(250);
    const bad = await page.$$eval('.table-wrap', (els) => els
      .filter((e) => e.scrollWidth > e.clientWidth + 1)
      .map((e) => `${e.querySelector('table')?.className ?? '?'} ${e.scrollWidth}>${e.clientWidth}`));
    const doc = await page.evaluate(() => document.documentElement.scrollWidth - document.documentElement.clientWidth);
    const tables = await page.locator('.table-wrap table').count();
    check(bad.length === 0 && doc <= 0, `${name} at ${w}×${hgt}: ${tables} tables, none overflows (${bad.join('; ') || 'ok'}; page ${doc} px)`);
    await shot(`issue18-${name}-${w}x${hgt}.png`);
  }
  await page.setViewportSize({ width: 1440, height: 1000 });
}

try {
  const all = (await apiJson(API, '/api/experiments?limit=200')).data;
  const imported = new Map(all.filter((e) => e.spec.world?.name === 'gadanho2003').map((e) => [e.preset, e]));
  const ebii = imported.get('ebii');
  const random = imported.get('random');
  check(imported.size === 20, `the reproduction is imported (${imported.size} controllers)`);

  // -- 6: the experiment page updates Finished and the rule set from the event stream ------------
  await page.goto(`${dash.url}/#/`);
  await page.fill('#token', TOKEN);
  await page.dispatchEvent('#token', 'change');
  const made = await apiJson(API, '/api/experiments', {
    method: 'POST', token: TOKEN,
    body: { preset: 'alec-ii', trials: 2, steps: 20_000, period: 2_000, seed: 1, name: 'watch alec-ii' },
  });
  await visit(`#/experiments/${made.id}`, 'experiment');
  await page.evaluate(() => { window.__sameDocument = true; });
  const finishedBefore = await page.locator('dl.meta dt:text-is("Finished") + dd').textContent();
  await page.waitForFunction(() => document.querySelector('.exp-title .badge')?.textContent === 'completed', null, { timeout: 120_000 });
  await page.waitForFunction(() => /\d{4}-\d\d-\d\d/.test(document.querySelector('dl.meta dt:nth-of-type(7) + dd')?.textContent ?? ''), null, { timeout: 10_000 }).catch(() => {});
  const finishedAfter = await page.locator('dl.meta dt:text-is("Finished") + dd').textContent();
  // The first rule set a fresh server computes imports the simulator: allow for it.
  await page.locator('[data-testid="rules-table"] tbody tr[data-rule]').first().waitFor({ timeout: 90_000 }).catch(() => {});
  const ruleRows = await page.locator('[data-testid="rules-table"] tbody tr[data-rule]').count();
  const periodText = await page.locator('#rules select[aria-label="Period"]').textContent();
  const same = await page.evaluate(() => window.__sameDocument === true);
  check(same && finishedBefore.trim() === '—' && /^\d{4}-\d\d-\d\d \d\d:\d\d:\d\d/.test(finishedAfter), `Finished fills in from the event stream without a reload ("${finishedBefore}" → "${finishedAfter}")`);
  check(same && ruleRows >= 1 && !/no checkpoint yet/.test(periodText), `the rule set appears when the experiment ends (${ruleRows} rules, period list "${periodText.slice(0, 40)}…")`);

  // -- 5: the rules CSV has one column per bound ---------------------------------------------------
  // The table may still move from an earlier checkpoint's rule set to the last one: compare the
  // CSV with the rows shown when it was taken, once the two agree on a rule set.
  let rulesCsv;
  let shownRows;
  for (let attempt = 0; attempt < 5; attempt += 1) {
    if (attempt) await page.waitForTimeout(1_000);
    rulesCsv = csvRows(await download('#rules [data-action="csv"]'));
    shownRows = await page.locator('[data-testid="rules-table"] tbody tr[data-rule]').count();
    if (rulesCsv.length === shownRows + 1) break;
  }
  const widths = new Set(rulesCsv.map((r) => r.length));
  check(widths.size === 1 && rulesCsv[0].includes('energy_lo') && rulesCsv[0].includes('energy_hi') && shownRows >= 1 && rulesCsv.length === shownRows + 1,
    `rules CSV: ${rulesCsv[0].length} header columns, every row as wide (${[...widths].join(', ')}); header ${rulesCsv[0].slice(0, 5).join(',')}…`);
  await noOverflow('experiment-rules');

  // -- 4: seeds above 2^53 are exact in the trials table and its CSV -------------------------------
  const trialsApi = await fetch(new URL(`/api/experiments/${ebii.id}/trials`, API)).then((r) => r.text());
  const exactSeeds = [...trialsApi.matchAll(/"seed":"(\d+)"/g)].map((m) => m[1]);
  await visit(`#/experiments/${ebii.id}`, 'experiment');
  const shownSeeds = await page.locator('[data-testid="trials-table"] td.seed').allTextContents();
  const big = exactSeeds.filter((s) => BigInt(s) > 2n ** 53n);
  check(exactSeeds.length === 20 && big.length > 0 && shownSeeds.join() === exactSeeds.join(), `the trials table shows the exact seeds (${big.length} above 2^53, e.g. ${big[0]})`);
  const trialsCsv = csvRows(await download('[data-testid="trials"] [data-action="csv"]'));
  const seedCol = trialsCsv[0].indexOf('Seed');
  check(seedCol >= 0 && trialsCsv.slice(1).map((r) => r[seedCol]).join() === exactSeeds.join(), `the trials CSV carries the exact seeds (${trialsCsv[1]?.[seedCol]})`);

  // -- Build 5: the experiment page says where it differs from the paper ---------------------------
  await page.locator('[data-testid="gap-note"]').waitFor({ timeout: 30_000 });
  const gap = await page.locator('[data-testid="gap-note"]').innerText();
  check(/energy: ours 0\.\d\d, paper 0\.61/.test(gap) && (await page.locator('[data-testid="gap-note"] a[href="#/notes"]').isVisible()), `experiment page: "${gap.slice(0, 90)}…" with a link to the notes`);
  await noOverflow('experiment-imported');

  // -- Build 3: CI bands stay inside each indicator's range on screen ------------------------------
  let clipped = null;
  for (const e of [made, ...all]) {
    const c = await apiJson(API, `/api/experiments/${e.id}/curves`);
    for (const [k, s] of Object.entries(c.indicators)) {
      const [lo, hi] = RANGES[k] ?? [null, null];
      const edges = s.mean.flatMap((m, i) => (m === null || s.ci95[i] === null ? [] : [m - s.ci95[i], m + s.ci95[i]]));
      if ((lo !== null && Math.min(...edges) < lo) || (hi !== null && Math.max(...edges) > hi)) {
        clipped = { id: e.id, k, lo, hi, raw: [Math.min(...edges), Math.max(...edges)] };
        break;
      }
    }
    if (clipped) break;
  }
  if (clipped) {
    await visit(`#/experiments/${clipped.id}`, 'experiment');
    const fig = page.locator(`figure.chart[data-indicator="${clipped.k}"]`);
    const yMin = Number(await fig.getAttribute('data-y-min'));
    const yMax = Number(await fig.getAttribute('data-y-max'));
    check((clipped.lo === null || yMin >= clipped.lo - 1e-9) && (clipped.hi === null || yMax <= clipped.hi + 1e-9),
      `experiment ${clipped.id} ${clipped.k}: raw band ${clipped.raw.map((x) => x.toFixed(3)).join('…')}, the axis shows ${yMin}…${yMax} (range ${clipped.lo}…${clipped.hi})`);
    const summaryCell = await page.locator(`[data-testid="summary"] tbody tr`).allInnerTexts();
    log(`  (tables keep unclipped numbers: ${summaryCell.join(' | ').slice(0, 120)})`);
  } else check(false, 'found an experiment whose CI band leaves its indicator range');

  // -- 8: the list's filter counter counts the matches -------------------------------------------
  await visit('#/', 'experiments');
  await page.fill('input[aria-label="Name filter"]', 'alec');
  await page.waitForFunction(() => /matching/.test(document.querySelector('.toolbar .muted')?.textContent ?? ''), null, { timeout: 10_000 });
  await page.waitForTimeout(300);
  const counter = await page.locator('.toolbar > span.muted').first().textContent();
  const rowsShown = await page.locator('[data-testid="experiments-table"] tbody tr[data-id]').count();
  const want = (await apiJson(API, '/api/experiments?q=alec')).count;
  check(rowsShown === want && counter === `1–${want} of ${want} matching “alec”`, `filter "alec": ${rowsShown} rows, counter "${counter}" (server count ${want})`);
  await page.fill('input[aria-label="Name filter"]', '');
  await page.waitForFunction(() => !/matching/.test(document.querySelector('.toolbar .muted')?.textContent ?? ''), null, { timeout: 10_000 });

  // -- Build 4: the paper's protocol in one click -------------------------------------------------
  await page.click('[data-action="paper-protocol"]');
  const protocol = await Promise.all(['trials', 'steps', 'period'].map((k) => page.inputValue(`[name="${k}"]`)));
  check(protocol.join(' ') === '100 3000000 50000', `the form's paper-protocol button fills ${protocol.join(' / ')}`);
  // A running experiment's row has the widest cells (progress with an ETA, the Cancel button).
  const long = await apiJson(API, '/api/experiments', { method: 'POST', token: TOKEN, body: { preset: 'random', trials: 1, steps: 3_000_000, period: 50_000, name: 'a long run whose row carries a Cancel button' } });
  await page.locator(`tr[data-id="${long.id}"] [data-action="cancel"]`).waitFor({ timeout: 20_000 });
  await noOverflow('experiments');
  const cancelBox = await page.locator(`tr[data-id="${long.id}"] [data-action="cancel"]`).boundingBox();
  const wrapBox = await page.locator('[data-testid="experiments-table"]').evaluate((t) => t.closest('.table-wrap').getBoundingClientRect().toJSON());
  check(cancelBox && cancelBox.x + cancelBox.width <= wrapBox.x + wrapBox.width + 1, `the Cancel button of a running experiment is inside the table (${Math.round(cancelBox?.x + cancelBox?.width)} ≤ ${Math.round(wrapBox.x + wrapBox.width)})`);
  await apiJson(API, `/api/experiments/${long.id}/cancel`, { method: 'POST', token: TOKEN });

  // -- 7: experiments that cannot be tested together say why, before the tests --------------------
  await visit(`#/compare?ids=${ebii.id},${made.id}`, 'compare');
  const warn = await page.locator('[data-testid="compare-warnings"]').innerText();
  await page.locator(`[data-testid="verdicts"] tr[data-id="${made.id}"] td.not-tested`).waitFor({ timeout: 10_000 });
  const notTested = await page.locator(`[data-testid="verdicts"] tr[data-id="${made.id}"]`).innerText();
  check(/different trial lengths/.test(notTested) && /3,000,000/.test(notTested) && !/period counts differ/.test(notTested), `not tested, in words: "${notTested.replace(/\s+/g, ' ').slice(0, 140)}"`);
  check(/different worlds/.test(warn) && /gadanho2003/.test(warn), `the compare page warns visibly: "${warn.replace(/\s+/g, ' ').slice(0, 140)}"`);
  await noOverflow('compare-not-tested');

  // -- Build 3: "too few trials", not "same"; p at the floor is "< 1e-4" -----------------------------
  const r1 = await apiJson(API, '/api/experiments', { method: 'POST', token: TOKEN, body: { preset: 'random', trials: 2, steps: 2000, period: 500, seed: 1, name: 'few a' } });
  const r2 = await apiJson(API, '/api/experiments', { method: 'POST', token: TOKEN, body: { preset: 'random', trials: 2, steps: 2000, period: 500, seed: 2, name: 'few b' } });
  await waitDone(API, [r1.id, r2.id]);
  await visit(`#/compare?ids=${r1.id},${r2.id}`, 'compare', 'compare:tests');
  const few = await page.locator('[data-testid="verdicts"] .verdict').allTextContents();
  const fewTrials = await page.locator(`[data-testid="verdicts"] tr[data-id="${r2.id}"] td.num`).first().textContent();
  check(few.length === 4 && !few.includes('same') && few.includes('too few trials') && fewTrials === '2 vs 2', `2 vs 2 trials: verdicts ${few.join(', ')}; trials "${fewTrials}"`);
  await visit(`#/compare?ids=${ebii.id},${random.id}`, 'compare', 'compare:tests');
  const pvals = await page.locator('[data-testid="verdicts"] .pvals').allTextContents();
  check(pvals.some((p) => p.includes('< 1e-4')) && !pvals.some((p) => /(^|\s)0(\s|$)/.test(p.replace(/^p /, ' '))), `p-values at the floor read "< 1e-4": ${pvals.join(' | ')}`);

  // -- Build 2: twenty curves, twenty colours, a legend that toggles, the tests under 2 s warm ------
  const twenty = [ebii, ...[...imported.values()].filter((e) => e.id !== ebii.id)].map((e) => e.id);
  const tCold = Date.now();
  await visit(`#/compare?ids=${twenty.join(',')}`, 'compare', 'compare:tests', 180_000); // fills the server's cache
  const coldMs = Date.now() - tCold;
  await visit('#/', 'experiments');
  const t1 = Date.now();
  await visit(`#/compare?ids=${twenty.join(',')}`, 'compare', 'compare:tests');
  const warmMs = Date.now() - t1;
  log(`  (the 19 pairs' tests table: ${coldMs} ms cold, ${warmMs} ms warm, from navigation to drawn)`);
  const testRows = await page.locator('[data-testid="verdicts"] tbody tr').count();
  const verdictCells = await page.locator('[data-testid="verdicts"] td[data-indicator] .verdict').count();
  check(testRows === 19 && verdictCells >= 19 * 3 && warmMs < 2000, `20 experiments: 19 pairs against the baseline tested (${verdictCells} verdict cells) in ${warmMs} ms warm (< 2000)`);
  const legendColours = await page.$$eval('.legend .legend-item line', (ls) => ls.map((l) => l.getAttribute('stroke')));
  const curves = await page.$$eval('figure.chart', (fs) => fs.map((f) => f.dataset.curves));
  check(legendColours.length === 20 && new Set(legendColours).size === 20 && curves.every((c) => c === '20'), `20 curves on every chart (${curves.join(',')}) in 20 distinct colours`);
  const ink = await chartInk(page, legendColours);
  const inked = legendColours.filter((c) => Object.values(ink).some((k) => k.colours[c] > 20));
  check(inked.length === 20, `each of the 20 colours is drawn (${inked.length}/20 found in the canvases)`);
  await page.click('.legend button.legend-item >> nth=3');
  const hidden = await page.$$eval('figure.chart', (fs) => fs.map((f) => f.dataset.curves).join(','));
  await page.click('.legend button.legend-item >> nth=3');
  const shown = await page.$$eval('figure.chart', (fs) => fs.map((f) => f.dataset.curves).join(','));
  check(hidden === '19,19,19,19' && shown === '20,20,20,20', `the legend toggles a series on every chart (${hidden} → ${shown})`);
  await noOverflow('compare-20');

  // -- Build 1: the paper page, one click from the top bar ---------------------------------------
  await visit('#/', 'experiments');
  let n = await renderCount();
  await page.click('nav.nav a[data-route="paper"]');
  await waitRender(page, 'paper', n, 120_000);
  const headings = await page.locator('main .card-head h2').allTextContents();
  check(['Table 3', 'Table 4', 'Table 5'].every((t) => headings.some((x) => x.startsWith(t))), `paper page: ${headings.slice(0, 3).join(' | ')}`);
  const ebiiRow = await page.locator('table[data-table="3"] tr[data-preset="ebii"]').innerText();
  check(/EBII/.test(ebiiRow) && /0\.61 ± 0\.03/.test(ebiiRow) && /≠ paper/.test(ebiiRow), `Table 3's EBII row, ours beside the paper's, the gap marked: "${ebiiRow.replace(/\s+/g, ' ')}"`);
  const t4 = await page.locator('table[data-table="4"] tbody tr[data-preset]').count();
  const t5 = await page.locator('table[data-table="5"] tbody tr[data-preset]').count();
  const ends = await page.locator('[data-testid="end-states"] tbody tr').allInnerTexts();
  check(t4 === 10 && t5 === 8 && ends.length === 4 && ends.some((r) => /8 bumping, 15 moving/.test(r)), `Table 4 (${t4} rows, end states ${ends.length} rows beside the paper's counts) and Table 5 (${t5} rows)`);
  const tests = await page.locator('[data-testid="paper-tests"] tbody tr').count();
  const testVerdicts = new Set(await page.locator('[data-testid="paper-tests"] .verdict').allTextContents());
  const claims = await page.locator('[data-testid="claims"] > li').count();
  const claimVerdicts = new Set(await page.locator('[data-testid="claims"] .claim-verdict').allTextContents());
  check(tests >= 15 && [...testVerdicts].every((v) => ['different', 'same', 'inconclusive', 'too few trials'].includes(v)) && claims === 9 && [...claimVerdicts].every((v) => ['reproduced', 'not reproduced', 'inconclusive', 'not run'].includes(v)),
    `RANOVA verdicts (${tests} rows: ${[...testVerdicts].join(', ')}) and the 9 claims judged (${[...claimVerdicts].join(', ')})`);
  const headGap = await page.locator('[data-testid="paper-head"] [data-testid="gap-note"]').innerText();
  check(/energy: ours 0\.\d\d, paper 0\.61/.test(headGap), `paper page gap note: "${headGap.slice(0, 80)}…"`);
  const links = await page.locator('table[data-table="5"] th a[href^="#/experiments/"]').count();
  check(links === 8, `each table row links to its experiment (${links} in Table 5)`);
  // Warm: the server's cached page, measured in the browser.
  const warm = await page.evaluate(async () => {
    const t = performance.now();
    const r = await fetch('/api/paper');
    await r.json();
    return performance.now() - t;
  });
  check(warm < 1000, `the paper page's data warm in ${warm.toFixed(0)} ms (< 1000) for 20 experiments × 20 trials × 60 periods`);
  await noOverflow('paper');
  n = await renderCount();
  await page.click('[data-testid="paper-head"] a[href="#/notes"] >> nth=0');
  await page.locator('[data-testid="notes"] h3, [data-testid="notes"] h4').first().waitFor({ timeout: 10_000 });
  const notes = await page.locator('[data-testid="notes"]').innerText();
  check(/The budget/.test(notes) && /Where we differ/.test(notes), 'the reproduction notes open from the paper page');
  await noOverflow('notes');

  // -- 9: /docs works offline ---------------------------------------------------------------------
  await page.goto(`${dash.url}/docs`);
  await page.locator('.swagger-ui .opblock').first().waitFor({ timeout: 30_000 });
  const ops = await page.locator('.swagger-ui .opblock').count();
  const title = await page.locator('.swagger-ui .info .title').textContent();
  check(ops >= 15 && /ALEC Lab/.test(title), `/docs offline: Swagger UI shows "${title.trim()}" with ${ops} operations`);
  await noOverflow('docs');

  check(external.length === 0, `no request left this machine (${external.length}: ${external.slice(0, 3).join(', ')})`);
  check(errors.length === 0, `no page errors${errors.length ? `: ${errors.join(' | ')}` : ''}`);
} catch (err) {
  failures.push(String(err?.stack ?? err));
  console.error(err);
  await shot('issue18-failure.png').catch(() => {});
} finally {
  await browser.close();
  await dash.close();
}
log(failures.length ? `${failures.length} FAILED:\n  ${failures.join('\n  ')}` : 'all checks passed');
process.exit(failures.length ? 1 : 0);
