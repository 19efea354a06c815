// The disassembly graph with cytoscape: nodes at the server's layered layout (preset), coloured
// by how each configuration was decided, a highlighted path, click to select. Large graphs are
// added in chunks, one per animation frame, so the page keeps answering while they load.

import cytoscape from '/vendor/cytoscape.esm.min.mjs';

export const DECISION_COLORS = {simulated: '#4e79a7', A: '#59a14f', B: '#e6b422', C: '#b07aa1'};
const X_SPACING = 70, Y_SPACING = 90, CHUNK = 1500;

/** The masks of the children of `mask` that are in `present` (stable configurations). */
export function childMasks(mask, present) {
  const out = [];
  const m = BigInt(mask);
  for (let i = 0n, bits = m; bits; i++, bits >>= 1n) {
    if (bits & 1n) {
      const child = '0x' + (m ^ (1n << i)).toString(16);
      if (present.has(child)) out.push(child);
    }
  }
  return out;
}

export class GraphView {
  constructor(container, {onSelect} = {}) {
    this.container = container;
    this.onSelect = onSelect || (() => {});
    this.cy = null;
    this.loading = 0;  // generation of the graph being added; a newer load aborts an older one
  }

  destroy() {
    this.loading++;
    if (this.cy) this.cy.destroy();
    this.cy = null;
  }

  /** Shows `nodes` (items of GET /v1/graphs/{id}/nodes). Resolves once every chunk is in. */
  async show(nodes) {
    this.destroy();
    const generation = this.loading;
    const large = nodes.length > 1500;
    this.cy = cytoscape({
      container: this.container,
      style: this._style(),
      layout: {name: 'preset'},
      minZoom: 0.02,
      maxZoom: 4,
      pixelRatio: 1,
      hideEdgesOnViewport: large,
      textureOnViewport: large,
      motionBlur: false,
      boxSelectionEnabled: false,
      autoungrabify: true,
    });
    this.cy.on('tap', 'node', (e) => this.onSelect(e.target.data()));

    const present = new Set(nodes.map((n) => n.mask));
    const elements = [];
    for (const n of nodes) {
      elements.push({
        group: 'nodes',
        data: {id: n.mask, level: n.level, decided_by: n.decided_by, bodies: n.bodies,
               terminal: n.terminal, label: n.bodies.join(' ')},
        position: {x: n.x * X_SPACING, y: n.y * Y_SPACING},
        classes: n.terminal ? 'terminal' : '',
      });
    }
    for (const n of nodes) {
      for (const child of childMasks(n.mask, present)) {
        elements.push({group: 'edges', data: {id: `${n.mask}>${child}`, source: n.mask, target: child}});
      }
    }
    this.edgeCount = elements.length - nodes.length;
    for (let i = 0; i < elements.length; i += CHUNK) {
      if (generation !== this.loading) return false;
      this.cy.batch(() => this.cy.add(elements.slice(i, i + CHUNK)));
      if (i === 0) this.cy.fit(undefined, 20);
      await new Promise((r) => requestAnimationFrame(r));
    }
    if (generation !== this.loading) return false;
    this.cy.fit(undefined, 20);
    return true;
  }

  _style() {
    const byDecision = Object.entries(DECISION_COLORS).map(([k, color]) => ({
      selector: `node[decided_by = "${k}"]`, style: {'background-color': color},
    }));
    return [
      {selector: 'node', style: {
        width: 18, height: 18, 'background-color': '#999', label: 'data(label)', 'font-size': 9,
        'text-valign': 'bottom', 'text-margin-y': 3, color: '#333', 'min-zoomed-font-size': 7,
      }},
      ...byDecision,
      {selector: 'node.terminal', style: {shape: 'diamond'}},
      {selector: 'edge', style: {width: 1, 'line-color': '#c3c8cf', 'curve-style': 'straight'}},
      {selector: 'node.path', style: {'border-width': 4, 'border-color': '#ff7f0e'}},
      {selector: 'edge.path', style: {width: 4, 'line-color': '#ff7f0e', 'z-index': 9}},
      {selector: 'node.current', style: {width: 30, height: 30, 'border-width': 4, 'border-color': '#d62728'}},
      {selector: 'node:selected', style: {'border-width': 4, 'border-color': '#111'}},
    ];
  }

  /** Highlights the path through `masks` (root first); [] clears it. */
  highlightPath(masks) {
    if (!this.cy) return;
    this.cy.batch(() => {
      this.cy.elements('.path').removeClass('path');
      for (let i = 0; i < masks.length; i++) {
        this.cy.getElementById(masks[i]).addClass('path');
        if (i > 0) this.cy.getElementById(`${masks[i - 1]}>${masks[i]}`).addClass('path');
      }
    });
  }

  /** Marks `mask` as the configuration shown in 3D. */
  setCurrent(mask) {
    if (!this.cy) return;
    this.cy.nodes('.current').removeClass('current');
    if (mask) this.cy.getElementById(mask).addClass('current');
  }

  has(mask) {
    return !!this.cy && this.cy.getElementById(mask).length > 0;
  }

  /** Where node `mask` is on screen (CSS pixels), for tests. */
  screenPoint(mask) {
    const node = this.cy && this.cy.getElementById(mask);
    if (!node || node.length === 0) return null;
    const p = node.renderedPosition();
    const rect = this.container.getBoundingClientRect();
    return {x: rect.left + p.x, y: rect.top + p.y};
  }

  counts() {
    return this.cy ? {nodes: this.cy.nodes().length, edges: this.cy.edges().length} : {nodes: 0, edges: 0};
  }
}
