// The app shell: header (navigation, API token), hash routing, page lifecycle.
//   #/                    experiments
//   #/experiments/ID      one experiment
//   #/compare?ids=A,B,…   comparison (A is the baseline)
//   #/paper[?ids=A,B,…]   the paper's Tables 3-5, verdicts and claims beside ours
//   #/notes               the reproduction notes
//   #/studies[/ID]        studies (sweeps) and one study's table and plot
import './style.css';
import { setReadToken } from './api';
import { h } from './dom';
import { comparePage } from './pages/compare';
import { experimentPage } from './pages/experiment';
import { experimentsPage } from './pages/experiments';
import { notesPage, paperPage } from './pages/paperPage';
import { studiesPage, studyPage } from './pages/studies';
import type { Page, Route } from './pages/page';
import { getToken, setToken } from './token';

export function parseRoute(hash: string): Route {
  const raw = hash.replace(/^#/, '') || '/';
  const [path, qs = ''] = raw.split('?');
  const query = new URLSearchParams(qs);
  const m = /^\/experiments\/(\d+)\/?$/.exec(path);
  if (m) return { name: 'experiment', id: Number(m[1]), query };
  const st = /^\/studies\/(\d+)\/?$/.exec(path);
  if (st) return { name: 'study', id: Number(st[1]), query };
  if (/^\/studies\/?$/.test(path)) return { name: 'studies', query };
  if (/^\/compare\/?$/.test(path)) return { name: 'compare', query };
  if (/^\/paper\/?$/.test(path)) return { name: 'paper', query };
  if (/^\/notes\/?$/.test(path)) return { name: 'notes', query };
  return { name: 'experiments', query };
}

const PAGES: Record<Route['name'], Page> = {
  experiments: experimentsPage,
  experiment: experimentPage,
  compare: comparePage,
  paper: paperPage,
  notes: notesPage,
  studies: studiesPage,
  study: studyPage,
};

function tokenBox(): HTMLElement {
  const input = h('input', {
    type: 'password', autocomplete: 'off', spellcheck: 'false', placeholder: 'paste a submit token',
    value: getToken(), 'aria-label': 'API token', id: 'token',
  });
  const state = h('span', { class: 'token-state' });
  const show = () => {
    const t = getToken();
    state.textContent = t ? 'saved' : 'none';
    state.dataset.state = t ? 'saved' : 'none';
  };
  input.addEventListener('change', () => {
    setToken(input.value);
    show();
  });
  document.addEventListener('alec:auth-error', () => {
    state.textContent = getToken() ? 'rejected' : 'needed';
    state.dataset.state = 'error';
    input.focus();
  });
  show();
  return h('label', {
    class: 'token', title: 'Writes (submit, cancel) need `Authorization: Bearer TOKEN`; create one with `alec token create --role submit`. Stored in this browser\'s localStorage only.',
  }, 'Token ', input, state);
}

function shell(): { main: HTMLElement; nav: HTMLElement } {
  const nav = h('nav', { class: 'nav' },
    h('a', { href: '#/', 'data-route': 'experiments' }, 'Experiments'),
    h('a', { href: '#/studies', 'data-route': 'studies' }, 'Studies'),
    h('a', { href: '#/compare', 'data-route': 'compare' }, 'Compare'),
    h('a', { href: '#/paper', 'data-route': 'paper' }, 'Paper'));
  const main = h('main', { id: 'main' });
  const app = document.getElementById('app') ?? document.body;
  app.replaceChildren(
    h('header', { class: 'top' },
      h('a', { class: 'brand', href: '#/' }, h('span', { class: 'logo', 'aria-hidden': 'true' }), 'ALEC Lab'),
      h('span', { class: 'tagline' }, 'emotion + cognition learning, Gadanho (JMLR 2003)'),
      nav, h('span', { class: 'spacer' }), tokenBox()),
    main);
  return { main, nav };
}

function start(): void {
  setReadToken(() => getToken() || null);
  const { main, nav } = shell();
  let cleanup: (() => void) | null = null;
  const route = () => {
    cleanup?.();
    const r = parseRoute(location.hash);
    for (const a of nav.querySelectorAll<HTMLAnchorElement>('a'))
      a.classList.toggle('active', a.dataset.route === (r.name === 'experiment' ? 'experiments' : r.name === 'notes' ? 'paper' : r.name === 'study' ? 'studies' : r.name));
    const titles: Record<string, string> = { compare: 'Compare', paper: 'The paper', notes: 'Reproduction notes' };
    document.title = r.name === 'experiment' ? `Experiment ${r.id} · ALEC Lab` : titles[r.name] ? `${titles[r.name]} · ALEC Lab` : 'ALEC Lab';
    main.replaceChildren();
    main.dataset.page = r.name;
    cleanup = PAGES[r.name](main, r);
    window.scrollTo(0, 0);
  };
  window.addEventListener('hashchange', route);
  route();
}

if (typeof document !== 'undefined' && document.getElementById('app')) start();
