// Issue 15's dashboard half in Debian's headless Chromium against a real `alec serve`: a study
// (EBII at two temperatures + the random baseline) submitted over the API, its page opened while
// it runs (it follows the event stream to completed), then the Studies list and the study page:
// its table's visible rows and columns, sorting by a column, the link to each experiment, and one
// plot per indicator with a point and a CI bar per temperature; then a two-axis study's heat
// maps; the PNG export of a plot and of a heat map. Screenshots: $ALEC_SCREENSHOTS/issue15-studies.png, issue15-study.png and
// issue15-study-heatmap.png, issue15-study-search.png (a search's objective over its history and
// its best setting). Exit 0 = pass.
import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import { apiJson, checks, dashboardOrigin, launch, scriptEnv, waitDone } from './lib.mjs';

const { API, TOKEN, SHOTS } = scriptEnv();
const { check, failures } = checks();

/** Click the PNG button of the figure `selector` and check that a PNG of its plot downloads. */
async function pngExport(page, selector, name) {
  const [dl] = await Promise.all([page.waitForEvent('download'), page.click(`${selector} [data-action="png"]`)]);
  const bytes = readFileSync(await dl.path());
  check(bytes.subarray(1, 4).toString() === 'PNG' && bytes.length > 3000 && dl.suggestedFilename() === name,
    `PNG export ${dl.suggestedFilename()} (${bytes.length} bytes)`);
}

const study = await apiJson(API, '/api/studies', {
  method: 'POST',
  token: TOKEN,
  body: {
    name: 'EBII temperature', preset: 'ebii', trials: 2, steps: 4000, period: 2000, seed: 1,
    axes: [{ path: 'controller.qnet.temperature', values: [0.3, 0.05] }],
    baselines: ['random'], permutations: 200,
  },
});
const browser = await launch();
const dash = await dashboardOrigin(API);
const page = await browser.context.newPage();
const errors = [];
page.on('pageerror', (e) => errors.push(`pageerror: ${e.message}`));
try {
  // Opened while it runs, the study page follows it to the end by the event stream.
  await page.goto(`${dash.url}/#/studies/${study.id}`);
  await page.waitForSelector('#study-table');
  const first = await page.textContent('h1 .badge');
  check(first === 'queued' || first === 'running', `study page opened while ${first}`);
  await page.waitForSelector('h1 .badge[data-status="completed"]', { timeout: 300_000 });
  check(true, 'the study page shows completed without a reload');
  await waitDone(API, study.experiments, 10_000);
  const done = await apiJson(API, `/api/studies/${study.id}`);
  check(done.status === 'completed', `study completed (${done.status})`);

  await page.goto(`${dash.url}/#/studies`);
  await page.waitForSelector('#studies tbody tr[data-id]');
  const listed = await page.$$eval('#studies tbody tr', (rows) => rows.map((r) => [...r.cells].map((c) => c.textContent.trim())));
  check(listed.length === 1 && listed[0][1] === 'EBII temperature' && listed[0][3] === '3' && listed[0][4] === 'completed',
    `studies list shows the study: ${JSON.stringify(listed)}`);
  await page.screenshot({ path: join(SHOTS, 'issue15-studies.png'), fullPage: true });

  await page.click('#studies a');
  await page.waitForSelector('#study-table tbody tr');
  const table = () => page.$$eval('#study-table', ([t]) => ({
    head: [...t.tHead.rows[0].cells].map((c) => c.dataset.key),
    rows: [...t.tBodies[0].rows].filter((r) => r.offsetParent !== null).map((r) => Object.fromEntries([...r.cells].map((c) => [c.dataset.key, c.textContent.trim()]))),
  }));
  const t = await table();
  check(JSON.stringify(t.head.slice(0, 2)) === '["setting","controller.qnet.temperature"]', `columns start with setting, axis: ${t.head.slice(0, 3)}`);
  for (const name of ['energy', 'collisions', 'distance']) check(t.head.includes(name) && t.head.includes(`${name}:verdict`), `columns for ${name} and its verdict`);
  check(t.head.at(-1) === 'experiment', 'last column links the experiment');
  check(t.rows.length === 3, `3 visible rows (${t.rows.length})`);
  const byLabel = Object.fromEntries(t.rows.map((r) => [r.setting, r]));
  for (const s of done.settings) {
    const row = byLabel[s.label];
    const cell = s.indicators.energy;
    const want = `${cell.mean.toPrecision(3)} ± ${cell.ci95.toPrecision(2)}`;
    check(row && row.energy === want, `${s.label}: energy ${row?.energy} = API's ${want}`);
    check(row && row.experiment === `#${s.experiment_id}`, `${s.label}: links experiment ${s.experiment_id}`);
    const verdict = s.baseline ? 'baseline' : s.verdicts.energy;
    check(row && row['energy:verdict'] === verdict, `${s.label}: verdict ${row?.['energy:verdict']} = ${verdict}`);
  }
  check(t.rows.map((r) => r.setting).join('|') === 'ebii temperature=0.05|ebii temperature=0.3|random', `sorted by setting: ${t.rows.map((r) => r.setting)}`);
  await page.click('#study-table th[data-key="controller.qnet.temperature"]');
  const byT = (await table()).rows.map((r) => r['controller.qnet.temperature']);
  check(JSON.stringify(byT) === '["0.05","0.3","—"]', `sorted by temperature: ${byT}`);
  await page.click('#study-table th[data-key="controller.qnet.temperature"]');
  const byTdesc = (await table()).rows.map((r) => r['controller.qnet.temperature']);
  check(JSON.stringify(byTdesc) === '["0.3","0.05","—"]', `sorted by temperature, descending: ${byTdesc}`);

  const plots = await page.$$eval('#study-plots svg', (svgs) => svgs.map((s) => ({
    indicator: s.dataset.indicator,
    points: [...s.querySelectorAll('circle.point')].map((c) => [Number(c.dataset.x), Number(c.dataset.mean)]),
    bars: s.querySelectorAll('line.ci-bar').length,
    series: s.querySelectorAll('polyline.series').length,
  })));
  check(plots.length === done.indicators.length, `one plot per indicator (${plots.map((p) => p.indicator)})`);
  for (const p of plots) {
    const want = done.settings.filter((s) => !s.baseline).map((s) => [s.values['controller.qnet.temperature'], s.indicators[p.indicator].mean]).sort((a, b) => a[0] - b[0]);
    check(JSON.stringify(p.points) === JSON.stringify(want) && p.bars === 2 && p.series === 1, `${p.indicator}: points ${JSON.stringify(p.points)} with 2 CI bars`);
  }
  await pngExport(page, '#study-plots figure[data-indicator="energy"]', `study-${study.id}-energy.png`);
  await page.screenshot({ path: join(SHOTS, 'issue15-study.png'), fullPage: true });
  await page.click('#study-table td[data-key="experiment"] a');
  await page.waitForFunction(() => /#\/experiments\/\d+$/.test(location.hash));
  check(true, `experiment link opens ${await page.evaluate(() => location.hash)}`);

  // A two-axis study: one heat map per indicator, a cell per setting with its mean.
  const grid = await apiJson(API, '/api/studies', {
    method: 'POST',
    token: TOKEN,
    body: {
      name: 'EBII T × lr', preset: 'ebii', trials: 2, steps: 2000, period: 1000, seed: 2,
      axes: [{ path: 'controller.qnet.temperature', values: [0.05, 0.3] }, { path: 'controller.qnet.learning_rate', values: [0.01, 0.1] }],
      permutations: 100,
    },
  });
  await waitDone(API, grid.experiments, 300_000);
  const gridDone = await apiJson(API, `/api/studies/${grid.id}`);
  await page.goto(`${dash.url}/#/studies/${grid.id}`);
  await page.waitForSelector('#study-heatmaps svg');
  check((await page.$$('#study-plots')).length === 0, 'no line plots for two axes');
  const heads = await page.$$eval('#study-table th', (ths) => ths.map((t) => t.dataset.key));
  check(!heads.some((k) => k.endsWith(':verdict')), `no verdict columns without a baseline (${heads})`);
  const maps = await page.$$eval('#study-heatmaps svg', (svgs) => svgs.map((s) => ({
    indicator: s.dataset.indicator,
    cells: [...s.querySelectorAll('rect.heat-cell')].map((r) => [r.dataset.x, r.dataset.y, Number(r.dataset.mean)]),
  })));
  check(maps.length === gridDone.indicators.length, `one heat map per indicator (${maps.map((m) => m.indicator)})`);
  for (const m of maps) {
    const want = gridDone.settings.map((s) => [String(s.values['controller.qnet.temperature']), String(s.values['controller.qnet.learning_rate']), s.indicators[m.indicator].mean]);
    const key = (c) => `${c[0]}|${c[1]}`;
    const got = Object.fromEntries(m.cells.map((c) => [key(c), c[2]]));
    check(m.cells.length === 4 && want.every((w) => got[key(w)] === w[2]), `${m.indicator}: 4 cells with the API's means ${JSON.stringify(m.cells)}`);
  }
  const rows = await page.$$eval('#study-table tbody tr', (rs) => rs.length);
  check(rows === 4, `4 rows in the two-axis table (${rows})`);
  await pngExport(page, '#study-heatmaps figure[data-indicator="energy"]', `study-${grid.id}-energy-heatmap.png`);
  await page.screenshot({ path: join(SHOTS, 'issue15-study-heatmap.png'), fullPage: true });

  // A search (3 trials, seeded TPE): the objective over its history, infeasible trials and the
  // best marked, and the best feasible setting with its CI.
  const search = await apiJson(API, '/api/studies', {
    method: 'POST',
    token: TOKEN,
    body: {
      name: 'EBII search', preset: 'ebii', trials: 2, steps: 4000, period: 2000, seed: 1,
      search: { n: 3, objective: 'maximize energy; collisions <= 12', seed: 5, startup: 2,
        ranges: [{ path: 'controller.qnet.temperature', low: 0.02, high: 0.5, log: true }] },
    },
  });
  check(search.settings.length === 1 && search.search.history.length === 0, `a search starts with its first trial (${search.settings.length})`);
  await page.goto(`${dash.url}/#/studies/${search.id}`);
  await page.waitForSelector('#search-best');
  await page.waitForSelector('h1 .badge[data-status="completed"]', { timeout: 300_000 });
  const found = await apiJson(API, `/api/studies/${search.id}`);
  check(found.status === 'completed' && found.search.history.length === 3, `search completed with 3 trials (${found.status}, ${found.search.history.length})`);
  const plotted = await page.$$eval('#search-plot .search-point', (els) => els.map((e) => ({
    number: Number(e.dataset.number), objective: Number(e.dataset.objective), feasible: e.dataset.feasible === 'true',
    shape: e.tagName, best: e.classList.contains('best'),
  })));
  const wantPts = found.search.history.filter((t) => t.objective !== null).map((t) => ({
    number: t.number, objective: t.objective, feasible: t.feasible, shape: t.feasible ? 'circle' : 'rect',
    best: found.search.best?.number === t.number,
  }));
  check(plotted.length === 3 && JSON.stringify(plotted) === JSON.stringify(wantPts), `search plot: ${JSON.stringify(plotted)} = API's ${JSON.stringify(wantPts)}`);
  const infeasible = await page.$$eval('#search-plot .search-point.infeasible', (els) => els.length);
  check(infeasible === found.search.history.filter((t) => !t.feasible).length, `${infeasible} infeasible point(s) marked as hollow squares`);
  const bestText = (await page.textContent('#search-best')).trim();
  const b = found.search.best;
  const wantBest = b
    ? [`#${b.number} temperature=${b.values['controller.qnet.temperature'].toPrecision(4)}`,
      `${b.objective.mean.toPrecision(3)} ± ${b.objective.ci95.toPrecision(2)} (n = 2)`, `experiment #${b.experiment_id}`]
    : ['no feasible setting yet'];
  check(bestText.startsWith('Best feasible setting: ') && wantBest.every((w) => bestText.includes(w)), `best setting text "${bestText}" has ${JSON.stringify(wantBest)}`);
  check((await page.$$('#search-plot .best-mark')).length === (b ? 1 : 0), 'the best point is ringed');
  const searchRows = await page.$$eval('#study-table tbody tr', (rs) => rs.map((r) => r.dataset.label));
  check(searchRows.length === 3 && searchRows.every((l, i) => l.startsWith(`#${i} temperature=`)), `search table rows ${searchRows}`);
  await pngExport(page, '#search-plot figure', `study-${search.id}-search.png`);
  await page.screenshot({ path: join(SHOTS, 'issue15-study-search.png'), fullPage: true });
} finally {
  await browser.close();
  await dash.close();
}
check(errors.length === 0, `no page errors ${errors.join('; ')}`);
if (failures.length) {
  console.error(`${failures.length} failure(s):\n  ${failures.join('\n  ')}`);
  process.exit(1);
}
