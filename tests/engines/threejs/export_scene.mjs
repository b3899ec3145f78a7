// A scene built the way a three.js r188 user builds one, written by three.js's own GLTFExporter, for the
// testbench's glTF reader to import (tests/engines/test_threejs_export.py). Usage: node export_scene.mjs OUT_FOLDER
// Writes OUT/threejs-room.gltf (buffers as data: URIs, as the exporter embeds them) and OUT/threejs-room.glb, and
// prints one JSON line: what was built (the lights' world positions, directions, colour x intensity, distance,
// angles; the meshes' triangle counts and world bounds; the camera's fov, aspect, position and direction), from
// three.js's own objects.
// GLTFExporter reads its Blobs with the DOM's FileReader, which Node lacks: a minimal one over Blob.arrayBuffer()
// stands in for it.
import { writeFileSync } from 'node:fs';
import { join } from 'node:path';
import {
  BoxGeometry, Box3, Color, Group, Mesh, MeshStandardMaterial, PerspectiveCamera, PlaneGeometry, PointLight,
  REVISION, Scene, SphereGeometry, SpotLight, Vector3,
} from 'three';
import { GLTFExporter } from 'three/examples/jsm/exporters/GLTFExporter.js';

globalThis.FileReader ??= class FileReader {
  readAsArrayBuffer(blob) {
    blob.arrayBuffer().then((buffer) => { this.result = buffer; this.onloadend?.(); this.onload?.(); });
  }
  readAsDataURL(blob) {
    blob.arrayBuffer().then((buffer) => {
      this.result = `data:${blob.type || 'application/octet-stream'};base64,${Buffer.from(buffer).toString('base64')}`;
      this.onloadend?.(); this.onload?.();
    });
  }
};

const out = process.argv[2];
const scene = new Scene();

// A floor (a rotated plane) and, in a transformed group, a sphere and a box: PBR materials as three.js makes them.
const floor = new Mesh(new PlaneGeometry(8, 8), new MeshStandardMaterial({ color: 0xb0b0b0, roughness: 0.9 }));
floor.rotation.x = -Math.PI / 2;
floor.name = 'floor';
scene.add(floor);
const group = new Group();
group.name = 'props';
group.position.set(0.5, 0, -0.5);
group.rotation.y = Math.PI / 6;
group.scale.setScalar(1.5);
scene.add(group);
const ball = new Mesh(new SphereGeometry(0.5, 24, 16),
  new MeshStandardMaterial({ color: new Color(0.8, 0.2, 0.1), roughness: 0.4, metalness: 0.0 }));
ball.position.set(-0.6, 0.5, 0);
ball.name = 'ball';
group.add(ball);
const box = new Mesh(new BoxGeometry(0.6, 0.6, 0.6), new MeshStandardMaterial({ color: 0x3366cc, roughness: 0.6 }));
box.position.set(0.7, 0.3, 0.2);
box.name = 'box';
group.add(box);

// A point light with a range, and a spot light whose target is its child at (0, 0, -1), as GLTFExporter asks
// ("for best results, make light.target a child of the light"), turned towards the floor.
const lamp = new PointLight(0xffe0c0, 12, 9, 2);
lamp.position.set(-2, 3, 1.5);
lamp.name = 'lamp';
scene.add(lamp);
const spot = new SpotLight(0xc0d0ff, 30, 12, Math.PI / 7, 0.3, 2);
spot.position.set(2.5, 4, 2);
spot.lookAt(0, 0, 0);
spot.add(spot.target);
spot.target.position.set(0, 0, -1);
spot.name = 'spot';
scene.add(spot);

const camera = new PerspectiveCamera(45, 4 / 3, 0.1, 100);
camera.position.set(0, 3, 7);
camera.lookAt(0, 0.5, 0);
camera.name = 'camera';
scene.add(camera);
scene.updateMatrixWorld(true);

const v = (p) => [p.x, p.y, p.z];
const built = { revision: REVISION, lights: [], meshes: [],
                camera: { fov: camera.fov, aspect: camera.aspect, position: v(camera.getWorldPosition(new Vector3())),
                          direction: v(camera.getWorldDirection(new Vector3())) } };
for (const light of [lamp, spot]) {
  const position = light.getWorldPosition(new Vector3());
  const entry = { name: light.name, type: light.type, position: v(position),
                  rgb: [light.color.r, light.color.g, light.color.b].map((c) => c * light.intensity),
                  distance: light.distance, decay: light.decay };
  if (light.isSpotLight) {
    entry.direction = v(light.target.getWorldPosition(new Vector3()).sub(position).normalize());
    entry.outer = light.angle;
    entry.inner = light.angle * (1 - light.penumbra);  // GLTFExporter writes innerConeAngle so
  }
  built.lights.push(entry);
}
for (const mesh of [floor, ball, box]) {
  const index = mesh.geometry.index;
  built.meshes.push({ name: mesh.name, triangles: (index ? index.count : mesh.geometry.attributes.position.count) / 3,
                      bounds: ((b) => [v(b.min), v(b.max)])(new Box3().setFromObject(mesh, true)) });
}

const exporter = new GLTFExporter();
const warnings = [];
const warn = console.warn;
console.warn = (...args) => warnings.push(args.join(' '));
const json = await exporter.parseAsync(scene, { binary: false });
writeFileSync(join(out, 'threejs-room.gltf'), JSON.stringify(json));
const glb = await exporter.parseAsync(scene, { binary: true });
writeFileSync(join(out, 'threejs-room.glb'), Buffer.from(glb));
console.warn = warn;
built.warnings = warnings;
console.log(JSON.stringify(built));
