// The disassembly graph with cytoscape: nodes at the server's layered layout (preset), coloured
// by how each configuration was decided, a highlighted path, click to select. Large graphs are
// added in chunks, one per animation frame, so the page keeps answering while they load.

import cytoscape from '/vendor/cytoscape.esm.min.mjs';
import {childMasks, parentMasks} from '/assets/masks.js';

export const DECISION_COLORS = {simulated: '#4e79a7', A: '#59a14f', B: '#e6b422', C: '#b07aa1'};
const X_SPACING = 70, Y_SPACING = 90, CHUNK = 500;
/** Above this many nodes only the edges of the path and of the current node are drawn. */
const ALL_EDGES_LIMIT = 1500;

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
    const large = nodes.length > ALL_EDGES_LIMIT;
    this.cy = cytoscape({
      container: this.container,
      style: this._style(nodes.length),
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
    this.present = present;
    this.root = nodes.length ? nodes[0].mask : '0x0';
    this.allEdges = !large;
    // Wide layers are squeezed so the whole graph keeps a readable aspect when fitted.
    let minX = 0, maxX = 0, maxY = 0;
    for (const n of nodes) {
      minX = Math.min(minX, n.x), maxX = Math.max(maxX, n.x), maxY = Math.max(maxY, n.y);
    }
    const xSpacing = Math.min(X_SPACING, (2.5 * Math.max(maxY, 1) * Y_SPACING) / Math.max(maxX - minX, 1));
    const elements = [];
    for (const n of nodes) {
      elements.push({
        group: 'nodes',
        data: {id: n.mask, level: n.level, decided_by: n.decided_by, bodies: n.bodies,
               terminal: n.terminal, label: n.bodies.join(' ')},
        position: {x: n.x * xSpacing, y: n.y * Y_SPACING},
        classes: n.terminal ? 'terminal' : '',
      });
    }
    this.edgeCount = 0;
    for (const n of nodes) {
      for (const child of childMasks(n.mask, present)) {
        this.edgeCount++;
        if (this.allEdges) {
          elements.push({group: 'edges', data: {id: `${n.mask}>${child}`, source: n.mask, target: child}});
        }
      }
    }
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

  _style(count) {
    // Labels cost a text measurement per node and haystack edges are the cheapest to draw:
    // large graphs go without labels and with haystack edges.
    const small = count <= 600;
    const byDecision = Object.entries(DECISION_COLORS).map(([k, color]) => ({
      selector: `node[decided_by = "${k}"]`, style: {'background-color': color},
    }));
    return [
      {selector: 'node', style: {
        width: 18, height: 18, 'background-color': '#999',
        ...(small ? {label: 'data(label)', 'font-size': 9, 'text-valign': 'bottom', 'text-margin-y': 3,
                     color: '#333', 'min-zoomed-font-size': 7} : {}),
      }},
      ...byDecision,
      {selector: 'node.terminal', style: {shape: 'diamond'}},
      {selector: 'edge', style: {width: 1, 'line-color': '#c3c8cf', 'curve-style': small ? 'straight' : 'haystack'}},
      {selector: 'node.path', style: {'border-width': 4, 'border-color': '#ff7f0e'}},
      {selector: 'edge.local', style: {width: 2, 'line-color': '#8c959f'}},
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
        if (i > 0) this._edge(masks[i - 1], masks[i]).addClass('path');
      }
      this._dropUnusedEdges();
    });
  }

  /** The edge parent -> child, added first when the graph is drawn without all its edges. */
  _edge(parent, child) {
    const id = `${parent}>${child}`;
    const edge = this.cy.getElementById(id);
    if (edge.length || this.allEdges || !this.present.has(parent) || !this.present.has(child)) return edge;
    return this.cy.add({group: 'edges', data: {id, source: parent, target: child}});
  }

  /** Without all edges: keeps only those of the path and of the current node. */
  _dropUnusedEdges() {
    if (!this.allEdges) this.cy.edges().not('.path, .local').remove();
  }

  /** Marks `mask` as the configuration shown in 3D. */
  setCurrent(mask) {
    if (!this.cy) return;
    this.cy.batch(() => {
      this.cy.nodes('.current').removeClass('current');
      this.cy.edges('.local').removeClass('local');
      if (mask && this.present.has(mask)) {
        this.cy.getElementById(mask).addClass('current');
        if (!this.allEdges) {
          for (const c of childMasks(mask, this.present)) this._edge(mask, c).addClass('local');
          for (const p of parentMasks(mask, this.root, this.present)) this._edge(p, mask).addClass('local');
        }
      }
      this._dropUnusedEdges();
    });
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
