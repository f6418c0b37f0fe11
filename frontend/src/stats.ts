// Shaping the server's aggregates for plotting and tables (the statistics themselves are
// computed on the server; nothing here estimates anything).
import type { CurveStats, Curves } from './api';

/** An indicator's possible values (lab.indicators.INDICATOR_RANGES); null = unbounded. */
export type Range = readonly [number | null, number | null];

/**
 * Lower and upper edges of the 95 % CI band: mean ∓ ci95, null where either is unknown, clipped
 * to the indicator's `range` (a band past energy 1 or below 0 collisions shows impossible
 * values; the tables keep the unclipped numbers).
 */
export function band(mean: readonly (number | null)[], ci95: readonly (number | null)[], range: Range = [null, null]) {
  const [lo, hi] = range;
  const clip = (v: number) => Math.min(hi ?? Infinity, Math.max(lo ?? -Infinity, v));
  const lower: (number | null)[] = [];
  const upper: (number | null)[] = [];
  for (let i = 0; i < mean.length; i++) {
    const m = mean[i];
    const c = ci95[i];
    const ok = m !== null && m !== undefined && c !== null && c !== undefined && Number.isFinite(m) && Number.isFinite(c);
    lower.push(ok ? clip(m - c) : null);
    upper.push(ok ? clip(m + c) : null);
  }
  return { lower, upper };
}

/** x of each point: the step at which its period ends, (period + 1) × period_steps. */
export function stepsOf(c: Pick<Curves, 'periods' | 'period_steps'>): number[] {
  return c.periods.map((p) => (p + 1) * c.period_steps);
}

/** The x-axis scale report.py uses: ×10⁵ steps for long runs, plain steps otherwise. */
export function stepScale(maxSteps: number): { scale: number; label: string } {
  return maxSteps >= 100_000 ? { scale: 100_000, label: 'steps (×10⁵)' } : { scale: 1, label: 'steps' };
}

/** The most points any indicator of a curves payload carries (the payload-size target). */
export function maxPoints(c: Pick<Curves, 'indicators'>): number {
  return Math.max(0, ...Object.values(c.indicators).map((s: CurveStats) => s.mean.length));
}

/** Decimals for a value: enough to show its CI's leading digit, 2 by default (the paper's). */
export function digitsFor(ci: number | null | undefined, base = 2): number {
  if (ci === null || ci === undefined || !Number.isFinite(ci) || ci <= 0) return base;
  const lead = -Math.floor(Math.log10(ci));
  return Math.min(6, Math.max(base, lead));
}

export function fmtNum(x: number | null | undefined, digits = 2): string {
  if (x === null || x === undefined || !Number.isFinite(x)) return '—';
  const s = x.toFixed(digits);
  return /^-0\.?0*$/.test(s) ? s.slice(1) : s;
}

/** `0.61 ± 0.03` (the paper's table cells). */
export function fmtMeanCi(mean: number | null | undefined, ci: number | null | undefined, digits = 2): string {
  if (mean === null || mean === undefined || !Number.isFinite(mean)) return '—';
  return ci === null || ci === undefined || !Number.isFinite(ci)
    ? fmtNum(mean, digits)
    : `${fmtNum(mean, digits)} ± ${fmtNum(ci, digits)}`;
}

/**
 * A p-value as text. A permutation p of 0 only says no relabelling reached the observed F: with
 * K permutations it reads "< 1/K" ("< 1e-4" for K = 10,000), never "0" (lab.stats.format_p).
 */
export function fmtP(p: number | null | undefined, permutations?: number | null): string {
  if (p === null || p === undefined || !Number.isFinite(p)) return '—';
  if (p === 0) {
    if (!permutations) return '0';
    const [mantissa, exponent] = (1 / permutations).toExponential(0).split('e');
    return `< ${mantissa}e${Number(exponent)}`;
  }
  if (p < 1e-4) return p.toExponential(1);
  return p < 0.01 ? p.toFixed(4) : p.toFixed(3);
}

export function fmtDuration(seconds: number | null | undefined): string {
  if (seconds === null || seconds === undefined || !Number.isFinite(seconds) || seconds < 0) return '';
  if (seconds < 1) return '< 1 s';
  if (seconds < 90) return `${Math.round(seconds)} s`;
  if (seconds < 5400) return `${Math.round(seconds / 60)} min`;
  if (seconds < 172_800) return `${(seconds / 3600).toFixed(1)} h`;
  return `${(seconds / 86_400).toFixed(1)} d`;
}

export function fmtSteps(n: number): string {
  if (n >= 1_000_000 && n % 100_000 === 0) return `${n / 1_000_000}M`;
  if (n >= 10_000 && n % 1000 === 0) return `${n / 1000}k`;
  return n.toLocaleString('en-US');
}
