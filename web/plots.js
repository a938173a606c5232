// Plot helpers on top of the vendored uPlot. The arrays drawn are the crate's own decimated series
// (min/max per pixel column); nothing here computes on the data beyond handing it to uPlot.

import uPlot from './vendor/uplot/uPlot.esm.js';
import { h, clear } from './ui.js';

/** Colour-blind safe (Okabe–Ito) colours, each readable on white. */
export const COLORS = {
  before: '#c85200',
  after: '#0b62a4',
  reference: '#1a1d21',
  baseline: '#8a5cb8',
  extra: '#127a5a',
};

const charts = new Set();
let observer = null;

function observe(chart, box) {
  if (!observer) {
    observer = new ResizeObserver((entries) => {
      // Resizing inside the observer's callback would change layout again within the same frame
      // (a "ResizeObserver loop"); the next frame is soon enough.
      const sizes = entries.map((entry) => [entry.target.__uplot, Math.max(200, Math.floor(entry.contentRect.width))]);
      requestAnimationFrame(() => {
        for (const [chart, width] of sizes) {
          if (chart && charts.has(chart) && Math.abs(width - chart.width) > 1) chart.setSize({ width, height: chart.height });
        }
      });
    });
  }
  box.__uplot = chart;
  observer.observe(box);
}

/** Destroys every chart drawn into `container` (or all charts) and empties it. */
export function destroyCharts(container) {
  for (const chart of [...charts]) {
    if (!container || container.contains(chart.root)) {
      if (observer && chart.root.parentElement) observer.unobserve(chart.root.parentElement);
      chart.destroy();
      charts.delete(chart);
      for (const group of zoomGroups.values()) group.delete(chart);
    }
  }
  if (container) clear(container);
}

function widthOf(box) {
  return Math.max(240, Math.floor(box.getBoundingClientRect().width || box.parentElement?.getBoundingClientRect().width || 480));
}

/** The fill of the time spans drawn behind a chart's lines (excluded segments). */
export const BAND_FILL = 'rgba(163, 16, 31, 0.16)';

/** The fills of the chosen ranges of step 4: to fit, and to leave out. */
export const RANGE_FILLS = { include: 'rgba(11, 98, 164, 0.16)', exclude: 'rgba(74, 83, 96, 0.38)' };

/**
 * A uPlot hook that shades `bands` (`[[x0, x1, fill?], …]` on the x scale) over the plotting area,
 * under the series: it runs when the canvas has been cleared, before anything is drawn.
 */
function bandsHook(bands) {
  return (chart) => {
    const { ctx, bbox } = chart;
    ctx.save();
    for (const [x0, x1, fill] of bands) {
      ctx.fillStyle = fill || BAND_FILL;
      const left = Math.max(bbox.left, chart.valToPos(x0, 'x', true));
      const right = Math.min(bbox.left + bbox.width, chart.valToPos(x1, 'x', true));
      // A segment shorter than a pixel column is still drawn one column wide.
      if (right >= bbox.left && left <= bbox.left + bbox.width) ctx.fillRect(left, bbox.top, Math.max(1, right - left), bbox.height);
    }
    ctx.restore();
  };
}

/** Charts whose time axes zoom together, by group name. */
const zoomGroups = new Map();

/** A uPlot hook that gives every other chart of `group` the x range this one was zoomed to. */
function zoomTogether(group) {
  return (chart, key) => {
    if (key !== 'x' || chart.__zooming) return;
    const { min, max } = chart.scales.x;
    for (const other of zoomGroups.get(group) || []) {
      if (other === chart || !charts.has(other)) continue;
      const scale = other.scales.x;
      if (scale.min === min && scale.max === max) continue;
      other.__zooming = true;
      other.setScale('x', { min, max });
      other.__zooming = false;
    }
  };
}

/**
 * A line chart. `x` is one array, `lines` is `[{ label, values, color, dash, width }]`.
 * `onSelect(x0, x1)` turns on the drag-to-select brush; `onReset()` is called on double click.
 * Without `onSelect`, dragging across the chart zooms its time axis and a double click shows
 * all of it again; charts of one `zoomGroup` zoom together.
 * `bands` (`[[x0, x1], …]`) are shaded behind the lines; `yRange` (`[min, max]`) fixes the y axis.
 */
export function lineChart(box, { x, lines, xLabel = 'time (s)', yLabel = '', height = 220, onSelect, onReset, selection, liveLegend = true, bands = [], yRange = null, zoomGroup = null, extraAxes = [] }) {
  const zoom = !onSelect;
  const width = widthOf(box);
  // On a narrow screen (a phone) the y axis takes thousands as "k" in a narrower gutter, and the
  // extra scales (height, throttle) keep their lines but lose their axes, so that the plotting
  // area is not squeezed between two gutters; the live legend gives their values instead.
  const narrow = width < NARROW_PX;
  box.dataset.narrow = String(narrow);
  const extraScales = Object.fromEntries(extraAxes.map((axis) => [axis.scale, { auto: true }]));
  const options = {
    width,
    height,
    legend: { live: liveLegend || (narrow && extraAxes.length > 0) },
    // Narrow: a small right margin instead of room for half the last time label.
    ...(narrow ? { padding: [12, 8, 0, 0] } : {}),
    cursor: { drag: zoom ? { x: true, y: false, setScale: true } : { x: true, y: false, setScale: false } },
    scales: { ...extraScales, ...(yRange ? { x: { time: false }, y: { auto: false, range: yRange } } : { x: { time: false } }) },
    axes: [
      { label: xLabel, stroke: '#4a5360', grid: { stroke: '#e3e7ec' }, ticks: { stroke: '#c9d0d8' } },
      narrow
        ? { label: yLabel, labelSize: 14, labelGap: 0, stroke: '#4a5360', grid: { stroke: '#e3e7ec' }, ticks: { stroke: '#c9d0d8', size: 4 }, size: 38, gap: 3, values: (chart, splits) => compactTicks(splits) }
        : { label: yLabel, stroke: '#4a5360', grid: { stroke: '#e3e7ec' }, ticks: { stroke: '#c9d0d8' }, size: 64 },
      // Lines on scales of their own (height, throttle), with an axis on the right when labelled
      // and there is room for it.
      ...extraAxes.map((axis) => ({ scale: axis.scale, label: axis.label, side: 1, show: !narrow && axis.show !== false, stroke: '#4a5360', grid: { show: false }, size: 56 })),
    ],
    series: [
      { label: xLabel },
      ...lines.map((line) => ({
        label: line.label,
        stroke: line.color,
        width: line.width || 1.25,
        dash: line.dash,
        scale: line.scale || 'y',
        points: { show: false },
        spanGaps: false,
      })),
    ],
    hooks: {},
  };
  if (bands.length) options.hooks.drawClear = [bandsHook(bands)];
  if (zoom && zoomGroup) options.hooks.setScale = [zoomTogether(zoomGroup)];
  if (onSelect) {
    options.hooks.setSelect = [(chart) => {
      const { left, width } = chart.select;
      if (width < 3) return;
      onSelect(chart.posToVal(left, 'x'), chart.posToVal(left + width, 'x'));
    }];
    options.hooks.ready = [(chart) => {
      chart.over.addEventListener('dblclick', () => {
        chart.setSelect({ left: 0, width: 0, top: 0, height: 0 }, false);
        if (onReset) onReset();
      });
      if (selection) showSelection(chart, selection);
    }];
  }
  const chart = new uPlot(options, [x, ...lines.map((line) => line.values)], box);
  charts.add(chart);
  observe(chart, box);
  if (zoom) {
    box.dataset.zoom = 'x';
    if (zoomGroup) {
      if (!zoomGroups.has(zoomGroup)) zoomGroups.set(zoomGroup, new Set());
      zoomGroups.get(zoomGroup).add(chart);
    }
  }
  return chart;
}

/** Below this chart width (px) the axes are made compact (see `lineChart`). */
const NARROW_PX = 480;

/**
 * Tick values in few characters: thousands as "k" (40 000 → "40k", 2 500 → "2.5k"), with as
 * many significant digits as the ticks need to read apart (54 410 and 54 420 → "54.41k" and
 * "54.42k", not "54.4k" twice).
 */
export function compactTicks(splits) {
  for (let digits = 3; digits < 8; digits += 1) {
    const texts = splits.map((v) => compactTick(v, digits));
    if (new Set(texts.filter((t) => t !== '')).size === texts.filter((t) => t !== '').length) return texts;
  }
  return splits.map((v) => compactTick(v, 8));
}

function compactTick(v, digits) {
  if (v === null || v === undefined) return '';
  const a = Math.abs(v);
  if (a >= 1000) return `${Number((v / 1000).toPrecision(digits))}k`;
  return String(Number(v.toPrecision(digits)));
}

/** Draws the brush rectangle for `[x0, x1]` without firing the select hook. */
export function showSelection(chart, selection) {
  if (!selection) {
    chart.setSelect({ left: 0, width: 0, top: 0, height: 0 }, false);
    return;
  }
  const left = chart.valToPos(selection[0], 'x');
  const right = chart.valToPos(selection[1], 'x');
  chart.setSelect({ left, width: Math.max(0, right - left), top: 0, height: chart.over.clientHeight || chart.bbox.height }, false);
}

/** A histogram from bin edges or centres and counts, one or more groups drawn as steps. */
export function histogramChart(box, { x, groups, xLabel, yLabel = 'samples', height = 200 }) {
  const options = {
    width: widthOf(box),
    height,
    legend: { live: false },
    cursor: { drag: { x: false, y: false } },
    scales: { x: { time: false } },
    axes: [
      { label: xLabel, stroke: '#4a5360', grid: { stroke: '#e3e7ec' } },
      { label: yLabel, stroke: '#4a5360', grid: { stroke: '#e3e7ec' }, size: 56 },
    ],
    series: [
      { label: xLabel },
      ...groups.map((group) => ({
        label: group.label,
        stroke: group.color,
        fill: `${group.color}33`,
        width: 1.25,
        paths: uPlot.paths.stepped({ align: 1 }),
        points: { show: false },
      })),
    ],
  };
  const chart = new uPlot(options, [x, ...groups.map((group) => group.values)], box);
  charts.add(chart);
  observe(chart, box);
  return chart;
}

/** Returns a uPlot `paths` function that draws each point of a mode-2 series as a dot. */
function dots(color, size) {
  return (chart, seriesIndex) => {
    const ratio = window.devicePixelRatio || 1;
    const radius = (size * ratio) / 2;
    uPlot.orient(chart, seriesIndex, (series, dataX, dataY, scaleX, scaleY, valToPosX, valToPosY, xOff, yOff, xDim, yDim, moveTo, lineTo, rect, arc) => {
      const [xs, ys] = chart.data[seriesIndex];
      const path = new Path2D();
      for (let i = 0; i < xs.length; i += 1) {
        const x = xs[i];
        const y = ys[i];
        if (x < scaleX.min || x > scaleX.max || y < scaleY.min || y > scaleY.max) continue;
        const cx = valToPosX(x, scaleX, xDim, xOff);
        const cy = valToPosY(y, scaleY, yDim, yOff);
        path.moveTo(cx + radius, cy);
        arc(path, cx, cy, radius, 0, 2 * Math.PI);
      }
      chart.ctx.save();
      chart.ctx.fillStyle = color;
      chart.ctx.fill(path);
      chart.ctx.restore();
    });
    return null;
  };
}

/** A scatter of points (unsorted x), for attitude coverage. */
export function scatterChart(box, { sets, xLabel, yLabel, height = 240, xRange, yRange }) {
  const options = {
    mode: 2,
    width: widthOf(box),
    height,
    legend: { live: false },
    cursor: { drag: { x: false, y: false }, points: { show: false } },
    scales: {
      x: { time: false, auto: !xRange, range: xRange },
      y: { auto: !yRange, range: yRange },
    },
    axes: [
      { label: xLabel, stroke: '#4a5360', grid: { stroke: '#e3e7ec' } },
      { label: yLabel, stroke: '#4a5360', grid: { stroke: '#e3e7ec' }, size: 56 },
    ],
    series: [
      {},
      ...sets.map((set) => ({
        label: set.label,
        stroke: set.color,
        fill: set.color,
        paths: dots(set.color, set.size || 3),
        points: { show: false },
      })),
    ],
  };
  const chart = new uPlot(options, [null, ...sets.map((set) => [set.x, set.y])], box);
  charts.add(chart);
  observe(chart, box);
  return chart;
}

/** A titled box to hold one chart, with a caption under it. */
export function plotBox(title, caption, testid) {
  const plot = h('div', { class: 'plot', role: 'img', 'aria-label': `${title}. ${caption || ''}` });
  const box = h('figure', { class: 'plot-box', dataset: testid ? { testid } : undefined },
    h('h3', {}, title), plot, caption ? h('figcaption', { class: 'caption' }, caption) : null);
  return { box, plot };
}
