// One colour per controller, the same as lab/report.py's figures: PRESET_COLORS, else a fallback
// picked by zlib.crc32 of the name (so a custom controller keeps its colour everywhere).
import { LAB } from './paper';

let table: Uint32Array | null = null;

/** zlib.crc32 of the UTF-8 bytes (Python's `zlib.crc32(name.encode())`). */
export function crc32(s: string): number {
  if (!table) {
    table = new Uint32Array(256);
    for (let n = 0; n < 256; n++) {
      let c = n;
      for (let k = 0; k < 8; k++) c = c & 1 ? 0xedb88320 ^ (c >>> 1) : c >>> 1;
      table[n] = c >>> 0;
    }
  }
  let crc = 0xffffffff;
  for (const b of new TextEncoder().encode(s)) crc = table[(crc ^ b) & 0xff] ^ (crc >>> 8);
  return (crc ^ 0xffffffff) >>> 0;
}

export function controllerColor(name: string): string {
  const fixed = LAB.preset_colors[name];
  if (fixed) return fixed;
  const fb = LAB.fallback_colors;
  return fb[crc32(name) % fb.length];
}

export function withAlpha(hex: string, alpha: number): string {
  const m = /^#?([0-9a-f]{2})([0-9a-f]{2})([0-9a-f]{2})$/i.exec(hex);
  if (!m) return hex;
  const [r, g, b] = m.slice(1).map((x) => parseInt(x, 16));
  return `rgba(${r}, ${g}, ${b}, ${alpha})`;
}

/** Runs of the same controller share a colour and differ in dash (report.py's line styles). */
export const DASHES: readonly (number[] | undefined)[] = [undefined, [8, 4], [2, 3], [8, 3, 2, 3]];

/**
 * Kelly's (1965) colours of maximum contrast, without white and black: 20 hues that stay
 * distinguishable side by side, for comparisons where the preset colours would repeat (the
 * same controller twice) or crowd (more than ten experiments, where tab10's and tab20's hues
 * pair up).
 */
export const CATEGORICAL_20: readonly string[] = [
  '#f3c300', '#875692', '#f38400', '#a1caf1', '#be0032', '#c2b280', '#848482', '#008856',
  '#e68fac', '#0067a5', '#f99379', '#604e97', '#f6a600', '#b3446c', '#dcd300', '#882d17',
  '#8db600', '#654522', '#e25822', '#2b3d26',
];
/** Up to this many different controllers keep their preset colours on the compare page. */
export const PRESET_COLOUR_LIMIT = 10;
