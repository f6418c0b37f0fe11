// Compare two or more experiments: overlaid curves with bands, the summary in the layout of the
// paper's Tables 3-5 with the paper's values beside ours, and RANOVA verdicts of each experiment
// against the first (the baseline).
import {
  api,
  controllerName,
  type CompareCheck,
  type CompareResponse,
  type Curves,
  type Experiment,
  type ExperimentPage,
  type Summary,
} from '../api';
import { CATEGORICAL_20, controllerColor, DASHES, PRESET_COLOUR_LIMIT } from '../colors';
import { chartGrid, type ChartGrid, type CurveSource } from '../curves';
import { card, clear, controllerSwatch, csvButton, errorBox, h, statusBadge } from '../dom';
import { INDICATORS, LAB, rowFor, tableHeading, type PaperCell, type PaperTable } from '../paper';
import { measureRender } from '../perf';
import { digitsFor, fmtMeanCi, fmtP } from '../stats';
import type { Page } from './page';

interface Item {
  exp: Experiment;
  curves: Curves;
  summary: Summary;
  label: string;
  color: string;
  dash?: number[];
}

/** Comparisons in flight at once (the server runs them in its thread pool). */
const TEST_CONCURRENCY = 4;

export function parseIds(q: string | null): number[] {
  const out: number[] = [];
  for (const part of (q ?? '').split(',')) {
    const n = Number(part.trim());
    if (Number.isInteger(n) && n > 0 && !out.includes(n)) out.push(n);
  }
  return out;
}

/**
 * Colour per controller (lab/report.py's) while at most PRESET_COLOUR_LIMIT different
 * controllers are compared; a repeated controller, or more experiments than that, get
 * CATEGORICAL_20's colours by position instead, so every curve stays distinguishable.
 */
export function styleItems(exps: Experiment[]): { color: string; dash?: number[] }[] {
  const names = exps.map(controllerName);
  const byPreset = new Set(names).size === names.length && names.length <= PRESET_COLOUR_LIMIT;
  return names.map((name, i) =>
    byPreset
      ? { color: controllerColor(name) }
      : { color: CATEGORICAL_20[i % CATEGORICAL_20.length], dash: DASHES[Math.floor(i / CATEGORICAL_20.length) % DASHES.length] });
}

function ours(item: Item, k: string): HTMLElement {
  const s = item.summary.indicators[k];
  return h('td', { class: 'ours', 'data-csv': JSON.stringify([s?.mean ?? '', s?.ci95 ?? '']) }, fmtMeanCi(s?.mean, s?.ci95, digitsFor(s?.ci95)));
}

function paperTd(cell: PaperCell | undefined): HTMLElement {
  if (!cell) return h('td', { class: 'paper muted', 'data-csv': JSON.stringify(['', '']) }, '—');
  if ('text' in cell) return h('td', { class: 'paper', 'data-csv': JSON.stringify([cell.text, '']) }, cell.text);
  return h('td', { class: 'paper', 'data-csv': JSON.stringify([cell.mean, cell.ci95]) }, fmtMeanCi(cell.mean, cell.ci95));
}

/** The item's colour on the page (its curve's), which is not always its preset colour. */
function swatch(item: Item): HTMLElement {
  return h('span', { class: 'swatch', style: `background:${item.color}`, 'aria-hidden': 'true' });
}

function nameCell(item: Item, label?: string): HTMLElement {
  return h('th', { scope: 'row', 'data-csv': label ? `${label} (${item.label})` : item.label },
    swatch(item), ' ', label ?? item.label,
    label ? h('div', { class: 'muted small' }, item.label) : null);
}

/** One of the paper's tables with a row per compared experiment that reproduces one of its rows. */
export function paperTable(table: PaperTable, items: Item[]): HTMLTableElement | null {
  const matched: { section: string; label: string; cells: Record<string, PaperCell>; item: Item }[] = [];
  for (const row of table.rows)
    for (const item of items) {
      const preset = item.exp.preset;
      if (!preset) continue;
      // Its own row, or a row the paper says is the same controller (when that one was not run).
      const own = row.preset === preset;
      const equiv = row.equivalent.includes(preset) && !items.some((i) => i.exp.preset === row.preset) && rowFor(table, preset) === row;
      if (own || equiv) matched.push({ section: row.section, label: row.label, cells: row.cells, item });
    }
  if (!matched.length) return null;
  const head = h('tr', null, h('th', { scope: 'col' }, 'Controller'),
    table.indicators.map((k) => [
      h('th', { scope: 'col', class: 'ours', 'data-csv': JSON.stringify([`${k} mean`, `${k} ci95`]) }, `${tableHeading(k)} — ours`),
      h('th', { scope: 'col', class: 'paper', 'data-csv': JSON.stringify([`${k} paper mean`, `${k} paper ci95`]) }, 'paper'),
    ]));
  const body = h('tbody');
  let section = '';
  for (const m of matched) {
    if (m.section && m.section !== section) {
      section = m.section;
      body.append(h('tr', { class: 'section', 'data-csv-skip': true }, h('th', { colspan: 1 + 2 * table.indicators.length }, section)));
    }
    body.append(h('tr', { 'data-id': m.item.exp.id }, nameCell(m.item, m.label),
      table.indicators.map((k) => [ours(m.item, k), paperTd(m.cells[k])])));
  }
  return h('table', { class: 'grid paper-table', 'data-table': table.number }, h('thead', null, head), body);
}

function otherTable(items: Item[]): HTMLTableElement | null {
  if (!items.length) return null;
  return h('table', { class: 'grid paper-table', 'data-table': 'other' },
    h('thead', null, h('tr', null, h('th', { scope: 'col' }, 'Controller'),
      INDICATORS.map((k) => h('th', { scope: 'col', 'data-csv': JSON.stringify([`${k} mean`, `${k} ci95`]) }, tableHeading(k))))),
    h('tbody', null, items.map((it) => h('tr', { 'data-id': it.exp.id }, nameCell(it), INDICATORS.map((k) => ours(it, k))))));
}

/** What the compare page knows of a pair before, or instead of, its tests. */
export type PairResult = CompareResponse | Error | { notTested: string[] };

/** One row per experiment tested against the baseline, one cell per indicator. */
function verdictTable(items: Item[], results: Map<number, PairResult>): HTMLTableElement {
  const base = items[0];
  const cols = INDICATORS;
  const rows = items.slice(1).map((it) => {
    const r = results.get(it.exp.id);
    const name = h('th', { scope: 'row', 'data-csv': it.label }, swatch(it), ' ', it.label);
    if (r && 'notTested' in r)
      return h('tr', { 'data-id': it.exp.id, class: 'not-tested' }, name,
        h('td', { colspan: cols.length + 2, class: 'not-tested' },
          h('strong', null, 'Not tested: '), `${r.notTested.join('; ')}.`));
    if (!r || r instanceof Error)
      return h('tr', { 'data-id': it.exp.id }, name,
        h('td', { colspan: cols.length + 2, class: r ? 'error-text' : 'muted' }, r ? r.message : 'running the tests…'));
    const any = Object.values(r.indicators)[0];
    return h('tr', { 'data-id': it.exp.id }, name,
      cols.map((k) => {
        const c = r.indicators[k];
        if (!c) return h('td', { class: 'muted', 'data-csv': JSON.stringify(['', '', '', '', '']) }, '—');
        return h('td', {
          class: 'test', 'data-indicator': k,
          title: `two-way ANOVA: p(controller) ${fmtP(c.anova_p_controller)}, p(interaction) ${fmtP(c.anova_p_interaction)}; F ${c.f_controller?.toFixed(2) ?? '—'} / ${c.f_interaction?.toFixed(2) ?? '—'}${c.verdict === 'too few trials' ? `; nothing rejected, but "same" needs at least 10 trials per side (here ${c.n.join(' and ')})` : ''}`,
          'data-csv': JSON.stringify([c.verdict, c.ranova_p_controller, c.ranova_p_interaction, c.anova_p_controller, c.anova_p_interaction]),
        },
        h('span', { class: `verdict verdict-${c.verdict.replace(/ /g, '-')}` }, c.verdict),
        h('div', { class: 'pvals' }, `p ${fmtP(c.ranova_p_controller, c.permutations)} · ${fmtP(c.ranova_p_interaction, c.permutations)}`));
      }),
      h('td', { class: 'num', title: 'complete trials that entered the tests: baseline vs this one' }, any ? `${any.n[0]} vs ${any.n[1]}` : ''),
      h('td', { class: 'num' }, any ? String(any.periods) : ''));
  });
  return h('table', { class: 'grid verdicts', 'data-testid': 'verdicts' },
    h('thead', null, h('tr', null,
      h('th', { scope: 'col' }, `vs baseline ${base.label}`),
      cols.map((k) => h('th', {
        scope: 'col', title: 'verdict; RANOVA p of the controller effect · of the controller × period interaction',
        'data-csv': JSON.stringify([`${k} verdict`, `${k} ranova p controller`, `${k} ranova p interaction`, `${k} anova p controller`, `${k} anova p interaction`]),
      }, tableHeading(k))),
      h('th', { scope: 'col', class: 'num' }, 'Trials'),
      h('th', { scope: 'col', class: 'num' }, 'Periods'))),
    h('tbody', null, rows));
}

/** The picker: every listed experiment with a checkbox, the baseline marked (`go` navigates). */
function pickerTable(list: Experiment[], ids: number[], go: (next: number[]) => void): HTMLElement[] {
  const rows = list.map((e) => {
    const box = h('input', { type: 'checkbox', checked: ids.includes(e.id), 'aria-label': `compare experiment ${e.id}` });
    box.addEventListener('change', () => go(box.checked ? [...ids, e.id] : ids.filter((x) => x !== e.id)));
    const pos = ids.indexOf(e.id);
    return h('tr', { class: pos === 0 ? 'baseline' : null, 'data-id': e.id },
      h('td', null, box),
      h('td', { class: 'num' }, String(e.id)),
      h('td', null, controllerSwatch(controllerName(e)), ' ', h('a', { href: `#/experiments/${e.id}` }, e.name)),
      h('td', null, controllerName(e)),
      h('td', null, statusBadge(e.status)),
      h('td', { class: 'num' }, `${e.spec.trials} × ${e.spec.steps.toLocaleString('en-US')}`),
      h('td', null, pos === 0 ? h('strong', null, 'baseline') : pos > 0
        ? h('button', { class: 'btn small', type: 'button', onclick: () => go([e.id, ...ids.filter((x) => x !== e.id)]) }, 'make baseline') : ''));
  });
  return [
    h('p', { class: 'muted small' }, 'Tick two or more experiments. Each is tested against the baseline (the first picked). Only complete trials enter the tests.'),
    h('div', { class: 'table-wrap scroll' }, h('table', { class: 'grid compact' },
      h('thead', null, h('tr', null, ['', 'ID', 'Name', 'Controller', 'Status', 'Trials × steps', ''].map((c) => h('th', null, c)))),
      h('tbody', null, rows))),
  ];
}

/** Each experiment (from the picker's listing when it has it), its curves and summary, styled. */
async function loadItems(ids: number[], listing: Promise<ExperimentPage>): Promise<Item[]> {
  const known = listing.catch(() => null);
  const loaded = await Promise.all(ids.map(async (id) => {
    const exp = known.then((k) => k?.data.find((e) => e.id === id) ?? api.getExperiment(id));
    const [e, curves, summary] = await Promise.all([exp, api.getCurves(id), api.getSummary(id)]);
    return { exp: e, curves, summary };
  }));
  const styles = styleItems(loaded.map((l) => l.exp));
  return loaded.map((l, i) => ({ ...l, label: `#${l.exp.id} ${l.exp.name}`, ...styles[i] }));
}

/** The tests, baseline vs each other experiment not in `results` yet, TEST_CONCURRENCY at a
 * time; each outcome (or error) goes into `results`. Stops taking new ones once `alive()` is false. */
function runTests(items: Item[], results: Map<number, PairResult>, permutations: number, alive: () => boolean): Promise<void[]> {
  const queue = items.slice(1).filter((it) => !results.has(it.exp.id));
  const worker = async () => {
    for (let it = queue.shift(); it && alive(); it = queue.shift()) {
      try {
        const r = await api.compare({ experiments: [items[0].exp.id, it.exp.id], permutations, seed: 0 });
        results.set(it.exp.id, r);
      } catch (err) {
        results.set(it.exp.id, err as Error);
      }
    }
  };
  return Promise.all(Array.from({ length: TEST_CONCURRENCY }, worker));
}

/** The paper's tables with a row for some experiment, then the other experiments in one table. */
function summaryTables(items: Item[]): { title: string; el: HTMLTableElement }[] {
  const tables: { title: string; el: HTMLTableElement }[] = [];
  const inPaper = new Set<number>();
  for (const t of LAB.tables) {
    const el = paperTable(t, items);
    if (!el) continue;
    el.querySelectorAll<HTMLElement>('tr[data-id]').forEach((tr) => inPaper.add(Number(tr.dataset.id)));
    tables.push({ title: `Table ${t.number}: ${t.caption}`, el });
  }
  const other = otherTable(items.filter((i) => !inPaper.has(i.exp.id)));
  if (other) tables.push({ title: inPaper.size ? 'Other experiments (no paper row)' : 'Summary', el: other });
  return tables;
}

/** How the experiments differ besides the controller, if they do. */
function warningsBox(warnings: string[], base: Item): HTMLElement | null {
  return warnings.length ? h('div', { class: 'alert warn', role: 'alert', 'data-testid': 'compare-warnings' },
    h('strong', null, `These experiments differ besides the controller (baseline ${base.label}):`),
    h('ul', null, warnings.map((w) => h('li', null, w)))) : null;
}

/** The summary card: each table with its CSV button. */
function summaryCard(items: Item[], tables: { title: string; el: HTMLTableElement }[], ids: number[]): HTMLElement {
  const s0 = items[0].summary;
  return card(['Summary beside the paper ', h('span', { class: 'muted small' }, `each trial's mean over its last ${s0.last_steps.toLocaleString('en-US')} steps; mean ± 95 % CI across trials`)],
    tables.map((t, i) => h('div', { class: 'paper-block' },
      h('div', { class: 'paper-block-head' }, h('h3', null, t.title), csvButton(`compare-${ids.join('-')}-${i + 1}.csv`, () => t.el)),
      h('div', { class: 'table-wrap' }, t.el))), [], { 'data-testid': 'paper-tables' });
}

export const comparePage: Page = (root, route) => {
  let alive = true;
  let ids = parseIds(route.query.get('ids'));
  const permutations = Number(route.query.get('permutations')) || 10_000;
  let grid: ChartGrid | null = null;

  const go = (next: number[], perms = permutations) => {
    location.hash = `#/compare?ids=${next.join(',')}${perms !== 10_000 ? `&permutations=${perms}` : ''}`;
  };

  // -- picker -----------------------------------------------------------------------------------
  const pickerSlot = h('div', { class: 'picker' }, h('p', { class: 'muted' }, 'Loading experiments…'));
  const permInput = h('input', { type: 'number', min: 1, max: 100_000, step: 1000, value: permutations, 'aria-label': 'RANOVA permutations' });
  permInput.addEventListener('change', () => go(ids, Math.max(1, Number(permInput.value) || 10_000)));
  const picker = card('Experiments to compare', pickerSlot, [h('label', { class: 'small' }, 'RANOVA permutations ', permInput)], { class: 'card picker-card' });

  const resultsSlot = h('div');
  clear(root, h('nav', { class: 'crumbs' }, h('a', { href: '#/' }, 'Experiments'), ' / compare'), picker, resultsSlot);

  // The picker's list doubles as the experiments' records (one request instead of one each).
  const listing = api.listExperiments({ limit: 200 });
  listing.then((page) => {
    if (alive) clear(pickerSlot, pickerTable(page.data, ids, (next) => go(next)));
  }, (err: Error) => alive && clear(pickerSlot, errorBox(err.message)));

  if (ids.length < 2) {
    clear(resultsSlot, h('p', { class: 'muted' }, ids.length ? 'Pick at least one more experiment.' : 'Pick at least two experiments.'));
    return () => {
      alive = false;
    };
  }

  // -- data + render ------------------------------------------------------------------------------
  clear(resultsSlot, h('p', { class: 'muted' }, `Loading ${ids.length} experiments…`));
  (async () => {
    let items: Item[];
    // Before any test: which experiments cannot be tested against the baseline, and why (asked
    // for at once, beside the curves).
    const checking = api.compareCheck(ids);
    checking.catch(() => {}); // awaited below; an early rejection is not unhandled
    try {
      items = await loadItems(ids, listing);
    } catch (err) {
      if (alive) clear(resultsSlot, errorBox(`Could not load the experiments: ${(err as Error).message}`));
      return;
    }
    if (!alive) return;
    ids = items.map((i) => i.exp.id);
    const results = new Map<number, PairResult>();
    let check: CompareCheck;
    try {
      check = await checking;
    } catch (err) {
      if (alive) clear(resultsSlot, errorBox(`Could not check the experiments: ${(err as Error).message}`));
      return;
    }
    if (!alive) return;
    for (const p of check.pairs) if (!p.testable) results.set(p.experiment, { notTested: [...p.problems, ...p.warnings] });
    // The tests start before the charts are drawn: a cold test is CPU-bound on the server, a
    // cached one a lookup.
    const testing = runTests(items, results, permutations, () => alive);
    const warnings = check.pairs.flatMap((p) => [...(p.testable ? [] : p.problems), ...p.warnings]);
    const verdictSlot = h('div', { class: 'table-wrap' });
    let verdictEl: HTMLTableElement | null = null;

    await measureRender('compare', () => {
      const chartsSlot = h('div');
      const tables = summaryTables(items);
      verdictEl = verdictTable(items, results);
      clear(verdictSlot, verdictEl);
      clear(resultsSlot,
        warningsBox(warnings, items[0]),
        card('Learning curves', chartsSlot, [], { 'data-testid': 'curves' }),
        summaryCard(items, tables, ids),
        card(['Statistical tests ', h('span', { class: 'muted small' }, `each experiment against the baseline: verdict, then RANOVA p (${permutations.toLocaleString('en-US')} permutations) of the controller effect · of the controller × period interaction (hover for two-way ANOVA); paper §5.3: different iff both p < 0.0001, same iff neither p < 0.05`)],
          verdictSlot, [csvButton(`compare-${ids.join('-')}-tests.csv`, () => verdictEl)], { 'data-testid': 'tests' }));
      const sources: CurveSource[] = items.map((i) => ({ label: i.label, color: i.color, dash: i.dash, curves: i.curves }));
      grid = chartGrid(chartsSlot, sources, `compare-${ids.join('-')}`, Math.max(...items.map((i) => i.exp.spec.steps)));
    }, { experiments: items.length });

    await testing;
    if (!alive) return;
    await measureRender('compare:tests', () => {
      verdictEl = verdictTable(items, results);
      clear(verdictSlot, verdictEl);
    }, { comparisons: items.length - 1 });
  })();

  return () => {
    alive = false;
    grid?.destroy();
  };
};
