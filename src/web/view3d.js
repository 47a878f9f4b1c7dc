// The 3D view: every block's polyhedron merged into one indexed BufferGeometry (free blocks)
// and one for the fixed blocks (grey, transparent), posed from the last step's displacement
// and rotation vector about each block's centroid, orbit and zoom, picking, and colouring by
// slide flag or by displacement magnitude with a legend.
import * as THREE from './three.module.js';
import { OrbitControls } from './OrbitControls.js';
import { fmt } from './charts.js';

const VIRIDIS = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
const SLIDING = [0.84, 0.19, 0.15], HOLDING = [0.27, 0.46, 0.71], NEUTRAL = [0.72, 0.62, 0.48];

function ramp(t) {
  const x = Math.min(1, Math.max(0, t)) * (VIRIDIS.length - 1);
  const i = Math.min(VIRIDIS.length - 2, Math.floor(x)), f = x - i;
  return VIRIDIS[i].map((c, k) => (c + (VIRIDIS[i + 1][k] - c) * f) / 255);
}

// One merged mesh of the blocks `which` (indices into doc.blocks).
function mergeBlocks(doc, which) {
  let nv = 0, nt = 0, ne = 0;
  for (const b of which) {
    const blk = doc.blocks[b];
    nv += blk.vertices.length;
    for (const f of blk.faces) { nt += f.length - 2; ne += f.length; }
  }
  const base = new Float32Array(nv * 3), vertBlock = new Uint32Array(nv);
  const index = new Uint32Array(nt * 3), edges = new Uint32Array(ne * 2);
  const start = new Uint32Array(which.length + 1);
  let v = 0, t = 0, e = 0;
  which.forEach((b, k) => {
    const blk = doc.blocks[b];
    start[k] = v;
    for (const p of blk.vertices) { base.set(p, v * 3); vertBlock[v] = k; v++; }
    for (const f of blk.faces) {
      const o = start[k];
      for (let i = 1; i + 1 < f.length; i++) { index[t++] = o + f[0]; index[t++] = o + f[i]; index[t++] = o + f[i + 1]; }
      for (let i = 0; i < f.length; i++) { edges[e++] = o + f[i]; edges[e++] = o + f[(i + 1) % f.length]; }
    }
  });
  start[which.length] = v;
  const geom = new THREE.BufferGeometry();
  const position = new THREE.BufferAttribute(base.slice(), 3);
  position.setUsage(THREE.DynamicDrawUsage);
  geom.setAttribute('position', position);
  geom.setAttribute('color', new THREE.BufferAttribute(new Float32Array(nv * 3), 3));
  geom.setIndex(new THREE.BufferAttribute(index, 1));
  geom.computeBoundingSphere();
  return { geom, base, vertBlock, start, which, edges };
}

function rotationMatrix(r) {
  const a = Math.hypot(r[0], r[1], r[2]);
  if (a < 1e-12) return null;
  const x = r[0] / a, y = r[1] / a, z = r[2] / a, c = Math.cos(a), s = Math.sin(a), C = 1 - c;
  return [c + x * x * C, x * y * C - z * s, x * z * C + y * s,
    y * x * C + z * s, c + y * y * C, y * z * C - x * s,
    z * x * C - y * s, z * y * C + x * s, c + z * z * C];
}

export class SlopeView {
  constructor(container, doc) {
    this.container = container;
    this.doc = doc;
    this.poses = null; // Float32Array, 10 per block (displacement, rotation, velocity, flags)
    this.mode = 'slide';
    const free = [], fixed = [];
    doc.blocks.forEach((b, i) => (b.fixed ? fixed : free).push(i));
    this.free = mergeBlocks(doc, free);
    this.fixed = mergeBlocks(doc, fixed);
    // Large jobs: no multisampling and one sample a CSS pixel, so a frame stays cheap.
    const large = doc.blocks.length > 20000;
    this.renderer = new THREE.WebGLRenderer({ antialias: !large, preserveDrawingBuffer: true });
    this.renderer.setPixelRatio(large ? 1 : Math.min(window.devicePixelRatio || 1, 2));
    this.renderer.setClearColor(0xfafbfc);
    container.appendChild(this.renderer.domElement);
    this.scene = new THREE.Scene();
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x667788, 1.6));
    const sun = new THREE.DirectionalLight(0xffffff, 1.6);
    sun.position.set(-0.4, -0.7, 1.0);
    this.scene.add(sun);
    this.freeMesh = new THREE.Mesh(this.free.geom, new THREE.MeshPhongMaterial({ vertexColors: true, flatShading: true, side: THREE.DoubleSide }));
    this.scene.add(this.freeMesh);
    const fixedMat = new THREE.MeshPhongMaterial({ color: 0x9aa3ab, flatShading: true, transparent: true, opacity: 0.22, depthWrite: false });
    this.fixedMesh = new THREE.Mesh(this.fixed.geom, fixedMat);
    this.scene.add(this.fixedMesh);
    if (doc.blocks.length <= 20000) this.addEdges();
    this.setupCamera();
    this.resize();
    new ResizeObserver(() => this.resize()).observe(container);
    this.colour();
  }

  addEdges() {
    for (const [part, colour, opacity] of [[this.free, 0x2b3a48, 0.55], [this.fixed, 0x6d7780, 0.25]]) {
      const g = new THREE.BufferGeometry();
      g.setAttribute('position', part.geom.getAttribute('position'));
      g.setIndex(new THREE.BufferAttribute(part.edges, 1));
      this.scene.add(new THREE.LineSegments(g, new THREE.LineBasicMaterial({ color: colour, transparent: true, opacity })));
    }
  }

  setupCamera() {
    const box = new THREE.Box3();
    for (const g of [this.free.geom, this.fixed.geom]) { g.computeBoundingBox(); if (g.boundingBox && isFinite(g.boundingBox.min.x)) box.union(g.boundingBox); }
    const centre = box.getCenter(new THREE.Vector3()), size = box.getSize(new THREE.Vector3()).length() || 1;
    this.camera = new THREE.PerspectiveCamera(40, 1, size / 1000, size * 20);
    this.camera.up.set(0, 0, 1);
    this.camera.position.copy(centre).add(new THREE.Vector3(0.55, -1.25, 0.6).multiplyScalar(size));
    this.controls = new OrbitControls(this.camera, this.renderer.domElement);
    this.controls.target.copy(centre);
    this.controls.update();
    this.controls.addEventListener('change', () => this.render());
  }

  resize() {
    const w = this.container.clientWidth || 800, h = this.container.clientHeight || 500;
    this.renderer.setSize(w, h, false);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    this.render();
  }

  render() { this.renderer.render(this.scene, this.camera); }

  // Poses of every block in the geometry's order (10 floats each, as /blocks?format=f32).
  setPoses(poses) {
    this.poses = poses;
    const part = this.free, pos = part.geom.getAttribute('position').array;
    part.which.forEach((b, k) => {
      const o = b * 10, c = this.doc.blocks[b].centroid;
      const d = [poses[o], poses[o + 1], poses[o + 2]], R = rotationMatrix([poses[o + 3], poses[o + 4], poses[o + 5]]);
      for (let v = part.start[k]; v < part.start[k + 1]; v++) {
        let x = part.base[3 * v] - c[0], y = part.base[3 * v + 1] - c[1], z = part.base[3 * v + 2] - c[2];
        if (R) { const X = R[0] * x + R[1] * y + R[2] * z, Y = R[3] * x + R[4] * y + R[5] * z; z = R[6] * x + R[7] * y + R[8] * z; x = X; y = Y; }
        pos[3 * v] = c[0] + d[0] + x; pos[3 * v + 1] = c[1] + d[1] + y; pos[3 * v + 2] = c[2] + d[2] + z;
      }
    });
    part.geom.getAttribute('position').needsUpdate = true;
    part.geom.computeBoundingSphere();
    this.colour();
  }

  setMode(mode) { this.mode = mode; this.colour(); }

  displacement(b) {
    if (!this.poses) return 0;
    const o = b * 10;
    return Math.hypot(this.poses[o], this.poses[o + 1], this.poses[o + 2]);
  }

  colour() {
    const part = this.free, col = part.geom.getAttribute('color').array;
    let max = 0;
    if (this.mode === 'disp') for (const b of part.which) max = Math.max(max, this.displacement(b));
    part.which.forEach((b, k) => {
      let c = NEUTRAL;
      if (this.poses && this.mode === 'slide') c = (this.poses[b * 10 + 9] & 1) ? SLIDING : HOLDING;
      if (this.poses && this.mode === 'disp') c = ramp(max > 0 ? this.displacement(b) / max : 0);
      for (let v = part.start[k]; v < part.start[k + 1]; v++) col.set(c, 3 * v);
    });
    part.geom.getAttribute('color').needsUpdate = true;
    this.maxDisplacement = max;
    this.legend();
    this.render();
  }

  legend() {
    let box = this.container.querySelector('.legend');
    if (!box) { box = document.createElement('div'); box.className = 'legend'; this.container.appendChild(box); }
    const fixedKey = '<div><span class="sw" style="background:#9aa3ab;opacity:.5"></span>fixed blocks</div>';
    if (!this.poses) {
      box.innerHTML = `<div><span class="sw" style="background:rgb(184,158,122)"></span>free blocks (no result yet)</div>${fixedKey}`;
    } else if (this.mode === 'slide') {
      box.innerHTML = '<div><b>Slide flag at the step shown</b></div><div><span class="sw" style="background:rgb(214,48,39)"></span>sliding</div>' +
        `<div><span class="sw" style="background:rgb(69,117,181)"></span>not sliding</div>${fixedKey}`;
    } else {
      const stops = VIRIDIS.map((c, i) => `rgb(${c}) ${(100 * i) / (VIRIDIS.length - 1)}%`).join(',');
      box.innerHTML = `<div><b>Displacement magnitude |u| (m)</b></div><div class="ramp" style="background:linear-gradient(90deg,${stops})"></div>` +
        `<div class="row" style="justify-content:space-between"><span>0</span><span>${fmt(this.maxDisplacement / 2)}</span><span>${fmt(this.maxDisplacement)}</span></div>${fixedKey}`;
    }
  }

  // The block index under a client point (canvas pixels), or null.
  pick(clientX, clientY) {
    const rect = this.renderer.domElement.getBoundingClientRect();
    const ndc = new THREE.Vector2(((clientX - rect.left) / rect.width) * 2 - 1, -((clientY - rect.top) / rect.height) * 2 + 1);
    const ray = new THREE.Raycaster();
    ray.setFromCamera(ndc, this.camera);
    const hit = ray.intersectObjects([this.freeMesh, this.fixedMesh], false)[0];
    if (!hit) return null;
    const part = hit.object === this.freeMesh ? this.free : this.fixed;
    return part.which[part.vertBlock[hit.face.a]];
  }
}
