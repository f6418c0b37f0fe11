// The experiments page: the table (filter, sort, page, cancel, pick for comparison), live
// progress by SSE (/api/events), and the submit form.
import {
  api,
  controllerName,
  eventsUrl,
  reportAuthRefusal,
  STATUSES,
  TERMINAL,
  type Experiment,
  type ExperimentPage,
  type Preset,
  type ProgressEvent,
} from '../api';
import { card, clear, controllerSwatch, csvButton, errorBox, fmtAgo, fmtDate, h, progressBar, statusBadge } from '../dom';
import { submitForm } from '../form';
import { measureRender } from '../perf';
import { fmtSteps } from '../stats';
import { subscribe, type ConnectionState } from '../sse';
import { getToken } from '../token';
import type { Page } from './page';

type SortKey = 'id' | 'name' | 'preset' | 'status' | 'progress' | 'created';

// Survives navigation between pages (module state): filters, sort, page, selection.
const state = {
  status: '' as string,
  preset: '' as string,
  q: '',
  sort: 'created' as SortKey,
  dir: -1 as 1 | -1,
  offset: 0,
  limit: 50,
  selected: [] as number[],
};

const COLUMNS: { key: SortKey | null; label: string; cls?: string }[] = [
  { key: null, label: '', cls: 'col-pick' },
  { key: 'id', label: 'ID', cls: 'num' },
  { key: 'name', label: 'Name' },
  { key: 'preset', label: 'Controller' },
  { key: 'status', label: 'Status' },
  { key: 'progress', label: 'Progress' },
  { key: null, label: 'Protocol' },
  { key: 'created', label: 'Created' },
  { key: null, label: '' },
];

const STATUS_ORDER: Record<string, number> = { running: 0, queued: 1, completed: 2, failed: 3, cancelled: 4 };

export function sortExperiments(list: Experiment[], key: SortKey, dir: 1 | -1): Experiment[] {
  const val = (e: Experiment): string | number => {
    switch (key) {
      case 'id':
        return e.id;
      case 'name':
        return e.name.toLowerCase();
      case 'preset':
        return controllerName(e);
      case 'status':
        return STATUS_ORDER[e.status] ?? 9;
      case 'progress':
        return e.progress;
      case 'created':
        return e.created_at;
    }
  };
  return [...list].sort((a, b) => {
    const x = val(a);
    const y = val(b);
    return (x < y ? -1 : x > y ? 1 : 0) * dir || (b.id - a.id);
  });
}

/**
 * An experiment with a progress event applied, unless the event is older than what the
 * experiment already says (a list fetched while events kept arriving can be either side).
 */
export function mergeProgress(e: Experiment, ev: Partial<ProgressEvent>): Experiment {
  const stale =
    (TERMINAL.has(e.status) && !TERMINAL.has(ev.status ?? '')) ||
    (ev.periods_done !== undefined && ev.periods_done !== null && ev.periods_done < e.periods_done);
  if (stale) return e;
  const fresh = Object.fromEntries(Object.entries(ev).filter(([k, v]) => v !== undefined && v !== null && k !== 'type' && k !== 'id'));
  return { ...e, ...fresh, eta_seconds: ev.eta_seconds ?? null } as Experiment;
}

function protocol(e: Experiment): HTMLElement {
  const s = e.spec;
  const text = `${s.trials} × ${fmtSteps(s.steps)} steps, period ${fmtSteps(s.period)}, seed ${s.seed}`;
  return h('td', { class: 'protocol', 'data-csv': text },
    h('div', null, `${s.trials} × ${fmtSteps(s.steps)} steps`),
    h('div', { class: 'muted small' }, `period ${fmtSteps(s.period)} · seed ${s.seed}`));
}

interface Row {
  exp: Experiment;
  tr: HTMLTableRowElement;
  progress: ReturnType<typeof progressBar>;
  status: HTMLElement;
  actions: HTMLElement;
}

/** One experiment's row; `onPick` is told when its comparison checkbox changes. */
function experimentRow(e: Experiment, onPick: (picked: boolean) => void): Row {
  const pb = progressBar(e);
  const status = h('td', null, statusBadge(e.status));
  const actions = h('td', { class: 'actions', 'data-csv-skip': true });
  const pick = h('input', { type: 'checkbox', 'aria-label': `select experiment ${e.id} for comparison`, checked: state.selected.includes(e.id) });
  pick.addEventListener('change', () => onPick(pick.checked));
  const name = controllerName(e);
  const tr = h('tr', { 'data-id': e.id, 'data-status': e.status },
    h('td', { class: 'col-pick', 'data-csv-skip': true }, pick),
    h('td', { class: 'num' }, String(e.id)),
    h('td', { class: 'name', title: e.name }, h('a', { href: `#/experiments/${e.id}` }, e.name)),
    h('td', { class: 'nowrap', 'data-csv': name }, controllerSwatch(name), ' ', e.preset ?? h('em', null, `${name} (custom)`)),
    status,
    h('td', { class: 'col-progress', 'data-csv': e.progress.toFixed(3) }, pb.el),
    protocol(e),
    h('td', { class: 'nowrap', title: fmtDate(e.created_at), 'data-csv': e.created_at }, fmtAgo(e.created_at)),
    actions);
  return { exp: e, tr, progress: pb, status, actions };
}

/** A two-click Cancel button (the first click arms it for 4 s); a refusal is shown in `slot`. */
function cancelButton(e: Experiment, slot: HTMLElement, onCancelled: (upd: Experiment) => void): HTMLButtonElement {
  let armed = false;
  const btn = h('button', { class: 'btn small danger', type: 'button', 'data-action': 'cancel', title: 'Cancel this experiment (needs a token)' }, 'Cancel');
  btn.addEventListener('click', async () => {
    if (!armed) {
      armed = true;
      btn.textContent = 'Confirm cancel';
      setTimeout(() => {
        armed = false;
        if (btn.isConnected) btn.textContent = 'Cancel';
      }, 4000);
      return;
    }
    btn.disabled = true;
    try {
      onCancelled(await api.cancelExperiment(e.id, { token: getToken() }));
    } catch (err) {
      reportAuthRefusal(err);
      btn.disabled = false;
      btn.textContent = 'Cancel';
      btn.title = err instanceof Error ? err.message : String(err);
      slot.append(h('div', { class: 'field-error' }, btn.title));
    }
  });
  return btn;
}

/** The header row, its sortable columns marked with the current sort; `onSort` on a click. */
function headerRow(onSort: (key: SortKey) => void): HTMLTableRowElement {
  return h('tr', null, COLUMNS.map((c) => {
    const th = h('th', { class: c.cls ?? null, 'data-csv-skip': c.key === null && !c.label ? true : null, scope: 'col' }, c.label);
    if (c.key) {
      const key = c.key;
      th.classList.add('sortable');
      th.setAttribute('aria-sort', state.sort === key ? (state.dir === 1 ? 'ascending' : 'descending') : 'none');
      th.append(h('span', { class: 'sort-mark' }, state.sort === key ? (state.dir === 1 ? ' ▲' : ' ▼') : ''));
      th.addEventListener('click', () => onSort(key));
    }
    return th;
  }));
}

/** Sort by `key`: again on the same column flips the direction; ids and dates start newest. */
function toggleSort(key: SortKey): void {
  state.dir = state.sort === key ? ((-state.dir) as 1 | -1) : key === 'created' || key === 'id' ? -1 : 1;
  state.sort = key;
}

/** "1–50 of 120 matching “x”", for a page fetched with name filter `q`. */
function countText(page: ExperimentPage, q: string): string {
  const from = page.count ? state.offset + 1 : 0;
  return page.count
    ? `${from}–${state.offset + page.data.length} of ${page.count}${q ? ` matching “${q}”` : ''}`
    : q ? `none matching “${q}”` : 'none';
}

/** The row of an empty page: nothing yet, or nothing matching the filter. */
function emptyRow(page: ExperimentPage, q: string): HTMLTableRowElement {
  return h('tr', { 'data-csv-skip': true }, h('td', { colspan: COLUMNS.length, class: 'empty' },
    page.count === 0 && !q && !state.status && !state.preset ? 'No experiments yet: queue one with the form.' : 'No experiment matches the filter.'));
}

/** The filters and the pager change `state` and call `refetch` (the name filter after a
 * 150 ms pause in typing); returns what stops a pending one. */
function bindFilters(
  c: { status: HTMLSelectElement; preset: HTMLSelectElement; search: HTMLInputElement; prev: HTMLButtonElement; next: HTMLButtonElement },
  refetch: () => void,
): () => void {
  let searchTimer: number | undefined;
  c.status.addEventListener('change', () => {
    state.status = c.status.value;
    state.offset = 0;
    refetch();
  });
  c.preset.addEventListener('change', () => {
    state.preset = c.preset.value;
    state.offset = 0;
    refetch();
  });
  c.search.addEventListener('input', () => {
    state.q = c.search.value;
    state.offset = 0;
    clearTimeout(searchTimer);
    searchTimer = window.setTimeout(refetch, 150);
  });
  c.prev.addEventListener('click', () => {
    state.offset = Math.max(0, state.offset - state.limit);
    refetch();
  });
  c.next.addEventListener('click', () => {
    state.offset += state.limit;
    refetch();
  });
  return () => clearTimeout(searchTimer);
}

export const experimentsPage: Page = (root) => {
  let page: (ExperimentPage & { q: string }) | null = null;
  let presets: Preset[] = [];
  let alive = true;
  let refetchTimer: number | undefined;
  const latest = new Map<number, ProgressEvent>();
  const rows = new Map<number, Row>();

  const statusSel = h('select', { 'aria-label': 'Status filter' }, h('option', { value: '' }, 'any status'),
    STATUSES.map((s) => h('option', { value: s }, s)));
  const presetSel = h('select', { 'aria-label': 'Controller filter' }, h('option', { value: '' }, 'any controller'));
  const search = h('input', { type: 'search', placeholder: 'filter by name…', 'aria-label': 'Name filter', value: state.q });
  statusSel.value = state.status;
  const countEl = h('span', { class: 'muted' });
  const prev = h('button', { class: 'btn small', type: 'button' }, '← newer');
  const next = h('button', { class: 'btn small', type: 'button' }, 'older →');
  const compareBtn = h('button', { class: 'btn', type: 'button', disabled: true, 'data-action': 'compare' }, 'Compare selected');
  const table = h('table', { class: 'grid experiments', 'data-testid': 'experiments-table' });
  const live = h('span', { class: 'live-dot', title: 'live updates (server-sent events)' });
  const tableWrap = h('div', { class: 'table-wrap' }, h('p', { class: 'muted' }, 'Loading…'));
  const formSlot = h('div', null, h('p', { class: 'muted' }, 'Loading presets…'));

  const listCard = card(['Experiments ', live],
    [h('div', { class: 'toolbar' }, statusSel, presetSel, search, countEl, h('span', { class: 'spacer' }), compareBtn, prev, next), tableWrap],
    [csvButton('experiments.csv', () => table)]);
  const formCard = card('New experiment', formSlot, [], { class: 'card form-card' });
  clear(root, h('div', { class: 'layout-experiments' }, listCard, formCard));

  const updateCompareBtn = () => {
    const n = state.selected.length;
    compareBtn.textContent = n ? `Compare selected (${n})` : 'Compare selected';
    compareBtn.disabled = n < 2;
  };
  compareBtn.addEventListener('click', () => {
    location.hash = `#/compare?ids=${state.selected.join(',')}`;
  });

  const renderRow = (e: Experiment): HTMLTableRowElement => {
    const row = experimentRow(e, (picked) => {
      state.selected = picked ? [...state.selected.filter((x) => x !== e.id), e.id] : state.selected.filter((x) => x !== e.id);
      updateCompareBtn();
    });
    rows.set(e.id, row);
    renderActions(e);
    return row.tr;
  };

  function renderActions(e: Experiment) {
    const r = rows.get(e.id);
    if (!r) return;
    if (TERMINAL.has(e.status)) {
      r.actions.replaceChildren();
      return;
    }
    r.actions.replaceChildren(cancelButton(e, r.actions, (upd) => applyUpdate({ ...upd, type: 'progress' })));
  }

  function applyUpdate(u: Partial<ProgressEvent> & { id: number }) {
    const i = page?.data.findIndex((x) => x.id === u.id) ?? -1;
    if (!page || i < 0) return;
    const prevStatus = page.data[i].status;
    const e = mergeProgress(page.data[i], u);
    if (e === page.data[i]) return;
    page.data[i] = e;
    const r = rows.get(u.id);
    if (!r) return;
    r.exp = e;
    r.progress.update(e);
    r.tr.dataset.status = e.status;
    if (prevStatus !== e.status) {
      r.status.replaceChildren(statusBadge(e.status));
      renderActions(e);
      if (state.status && state.status !== e.status) scheduleRefetch();
    }
  }

  const renderTable = () => {
    if (!page) return;
    // The name filter is applied by the server (`q`), so the count below is the matches'.
    const q = page.q;
    const shown = sortExperiments(page.data, state.sort, state.dir);
    rows.clear();
    const head = headerRow((key) => {
      toggleSort(key);
      void measureRender('experiments:sort', renderTable, { rows: page?.data.length ?? 0 });
    });
    const body = h('tbody', null, shown.map(renderRow));
    clear(table, h('thead', null, head), body);
    if (!shown.length) body.append(emptyRow(page, q));
    countEl.textContent = countText(page, q);
    prev.disabled = state.offset === 0;
    next.disabled = state.offset + page.data.length >= page.count;
    if (!tableWrap.contains(table)) clear(tableWrap, table);
  };

  const fetchList = async () => {
    try {
      const q = state.q.trim();
      const p = await api.listExperiments({ limit: state.limit, offset: state.offset, status: (state.status || null) as Experiment['status'] | null, preset: state.preset || null, q: q || null });
      if (!alive || q !== state.q.trim()) return; // a later keystroke has its own request
      // Events that arrived while the list was in flight may be newer than it.
      p.data = p.data.map((e) => {
        const ev = latest.get(e.id);
        return ev ? mergeProgress(e, ev) : e;
      });
      page = { ...p, q };
      await measureRender('experiments', renderTable, { rows: p.data.length });
    } catch (err) {
      if (alive) clear(tableWrap, errorBox(`Could not load experiments: ${(err as Error).message}`));
    }
  };
  function scheduleRefetch() {
    clearTimeout(refetchTimer);
    refetchTimer = window.setTimeout(() => void fetchList(), 250);
  }

  const stopFilters = bindFilters({ status: statusSel, preset: presetSel, search, prev, next }, () => void fetchList());

  const sub = subscribe(eventsUrl(), {
    onEvent: (ev: ProgressEvent) => {
      // Progress updates the row in place; a new or deleted experiment reloads the page.
      if (ev.type === 'progress') {
        latest.set(ev.id, ev);
        applyUpdate(ev);
      }
      else scheduleRefetch();
    },
    onState: (s: ConnectionState) => {
      live.dataset.state = s;
      live.title = `live updates: ${s}`;
    },
  });

  void fetchList();
  api.listPresets().then((ps) => {
    if (!alive) return;
    presets = ps.data;
    for (const p of presets) presetSel.append(h('option', { value: p.name }, p.name));
    presetSel.value = state.preset;
    void measureRender('experiments:form', () => clear(formSlot, submitForm(presets, { onCreated: () => scheduleRefetch() })), { presets: presets.length });
  }, (err: Error) => alive && clear(formSlot, errorBox(`Could not load presets: ${err.message}`)));
  updateCompareBtn();

  return () => {
    alive = false;
    clearTimeout(refetchTimer);
    stopFilters();
    sub.close();
  };
};
