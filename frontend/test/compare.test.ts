import { describe, expect, it } from 'vitest';
import type { Experiment, Summary } from '../src/api';
import { tableToCsv } from '../src/csv';
import { parseIds, paperTable, styleItems } from '../src/pages/compare';
import { LAB } from '../src/paper';
import { CATEGORICAL_20 } from '../src/colors';
import { parseRoute } from '../src/main';

const exp = (id: number, preset: string | null, name = preset ?? 'custom') =>
  ({ id, name, preset, spec: { controller: { name } } }) as unknown as Experiment;
const summary = (energy: number) =>
  ({ experiment_id: 1, last_periods: 10, last_steps: 500_000, indicators: { energy: { mean: energy, ci95: 0.01, sd: 0.05, n: 100 }, collisions: { mean: 1.2, ci95: 0.3, sd: 1, n: 100 }, distance: { mean: 1.7, ci95: 0.03, sd: 0.1, n: 100 } } }) as unknown as Summary;
const item = (e: Experiment, energy: number) => ({ exp: e, summary: summary(energy), curves: null as never, label: `#${e.id} ${e.name}`, color: '#000' });

describe('compare page helpers', () => {
  it('parses the id list: positive integers, first occurrence kept, order kept', () => {
    expect(parseIds('3,1,2')).toEqual([3, 1, 2]);
    expect(parseIds('3, 3,x,-1,0,4.5,7')).toEqual([3, 7]);
    expect(parseIds(null)).toEqual([]);
  });

  it('colours by controller while they are distinct and few, else by position from 20 colours', () => {
    const s = styleItems([exp(1, 'ebii'), exp(2, 'eb')]);
    expect(s.map((x) => x.color)).toEqual(['#1f77b4', '#ff7f0e']);
    const repeat = styleItems([exp(1, 'ebii'), exp(2, 'eb'), exp(3, 'ebii')]);
    expect(new Set(repeat.map((x) => x.color)).size).toBe(3);
    const many = styleItems(Array.from({ length: 20 }, (_, i) => exp(i + 1, LAB.tables.flatMap((t) => t.rows.map((r) => r.preset)).filter((p, j, a) => a.indexOf(p) === j)[i])));
    expect(many.map((x) => x.color)).toEqual([...CATEGORICAL_20]);
    expect(many.every((x) => x.dash === undefined)).toBe(true);
  });

  it('has 20 colours that differ pairwise by at least ΔE 15 (CIE76) and show on white', () => {
    const lab = (hex: string) => {
      const lin = [1, 3, 5].map((i) => parseInt(hex.slice(i, i + 2), 16) / 255).map((c) => (c > 0.04045 ? ((c + 0.055) / 1.055) ** 2.4 : c / 12.92));
      const [x, y, z] = [
        (0.4124 * lin[0] + 0.3576 * lin[1] + 0.1805 * lin[2]) / 0.95047,
        0.2126 * lin[0] + 0.7152 * lin[1] + 0.0722 * lin[2],
        (0.0193 * lin[0] + 0.1192 * lin[1] + 0.9505 * lin[2]) / 1.08883,
      ].map((t) => (t > 216 / 24389 ? Math.cbrt(t) : (24389 / 27 * t + 16) / 116));
      return [116 * y - 16, 500 * (x - y), 200 * (y - z)];
    };
    const pts = CATEGORICAL_20.map(lab);
    let min = Infinity;
    for (let i = 0; i < pts.length; i++)
      for (let j = i + 1; j < pts.length; j++) min = Math.min(min, Math.hypot(...pts[i].map((v, k) => v - pts[j][k])));
    expect(new Set(CATEGORICAL_20).size).toBe(20);
    expect(min).toBeGreaterThanOrEqual(15);
    expect(Math.max(...pts.map((p) => p[0]))).toBeLessThan(90); // no colour near white
  });

  it('lays out Table 3 with the paper’s values beside ours', () => {
    const t3 = LAB.tables.find((t) => t.number === 3)!;
    const el = paperTable(t3, [item(exp(1, 'ebii'), 0.6), item(exp(2, 'random'), 0.03)])!;
    expect(el).not.toBeNull();
    const csv = tableToCsv(el).trim().split('\r\n');
    expect(csv[0]).toBe('Controller,energy mean,energy ci95,energy paper mean,energy paper ci95,collisions mean,collisions ci95,collisions paper mean,collisions paper ci95,distance mean,distance ci95,distance paper mean,distance paper ci95');
    expect(csv[1]).toBe('EBII (#1 ebii),0.6,0.01,0.61,0.03,1.2,0.3,1.21,0.39,1.7,0.03,1.68,0.03');
    expect(csv[2].startsWith('Random (#2 random),0.03,0.01,0.02,0.01')).toBe(true);
  });

  it('uses an equivalent row only when its own preset was not run', () => {
    const t5 = LAB.tables.find((t) => t.number === 5)!;
    const onlyEbii = paperTable(t5, [item(exp(1, 'ebii'), 0.6)])!;
    expect(onlyEbii.textContent).toContain('Only emotional learning');
    expect(paperTable(t5, [item(exp(1, 'ebii'), 0.6), item(exp(2, 'only-emotional'), 0.6)])!.querySelectorAll('tbody tr').length).toBe(1);
    expect(paperTable(LAB.tables[0], [item(exp(3, null, 'mine'), 0.5)])).toBeNull();
  });
});

describe('routes', () => {
  it('maps hashes to pages', () => {
    expect(parseRoute('').name).toBe('experiments');
    expect(parseRoute('#/experiments/12')).toMatchObject({ name: 'experiment', id: 12 });
    const r = parseRoute('#/compare?ids=1,2');
    expect(r.name).toBe('compare');
    expect(r.query.get('ids')).toBe('1,2');
  });
});
