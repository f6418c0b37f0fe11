// Learning curves on canvas with uPlot: per indicator, each experiment's mean per period with its
// 95 % CI as a band (uPlot bands between mean − ci and mean + ci), optionally every trial as a
// thin line underneath. PNG export composes title, canvas and legend on a white background.
import uPlot from 'uplot';
import 'uplot/dist/uPlot.min.css';
import { withAlpha } from './colors';
import { download } from './csv';
import { h } from './dom';
import { indicatorAxis, indicatorRange, indicatorTitle, indicatorUnit, LAB } from './paper';
import { band, fmtMeanCi, digitsFor, stepScale } from './stats';

export interface CurveSeries {
  label: string;
  color: string;
  dash?: number[];
  /** Steps at the end of each period. */
  x: number[];
  mean: (number | null)[];
  ci95: (number | null)[];
  n?: number[];
  /** Per-trial series aligned with x (only when trials are toggled on). */
  trials?: (number | null)[][] | null;
}

export interface CurveChart {
  el: HTMLElement;
  plot: uPlot;
  setSeries(series: CurveSeries[]): void;
  toPng(): string;
  destroy(): void;
}

const FONT = '12px system-ui, -apple-system, "Segoe UI", Roboto, sans-serif';
const LABEL_FONT = '600 12px system-ui, -apple-system, "Segoe UI", Roboto, sans-serif';
const AXIS = { stroke: '#444', grid: { stroke: '#e8e8e8', width: 1 }, ticks: { stroke: '#ccc', width: 1 }, font: FONT, labelFont: LABEL_FONT };

function fmtTick(v: number): string {
  const a = Math.abs(v);
  if (a === 0) return '0';
  if (a >= 1000) return v.toLocaleString('en-US', { maximumFractionDigits: 0 });
  if (a >= 10) return v.toFixed(0);
  if (a >= 1) return String(Math.round(v * 10) / 10);
  return String(Math.round(v * 1000) / 1000);
}

interface Layout {
  data: uPlot.AlignedData;
  series: uPlot.Series[];
  bands: uPlot.Band[];
  /** Data-column index of each curve's mean (for the cursor readout). */
  means: { col: number; s: CurveSeries }[];
}

function layout(list: CurveSeries[], indicator: string): Layout {
  const tables: uPlot.AlignedData[] = [];
  const series: uPlot.Series[] = [{ label: 'steps' }];
  const bands: uPlot.Band[] = [];
  const means: { col: number; s: CurveSeries }[] = [];
  let col = 1;
  const trialAlpha = list.length > 1 ? 0.3 : 0.35;
  for (const s of list) {
    const { lower, upper } = band(s.mean, s.ci95, indicatorRange(indicator));
    const cols: (number | null)[][] = [];
    for (const t of s.trials ?? []) {
      cols.push(t);
      series.push({ label: `${s.label} trial`, stroke: withAlpha(s.color, trialAlpha), width: 1, points: { show: false }, spanGaps: true });
    }
    col += cols.length;
    cols.push(lower, upper, s.mean);
    const edge = { stroke: 'rgba(0,0,0,0)', width: 0, points: { show: false }, spanGaps: true };
    series.push({ label: `${s.label} −CI`, ...edge }, { label: `${s.label} +CI`, ...edge });
    bands.push({ series: [col + 1, col], fill: withAlpha(s.color, LAB.band_alpha) });
    series.push({ label: s.label, stroke: s.color, width: 2, dash: s.dash, points: { show: s.x.length <= 12, size: 5, fill: s.color }, spanGaps: true });
    means.push({ col: col + 2, s });
    col += 3;
    tables.push([s.x, ...cols] as uPlot.AlignedData);
  }
  const data = tables.length === 0 ? ([[]] as unknown as uPlot.AlignedData) : tables.length === 1 ? tables[0] : uPlot.join(tables);
  return { data, series, bands, means };
}

/** A padded axis range kept inside an indicator's bounds (null: unbounded on that side). */
function clampRange(r: uPlot.Range.MinMax, [lo, hi]: readonly [number | null, number | null]): uPlot.Range.MinMax {
  let [a, b] = r;
  if (lo !== null && a !== null && a < lo) a = lo;
  if (hi !== null && b !== null && b > hi) b = hi;
  return [a, b];
}

/** One indicator's chart. Call after `container` is in the document (it sizes to its width). */
export function curveChart(
  container: HTMLElement,
  indicator: string,
  list: CurveSeries[],
  options: { height?: number; filename?: string; xMax?: number } = {},
): CurveChart {
  const height = options.height ?? 260;
  const title = indicatorTitle(indicator);
  const readout = h('div', { class: 'readout', 'aria-live': 'off' }, '\u00a0');
  const plotEl = h('div', { class: 'plot' });
  const png = h('button', { class: 'btn small', type: 'button', 'data-action': 'png', title: `Download the ${title.toLowerCase()} chart as PNG` }, 'PNG');
  const el = h('figure', { class: 'chart', 'data-indicator': indicator },
    h('figcaption', null, h('span', null, title, h('span', { class: 'unit' }, ` — ${indicatorUnit(indicator)}`)), png), plotEl, readout);
  container.append(el);
  png.addEventListener('click', () => download(`${options.filename ?? 'curve'}-${indicator}.png`, chart.toPng()));

  let current = layout(list, indicator);
  const width = () => Math.max(280, Math.floor(plotEl.clientWidth || container.clientWidth || 560));

  const build = (lay: Layout): uPlot => {
    // A running experiment's x axis spans its whole protocol, so the curve grows into it.
    const maxX = Math.max(options.xMax ?? 0, ...list.map((s) => s.x[s.x.length - 1] ?? 0));
    const { scale, label } = stepScale(maxX);
    const opts: uPlot.Options = {
      width: width(),
      height,
      pxAlign: 0,
      legend: { show: false },
      cursor: { points: { show: false }, drag: { x: true, y: false, setScale: true } },
      // x from 0 like the paper's figures; the y range is uPlot's (padded around the data),
      // kept inside the indicator's range (energy 0–1, collisions 0–100 %, distance ≥ 0).
      scales: {
        x: { time: false, range: (_u, _min, max) => [0, Math.max(max, maxX) || 1] },
        y: { range: (_u, min, max) => clampRange(uPlot.rangeNum(min, max, 0.1, true), indicatorRange(indicator)) },
      },
      series: lay.series,
      bands: lay.bands,
      axes: [
        { ...AXIS, label, labelSize: 20, values: (_u, splits) => splits.map((v) => fmtTick(v / scale)) },
        { ...AXIS, label: indicatorUnit(indicator), labelSize: 18, size: 54, values: (_u, splits) => splits.map(fmtTick) },
      ],
      hooks: {
        // What the y axis shows (its range follows the clipped bands), for tests and readers.
        draw: [
          (u) => {
            el.dataset.yMin = String(u.scales.y.min);
            el.dataset.yMax = String(u.scales.y.max);
          },
        ],
        setCursor: [
          (u) => {
            const i = u.cursor.idx;
            if (i === null || i === undefined) {
              readout.textContent = '\u00a0';
              return;
            }
            const x = u.data[0][i];
            const parts = current.means.map(({ col, s }) => {
              const j = s.x.indexOf(x as number);
              const m = u.data[col][i] as number | null;
              const ci = j >= 0 ? s.ci95[j] : null;
              const n = j >= 0 && s.n ? ` (n ${s.n[j]})` : '';
              return `${s.label}: ${fmtMeanCi(m, ci, digitsFor(ci, 3))}${n}`;
            });
            readout.textContent = `step ${Number(x).toLocaleString('en-US')} — ${parts.join(' · ')}`;
          },
        ],
      },
    };
    el.dataset.curves = String(lay.means.length);
    el.dataset.trialLines = String(list.reduce((n, s) => n + (s.trials?.length ?? 0), 0));
    el.dataset.points = String(Math.max(0, ...list.map((s) => s.x.length)));
    return new uPlot(opts, lay.data, plotEl);
  };

  let plot = build(current);
  const ro = new ResizeObserver(() => {
    const w = width();
    if (Math.abs(w - plot.width) > 1) plot.setSize({ width: w, height });
  });
  ro.observe(plotEl);

  const chart: CurveChart = {
    el,
    get plot() {
      return plot;
    },
    setSeries(next) {
      list = next;
      current = layout(next, indicator);
      plot.destroy();
      plot = build(current);
    },
    toPng() {
      return composePng(plot, `${title} — ${indicatorAxis(indicator)}`, list);
    },
    destroy() {
      ro.disconnect();
      plot.destroy();
      el.remove();
    },
  };
  return chart;
}

/** Title + the uPlot canvas + a legend, on white (uPlot's canvas is transparent). */
function composePng(plot: uPlot, title: string, list: CurveSeries[]): string {
  const src = plot.ctx.canvas;
  const ratio = src.width / Math.max(1, plot.width);
  const pad = 12 * ratio;
  const titleH = 26 * ratio;
  const rowH = 18 * ratio;
  const legendH = (list.length ? list.length * rowH + pad : 0) + 22 * ratio;
  const out = document.createElement('canvas');
  out.width = src.width + 2 * pad;
  out.height = titleH + src.height + legendH + pad;
  const ctx = out.getContext('2d');
  if (!ctx) return src.toDataURL('image/png');
  ctx.fillStyle = '#fff';
  ctx.fillRect(0, 0, out.width, out.height);
  ctx.fillStyle = '#111';
  ctx.font = `600 ${14 * ratio}px system-ui, sans-serif`;
  ctx.textBaseline = 'middle';
  ctx.fillText(title, pad, titleH / 2 + 4 * ratio);
  ctx.drawImage(src, pad, titleH);
  let y = titleH + src.height + pad + rowH / 2;
  ctx.font = `${12 * ratio}px system-ui, sans-serif`;
  for (const s of list) {
    ctx.fillStyle = withAlpha(s.color, LAB.band_alpha);
    ctx.fillRect(pad, y - 5 * ratio, 28 * ratio, 10 * ratio);
    ctx.strokeStyle = s.color;
    ctx.lineWidth = 2 * ratio;
    ctx.setLineDash((s.dash ?? []).map((d) => d * ratio));
    ctx.beginPath();
    ctx.moveTo(pad, y);
    ctx.lineTo(pad + 28 * ratio, y);
    ctx.stroke();
    ctx.setLineDash([]);
    ctx.fillStyle = '#222';
    ctx.fillText(s.label, pad + 36 * ratio, y);
    y += rowH;
  }
  ctx.fillStyle = '#666';
  ctx.font = `${11 * ratio}px system-ui, sans-serif`;
  ctx.fillText('line: mean over trials per period · band: 95 % CI of the mean', pad, y + 2 * ratio);
  return out.toDataURL('image/png');
}

/**
 * The shared legend of a chart grid (DOM; the PNG export draws its own). With `onToggle`, each
 * entry is a button that hides or shows that series on every chart.
 */
export function legend(
  list: CurveSeries[],
  opts: { hidden?: ReadonlySet<string>; onToggle?: (label: string) => void; note?: string } = {},
): HTMLElement {
  const note = opts.note ?? 'line: mean per period · band: 95 % CI of the mean';
  const el = h('div', { class: 'legend' },
    list.map((s) => {
      const off = opts.hidden?.has(s.label) ?? false;
      const attrs = { class: `legend-item${off ? ' off' : ''}`, 'data-label': s.label };
      const body = [h('span', { class: 'legend-swatch', 'aria-hidden': 'true' }), s.label];
      return opts.onToggle
        ? h('button', { ...attrs, type: 'button', 'aria-pressed': String(!off), title: off ? 'show this series' : 'hide this series', onclick: () => opts.onToggle?.(s.label) }, body)
        : h('span', attrs, body);
    }),
    h('span', { class: 'legend-note' }, note));
  paintLegend(el, list);
  return el;
}

/** Fill the legend's swatches (SVG built as markup: h() creates HTML elements, not SVG). */
function paintLegend(el: HTMLElement, list: CurveSeries[]): void {
  const slots = el.querySelectorAll('.legend-swatch');
  list.forEach((s, i) => {
    const slot = slots[i];
    if (!slot) return;
    const dash = s.dash ? ` stroke-dasharray="${s.dash.join(' ')}"` : '';
    slot.innerHTML = `<svg width="30" height="12" viewBox="0 0 30 12"><rect x="0" y="1" width="30" height="10" fill="${withAlpha(s.color, LAB.band_alpha)}"/>` +
      `<line x1="0" y1="6" x2="30" y2="6" stroke="${s.color}" stroke-width="2"${dash}/></svg>`;
  });
}
