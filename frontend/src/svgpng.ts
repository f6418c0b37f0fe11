// PNG export of an SVG plot (the study page's plots and heat maps), like the charts' PNG button:
// the SVG serialised with its fonts inline, drawn at 2× on a white canvas, downloaded.
import { download } from './csv';
import { h } from './dom';

const SCALE = 2;

/** The SVG as a PNG data URL, on white, at `scale` × its size. */
export function svgToPng(svg: SVGSVGElement, scale = SCALE): Promise<string> {
  const width = Number(svg.getAttribute('width')) || svg.clientWidth;
  const height = Number(svg.getAttribute('height')) || svg.clientHeight;
  const clone = svg.cloneNode(true) as SVGSVGElement;
  clone.setAttribute('xmlns', 'http://www.w3.org/2000/svg');
  clone.setAttribute('font-family', 'system-ui, sans-serif');
  const url = `data:image/svg+xml;charset=utf-8,${encodeURIComponent(new XMLSerializer().serializeToString(clone))}`;
  return new Promise((resolve, reject) => {
    const img = new Image();
    img.onload = () => {
      const canvas = document.createElement('canvas');
      canvas.width = width * scale;
      canvas.height = height * scale;
      const ctx = canvas.getContext('2d');
      if (!ctx) return reject(new Error('PNG export: no 2D canvas'));
      ctx.fillStyle = '#fff';
      ctx.fillRect(0, 0, canvas.width, canvas.height);
      ctx.drawImage(img, 0, 0, canvas.width, canvas.height);
      resolve(canvas.toDataURL('image/png'));
    };
    img.onerror = () => reject(new Error('PNG export: the plot did not draw'));
    img.src = url;
  });
}

/** The plot in a figure with a PNG button (`data-action="png"`) that downloads it as `filename`. */
export function pngFigure(svg: SVGSVGElement, filename: string, title: string): HTMLElement {
  const button = h('button', { class: 'btn small', type: 'button', 'data-action': 'png', title: `Download ${title} as PNG` }, 'PNG');
  button.addEventListener('click', () => {
    void svgToPng(svg).then((png) => download(filename, png)).catch((e: Error) => { button.title = e.message; });
  });
  return h('figure', { class: 'study-plot', 'data-indicator': svg.dataset.indicator ?? null }, svg, button);
}
