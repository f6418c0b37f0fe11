import { describe, expect, it } from 'vitest';
import type { Paper, PaperGap } from '../src/api';
import { gapNote, markdown, paperTableEl } from '../src/pages/paperPage';
import { tableToCsv } from '../src/csv';

const gap = (indicator: string, ours: number, paper: number): PaperGap => ({
  experiment_id: 1, table: 3, row: 'EBII', indicator, ours, paper, text: `${indicator}: ours ${ours.toFixed(2)}, paper ${paper.toFixed(2)}`,
});

describe('paper page', () => {
  it('says in one line where ours differs, with a link to the notes', () => {
    const el = gapNote([gap('energy', 0.12, 0.61), gap('distance', 1.33, 1.68)])!;
    expect(el.textContent).toContain('energy: ours 0.12, paper 0.61 · distance: ours 1.33, paper 1.68');
    expect(el.querySelector('a')!.getAttribute('href')).toBe('#/notes');
    expect(gapNote([])).toBeNull();
  });

  it('lays a table out as the paper does, marks cells whose intervals do not touch', () => {
    const t: Paper['tables'][number] = {
      number: 3, caption: 'EBII compared', indicators: ['energy'], sections: [''],
      rows: [
        { label: 'EBII', section: '', preset: 'ebii', experiment_id: 15, cells: { energy: { ours: { mean: 0.12, ci95: 0.03, n: 20 }, paper: { mean: 0.61, ci95: 0.03 }, paper_text: null, differs: true } } },
        { label: 'EB (not run)', section: '', preset: 'eb', experiment_id: null, cells: { energy: { ours: null, paper: { mean: 0.54, ci95: 0.01 }, paper_text: null, differs: false } } },
      ],
    };
    const el = paperTableEl(t);
    const rows = el.querySelectorAll('tbody tr');
    expect(rows[0].textContent).toContain('0.12 ± 0.03 ≠ paper');
    expect(rows[0].querySelector('a')!.getAttribute('href')).toBe('#/experiments/15');
    expect(rows[1].textContent).not.toContain('≠');
    expect(tableToCsv(el).split('\r\n')[1]).toBe('EBII,0.12,0.03,0.61,0.03');
  });

  it('renders the notes’ Markdown: headings, lists, emphasis, code; no foreign links', () => {
    const el = markdown('### The budget\n\nWe ran **20 trials** of `3,000,000`\nsteps.\n\n- one\n- two [x](https://example.org)');
    expect(el.querySelector('h4')!.textContent).toBe('The budget');
    expect(el.querySelector('p strong')!.textContent).toBe('20 trials');
    expect(el.querySelector('p')!.textContent).toBe('We ran 20 trials of 3,000,000 steps.');
    expect(el.querySelectorAll('li').length).toBe(2);
    expect(el.querySelector('a')).toBeNull();
  });
});
