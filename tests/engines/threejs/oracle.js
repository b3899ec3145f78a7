// three.js r188 as an oracle for tests/engines/threejs_oracle.py: window.renderScene(scene) draws the scene with
// three.js's own WebGLRenderer and MeshLambertMaterial into a float32 render target and returns the linear
// radiance per pixel, and, from a second pass with the same vertex transform, the interpolated world position.
// Float32 data comes back as base64 of the little-endian bytes, so the values cross Selenium bit for bit.
import * as THREE from 'three';

const messages = [];
for (const level of ['error', 'warn']) {
  const original = console[level].bind(console);
  console[level] = (...args) => { messages.push(`${level}: ${args.map(String).join(' ')}`); original(...args); };
}

THREE.ColorManagement.enabled = false;  // colours are linear as given: no sRGB conversion of inputs

const canvas = document.getElementById('c');
const renderer = new THREE.WebGLRenderer({ canvas, antialias: false, alpha: true });
renderer.outputColorSpace = THREE.LinearSRGBColorSpace;
renderer.toneMapping = THREE.NoToneMapping;
renderer.setPixelRatio(1);
renderer.setClearColor(0x000000, 0);
renderer.debug.checkShaderErrors = true;

// The world position per fragment, with the vertex transform of MeshLambertMaterial (begin_vertex,
// project_vertex), so that both passes rasterize the same fragments.
const positionMaterial = new THREE.ShaderMaterial({
  vertexShader: /* glsl */`
    varying vec3 vWorldPosition;
    void main() {
      #include <begin_vertex>
      #include <project_vertex>
      vWorldPosition = ( modelMatrix * vec4( transformed, 1.0 ) ).xyz;
    }`,
  fragmentShader: /* glsl */`
    varying vec3 vWorldPosition;
    void main() {
      gl_FragColor = vec4( vWorldPosition, 1.0 );
    }`,
});

let target = null;
// One MeshLambertMaterial per mesh slot, kept across renders: disposing a material releases its program, and
// compiling the program again would cost most of a render.  Colours change through uniforms only.
const lambertMaterials = [];

function lambert(i, diffuse) {
  if (lambertMaterials.length <= i) lambertMaterials.push(new THREE.MeshLambertMaterial());
  const material = lambertMaterials[i];
  material.color.setRGB(...diffuse);
  return material;
}

function renderTarget(width, height) {
  if (target === null || target.width !== width || target.height !== height) {
    if (target !== null) target.dispose();
    target = new THREE.WebGLRenderTarget(width, height, {
      type: THREE.FloatType, format: THREE.RGBAFormat, colorSpace: THREE.NoColorSpace,
      minFilter: THREE.NearestFilter, magFilter: THREE.NearestFilter, generateMipmaps: false,
      depthBuffer: true, stencilBuffer: false, samples: 0,
    });
  }
  return target;
}

function base64(floats) {
  const bytes = new Uint8Array(floats.buffer, floats.byteOffset, floats.byteLength);
  let s = '';
  for (let i = 0; i < bytes.length; i += 0x8000) s += String.fromCharCode.apply(null, bytes.subarray(i, i + 0x8000));
  return btoa(s);
}

function read(rt, width, height) {
  const pixels = new Float32Array(width * height * 4);
  renderer.readRenderTargetPixels(rt, 0, 0, width, height, pixels);
  return pixels;
}

function build(s) {
  const scene = new THREE.Scene();
  const meshes = [];
  for (const [i, m] of s.meshes.entries()) {
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute('position', new THREE.Float32BufferAttribute(m.positions, 3));
    geometry.setAttribute('normal', new THREE.Float32BufferAttribute(m.normals, 3));
    geometry.setIndex(m.indices);
    const mesh = new THREE.Mesh(geometry, lambert(i, m.diffuse));
    scene.add(mesh);
    meshes.push(mesh);
  }
  for (const l of s.lights) {
    const color = new THREE.Color().setRGB(...l.color);
    let light;
    if (l.type === 'point') {
      light = new THREE.PointLight(color, l.intensity, l.distance, l.decay);
    } else if (l.type === 'spot') {
      light = new THREE.SpotLight(color, l.intensity, l.distance, l.angle_rad, l.penumbra, l.decay);
      const [x, y, z] = l.position, [dx, dy, dz] = l.direction;
      light.target.position.set(x + dx, y + dy, z + dz);
      scene.add(light.target);
    } else {
      throw new Error(`unknown light type ${l.type}`);
    }
    light.position.set(...l.position);
    scene.add(light);
  }
  if (s.ambient) scene.add(new THREE.AmbientLight(new THREE.Color().setRGB(...s.ambient), 1.0));
  const [width, height] = s.resolution;
  const c = s.camera;
  const camera = new THREE.PerspectiveCamera(c.fovy_deg, width / height, c.near, c.far);
  camera.position.set(...c.eye);
  camera.up.set(...c.up);
  camera.lookAt(...c.target);
  camera.updateProjectionMatrix();
  scene.updateMatrixWorld(true);
  camera.updateMatrixWorld(true);
  return { scene, camera, meshes, width, height };
}

function dispose(meshes) {
  for (const mesh of meshes) mesh.geometry.dispose();
}

function rendererName(gl) {
  const info = gl.getExtension('WEBGL_debug_renderer_info');
  return info ? gl.getParameter(info.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER);
}

window.renderScene = function (s) {
  messages.length = 0;
  const { scene, camera, meshes, width, height } = build(s);
  try {
    const rt = renderTarget(width, height);
    const t0 = performance.now();
    renderer.setRenderTarget(rt);
    renderer.clear(true, true, true);
    renderer.render(scene, camera);
    const rgba = read(rt, width, height);
    scene.overrideMaterial = positionMaterial;
    renderer.clear(true, true, true);
    renderer.render(scene, camera);
    const position = read(rt, width, height);
    renderer.setRenderTarget(null);
    const gl = renderer.getContext();
    const error = gl.getError();
    if (error !== gl.NO_ERROR) messages.push(`GL error ${error}`);
    return {
      width, height, rgba: base64(rgba), position: base64(position), messages: messages.slice(),
      revision: THREE.REVISION, renderer: rendererName(gl), ms: performance.now() - t0,
    };
  } finally {
    dispose(meshes);
  }
};

window.threejsReady = true;
