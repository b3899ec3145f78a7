// three.js r188's GLTFLoader in Node (no DOM, no WebGL): parses each file named and prints, one JSON line per
// file, what three.js made of it: its lights (type, world position, world direction towards the target, colour x
// intensity, distance, decay, angle, penumbra), meshes (vertex and triangle counts, world-space bounds) and cameras
// (tests/engines/test_gltf_export.py). Usage: node gltf_lights.mjs FILE.gltf|FILE.glb...
// A .gltf's buffer, a data: URI, goes through three's FileLoader, which reads it with fetch() and reports progress
// with the DOM's ProgressEvent; Node has fetch() and Event but no ProgressEvent, so a minimal one stands in for it.
import { readFileSync } from 'node:fs';
import { basename } from 'node:path';
import { Box3, REVISION, Vector3 } from 'three';
import { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';

function parse(data, name) {
  return new Promise((resolve, reject) => new GLTFLoader().parse(data, '', resolve, (e) => reject(new Error(`${name}: ${e}`))));
}

globalThis.ProgressEvent ??= class ProgressEvent extends Event {
  constructor(type, init = {}) {
    super(type);
    Object.assign(this, init);
  }
};

const v = (p) => [p.x, p.y, p.z];

for (const file of process.argv.slice(2)) {
  const bytes = readFileSync(file);
  const data = bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.byteLength);
  const gltf = await parse(data, basename(file));
  const scene = gltf.scene;
  scene.updateMatrixWorld(true);
  const lights = [];
  const meshes = [];
  scene.traverse((o) => {
    if (o.isLight) {
      const position = o.getWorldPosition(new Vector3());
      const entry = { name: o.name, type: o.type, position: v(position), colour: [o.color.r, o.color.g, o.color.b],
                      intensity: o.intensity, extras: o.userData };
      if (o.target) entry.direction = v(o.target.getWorldPosition(new Vector3()).sub(position).normalize());
      for (const key of ['distance', 'decay', 'angle', 'penumbra']) if (key in o) entry[key] = o[key];
      lights.push(entry);
    }
    if (o.isMesh) {
      const box = new Box3().setFromObject(o);
      const index = o.geometry.index;
      meshes.push({ name: o.name, vertices: o.geometry.attributes.position.count,
                    triangles: (index ? index.count : o.geometry.attributes.position.count) / 3,
                    normals: 'normal' in o.geometry.attributes, min: v(box.min), max: v(box.max),
                    material: o.material.type });
    }
  });
  const cameras = gltf.cameras.map((c) => ({ type: c.type, fov: c.fov, aspect: c.aspect, near: c.near,
                                             position: v(c.getWorldPosition(new Vector3())),
                                             direction: v(c.getWorldDirection(new Vector3())) }));
  process.stdout.write(JSON.stringify({ file, revision: REVISION, lights, meshes, cameras }) + '\n');
}
