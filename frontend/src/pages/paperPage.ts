// The paper page: Tables 3, 4 (with the end states) and 5 laid out as in the paper, ours ± CI
// beside the paper's, the paper's RANOVA comparisons with our verdicts and its qualitative claims
// judged — all computed by the server (GET /api/paper: lab/report.py and lab/claims.py), from the
// newest complete experiment of each paper controller in the reproduction world by default.
import { api, type Paper, type PaperGap, type PaperTableCell } from '../api';
import { controllerColor } from '../colors';
import { card, clear, csvButton, errorBox, h } from '../dom';
import { tableHeading } from '../paper';
import { measureRender } from '../perf';
import { digitsFor, fmtMeanCi, fmtP } from '../stats';
import type { Page } from './page';
import { parseIds } from './compare';

type Table = Paper['tables'][number];

/** "energy: ours 0.12, paper 0.61 · …" with a link to the notes: where we differ, in one line. */
export function gapNote(gaps: readonly PaperGap[], label: (g: PaperGap) => string | null = () => null): HTMLElement | null {
  if (!gaps.length) return null;
  const shown = gaps.slice(0, 4).map((g) => {
    const who = label(g);
    return who ? `${g.text} (${who})` : g.text;
  });
  const more = gaps.length > shown.length ? ` · and ${gaps.length - shown.length} more` : '';
  return h('p', { class: 'gap-note', 'data-testid': 'gap-note' },
    h('strong', null, 'Differs from the paper: '), shown.join(' · '), more, ' — ',
    h('a', { href: '#/notes' }, 'why: the reproduction notes'));
}

function oursTd(cell: PaperTableCell | undefined): HTMLElement {
  const o = cell?.ours;
  if (!o) return h('td', { class: 'ours muted', 'data-csv': JSON.stringify(['', '']) }, '—');
  const text = fmtMeanCi(o.mean, o.ci95, digitsFor(o.ci95));
  return h('td', {
    class: `ours${cell.differs ? ' differs' : ''}`,
    title: cell.differs ? 'ours and the paper’s 95 % intervals do not touch' : `n = ${o.n ?? '?'}`,
    'data-csv': JSON.stringify([o.mean, o.ci95 ?? '']),
  }, text, cell.differs ? h('span', { class: 'differs-mark' }, ' ≠ paper') : null);
}

function paperTd(cell: PaperTableCell | undefined): HTMLElement {
  if (cell?.paper) return h('td', { class: 'paper', 'data-csv': JSON.stringify([cell.paper.mean, cell.paper.ci95 ?? '']) }, fmtMeanCi(cell.paper.mean, cell.paper.ci95));
  const text = cell?.paper_text ?? '';
  return h('td', { class: 'paper', 'data-csv': JSON.stringify([text, '']) }, text || '—');
}

function rowLabel(label: string, preset: string, id: number | null): HTMLElement {
  const sw = h('span', { class: 'swatch', style: `background:${controllerColor(preset)}`, 'aria-hidden': 'true' });
  return h('th', { scope: 'row', 'data-csv': label }, sw, ' ',
    id === null ? h('span', { class: 'muted' }, label) : h('a', { href: `#/experiments/${id}` }, label));
}

export function paperTableEl(t: Table): HTMLTableElement {
  const head = h('tr', null, h('th', { scope: 'col' }, 'Controller'),
    t.indicators.map((k) => [
      h('th', { scope: 'col', class: 'ours', 'data-csv': JSON.stringify([`${k} mean`, `${k} ci95`]) }, `${tableHeading(k)} — ours`),
      h('th', { scope: 'col', class: 'paper', 'data-csv': JSON.stringify([`${k} paper mean`, `${k} paper ci95`]) }, 'paper'),
    ]));
  const body = h('tbody');
  for (const section of t.sections) {
    if (section) body.append(h('tr', { class: 'section', 'data-csv-skip': true }, h('th', { colspan: 1 + 2 * t.indicators.length }, `${section} …`)));
    for (const r of t.rows.filter((x) => x.section === section))
      body.append(h('tr', { 'data-preset': r.preset, 'data-id': r.experiment_id ?? '' }, rowLabel(r.label, r.preset, r.experiment_id),
        t.indicators.map((k) => [oursTd(r.cells[k]), paperTd(r.cells[k])])));
  }
  return h('table', { class: 'grid paper-table', 'data-table': t.number }, h('thead', null, head), body);
}

function endStatesEl(p: Paper): HTMLTableElement | null {
  if (!p.end_states.length) return null;
  return h('table', { class: 'grid', 'data-testid': 'end-states' },
    h('thead', null, h('tr', null, ['Controller', 'Trials', 'Moving', 'Bumping', 'Stationary', 'Paper (of 100)'].map((c) => h('th', { scope: 'col' }, c)))),
    h('tbody', null, p.end_states.map((e) => h('tr', { 'data-id': e.experiment_id },
      h('th', { scope: 'row', 'data-csv': e.label }, h('a', { href: `#/experiments/${e.experiment_id}` }, e.label)),
      h('td', { class: 'num' }, String(e.trials)), h('td', { class: 'num' }, String(e.moving)),
      h('td', { class: 'num' }, String(e.bumping)), h('td', { class: 'num' }, String(e.stationary)),
      h('td', { class: 'paper' }, e.paper)))));
}

function comparisonsEl(p: Paper): HTMLTableElement {
  return h('table', { class: 'grid', 'data-testid': 'paper-tests' },
    h('thead', null, h('tr', null, ['Pair', 'Indicator', 'Paper', 'Ours', 'Agrees', 'p controller', 'p interaction', 'p (F) controller · interaction', 'Trials'].map((c) => h('th', { scope: 'col' }, c)))),
    h('tbody', null, p.comparisons.flatMap((c) => c.tests.map((t) => h('tr', { 'data-pair': `${c.a}-${c.b}`, 'data-indicator': t.indicator },
      h('th', { scope: 'row', 'data-csv': `${c.a} vs ${c.b}` }, h('a', { href: `#/compare?ids=${c.a_id},${c.b_id}` }, `${c.a} vs ${c.b}`), h('span', { class: 'muted small' }, ` ${c.source}`)),
      h('td', null, t.indicator),
      h('td', null, t.paper),
      h('td', null, h('span', { class: `verdict verdict-${t.verdict.replace(/ /g, '-')}` }, t.verdict)),
      h('td', { class: t.agrees ? 'ok' : 'error-text' }, t.agrees ? 'yes' : 'no'),
      h('td', { class: 'num' }, t.p_controller),
      h('td', { class: 'num' }, t.p_interaction),
      h('td', { class: 'num' }, `${fmtP(t.p_controller_anova)} · ${fmtP(t.p_interaction_anova)}`),
      h('td', { class: 'num' }, t.n.join(' vs ')))))));
}

const MARK: Record<string, string> = { pass: '✓', fail: '✗', inconclusive: '?', 'not run': '–' };

function claimsEl(p: Paper): HTMLElement {
  return h('ol', { class: 'claims', 'data-testid': 'claims' }, p.claims.map((c) =>
    h('li', { 'data-verdict': c.verdict },
      h('span', { class: `claim-verdict claim-${c.verdict.replace(/ /g, '-')}` }, c.verdict), ' ', c.text, h('span', { class: 'muted small' }, ` (${c.source})`),
      h('ul', { class: 'checks' }, c.checks.map((k) => h('li', { class: `check-${k.outcome.replace(/ /g, '-')}` }, `${MARK[k.outcome] ?? ''} ${k.text}: `, h('span', { class: 'muted' }, k.detail)))))));
}

export const paperPage: Page = (root, route) => {
  let alive = true;
  const ids = parseIds(route.query.get('ids'));
  clear(root, h('p', { class: 'muted' }, 'Computing the paper’s tables…'));
  (async () => {
    let p: Paper;
    try {
      p = await api.getPaper(ids.length ? ids : null);
    } catch (err) {
      if (alive) clear(root, errorBox(`Could not compute the paper page: ${(err as Error).message}`));
      return;
    }
    if (!alive) return;
    await measureRender('paper', () => {
      const names = new Map(p.experiments.map((e) => [e.id, e.preset ?? e.name]));
      const from = p.chosen === 'default'
        ? `the newest complete experiment of each paper controller in the reproduction world “${p.world}”`
        : 'the experiments chosen';
      const tables = p.tables.map((t) => ({ t, el: paperTableEl(t) }));
      const ends = endStatesEl(p);
      const tests = comparisonsEl(p);
      clear(root,
        h('nav', { class: 'crumbs' }, h('a', { href: '#/' }, 'Experiments'), ' / the paper'),
        h('section', { class: 'card exp-head', 'data-testid': 'paper-head' },
          h('h1', null, 'Gadanho (2003) beside this reproduction'),
          h('p', { class: 'muted small' }, `Computed from ${p.experiments.length} experiment${p.experiments.length === 1 ? '' : 's'}: ${from}. Cells: each trial’s mean over its last summary periods, then mean ± 95 % CI across trials; the paper’s over 100 trials. “≠ paper”: the two intervals do not touch. `,
            h('a', { href: '#/notes' }, 'Reproduction notes')),
          p.experiments.length
            ? h('p', { class: 'small exp-links' }, p.experiments.map((e, i) => [i ? ' · ' : '', h('a', { href: `#/experiments/${e.id}` }, `#${e.id} ${e.preset ?? e.name}`), h('span', { class: 'muted' }, ` (${e.trials} trials)`)]))
            : h('p', null, `No completed experiment of a paper controller in “${p.world}” yet: import the committed reproduction (alec import results/…) or run one.`),
          gapNote(p.gaps, (g) => names.get(g.experiment_id) ?? null)),
        tables.map(({ t, el }, i) => card(`Table ${t.number} — ${t.caption}`,
          [h('div', { class: 'table-wrap' }, el),
            t.number === 4 && ends ? [h('h3', { class: 'sub' }, 'Table 4, end states: trials by how they ended (moving, bumping, stationary; last period)'), h('div', { class: 'table-wrap' }, ends)] : null],
          [csvButton(`paper-table-${t.number}.csv`, () => el)], { 'data-testid': `paper-table-${t.number}`, 'data-index': i })),
        card(['Statistical comparisons ', h('span', { class: 'muted small' }, `RANOVA, ${p.permutations.toLocaleString('en-US')} permutations; the paper’s rule: different iff both p < 0.0001, same iff both p ≥ 0.05 (and ≥ 10 trials a side)`)],
          h('div', { class: 'table-wrap' }, p.comparisons.length ? tests : h('p', { class: 'muted' }, 'None of the paper’s pairs is among these experiments.')),
          [csvButton('paper-comparisons.csv', () => tests)], { 'data-testid': 'paper-comparisons' }),
        card('The paper’s qualitative claims', claimsEl(p), [], { 'data-testid': 'paper-claims' }));
    }, { experiments: p.experiments.length });
  })();
  return () => {
    alive = false;
  };
};

/** Headings, paragraphs, lists, **bold**, *italic*, `code` and links: enough for the notes. */
export function markdown(text: string): HTMLElement {
  const out = h('div', { class: 'markdown' });
  const inline = (s: string): (Node | string)[] => {
    const parts: (Node | string)[] = [];
    const re = /(\*\*[^*]+\*\*|\*[^*]+\*|`[^`]+`|\[[^\]]+\]\([^)]+\))/g;
    let last = 0;
    for (const m of s.matchAll(re)) {
      parts.push(s.slice(last, m.index));
      const t = m[0];
      if (t.startsWith('**')) parts.push(h('strong', null, t.slice(2, -2)));
      else if (t.startsWith('`')) parts.push(h('code', null, t.slice(1, -1)));
      else if (t.startsWith('[')) {
        const [, label, href] = /^\[([^\]]+)\]\(([^)]+)\)$/.exec(t) ?? [];
        // Only local links: the notes' relative links point into the repository.
        parts.push(/^(#|\/)/.test(href ?? '') ? h('a', { href }, label) : label ?? t);
      } else parts.push(h('em', null, t.slice(1, -1)));
      last = (m.index ?? 0) + t.length;
    }
    parts.push(s.slice(last));
    return parts;
  };
  let para: string[] = [];
  let list: HTMLElement | null = null;
  const flush = () => {
    if (para.length) out.append(h('p', null, inline(para.join(' '))));
    para = [];
  };
  for (const line of text.split('\n')) {
    const heading = /^(#{1,4})\s+(.*)$/.exec(line);
    const item = /^\s*(?:[-*]|\d+\.)\s+(.*)$/.exec(line);
    if (heading) {
      flush();
      list = null;
      out.append(h(`h${Math.min(4, heading[1].length + 1)}` as 'h2', null, inline(heading[2])));
    } else if (item) {
      flush();
      list ??= out.appendChild(h('ul'));
      list.append(h('li', null, inline(item[1])));
    } else if (!line.trim()) {
      flush();
      list = null;
    } else if (list && /^\s+/.test(line)) {
      list.lastElementChild?.append(' ', ...inline(line.trim()));
    } else {
      list = null;
      para.push(line.trim());
    }
  }
  flush();
  return out;
}

export const notesPage: Page = (root) => {
  let alive = true;
  clear(root, h('p', { class: 'muted' }, 'Loading the reproduction notes…'));
  api.getNotes().then((n) => {
    if (!alive) return;
    clear(root,
      h('nav', { class: 'crumbs' }, h('a', { href: '#/' }, 'Experiments'), ' / ', h('a', { href: '#/paper' }, 'the paper'), ' / reproduction notes'),
      card(['Reproduction notes ', h('span', { class: 'muted small mono' }, n.path)], markdown(n.markdown), [], { 'data-testid': 'notes' }));
  }, (err: Error) => alive && clear(root, errorBox(`Could not load the notes: ${err.message}`)));
  return () => {
    alive = false;
  };
};
