// One image of a page's charts (instead of a mode bar on each): every drawn Plotly chart, one
// below the other, as a single PNG.
import { h, saveBlob, toast } from '../dom.js';

function loadImage(url) {
  return new Promise((resolve, reject) => {
    const img = new Image();
    img.onload = () => resolve(img);
    img.onerror = () => reject(new Error('a chart could not be drawn as an image'));
    img.src = url;
  });
}

/** The charts under `root` drawn into one canvas, as a PNG Blob (null when none is drawn). */
export async function chartsImage(root, scale = 2) {
  const P = window.Plotly;
  const divs = [...root.querySelectorAll('.js-plotly-plot')].filter((d) => d.offsetWidth > 0);
  if (!P || !divs.length) return null;
  const images = [];
  for (const div of divs) {
    const url = await P.toImage(div, { format: 'png', width: div.offsetWidth, height: div.offsetHeight, scale });
    images.push(await loadImage(url));
  }
  const width = Math.max(...images.map((i) => i.width));
  const canvas = h('canvas', { width: String(width), height: String(images.reduce((s, i) => s + i.height, 0)) });
  const ctx = canvas.getContext('2d');
  ctx.fillStyle = '#ffffff';
  ctx.fillRect(0, 0, canvas.width, canvas.height);
  let y = 0;
  for (const img of images) { ctx.drawImage(img, 0, y); y += img.height; }
  return new Promise((resolve) => { canvas.toBlob(resolve, 'image/png'); });
}

/** The page's one "Download charts" button. */
export function imageDownload(root, filename) {
  const button = h('button', { type: 'button', class: 'btn small image-download', id: 'download-charts', text: 'Download charts (PNG)' });
  button.addEventListener('click', async () => {
    button.disabled = true;
    try {
      const blob = await chartsImage(root);
      if (blob) saveBlob(blob, filename);
      else toast('No chart is drawn yet');
    } catch (err) {
      toast(`Could not make the image: ${err.message}`, 'error');
    } finally {
      button.disabled = false;
    }
  });
  return button;
}
