// One experiment: header with live progress (SSE), the four learning curves with 95 % CI bands
// (individual trials on demand), the table summary beside the paper, the trials with links to
// the live view, and the rule-set browser.
import {
  api,
  ApiError,
  controllerName,
  eventsUrl,
  liveUrl,
  reportAuthRefusal,
  TERMINAL,
  type Curves,
  type Experiment,
  type Rules,
  type Summary,
  type Trial,
  type Trials,
} from '../api';
import { controllerColor } from '../colors';
import { chartGrid, type ChartGrid, type CurveSource } from '../curves';
import { card, clear, controllerSwatch, csvButton, errorBox, fmtAgo, fmtDate, h, progressBar, statusBadge } from '../dom';
import { INDICATORS, LAB, paperRows, tableHeading } from '../paper';
import { measureRender } from '../perf';
import { subscribe } from '../sse';
import { digitsFor, fmtDuration, fmtMeanCi, fmtNum, fmtSteps } from '../stats';
import { getToken } from '../token';
import type { Page } from './page';
import { gapNote } from './paperPage';
import { PAPER_PROTOCOL } from '../form';

export function summaryTable(exp: Experiment, summary: Summary): HTMLTableElement {
  const paper = paperRows(exp.preset)[0];
  const head = h('tr', null,
    h('th', { scope: 'col' }, 'Indicator'),
    h('th', { scope: 'col', 'data-csv': JSON.stringify(['mean', 'ci95']) }, 'Mean ± 95 % CI'),
    h('th', { scope: 'col', class: 'num', title: 'standard deviation of the per-trial means' }, 'SD'),
    h('th', { scope: 'col', class: 'num', title: 'trials that have every summarised period' }, 'n'),
    paper ? h('th', { scope: 'col', title: `${paper.row.label} (100 trials)`, 'data-csv': JSON.stringify(['paper mean', 'paper ci95']) }, `Paper, Table ${paper.table.number}`) : null);
  const rows = INDICATORS.map((k) => {
    const s = summary.indicators[k];
    const d = digitsFor(s?.ci95);
    const cell = paper?.row.cells[k];
    let paperTd: HTMLElement | null = null;
    if (paper)
      paperTd = !cell
        ? h('td', { class: 'muted', 'data-csv': JSON.stringify(['', '']) }, 'not reported')
        : 'text' in cell
          ? h('td', { 'data-csv': JSON.stringify([cell.text, '']) }, cell.text)
          : h('td', { class: 'paper', 'data-csv': JSON.stringify([cell.mean, cell.ci95]) }, fmtMeanCi(cell.mean, cell.ci95));
    return h('tr', { 'data-indicator': k },
      h('th', { scope: 'row' }, tableHeading(k)),
      h('td', { class: 'ours', 'data-csv': JSON.stringify([s?.mean ?? '', s?.ci95 ?? '']) }, fmtMeanCi(s?.mean, s?.ci95, d)),
      h('td', { class: 'num', 'data-csv': s?.sd ?? '' }, fmtNum(s?.sd, d)),
      h('td', { class: 'num' }, String(s?.n ?? 0)),
      paperTd);
  });
  return h('table', { class: 'grid summary' }, h('thead', null, head), h('tbody', null, rows));
}

function trialsTable(exp: Experiment, trials: Trials, onRules: ((i: number) => void) | null): HTMLTableElement {
  const total = exp.spec.steps / exp.spec.period;
  const errors = trials.data.some((t) => t.error);
  // Imported trials re-simulated here (to be watched) say whether they reproduce the file.
  const verified = trials.data.some((t) => t.verification);
  return h('table', { class: 'grid trials', 'data-testid': 'trials-table' },
    h('thead', null, h('tr', null,
      ['Trial', 'Seed', 'Status', 'Periods', 'Attempts', 'Heartbeat', ...(verified ? ['Verified'] : []), ...(errors ? ['Error'] : [])].map((c) => h('th', { scope: 'col' }, c)),
      h('th', { 'data-csv-skip': true }, ''))),
    h('tbody', null, trials.data.map((t) =>
      h('tr', { 'data-trial': t.index, 'data-status': t.status },
        h('td', { class: 'num' }, String(t.index)),
        h('td', { class: 'num mono small seed', title: String(t.seed) }, String(t.seed)),
        h('td', null, statusBadge(t.status)),
        h('td', { class: 'num', 'data-csv': t.periods_done }, `${t.periods_done}/${total}`),
        h('td', { class: 'num' }, String(t.attempts)),
        h('td', { 'data-csv': t.heartbeat ?? '', title: fmtDate(t.heartbeat) }, fmtAgo(t.heartbeat) || '—'),
        verified ? h('td', { class: 'small', 'data-verification': t.verification ?? '', title: t.verification_detail ?? '' }, verificationText(t)) : null,
        errors ? h('td', { class: 'small error-text' }, t.error ?? '') : null,
        h('td', { class: 'actions', 'data-csv-skip': true },
          h('a', { class: 'btn small', href: liveUrl(exp.id, t.index), target: '_blank', rel: 'noopener', 'data-action': 'live' }, 'Live view ↗'),
          onRules ? h('button', { class: 'btn small', type: 'button', 'data-action': 'rules', onclick: () => onRules(t.index) }, 'Rules') : null)))));
}

/** "verified", "mismatch at period 5, energy: …", "re-simulating 12/60", or "—". */
function verificationText(t: Trial): string {
  const r = t.resimulation;
  if (t.verification === 'resimulating') return r ? `re-simulating ${r.periods_done}/${r.periods_total}` : 're-simulating';
  if (t.verification === 'mismatch') return `mismatch at ${t.verification_detail ?? '?'}`;
  return t.verification ?? '—';
}

export function rulesTable(rules: Rules, onlyMatching: boolean): HTMLTableElement {
  const inputs = LAB.rule_inputs;
  const list = rules.rules.filter((r) => !onlyMatching || r.matches === true);
  const iv = (v: unknown) => {
    const [lo, hi] = Array.isArray(v) ? (v as number[]) : [NaN, NaN];
    return lo === 0 && hi === 1 ? 'any' : `${fmtNum(lo, 1)}–${fmtNum(hi, 1)}`;
  };
  return h('table', { class: 'grid rules', 'data-testid': 'rules-table' },
    h('thead', null,
      h('tr', null,
        h('th', { scope: 'col' }, 'Rule'),
        h('th', { scope: 'col' }, 'Behaviour'),
        // One CSV column per bound: the cells below export [lo, hi] as two values.
        inputs.map((k) => h('th', { scope: 'col', class: 'cond', title: `condition interval on the ${k} input`, 'data-csv': JSON.stringify([`${k}_lo`, `${k}_hi`]) }, k)),
        ['SR', 'PM', 'NM', 'Age (steps)', 'Last use', 'Matches'].map((c) => h('th', { scope: 'col', class: 'num' }, c)))),
    h('tbody', null,
      list.length === 0
        ? h('tr', { 'data-csv-skip': true }, h('td', { colspan: inputs.length + 8, class: 'empty' }, onlyMatching ? 'No rule matches the last state.' : 'The rule set is empty at this checkpoint.'))
        : list.map((r) => {
            const cond = (r.condition ?? {}) as Record<string, unknown>;
            return h('tr', { class: r.matches ? 'match' : null, 'data-rule': String(r.id) },
              h('td', { class: 'num' }, String(r.id)),
              h('td', null, String(r.behaviour ?? '')),
              inputs.map((k) => h('td', { class: 'cond mono', 'data-csv': JSON.stringify(Array.isArray(cond[k]) ? cond[k] : ['', '']) }, iv(cond[k]))),
              h('td', { class: 'num', 'data-csv': String(r.sr) }, fmtNum(r.sr as number, 3)),
              h('td', { class: 'num', 'data-csv': String(r.pm) }, fmtNum(r.pm as number, 1)),
              h('td', { class: 'num', 'data-csv': String(r.nm) }, fmtNum(r.nm as number, 1)),
              h('td', { class: 'num' }, String(r.age ?? '')),
              h('td', { class: 'num' }, String(r.last_use ?? '')),
              h('td', { class: 'num', 'data-csv': String(Boolean(r.matches)) }, r.matches ? '✓' : ''));
          })));
}

/** The header's facts: controller, paper rows, protocol, seed and world, times, code version. */
function experimentMeta(e: Experiment): [string, string | Node][] {
  const s = e.spec;
  const paper = paperRows(e.preset);
  return [
    ['Controller', e.preset ? e.preset : `${controllerName(e)} (custom spec)`],
    ['Paper', paper.length ? paper.map((p) => `Table ${p.table.number}: ${p.row.label}`).join('; ') : '—'],
    ['Protocol', `${s.trials} trials × ${fmtSteps(s.steps)} steps, period ${fmtSteps(s.period)} (${s.steps / s.period} periods)`],
    ['Seed · world', `${s.seed} · ${s.world?.name ?? 'default'}`],
    ['Created', fmtDate(e.created_at)],
    ['Started', fmtDate(e.started_at)],
    ['Finished', e.finished_at ? `${fmtDate(e.finished_at)}${e.started_at ? ` (${fmtDuration((Date.parse(e.finished_at) - Date.parse(e.started_at)) / 1000)})` : ''}` : '—'],
    ['Code version', e.code_version],
  ];
}

/** The breadcrumbs and the header card: title, status, actions, progress, error, facts, spec. */
function experimentHeader(
  e: Experiment, slots: { status: HTMLElement; actions: HTMLElement; progress: HTMLElement },
): HTMLElement[] {
  const name = controllerName(e);
  return [
    h('nav', { class: 'crumbs' }, h('a', { href: '#/' }, 'Experiments'), ' / ', `#${e.id}`),
    h('section', { class: 'card exp-head' },
      h('div', { class: 'exp-title' },
        h('h1', null, controllerSwatch(name), ' ', e.name, h('span', { class: 'muted' }, ` #${e.id}`)),
        slots.status, h('span', { class: 'spacer' }), slots.actions,
        h('a', { class: 'btn', href: `#/compare?ids=${e.id}` }, 'Compare with…')),
      slots.progress,
      e.error ? errorBox(e.error) : null,
      h('dl', { class: 'meta' }, experimentMeta(e).map(([k, v]) => [h('dt', null, k), h('dd', null, v)])),
      h('details', { class: 'spec-json' }, h('summary', null, 'Full experiment spec (JSON)'),
        h('pre', { class: 'mono small' }, JSON.stringify(e.spec, null, 2)))),
  ];
}

/** Cancel `e`; `onRefused` is given a refusal's message. */
function cancelButton(e: Experiment, onCancelled: (upd: Experiment) => void, onRefused: (msg: string) => void): HTMLButtonElement {
  const btn = h('button', { class: 'btn danger', type: 'button', 'data-action': 'cancel' }, 'Cancel experiment');
  btn.addEventListener('click', async () => {
    btn.disabled = true;
    try {
      onCancelled(await api.cancelExperiment(e.id, { token: getToken() }));
    } catch (err) {
      reportAuthRefusal(err);
      btn.disabled = false;
      onRefused((err as Error).message);
    }
  });
  return btn;
}

/** `exp` with what an update (a progress event or an answer) says; the ETA is the update's. */
function withUpdate(exp: Experiment, u: Partial<Experiment>): Experiment {
  const fresh = Object.fromEntries(Object.entries(u).filter(([k, v]) => v !== undefined && v !== null && k !== 'type'));
  return { ...exp, ...fresh, eta_seconds: u.eta_seconds ?? null } as Experiment;
}

/** How the summary is computed, in words. */
function summaryNoteText(summary: Summary): string {
  return `each trial's mean over its last ${summary.last_steps.toLocaleString('en-US')} steps (${summary.last_periods} period${summary.last_periods === 1 ? '' : 's'}), then mean ± 95 % CI across trials`;
}

/** A completed run of a paper controller with the paper's trial length and periods (a short
 * test run is no reproduction to hold against the paper). */
function isPaperReproduction(e: Experiment): boolean {
  const paperLike = e.spec.steps === PAPER_PROTOCOL.steps && e.spec.period === PAPER_PROTOCOL.period;
  return paperRows(e.preset).length > 0 && e.status === 'completed' && paperLike;
}

/** The page below the header: curves, summary and trials side by side, the rule browser. */
function experimentBody(
  e: Experiment,
  parts: {
    charts: HTMLElement; trialsLabel: HTMLElement; summaryNote: HTMLElement; summary: HTMLElement;
    trials: HTMLElement; rules: HTMLElement | null;
    summaryTable: () => HTMLTableElement | null; trialsTable: () => HTMLTableElement | null;
  },
): (HTMLElement | null)[] {
  return [
    card('Learning curves', parts.charts, [parts.trialsLabel], { 'data-testid': 'curves' }),
    h('div', { class: 'two-col' },
      card('Summary', [parts.summaryNote, parts.summary], [csvButton(`experiment-${e.id}-summary.csv`, parts.summaryTable)], { 'data-testid': 'summary' }),
      card('Trials', parts.trials, [csvButton(`experiment-${e.id}-trials.csv`, parts.trialsTable)], { 'data-testid': 'trials' })),
    parts.rules,
  ];
}

/** Follow a running experiment's progress events: `onUpdate` for each, `onEnd` once it reaches
 * a terminal status, `onDeleted` if it goes. */
function watchProgress(
  id: number,
  on: { onUpdate: (u: Partial<Experiment>) => void; onEnd: () => void; onProgress: () => void; onDeleted: () => void },
): { close(): void } {
  return subscribe(eventsUrl(id), {
    onEvent: (ev) => {
      if (ev.type === 'deleted') return on.onDeleted();
      on.onUpdate(ev as unknown as Partial<Experiment>);
      if (TERMINAL.has(ev.status)) on.onEnd();
      else on.onProgress();
    },
    closeWhen: (ev) => TERMINAL.has(ev.status) || ev.type === 'deleted',
  });
}

/** The page of an experiment that could not be loaded. */
function loadFailure(id: number, err: unknown): HTMLElement[] {
  const msg = err instanceof ApiError && err.status === 404 ? `Experiment ${id} does not exist.` : `Could not load experiment ${id}: ${(err as Error).message}`;
  return [h('nav', { class: 'crumbs' }, h('a', { href: '#/' }, 'Experiments')), errorBox(msg)];
}

export const experimentPage: Page = (root, route) => {
  const id = route.id ?? NaN;
  let alive = true;
  let exp: Experiment | null = null;
  let curves: Curves | null = null;
  let trialCurves: Curves | null = null;
  let showTrials = false;
  let grid: ChartGrid | null = null;
  let refreshTimer: number | undefined;
  let lastRefresh = 0;
  let sub: { close(): void } | null = null;

  clear(root, h('p', { class: 'muted' }, `Loading experiment ${id}…`));

  const source = (): CurveSource[] => {
    if (!exp) return [];
    const c = showTrials && trialCurves ? trialCurves : curves;
    if (!c) return [];
    const name = controllerName(exp);
    return [{ label: exp.name, color: controllerColor(name), curves: c, withTrials: showTrials }];
  };

  // -- layout ---------------------------------------------------------------------------------
  const headerSlot = h('div');
  const gapSlot = h('div', { class: 'gap-slot' });
  /** Where this experiment's table cells differ from the paper's (the server's paper page). */
  const loadGaps = async (e: Experiment) => {
    if (!isPaperReproduction(e)) return;
    try {
      const p = await api.getPaper([e.id]);
      if (alive) clear(gapSlot, gapNote(p.gaps.filter((g) => g.experiment_id === e.id)));
    } catch (err) {
      console.warn('paper gaps failed', err);
    }
  };
  const chartsSlot = h('div', { class: 'charts-slot' });
  const summarySlot = h('div', { class: 'table-wrap' });
  const trialsSlot = h('div', { class: 'table-wrap' });
  const summaryNote = h('p', { class: 'muted small note' });
  const trialsToggle = h('input', { type: 'checkbox', 'data-action': 'toggle-trials' });
  const trialsLabel = h('label', { class: 'toggle', title: 'Fetch and draw every trial under the mean (more data)' }, trialsToggle, ' individual trials');
  let summaryEl: HTMLTableElement | null = null;
  let trialsEl: HTMLTableElement | null = null;
  let progress: ReturnType<typeof progressBar> | null = null;
  let statusSlot: HTMLElement | null = null;
  let actionsSlot: HTMLElement | null = null;
  let rules: ReturnType<typeof rulesBrowser> | null = null;

  const renderHeader = (e: Experiment) => {
    progress = progressBar(e);
    statusSlot = h('span', null, statusBadge(e.status));
    actionsSlot = h('span', { class: 'tools' });
    clear(headerSlot, experimentHeader(e, { status: statusSlot, actions: actionsSlot, progress: progress.el }));
    renderActions(e);
  };

  const renderActions = (e: Experiment) => {
    if (!actionsSlot) return;
    if (TERMINAL.has(e.status)) return actionsSlot.replaceChildren();
    actionsSlot.replaceChildren(cancelButton(e, apply, (msg) => actionsSlot?.append(h('span', { class: 'field-error' }, msg))));
  };

  const apply = (u: Partial<Experiment>) => {
    if (!exp) return;
    const prev = exp.status;
    exp = withUpdate(exp, u);
    progress?.update(exp);
    if (prev !== exp.status) {
      statusSlot?.replaceChildren(statusBadge(exp.status));
      renderActions(exp);
    }
  };

  const renderSummary = (summary: Summary) => {
    if (!exp) return;
    summaryEl = summaryTable(exp, summary);
    summaryNote.textContent = summaryNoteText(summary);
    clear(summarySlot, summaryEl);
  };
  const renderTrials = (t: Trials) => {
    if (!exp) return;
    trialsEl = trialsTable(exp, t, rules ? (i) => rules?.show(i) : null);
    clear(trialsSlot, trialsEl);
  };

  const renderAll = (e: Experiment, c: Curves, summary: Summary, t: Trials) => {
    renderHeader(e);
    const cognitive = e.spec.controller.cognitive != null;
    rules = cognitive ? rulesBrowser(e) : null;
    clear(root, headerSlot, gapSlot, experimentBody(e, {
      charts: chartsSlot, trialsLabel, summaryNote, summary: summarySlot, trials: trialsSlot,
      rules: rules?.el ?? null, summaryTable: () => summaryEl, trialsTable: () => trialsEl,
    }));
    renderSummary(summary);
    renderTrials(t);
    grid = chartGrid(chartsSlot, source(), `experiment-${e.id}`, e.spec.steps);
    void c;
  };

  /** The experiment reached a terminal status: what the progress events do not carry (the
   * finish time, the error) comes from the experiment itself, and the final checkpoints make
   * the rule set available. */
  const finished = async () => {
    try {
      const e = await api.getExperiment(id);
      if (!alive) return;
      exp = e;
      renderHeader(e);
      void loadGaps(e);
    } catch (err) {
      console.warn('refetch after the end failed', err);
    }
    rules?.refresh();
  };

  // -- data -----------------------------------------------------------------------------------
  const refresh = async () => {
    lastRefresh = performance.now();
    if (!exp) return;
    try {
      const [c, s, t] = await Promise.all([api.getCurves(id, showTrials), api.getSummary(id), api.getTrials(id)]);
      if (!alive) return;
      if (showTrials) trialCurves = c;
      else curves = c;
      await measureRender('experiment:update', () => {
        grid?.update(source());
        renderSummary(s);
        renderTrials(t);
      });
      rules?.refreshIfEmpty(); // checkpoints appear while it runs
    } catch (err) {
      console.warn('refresh failed', err);
    }
  };
  /** Refetch after progress events, at most every 1.5 s (and at once when it ends). */
  const scheduleRefresh = (now = false) => {
    clearTimeout(refreshTimer);
    const wait = now ? 0 : Math.max(0, 1500 - (performance.now() - lastRefresh));
    refreshTimer = window.setTimeout(() => void refresh(), wait);
  };

  trialsToggle.addEventListener('change', async () => {
    showTrials = trialsToggle.checked;
    if (showTrials && !trialCurves) {
      trialsToggle.disabled = true;
      try {
        trialCurves = await api.getCurves(id, true);
      } catch (err) {
        showTrials = false;
        trialsToggle.checked = false;
        trialsLabel.title = (err as Error).message;
      } finally {
        trialsToggle.disabled = false;
      }
    }
    if (!alive) return;
    await measureRender('experiment:trials', () => grid?.update(source()));
  });

  (async () => {
    try {
      const [e, c, s, t] = await Promise.all([api.getExperiment(id), api.getCurves(id), api.getSummary(id), api.getTrials(id)]);
      if (!alive) return;
      exp = e;
      curves = c;
      await measureRender('experiment', () => renderAll(e, c, s, t), { periods: c.periods.length });
      void loadGaps(e);
      if (!TERMINAL.has(e.status)) {
        sub = watchProgress(id, {
          onUpdate: apply,
          onProgress: () => scheduleRefresh(),
          onEnd: () => {
            trialCurves = null;
            scheduleRefresh(true);
            void finished();
          },
          onDeleted: () => clear(root, errorBox(`Experiment ${id} was deleted.`)),
        });
      }
    } catch (err) {
      if (alive) clear(root, loadFailure(id, err));
    }
  })();

  return () => {
    alive = false;
    clearTimeout(refreshTimer);
    sub?.close();
    grid?.destroy();
  };
};

/** Pick a trial and a checkpointed period; the rules at that checkpoint, matching ones marked. */
function rulesBrowser(exp: Experiment) {
  const trialSel = h('select', { 'aria-label': 'Trial' },
    Array.from({ length: exp.spec.trials }, (_, i) => h('option', { value: i }, `trial ${i}`)));
  const periodSel = h('select', { 'aria-label': 'Period' });
  const only = h('input', { type: 'checkbox' });
  const slot = h('div', { class: 'table-wrap' }, h('p', { class: 'muted' }, 'Pick a trial to see its rule set.'));
  const note = h('p', { class: 'muted small' });
  let table: HTMLTableElement | null = null;
  let rules: Rules | null = null;
  // Reloads overlap (progress events, the end, a click): only the latest one may draw.
  let latest = 0;
  let loading = false;

  const loadRules = async (ticket = ++latest) => {
    const trial = Number(trialSel.value);
    const period = periodSel.value === '' ? null : Number(periodSel.value);
    try {
      const got = await api.getRules(exp.id, trial, period);
      if (ticket !== latest) return;
      rules = got;
      draw();
    } catch (err) {
      if (ticket !== latest) return;
      rules = null;
      clear(slot, h('p', { class: 'muted' }, (err as Error).message));
    }
  };
  const draw = () => {
    if (!rules) return;
    table = rulesTable(rules, only.checked);
    const matching = rules.rules.filter((r) => r.matches).length;
    const periodEnd = (rules.period + 1) * exp.spec.period;
    note.textContent = `${rules.rules.length} rules at the checkpoint after period ${rules.period} (step ${periodEnd.toLocaleString('en-US')}); ${matching} match the trial's last decision state (highlighted). Intervals are the rule's condition on each input (0–1); “any” spans the whole range.`;
    clear(slot, table);
  };
  const loadPeriods = async () => {
    const ticket = ++latest;
    const trial = Number(trialSel.value);
    loading = true;
    try {
      const cp = await api.getCheckpoints(exp.id, trial);
      if (ticket !== latest) return;
      clear(periodSel, cp.periods.length
        ? [...cp.periods].reverse().map((p) => h('option', { value: p }, `period ${p} (step ${((p + 1) * exp.spec.period).toLocaleString('en-US')})`))
        : h('option', { value: '' }, 'no checkpoint yet'));
      await loadRules(ticket);
    } catch (err) {
      if (ticket === latest) clear(slot, h('p', { class: 'muted' }, (err as Error).message));
    } finally {
      if (ticket === latest) loading = false;
    }
  };
  trialSel.addEventListener('change', () => void loadPeriods());
  periodSel.addEventListener('change', () => void loadRules());
  only.addEventListener('change', draw);

  const el = card('Rule set', [
    h('div', { class: 'toolbar' }, trialSel, periodSel, h('label', { class: 'toggle' }, only, ' only matching rules')),
    note, slot,
  ], [csvButton(`experiment-${exp.id}-rules.csv`, () => table)], { 'data-testid': 'rules', id: 'rules' });
  void loadPeriods();
  return {
    el,
    /** Re-read the checkpoint list (new ones appear while the experiment runs). */
    refresh() {
      void loadPeriods();
    },
    /** Re-read it only while it has none (a running experiment's first checkpoint). */
    refreshIfEmpty() {
      if (!rules && !loading) void loadPeriods();
    },
    show(i: number) {
      trialSel.value = String(i);
      void loadPeriods();
      el.scrollIntoView({ behavior: 'smooth', block: 'start' });
    },
  };
}
