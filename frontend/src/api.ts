// The typed HTTP client. Every type comes from src/generated/api.ts (openapi-typescript over the
// backend's openapi.json); paths are checked against the generated `paths` at compile time.
import {
  experimentPublicStatusValues,
  type components,
  type operations,
  type paths,
} from './generated/api';

type Schemas = components['schemas'];
export type Experiment = Schemas['ExperimentPublic'];
export type ExperimentPage = Schemas['ExperimentsPublic'];
export type ExperimentCreate = Schemas['ExperimentCreate'];
export type ExperimentStatus = Experiment['status'];
export type Curves = Schemas['CurvesPublic'];
export type CurveStats = Schemas['CurveStats'];
export type Summary = Schemas['SummaryPublic'];
export type SummaryStats = Schemas['SummaryStats'];
export type Trial = Schemas['TrialPublic'];
export type Trials = Schemas['TrialsPublic'];
export type Checkpoints = Schemas['CheckpointsPublic'];
export type Rules = Schemas['RulesPublic'];
export type Preset = Schemas['PresetPublic'];
export type Presets = Schemas['PresetsPublic'];
export type CompareRequest = Schemas['CompareRequest'];
export type CompareResponse = Schemas['CompareResponse'];
export type Comparison = Schemas['Comparison'];
export type CompareCheck = Schemas['CompareCheckResponse'];
export type PairCheck = Schemas['PairCheck'];
/** The data of an SSE event (documented inline on the events routes, not as a component). */
export type ProgressEvent =
  operations['all_events_api_events_get']['responses'][200]['content']['text/event-stream'];
export type Paper = Schemas['PaperPublic'];
export type PaperGap = Schemas['PaperGap'];
export type PaperTableCell = Schemas['PaperTableCell'];
export type Notes = Schemas['NotesPublic'];
export type FieldError = Schemas['FieldError'];
export type Study = Schemas['StudyPublic'];
export type StudySetting = Schemas['SettingPublic'];
export type StudyPage = Schemas['StudiesPublic'];
export type ValidationProblem = Schemas['ValidationProblem'];

/** Every experiment status, in the order the backend declares them. */
export const STATUSES: readonly ExperimentStatus[] = experimentPublicStatusValues;
export const TERMINAL: ReadonlySet<string> = new Set(['completed', 'failed', 'cancelled']);

/** A non-2xx answer; `body` is the parsed JSON (a Message or a ValidationProblem) if any. */
export class ApiError extends Error {
  constructor(
    readonly status: number,
    readonly body: unknown,
    message: string,
  ) {
    super(message);
    this.name = 'ApiError';
  }

  /** A write refused for want of a (valid) token. */
  get isAuthRefusal(): boolean {
    return this.status === 401 || this.status === 403;
  }

  /** The 422 problems, if this is a validation error. */
  get problems(): FieldError[] {
    const detail = (this.body as { detail?: unknown } | null)?.detail;
    return this.status === 422 && Array.isArray(detail) ? (detail as FieldError[]) : [];
  }
}

function describe(status: number, body: unknown): string {
  if (body && typeof body === 'object') {
    const b = body as { message?: unknown; detail?: unknown };
    if (typeof b.message === 'string') return b.message;
    if (typeof b.detail === 'string') return b.detail;
  }
  return `HTTP ${status}`;
}

/** Fill `{name}` segments of a generated path. */
export function apiPath<P extends keyof paths>(
  path: P,
  params: Record<string, string | number> = {},
  query: Record<string, string | number | boolean | undefined | null> = {},
): string {
  const filled = path.replace(/\{(\w+)\}/g, (_, k: string) => {
    if (!(k in params)) throw new Error(`apiPath: ${path} needs ${k}`);
    return encodeURIComponent(String(params[k]));
  });
  const q = new URLSearchParams();
  for (const [k, v] of Object.entries(query)) if (v !== undefined && v !== null) q.set(k, String(v));
  const qs = q.toString();
  return qs ? `${filled}?${qs}` : filled;
}

export interface RequestOptions {
  /** For writes; reads use the stored token on their own (see `readToken`). */
  token?: string | null;
  signal?: AbortSignal;
}

/**
 * The token reads send: reads are open while the server is on loopback, but a server on another
 * interface wants a token for them too. Set by main.ts from localStorage.
 */
let readToken: () => string | null = () => null;
export function setReadToken(get: () => string | null): void {
  readToken = get;
}

/** Tell the page (its token field listens) when `err` is a write refused for want of a token;
 * true if it was. */
export function reportAuthRefusal(err: unknown): boolean {
  const refused = err instanceof ApiError && err.isAuthRefusal;
  if (refused) document.dispatchEvent(new CustomEvent('alec:auth-error'));
  return refused;
}

async function request<T>(
  method: 'GET' | 'POST',
  url: string,
  body?: unknown,
  opts: RequestOptions = {},
): Promise<T> {
  const headers: Record<string, string> = { Accept: 'application/json' };
  if (body !== undefined) headers['Content-Type'] = 'application/json';
  const token = opts.token ?? (method === 'GET' ? readToken() : null);
  if (token) headers.Authorization = `Bearer ${token}`;
  let res = await fetch(url, {
    method,
    headers,
    body: body === undefined ? undefined : JSON.stringify(body),
    signal: opts.signal,
  });
  if (res.status === 401 && method === 'GET' && token && !opts.token) {
    // A stale token makes even open reads fail (an unknown token is a 401): try without it.
    delete headers.Authorization;
    res = await fetch(url, { method, headers, signal: opts.signal });
    if (typeof document !== 'undefined') document.dispatchEvent(new CustomEvent('alec:auth-error'));
  }
  const text = await res.text();
  let parsed: unknown = null;
  if (text) {
    try {
      parsed = JSON.parse(text);
    } catch {
      parsed = text;
    }
  }
  if (!res.ok) throw new ApiError(res.status, parsed, describe(res.status, parsed));
  return parsed as T;
}

export interface ListQuery {
  limit?: number;
  offset?: number;
  status?: ExperimentStatus | null;
  preset?: string | null;
  /** Name or preset contains this (any case); filtered on the server, so `count` is exact. */
  q?: string | null;
}

export const api = {
  listExperiments: (q: ListQuery = {}, o?: RequestOptions) =>
    request<ExperimentPage>('GET', apiPath('/api/experiments', {}, { ...q }), undefined, o),
  listStudies: (o?: RequestOptions) => request<StudyPage>('GET', apiPath('/api/studies'), undefined, o),
  getStudy: (id: number, o?: RequestOptions) =>
    request<Study>('GET', apiPath('/api/studies/{study_id}', { study_id: id }), undefined, o),
  getExperiment: (id: number, o?: RequestOptions) =>
    request<Experiment>('GET', apiPath('/api/experiments/{experiment_id}', { experiment_id: id }), undefined, o),
  createExperiment: (body: ExperimentCreate, o?: RequestOptions) =>
    request<Experiment>('POST', apiPath('/api/experiments'), body, o),
  cancelExperiment: (id: number, o?: RequestOptions) =>
    request<Experiment>(
      'POST',
      apiPath('/api/experiments/{experiment_id}/cancel', { experiment_id: id }),
      undefined,
      o,
    ),
  /** Per-period mean, n and 95 % CI (one point per period); `trials` adds per-trial series. */
  getCurves: (id: number, trials = false, o?: RequestOptions) =>
    request<Curves>(
      'GET',
      apiPath('/api/experiments/{experiment_id}/curves', { experiment_id: id }, trials ? { trials: true } : {}),
      undefined,
      o,
    ),
  getSummary: (id: number, o?: RequestOptions) =>
    request<Summary>('GET', apiPath('/api/experiments/{experiment_id}/summary', { experiment_id: id }), undefined, o),
  getTrials: (id: number, o?: RequestOptions) =>
    request<Trials>('GET', apiPath('/api/experiments/{experiment_id}/trials', { experiment_id: id }), undefined, o),
  getCheckpoints: (id: number, trial: number, o?: RequestOptions) =>
    request<Checkpoints>(
      'GET',
      apiPath('/api/experiments/{experiment_id}/trials/{index}/checkpoints', { experiment_id: id, index: trial }),
      undefined,
      o,
    ),
  getRules: (id: number, trial: number, period: number | null, o?: RequestOptions) =>
    request<Rules>(
      'GET',
      apiPath(
        '/api/experiments/{experiment_id}/trials/{index}/rules',
        { experiment_id: id, index: trial },
        { period },
      ),
      undefined,
      o,
    ),
  /** The paper's tables, verdicts and claims from `ids` (default: the server's choice). */
  getPaper: (ids: number[] | null, o?: RequestOptions) =>
    request<Paper>('GET', apiPath('/api/paper', {}, { ids: ids?.length ? ids.join(',') : null }), undefined, o),
  getNotes: (o?: RequestOptions) => request<Notes>('GET', apiPath('/api/paper/notes'), undefined, o),
  listPresets: (o?: RequestOptions) => request<Presets>('GET', apiPath('/api/presets'), undefined, o),
  compare: (body: CompareRequest, o?: RequestOptions) =>
    request<CompareResponse>('POST', apiPath('/api/compare'), body, o),
  /** Before the tests: can each experiment be tested against the first, and how do they differ. */
  compareCheck: (experiments: number[], o?: RequestOptions) =>
    request<CompareCheck>('POST', apiPath('/api/compare/check'), { experiments }, o),
};

/** An event stream's URL. EventSource cannot send an Authorization header, so a stored token
 * goes in `?token=` (the server accepts it on its two event streams only). */
export const eventsUrl = (id?: number, token: string | null = readToken()): string => {
  const path =
    id === undefined
      ? apiPath('/api/events')
      : apiPath('/api/experiments/{experiment_id}/events', { experiment_id: id });
  return token ? `${path}?token=${encodeURIComponent(token)}` : path;
};

/** The live view of one trial (served by `live/` behind the backend). */
export const liveUrl = (experiment: number, trial: number): string =>
  `/live/?experiment=${experiment}&trial=${trial}`;

/** The controller name an experiment is coloured and labelled by: its preset, else its spec's. */
export function controllerName(e: Pick<Experiment, 'preset' | 'spec'>): string {
  return e.preset ?? e.spec.controller?.name ?? 'custom';
}
