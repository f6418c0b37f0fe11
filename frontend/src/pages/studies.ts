// #/studies: the studies (sweeps); #/studies/ID: one study's table (one row per setting: axis
// values, each indicator's mean ± 95 % CI, the verdict against the baseline, the experiment),
// sortable by any column; for a one-axis study each indicator against the axis value with CI
// bars, for a two-axis study a heat map per indicator. A running study's page follows its
// experiments' events. For a search, the objective over its history (infeasible trials and the
// best marked) and the best feasible setting with its CI. Every plot and heat map has a PNG button; the table a CSV one.
import { api, eventsUrl, TERMINAL, type Study, type StudySetting } from '../api';
import { card, clear, csvButton, h, statusBadge } from '../dom';
import { indicatorRange, indicatorTitle } from '../paper';
import { subscribe, type Subscription } from '../sse';
import { band } from '../stats';
import { pngFigure } from '../svgpng';
import type { Page } from './page';

const SVG = 'http://www.w3.org/2000/svg';

function fmt(x: number | null | undefined, digits = 3): string {
  return x === null || x === undefined ? '—' : x.toPrecision(digits);
}

function valueText(v: unknown): string {
  return typeof v === 'string' ? v : JSON.stringify(v);
}

export const studiesPage: Page = (root) => {
  let alive = true;
  const body = h('tbody');
  root.append(
    h('h1', null, 'Studies'),
    h('p', { class: 'muted' }, 'A study varies fields of an experiment (', h('code', null, 'alec sweep'),
      ' or POST /api/studies) and tests each setting against a baseline.'),
    h('div', { class: 'table-wrap' }, h('table', { class: 'grid', id: 'studies' },
      h('thead', null, h('tr', null, ...['id', 'name', 'axes', 'experiments', 'status', 'progress'].map((c) => h('th', null, c)))),
      body)),
  );
  void api.listStudies().then((page) => {
    if (!alive) return;
    clear(body, page.data.map((s) => h('tr', { 'data-id': s.id },
      h('td', null, String(s.id)),
      h('td', null, h('a', { href: `#/studies/${s.id}` }, s.name)),
      h('td', null, s.axes.join(', ')),
      h('td', null, String(s.settings)),
      h('td', null, statusBadge(s.status)),
      h('td', null, `${Math.round(s.progress * 100)} %`))));
    if (!page.data.length) clear(body, h('tr', null, h('td', { colspan: 6 }, 'No studies yet.')));
  });
  return () => { alive = false; };
};

interface Column {
  key: string;
  title: string;
  value: (s: StudySetting) => number | string | null;
  cell: (s: StudySetting) => Node | string;
}

function columns(study: Study): Column[] {
  const cols: Column[] = [{ key: 'setting', title: 'setting', value: (s) => s.label, cell: (s) => s.label }];
  for (const axis of study.axes) {
    const v = (s: StudySetting) => (axis in s.values ? (s.values[axis] as number | string) : null);
    cols.push({ key: axis, title: axis.split('.').pop() ?? axis, value: v, cell: (s) => (v(s) === null ? '—' : valueText(v(s))) });
  }
  for (const name of study.indicators) {
    cols.push({
      key: name, title: `${indicatorTitle(name)} ± CI`,
      value: (s) => s.indicators[name]?.mean ?? null,
      cell: (s) => {
        const c = s.indicators[name];
        return c ? `${fmt(c.mean)} ± ${fmt(c.ci95, 2)}` : '—';
      },
    });
    if (study.baseline) cols.push({
      key: `${name}:verdict`, title: 'verdict',
      value: (s) => s.verdicts[name] ?? null,
      cell: (s) => {
        const v = s.verdicts[name];
        return v ? h('span', { class: `verdict verdict-${v.replace(/ /g, '-')}` }, v) : s.baseline ? 'baseline' : '—';
      },
    });
  }
  cols.push({
    key: 'experiment', title: 'experiment', value: (s) => s.experiment_id ?? null,
    cell: (s) => (s.experiment_id ? h('a', { href: `#/experiments/${s.experiment_id}` }, `#${s.experiment_id}`) : '—'),
  });
  return cols;
}

function sortedTable(study: Study): HTMLElement {
  const cols = columns(study);
  let by = 'setting';
  let dir = 1;
  const body = h('tbody');
  const head = h('tr');
  const render = () => {
    const col = cols.find((c) => c.key === by) ?? cols[0];
    const rows = [...study.settings].sort((a, b) => {
      const x = col.value(a), y = col.value(b);
      if (x === y) return 0;
      if (x === null) return 1;
      if (y === null) return -1;
      return (x < y ? -1 : 1) * dir;
    });
    clear(head, cols.map((c) => h('th', {
      'data-key': c.key, class: 'sortable', title: c.key.endsWith(':verdict') ? `${c.key.split(':')[0]}: the paper's test (RANOVA + §5.3) against the baseline` : null, 'aria-sort': c.key === by ? (dir > 0 ? 'ascending' : 'descending') : null,
      onclick: () => { dir = by === c.key ? -dir : 1; by = c.key; render(); },
    }, c.title + (c.key === by ? (dir > 0 ? ' ▲' : ' ▼') : ''))));
    clear(body, rows.map((s) => h('tr', { 'data-label': s.label }, cols.map((c) => h('td', { 'data-key': c.key }, c.cell(s))))));
  };
  render();
  return h('div', { class: 'table-wrap' }, h('table', { class: 'grid compact', id: 'study-table' }, h('thead', null, head), body));
}

/** An empty W × H plot for `indicator` and a function adding an SVG element to it. */
function canvas(W: number, H: number, indicator: string) {
  const svg = document.createElementNS(SVG, 'svg');
  svg.setAttribute('viewBox', `0 0 ${W} ${H}`);
  svg.setAttribute('width', String(W));
  svg.setAttribute('height', String(H));
  svg.dataset.indicator = indicator;
  const add = (tag: string, attrs: Record<string, string | number>, text?: string) => {
    const el = document.createElementNS(SVG, tag);
    for (const [k, v] of Object.entries(attrs)) el.setAttribute(k, String(v));
    if (text !== undefined) el.textContent = text;
    svg.appendChild(el);
    return el;
  };
  return { svg, add };
}

/** The best feasible setting of a search so far, with the objective's mean ± CI. */
function searchBest(study: Study): HTMLElement | null {
  const search = study.search;
  if (!search) return null;
  const best = search.best;
  const text = best
    ? [`#${best.number} `, h('strong', null, Object.entries(best.values).map(([k, v]) => `${k.split('.').pop()}=${typeof v === 'number' ? v.toPrecision(4) : valueText(v)}`).join(' ')),
      ` · ${indicatorTitle(search.indicator)} ${fmt(best.objective.mean)} ± ${fmt(best.objective.ci95, 2)} (n = ${best.objective.n})`,
      best.experiment_id ? [' · ', h('a', { href: `#/experiments/${best.experiment_id}` }, `experiment #${best.experiment_id}`)] : '']
    : [search.history.length ? 'no feasible setting yet' : 'no trial has completed yet'];
  return h('p', { id: 'search-best' }, 'Best feasible setting: ', ...text.flat());
}

/** A search's objective over its history: trial number across, the objective up; an infeasible
 * trial is a hollow red square, the best feasible one a larger ringed point. */
function searchPlot(study: Study): HTMLElement | null {
  const search = study.search;
  if (!search) return null;
  const pts = search.history.filter((t) => t.objective !== null);
  const wrap = h('div', { class: 'study-plots', id: 'search-plot' });
  if (!pts.length) return wrap;
  const W = 480, H = 240, L = 56, R = 14, T = 26, B = 34, PAD = 16;
  const ys = pts.map((t) => t.objective as number);
  let [y0, y1] = [Math.min(...ys), Math.max(...ys)];
  if (y0 === y1) { y0 -= 1; y1 += 1; }
  const pad = (y1 - y0) * 0.08;
  [y0, y1] = [y0 - pad, y1 + pad];
  const n = Math.max(search.n - 1, 1);
  const sx = (x: number) => L + PAD + (x / n) * (W - L - R - 2 * PAD);
  const sy = (y: number) => T + (1 - (y - y0) / (y1 - y0)) * (H - T - B);
  const { svg, add } = canvas(W, H, search.indicator);
  add('text', { x: W / 2, y: 14, 'text-anchor': 'middle', class: 'plot-title', 'font-size': 12, 'font-weight': 600 }, `${search.direction} ${indicatorTitle(search.indicator)} over the search`);
  add('line', { x1: L, y1: H - B, x2: W - R, y2: H - B, stroke: '#888' });
  add('line', { x1: L, y1: T, x2: L, y2: H - B, stroke: '#888' });
  add('text', { x: L - 4, y: sy(y1) + 4, 'text-anchor': 'end', 'font-size': 10 }, fmt(y1, 3));
  add('text', { x: L - 4, y: sy(y0), 'text-anchor': 'end', 'font-size': 10 }, fmt(y0, 3));
  add('text', { x: (L + W - R) / 2, y: H - 4, 'text-anchor': 'middle', 'font-size': 10 }, 'search trial');
  for (const t of pts) {
    const [x, y] = [sx(t.number), sy(t.objective as number)];
    const data = { 'data-number': t.number, 'data-objective': t.objective as number, 'data-feasible': String(t.feasible) };
    const best = search.best?.number === t.number;
    if (best) add('circle', { cx: x, cy: y, r: 8, fill: 'none', stroke: '#e0a000', 'stroke-width': 2, class: 'best-mark' });
    if (t.feasible) add('circle', { cx: x, cy: y, r: 4, fill: '#3a7bd5', class: `search-point feasible${best ? ' best' : ''}`, ...data });
    else add('rect', { x: x - 4, y: y - 4, width: 8, height: 8, fill: 'none', stroke: '#c0392b', 'stroke-width': 1.5, class: 'search-point infeasible', ...data });
    add('text', { x, y: H - B + 14, 'text-anchor': 'middle', 'font-size': 10 }, String(t.number));
  }
  wrap.appendChild(pngFigure(svg, `study-${study.id}-search.png`, 'the search plot'));
  wrap.appendChild(h('p', { class: 'muted' }, '● feasible · □ infeasible (a constraint not met) · ringed: the best feasible'));
  return wrap;
}

/** Each indicator against a numeric axis value: mean with its 95 % CI bar, one small plot each. */
function axisPlots(study: Study): HTMLElement | null {
  if (study.axes.length !== 1) return null;
  const axis = study.axes[0];
  const points = study.settings.filter((s) => typeof s.values[axis] === 'number');
  if (!points.length) return null;
  const wrap = h('div', { class: 'study-plots', id: 'study-plots' });
  for (const name of study.indicators) {
    const pts = points
      .map((s) => ({ x: s.values[axis] as number, c: s.indicators[name] }))
      .filter((p) => p.c && p.c.mean !== null)
      .sort((a, b) => a.x - b.x);
    if (!pts.length) continue;
    const W = 320, H = 200, L = 50, R = 10, T = 26, B = 30, PAD = 16;
    const xs = pts.map((p) => p.x);
    const means = pts.map((p) => p.c!.mean ?? 0);
    const edges = band(means, pts.map((p) => p.c!.ci95 ?? 0), indicatorRange(name));
    const lo = edges.lower.map((v, i) => v ?? means[i]);
    const hi = edges.upper.map((v, i) => v ?? means[i]);
    const [x0, x1] = [Math.min(...xs), Math.max(...xs)];
    let [y0, y1] = [Math.min(...lo), Math.max(...hi)];
    if (y0 === y1) { y0 -= 1; y1 += 1; }
    const sx = (x: number) => (x1 === x0 ? (L + W - R) / 2 : L + PAD + ((x - x0) / (x1 - x0)) * (W - L - R - 2 * PAD));
    const sy = (y: number) => T + (1 - (y - y0) / (y1 - y0)) * (H - T - B);
    const { svg, add } = canvas(W, H, name);
    add('text', { x: W / 2, y: 14, 'text-anchor': 'middle', class: 'plot-title', 'font-size': 12, 'font-weight': 600 }, `${indicatorTitle(name)} vs ${axis.split('.').pop()}`);
    add('line', { x1: L, y1: H - B, x2: W - R, y2: H - B, stroke: '#888' });
    add('line', { x1: L, y1: T, x2: L, y2: H - B, stroke: '#888' });
    add('text', { x: L - 4, y: sy(y1) + 4, 'text-anchor': 'end', 'font-size': 10 }, fmt(y1, 2));
    add('text', { x: L - 4, y: sy(y0), 'text-anchor': 'end', 'font-size': 10 }, fmt(y0, 2));
    add('polyline', { points: pts.map((p) => `${sx(p.x)},${sy(p.c!.mean ?? 0)}`).join(' '), fill: 'none', stroke: '#3a7bd5', 'stroke-width': 1.5, class: 'series' });
    pts.forEach((p, i) => {
      const x = sx(p.x);
      add('line', { x1: x, y1: sy(lo[i]), x2: x, y2: sy(hi[i]), stroke: '#3a7bd5', class: 'ci-bar' });
      add('circle', { cx: x, cy: sy(p.c!.mean ?? 0), r: 3, fill: '#3a7bd5', class: 'point', 'data-x': p.x, 'data-mean': p.c!.mean ?? '' });
      add('text', { x, y: H - B + 14, 'text-anchor': 'middle', 'font-size': 10 }, valueText(p.x));
    });
    wrap.appendChild(pngFigure(svg, `study-${study.id}-${name}.png`, `the ${indicatorTitle(name).toLowerCase()} plot`));
  }
  return wrap;
}

/** For a two-axis study, one heat map per indicator: the first axis across, the second down,
 * each cell the setting's mean (shaded from the lowest to the highest) with its CI. */
function heatMaps(study: Study): HTMLElement | null {
  if (study.axes.length !== 2) return null;
  const [ax, ay] = study.axes;
  const settings = study.settings.filter((s) => !s.baseline);
  const distinct = (axis: string) => {
    const seen = new Map<string, unknown>();
    for (const s of settings) seen.set(valueText(s.values[axis]), s.values[axis]);
    return [...seen.entries()].sort(([, a], [, b]) => (typeof a === 'number' && typeof b === 'number' ? a - b : String(a) < String(b) ? -1 : 1)).map(([k]) => k);
  };
  const xs = distinct(ax), ys = distinct(ay);
  const wrap = h('div', { class: 'study-plots', id: 'study-heatmaps' });
  for (const name of study.indicators) {
    const cell = (x: string, y: string) => settings.find((s) => valueText(s.values[ax]) === x && valueText(s.values[ay]) === y)?.indicators[name];
    const means = settings.map((s) => s.indicators[name]?.mean).filter((m): m is number => m !== null && m !== undefined);
    if (!means.length) continue;
    const [lo, hi] = [Math.min(...means), Math.max(...means)];
    const CW = 84, CH = 40, L = 70, T = 34;
    const W = Math.max(260, L + CW * xs.length + 10), H = T + CH * ys.length + 42;
    const { svg, add } = canvas(W, H, name);
    add('text', { x: W / 2, y: 14, 'text-anchor': 'middle', class: 'plot-title', 'font-size': 12, 'font-weight': 600 }, indicatorTitle(name));
    add('text', { x: L + (CW * xs.length) / 2, y: H - 6, 'text-anchor': 'middle', 'font-size': 10, class: 'axis-x' }, ax.split('.').pop() ?? ax);
    add('text', { x: 4, y: T - 8, 'font-size': 10, class: 'axis-y' }, ay.split('.').pop() ?? ay);
    xs.forEach((x, i) => add('text', { x: L + CW * (i + 0.5), y: T + CH * ys.length + 16, 'text-anchor': 'middle', 'font-size': 10 }, x));
    ys.forEach((y, j) => add('text', { x: L - 6, y: T + CH * (j + 0.5) + 4, 'text-anchor': 'end', 'font-size': 10 }, y));
    ys.forEach((y, j) => xs.forEach((x, i) => {
      const c = cell(x, y);
      const m = c?.mean ?? null;
      const f = m === null || hi === lo ? 0.5 : (m - lo) / (hi - lo);
      add('rect', {
        x: L + CW * i, y: T + CH * j, width: CW - 2, height: CH - 2, class: 'heat-cell',
        fill: m === null ? '#eee' : `rgb(${Math.round(235 - 177 * f)},${Math.round(242 - 119 * f)},${Math.round(250 - 37 * f)})`,
        'data-x': x, 'data-y': y, 'data-mean': m ?? '',
      });
      add('text', { x: L + CW * (i + 0.5) - 1, y: T + CH * (j + 0.5) + 4, 'text-anchor': 'middle', 'font-size': 10, fill: f > 0.6 ? '#fff' : '#111' },
        c ? `${fmt(c.mean)} ± ${fmt(c.ci95, 2)}` : '—');
    }));
    wrap.appendChild(pngFigure(svg, `study-${study.id}-${name}-heatmap.png`, `the ${indicatorTitle(name).toLowerCase()} heat map`));
  }
  return wrap;
}

export const studyPage: Page = (root, route) => {
  let alive = true;
  const id = route.id ?? 0;
  const box = h('div', null, h('p', { class: 'muted' }, 'Loading…'));
  root.append(box);
  let sub: Subscription | null = null;
  let timer: ReturnType<typeof setTimeout> | null = null;
  const mine = new Set<number>();
  const render = (study: Study) => {
    clear(box,
      h('h1', null, study.name, ' ', statusBadge(study.status)),
      h('p', { class: 'muted', id: 'study-meta' },
        `${study.settings.length} experiments · `,
        study.search
          ? `search of ${study.search.n} (seed ${study.search.seed}): ${study.search.objective} · `
          : `${study.mode} over ${study.axes.join(', ')} · `,
        `summary: last ${study.summary_periods} period(s) · verdicts vs ${study.baseline ?? 'no baseline'} · `,
        `${Math.round(study.progress * 100)} % done`),
      card('Settings', sortedTable(study), [csvButton(`study-${study.id}.csv`, () => box.querySelector('#study-table'))]),
      study.search ? card('Search', h('div', null, searchBest(study), searchPlot(study)), []) : null,
      axisPlots(study),
      heatMaps(study));
  };
  const load = () => api.getStudy(id).then((study) => {
    if (!alive) return;
    render(study);
    // Live while it runs: its experiments' events (the list's stream) refetch the study, at
    // most once a second; a finished study changes no more.
    if (TERMINAL.has(study.status)) {
      sub?.close();
      sub = null;
    } else {
      // A search's next trial appears once the previous one completed (whose events reload).
      for (const e of study.experiments) mine.add(e);
      if (sub) return;
      sub = subscribe(eventsUrl(), {
        onEvent: (ev) => {
          if (!mine.has(ev.id) || timer) return;
          timer = setTimeout(() => { timer = null; void load(); }, 1000);
        },
      });
    }
  }).catch((e: Error) => { if (alive) clear(box, h('p', { class: 'error' }, e.message)); });
  void load();
  return () => {
    alive = false;
    sub?.close();
    if (timer) clearTimeout(timer);
  };
};
