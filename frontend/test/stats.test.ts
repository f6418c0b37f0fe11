import { describe, expect, it } from 'vitest';
import { band, digitsFor, fmtDuration, fmtMeanCi, fmtP, fmtSteps, maxPoints, stepScale, stepsOf } from '../src/stats';

describe('band', () => {
  it('is mean ∓ ci95, with gaps where the mean or the CI is unknown', () => {
    const { lower, upper } = band([1, 2, null, 4], [0.5, null, 0.1, 1]);
    expect(lower).toEqual([0.5, null, null, 3]);
    expect(upper).toEqual([1.5, null, null, 5]);
  });
  it('keeps lengths aligned with the input', () => {
    expect(band([], []).lower).toEqual([]);
  });
  it('clips the band to the indicator’s range (energy 0–1, distance ≥ 0)', () => {
    const energy = band([0.95, 0.02], [0.1, 0.05], [0, 1]);
    expect(energy.upper[0]).toBe(1);
    expect(energy.lower[1]).toBe(0);
    expect(energy.lower[0]).toBeCloseTo(0.85);
    expect(band([0.1], [0.3], [0, null]).lower).toEqual([0]);
    expect(band([0.1], [0.3], [0, null]).upper[0]).toBeCloseTo(0.4);
  });
});

describe('x axis', () => {
  it('places each period at its last step', () => {
    expect(stepsOf({ periods: [0, 1, 3], period_steps: 500 })).toEqual([500, 1000, 2000]);
  });
  it('switches to ×10⁵ steps for long runs like report.py', () => {
    expect(stepScale(3_000_000)).toEqual({ scale: 100_000, label: 'steps (×10⁵)' });
    expect(stepScale(2000)).toEqual({ scale: 1, label: 'steps' });
  });
});

describe('maxPoints', () => {
  it('is the longest indicator series of a payload', () => {
    const s = (n: number) => ({ mean: Array(n).fill(0), n: Array(n).fill(2), ci95: Array(n).fill(0) });
    expect(maxPoints({ indicators: { energy: s(60), distance: s(59) } })).toBe(60);
    expect(maxPoints({ indicators: {} })).toBe(0);
  });
});

describe('formatting', () => {
  it('prints the paper’s mean ± CI cells', () => {
    expect(fmtMeanCi(0.6123, 0.0291)).toBe('0.61 ± 0.03');
    expect(fmtMeanCi(-0.001, 0.05)).toBe('0.00 ± 0.05');
    expect(fmtMeanCi(1.5, null)).toBe('1.50');
    expect(fmtMeanCi(null, 0.1)).toBe('—');
  });
  it('shows enough decimals for small CIs', () => {
    expect(digitsFor(0.03)).toBe(2);
    expect(digitsFor(0.002)).toBe(3);
    expect(digitsFor(null)).toBe(2);
    expect(digitsFor(0)).toBe(2);
  });
  it('formats p-values, durations and step counts', () => {
    expect(fmtP(0)).toBe('0');
    expect(fmtP(0, 10_000)).toBe('< 1e-4');
    expect(fmtP(0, 100_000)).toBe('< 1e-5');
    expect(fmtP(0.0042, 10_000)).toBe('0.0042');
    expect(fmtP(0.00001)).toBe('1.0e-5');
    expect(fmtP(0.0042)).toBe('0.0042');
    expect(fmtP(0.31)).toBe('0.310');
    expect(fmtDuration(0.2)).toBe('< 1 s');
    expect(fmtDuration(42)).toBe('42 s');
    expect(fmtDuration(600)).toBe('10 min');
    expect(fmtDuration(null)).toBe('');
    expect(fmtSteps(3_000_000)).toBe('3M');
    expect(fmtSteps(50_000)).toBe('50k');
    expect(fmtSteps(2000)).toBe('2,000');
  });
});
