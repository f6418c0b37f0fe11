// What the dashboard knows from lab/ — generated at build time from lab/paper.py, lab/report.py,
// sim/spec.py and agent/spec.py by scripts/paper-values.py (npm run gen:paper).
import data from './generated/paper.json';

export type PaperCell = { mean: number; ci95: number } | { text: string };
export interface PaperRow {
  preset: string;
  label: string;
  section: string;
  equivalent: string[];
  cells: Record<string, PaperCell>;
}
export interface PaperTable {
  number: number;
  caption: string;
  indicators: string[];
  sections: string[];
  rows: PaperRow[];
}
interface LabData {
  indicators: string[];
  indicator_titles: Record<string, string>;
  indicator_axes: Record<string, string>;
  table_headings: Record<string, string>;
  preset_colors: Record<string, string>;
  fallback_colors: string[];
  band_alpha: number;
  indicator_ranges: Record<string, (number | null)[]>;
  worlds: string[];
  rule_inputs: string[];
  behaviours: string[];
  tables: PaperTable[];
  figures: { number: number; caption: string; presets: string[] }[];
}

export const LAB = data as LabData;
/** The four indicators of the paper, in its order. */
export const INDICATORS: readonly string[] = LAB.indicators;

export const indicatorTitle = (k: string): string => LAB.indicator_titles[k] ?? k;
export const indicatorAxis = (k: string): string => LAB.indicator_axes[k] ?? k;
/** The unit part of report.py's axis label ("energy (mean level, 0–1)" → "mean level, 0–1"). */
export const indicatorUnit = (k: string): string => /\(([^)]*)\)\s*$/.exec(indicatorAxis(k))?.[1] ?? indicatorAxis(k);
/** The values an indicator can take (lab.indicators.INDICATOR_RANGES): CI bands are clipped to it. */
export function indicatorRange(k: string): readonly [number | null, number | null] {
  const r = LAB.indicator_ranges[k];
  return r ? [r[0] ?? null, r[1] ?? null] : [null, null];
}
export const tableHeading = (k: string): string => LAB.table_headings[k] ?? indicatorTitle(k);

/** The paper's rows for a preset, by table number (like `lab.paper.REFERENCE`). */
export function paperRows(preset: string | null | undefined): { table: PaperTable; row: PaperRow }[] {
  if (!preset) return [];
  const out: { table: PaperTable; row: PaperRow }[] = [];
  for (const table of LAB.tables)
    for (const row of table.rows) if (row.preset === preset) out.push({ table, row });
  return out;
}

/** The row a preset reproduces in a table: its own, else one that names it as equivalent. */
export function rowFor(table: PaperTable, preset: string): PaperRow | undefined {
  return table.rows.find((r) => r.preset === preset) ?? table.rows.find((r) => r.equivalent.includes(preset));
}
