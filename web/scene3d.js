// The 3D view: a stored scene (GET /v1/scenes/{id}) as three.js objects, z up, orbit camera,
// picking, ghosting of removed bodies, marks for a goal's answer and the poses of a removal motion.

import * as THREE from 'three';
import {OrbitControls} from '/vendor/OrbitControls.js';
import {OBJLoader} from '/vendor/OBJLoader.js';
import {STLLoader} from '/vendor/STLLoader.js';
import {apiFetch} from '/assets/api.js';

THREE.Object3D.DEFAULT_UP.set(0, 0, 1);

const PALETTE = [0x4e79a7, 0xf28e2b, 0x59a14f, 0xe15759, 0x76b7b2, 0xedc948,
                 0xb07aa1, 0xff9da7, 0x9c755f, 0x86bcb6, 0x8cd17d, 0xd4a6c8];
const FIXED_COLOR = 0x8a8f98;
const SELECTED_GLOW = 0x553300;

/**
 * Marks drawn over a body's own colour, for a goal's answer: its colour and a faint glow of the
 * same hue, so a marked body stands out from the palette's muted green, orange or purple.
 */
export const MARKS = {
  removable: {color: 0x1ed65f, glow: 0x0c5a25},
  undecided: {color: 0xffa600, glow: 0x5a3a00},
  target: {color: 0xe0209a, glow: 0x5a0a3c},
};

/** A three.js quaternion from the API's [w, x, y, z]. */
export function quaternionFromApi(q) {
  return new THREE.Quaternion(q[1], q[2], q[3], q[0]);
}

function applyPose(object, pose) {
  object.position.fromArray(pose.position);
  object.quaternion.copy(quaternionFromApi(pose.orientation));
}

function flat(geometry) {
  const g = geometry.index ? geometry.toNonIndexed() : geometry;
  g.computeVertexNormals();
  return g;
}

export class SceneView {
  constructor(container, {onPick} = {}) {
    this.container = container;
    this.onPick = onPick || (() => {});
    this.renderer = new THREE.WebGLRenderer({antialias: true});
    this.renderer.setPixelRatio(Math.min(window.devicePixelRatio, 2));
    this.renderer.setClearColor(0xf4f5f7);
    container.appendChild(this.renderer.domElement);

    this.scene = new THREE.Scene();
    this.camera = new THREE.PerspectiveCamera(40, 1, 0.001, 1000);
    this.camera.up.set(0, 0, 1);
    this.controls = new OrbitControls(this.camera, this.renderer.domElement);
    this.controls.addEventListener('change', () => this.requestRender());

    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x667788, 2.2));
    const sun = new THREE.DirectionalLight(0xffffff, 1.6);
    sun.position.set(2, -3, 5);
    this.scene.add(sun);

    this.world = new THREE.Group();  // bodies, ground and contact markers
    this.scene.add(this.world);
    this.bodies = new Map();         // id -> {group, material, color, body, home: pose, state, mark}
    this.markers = new THREE.Group();
    this.scene.add(this.markers);
    this.selected = null;
    this.renderCount = 0;
    this._frame = 0;

    new ResizeObserver(() => this.resize()).observe(container);
    this._installPicking();
    this.resize();
  }

  resize() {
    const w = Math.max(1, this.container.clientWidth), h = Math.max(1, this.container.clientHeight);
    this.renderer.setSize(w, h, false);
    this.renderer.domElement.style.width = '100%';
    this.renderer.domElement.style.height = '100%';
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    this.requestRender();
  }

  requestRender() {
    if (this._frame) return;
    this._frame = requestAnimationFrame(() => {
      this._frame = 0;
      this.renderNow();
    });
  }

  renderNow() {
    this.renderer.render(this.scene, this.camera);
    this.renderCount++;
  }

  /** The WebGL renderer's name (the tests read it to know a real GL context is up). */
  glRenderer() {
    const gl = this.renderer.getContext();
    const info = gl.getExtension('WEBGL_debug_renderer_info');
    return info ? gl.getParameter(info.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER);
  }

  /** Builds the objects of `scene` (the API's scene document). Meshes are fetched by id. */
  async load(scene) {
    this.clear();
    this.sceneDoc = scene;
    const builds = scene.bodies.map(async (body, index) => {
      const color = body.fixed ? FIXED_COLOR : PALETTE[index % PALETTE.length];
      const material = new THREE.MeshStandardMaterial({color, roughness: 0.65, metalness: 0.05});
      const group = new THREE.Group();
      group.userData.bodyId = body.id;
      const object = await this._shapeObject(body.shape, material);
      group.add(object);
      applyPose(group, body.pose);
      group.traverse((o) => {
        if (o.isMesh) {
          o.material = material;
          o.userData.bodyId = body.id;
        }
      });
      this.world.add(group);
      this.bodies.set(body.id, {group, material, color, body, home: body.pose, state: 'normal', mark: null});
    });
    await Promise.all(builds);
    this._addGround(scene);
    this.frameAll();
    this.requestRender();
  }

  clear() {
    for (const {group, material} of this.bodies.values()) {
      group.traverse((o) => o.geometry && o.geometry.dispose());
      material.dispose();
    }
    this.world.clear();
    this.markers.clear();
    this.bodies.clear();
    this.selected = null;
  }

  async _shapeObject(shape, material) {
    switch (shape.type) {
      case 'box':
        return new THREE.Mesh(new THREE.BoxGeometry(...shape.size), material);
      case 'sphere':
        return new THREE.Mesh(new THREE.SphereGeometry(shape.radius, 32, 16), material);
      case 'cylinder': {
        // three's cylinder runs along y; the scene's along the body's z.
        const g = new THREE.CylinderGeometry(shape.radius, shape.radius, shape.length, 40);
        g.rotateX(Math.PI / 2);
        return new THREE.Mesh(g, material);
      }
      case 'mesh':
        return this._meshObject(shape, material);
      case 'compound': {
        const group = new THREE.Group();
        for (const part of shape.parts) {
          const child = await this._shapeObject(part.shape, material);
          applyPose(child, part.pose);
          group.add(child);
        }
        return group;
      }
      default:
        throw new Error(`unknown shape type ${shape.type}`);
    }
  }

  async _meshObject(shape, material) {
    const scale = shape.scale ?? 1;
    let geometry;
    if (shape.vertices) {
      geometry = new THREE.BufferGeometry();
      geometry.setAttribute('position', new THREE.Float32BufferAttribute(shape.vertices.flat(), 3));
      geometry.setIndex(shape.triangles.flat());
    } else if (shape.mesh) {
      const response = await apiFetch(`/v1/meshes/${shape.mesh}/data`);
      if (!response.ok) throw new Error(`mesh ${shape.mesh}: HTTP ${response.status}`);
      if ((response.headers.get('Content-Type') || '').includes('stl')) {
        geometry = new STLLoader().parse(await response.arrayBuffer());
      } else {
        const parsed = new OBJLoader().parse(await response.text());
        const parts = [];
        parsed.traverse((o) => o.isMesh && parts.push(o.geometry));
        geometry = parts.length === 1 ? parts[0] : mergePositions(parts);
      }
    } else {
      throw new Error('mesh shape without vertices or mesh id');
    }
    const mesh = new THREE.Mesh(flat(geometry), material);
    mesh.scale.setScalar(scale);
    return mesh;
  }

  _addGround(scene) {
    const box = this.bounds();
    const size = Math.max(box.getSize(new THREE.Vector3()).length() * 1.6, 0.2);
    const height = scene.ground ? scene.ground.height : 0;
    const plane = new THREE.Mesh(new THREE.PlaneGeometry(size, size),
                                 new THREE.MeshStandardMaterial({color: 0xdfe3e8, roughness: 1}));
    const center = box.getCenter(new THREE.Vector3());
    plane.position.set(center.x, center.y, height - 1e-4);
    const grid = new THREE.GridHelper(size, 20, 0xb8bec7, 0xcfd4da);
    grid.rotation.x = Math.PI / 2;
    grid.position.set(center.x, center.y, height);
    this.world.add(plane, grid);
  }

  bounds() {
    const box = new THREE.Box3();
    for (const {group} of this.bodies.values()) box.expandByObject(group);
    if (box.isEmpty()) box.set(new THREE.Vector3(-0.1, -0.1, 0), new THREE.Vector3(0.1, 0.1, 0.1));
    return box;
  }

  frameAll() {
    const box = this.bounds();
    const center = box.getCenter(new THREE.Vector3());
    const radius = Math.max(box.getSize(new THREE.Vector3()).length() / 2, 0.02);
    const distance = radius / Math.sin((this.camera.fov * Math.PI) / 360) * 1.15;
    const dir = new THREE.Vector3(0.9, -1.4, 0.9).normalize();
    this.camera.position.copy(center).addScaledVector(dir, distance);
    this.camera.near = distance / 100;
    this.camera.far = distance * 100;
    this.camera.updateProjectionMatrix();
    this.controls.target.copy(center);
    this.controls.update();
    this.radius = radius;
  }

  /** 'normal', 'ghost' (see-through) or 'hidden' for body `id`. */
  setBodyState(id, state, force = false) {
    const entry = this.bodies.get(id);
    if (!entry || (entry.state === state && !force)) return;
    entry.state = state;
    entry.group.visible = state !== 'hidden';
    const ghost = state === 'ghost';
    entry.material.transparent = ghost;
    entry.material.opacity = ghost ? 0.15 : 1;
    entry.material.depthWrite = !ghost;
    entry.material.needsUpdate = true;
    this.requestRender();
  }

  /** Shows the configuration holding the bodies `present`; the others as `absentState`. */
  showConfiguration(present, absentState = 'ghost') {
    const keep = new Set(present);
    for (const id of this.bodies.keys()) {
      this.setBodyState(id, keep.has(id) ? 'normal' : absentState);
    }
  }

  bodyStates() {
    const out = {};
    for (const [id, entry] of this.bodies) out[id] = entry.state;
    return out;
  }

  setBodyPose(id, position, orientation, opacity = 1) {
    const entry = this.bodies.get(id);
    if (!entry) return;
    entry.group.position.fromArray(position);
    entry.group.quaternion.copy(quaternionFromApi(orientation));
    if (entry.state !== 'ghost') {
      const transparent = opacity < 1;
      if (entry.material.transparent !== transparent) entry.material.needsUpdate = true;
      entry.material.transparent = transparent;
      entry.material.opacity = opacity;
    }
  }

  /**
   * Marks bodies by name ({id: 'removable' | 'undecided' | 'target'}, see MARKS); the bodies not
   * named lose their mark. {} clears every mark.
   */
  setMarks(marks) {
    for (const [id, entry] of this.bodies) {
      const mark = marks[id];
      entry.mark = mark && MARKS[mark] ? mark : null;
      entry.material.color.setHex(this.colorOf(id));
      this._glow(id);
    }
    this.requestRender();
  }

  /** The marks in place: {id: name} of the marked bodies. */
  marks() {
    const out = {};
    for (const [id, entry] of this.bodies) if (entry.mark) out[id] = entry.mark;
    return out;
  }

  /** The colour body `id` is drawn in when nothing else overrides it: its mark's, else its own. */
  colorOf(id) {
    const entry = this.bodies.get(id);
    if (!entry) return 0;
    return entry.mark ? MARKS[entry.mark].color : entry.color;
  }

  _glow(id) {
    const entry = this.bodies.get(id);
    if (!entry) return;
    const glow = id === this.selected ? SELECTED_GLOW : entry.mark ? MARKS[entry.mark].glow : 0x000000;
    entry.material.emissive.setHex(glow);
  }

  resetPoses() {
    for (const [id, entry] of this.bodies) {
      applyPose(entry.group, entry.home);
      entry.material.color.setHex(this.colorOf(id));
      this.setBodyState(id, entry.state, true);
    }
    this.requestRender();
  }

  select(id) {
    const before = this.selected;
    this.selected = this.bodies.has(id) ? id : null;
    this._glow(before);
    this._glow(this.selected);
    this.requestRender();
  }

  /** Small dots at `points` ([[x,y,z]...]), e.g. the contacts of the picked body. */
  showMarkers(points) {
    this.markers.clear();
    const r = (this.radius || 0.1) * 0.015;
    const geometry = new THREE.SphereGeometry(r, 12, 8);
    const material = new THREE.MeshBasicMaterial({color: 0xd62728, depthTest: false});
    for (const p of points) {
      const dot = new THREE.Mesh(geometry, material);
      dot.position.fromArray(p);
      dot.renderOrder = 10;
      this.markers.add(dot);
    }
    this.requestRender();
  }

  /** The body under the canvas point (x, y in CSS pixels), or null. Ghosts are not picked. */
  pickAt(x, y) {
    const rect = this.renderer.domElement.getBoundingClientRect();
    const ndc = new THREE.Vector2(((x - rect.left) / rect.width) * 2 - 1,
                                  -((y - rect.top) / rect.height) * 2 + 1);
    const ray = new THREE.Raycaster();
    ray.setFromCamera(ndc, this.camera);
    const targets = [];
    for (const entry of this.bodies.values()) {
      if (entry.state === 'normal') targets.push(entry.group);
    }
    const hit = ray.intersectObjects(targets, true)[0];
    return hit ? hit.object.userData.bodyId : null;
  }

  /** Where body `id` appears on screen (CSS pixels), for tests and tooltips. */
  screenPoint(id) {
    const entry = this.bodies.get(id);
    if (!entry) return null;
    const box = new THREE.Box3().setFromObject(entry.group);
    const p = box.getCenter(new THREE.Vector3()).project(this.camera);
    const rect = this.renderer.domElement.getBoundingClientRect();
    return {x: rect.left + ((p.x + 1) / 2) * rect.width, y: rect.top + ((1 - p.y) / 2) * rect.height};
  }

  _installPicking() {
    const canvas = this.renderer.domElement;
    let down = null;
    canvas.addEventListener('pointerdown', (e) => (down = {x: e.clientX, y: e.clientY}));
    canvas.addEventListener('pointerup', (e) => {
      if (!down || Math.hypot(e.clientX - down.x, e.clientY - down.y) > 4) return;
      down = null;
      this.onPick(this.pickAt(e.clientX, e.clientY));
    });
  }
}

function mergePositions(geometries) {
  const arrays = geometries.map((g) => (g.index ? g.toNonIndexed() : g).getAttribute('position').array);
  const merged = new Float32Array(arrays.reduce((n, a) => n + a.length, 0));
  let offset = 0;
  for (const a of arrays) {
    merged.set(a, offset);
    offset += a.length;
  }
  const g = new THREE.BufferGeometry();
  g.setAttribute('position', new THREE.BufferAttribute(merged, 3));
  return g;
}
