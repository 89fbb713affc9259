// lightest web: a `lightest serve` stream in the browser, drawn with three.js.
//
// Only what docs/topics.md tells a client author is used: the camera's pinhole intrinsics
// give the projection, the plane's plane_to_camera places the world, the lights message's
// position_plane, intensity and color give one PointLight each, its
// ambient_spherical_harmonics feed a LightProbe as WebXR's XREstimatedLight does. The world
// frame is the SH frame (docs: X = plane x, Y = plane normal, Z = -plane y), y-up as three.js
// and WebXR expect, so the harmonics need no rotation. The virtual objects stand on the
// plane (scene.json's form, from the relay's hello event) and cast their shadows on a
// ShadowMaterial plane over the camera frame. Each frame is drawn with the lights message
// of the same frame number, once both have come.
import * as THREE from 'three';

const SCHEMAS = { camera: 'lightest/camera/1', plane: 'lightest/plane/1', lights: 'lightest/lights/1' };
const MAX_LIGHTS = 64;            // docs/topics.md: at most 64 lights
const SHADOW_LIGHTS = 4;          // shadow casters (the strongest), as lightest render
const NEAR_M = 0.02, FAR_M = 100; // lightest render's camera depth range
const MIN_COSINE = 1e-3;          // a light grazing the plane centre lights nothing there
const SH_MIN_COSINE = 0.05;       // the incidence below which serve clamps a light's cosine
const STALE_S = 5;                // no message for this long: the stream stopped
const KEPT = 32;                  // frames and lights messages kept waiting for their partner
// Plane frame -> SH (world) frame.
const PLANE_TO_SH = new THREE.Matrix4().set(1, 0, 0, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 0, 0, 1);

const statusLine = document.getElementById('status');
const canvas = document.getElementById('view');
const renderer = new THREE.WebGLRenderer({ canvas, antialias: false, preserveDrawingBuffer: true });
renderer.setPixelRatio(1);
renderer.outputColorSpace = THREE.SRGBColorSpace;
renderer.toneMapping = THREE.NoToneMapping;
renderer.shadowMap.enabled = true;
renderer.shadowMap.type = THREE.PCFShadowMap;

const scene = new THREE.Scene();
const camera = new THREE.PerspectiveCamera();
camera.matrixAutoUpdate = false;
const onPlane = new THREE.Group(); // children in plane-frame coordinates
onPlane.matrixAutoUpdate = false;
onPlane.matrix.copy(PLANE_TO_SH);
scene.add(onPlane);
const probe = new THREE.LightProbe();
scene.add(probe);
const receiver = new THREE.Mesh(new THREE.PlaneGeometry(20, 20), new THREE.ShadowMaterial());
receiver.receiveShadow = true;
onPlane.add(receiver);
const objects = new THREE.Group();
onPlane.add(objects);
let lights = [];

// What the page shows, for people (the status line) and for tests (window.lightest).
const view = {
  status: 'connecting', message: '', stream: null, exposure: 1, camera: null, plane: null,
  frame: null, pictured: false, lights: [], ambientHarmonics: null, dropped: 0,
};
window.lightest = view;
const stream = {
  connected: false, everConnected: false, schemaError: null, lastLights: null,
  lastMessageAt: 0, sawFrame: false, frames: new Map(), lightsByFrame: new Map(),
  decoding: 0,
};

class BadMessage extends Error {}
class UnknownSchema extends Error {}

function need(condition, what) {
  if (!condition) throw new BadMessage(what);
}
const isNumber = (x) => typeof x === 'number' && Number.isFinite(x);
const isVector = (v, n) => Array.isArray(v) && v.length === n && v.every(isNumber);

function read(topic, text) {
  let message;
  try {
    message = JSON.parse(text);
  } catch {
    throw new BadMessage(`${topic}: not JSON`);
  }
  need(message !== null && typeof message === 'object', `${topic}: not an object`);
  if (message.schema !== SCHEMAS[topic]) {
    const named = typeof message.schema === 'string' ? message.schema.slice(0, 80) : 'none';
    throw new UnknownSchema(`lightest/${view.stream}/${topic} sends schema ${named}; this page reads ${SCHEMAS[topic]}`);
  }
  need(message.stream === view.stream, `${topic}: stream ${String(message.stream).slice(0, 80)}`);
  return message;
}

function checkCamera(m) {
  need(Number.isInteger(m.width) && Number.isInteger(m.height), 'camera: width, height');
  need(m.width >= 1 && m.width <= 8192 && m.height >= 1 && m.height <= 8192, 'camera: size');
  need(isNumber(m.fx) && isNumber(m.fy) && m.fx > 0 && m.fy > 0, 'camera: fx, fy');
  need(isNumber(m.cx) && isNumber(m.cy), 'camera: cx, cy');
}

function checkPlane(m) {
  const frame = m.plane_to_camera;
  need(frame && Array.isArray(frame.rotation) && frame.rotation.length === 3, 'plane: rotation');
  need(frame.rotation.every((row) => isVector(row, 3)), 'plane: rotation rows');
  need(isVector(frame.translation, 3), 'plane: translation');
}

function checkLights(m) {
  need(Number.isInteger(m.frame) && m.frame >= 0, 'lights: frame');
  need(Array.isArray(m.lights) && m.lights.length <= MAX_LIGHTS, 'lights: lights');
  for (const light of m.lights) {
    need(isVector(light.position_plane, 3), 'lights: position_plane');
    need(isNumber(light.intensity) && light.intensity >= 0 && light.intensity <= 1, 'lights: intensity');
    need(isVector(light.color, 3), 'lights: color');
  }
  need(isNumber(m.ambient) && m.ambient >= 0 && m.ambient <= 1, 'lights: ambient');
  need(isVector(m.ambient_spherical_harmonics, 27), 'lights: ambient_spherical_harmonics');
}

// Camera: the projection of lightest render (pixel centres at integers, u = fx x / z + cx),
// written for three.js's camera looking down -z with y up; plane: where the camera sits in
// the world (SH) frame.
function placeCamera() {
  const c = view.camera;
  const w = c.width, h = c.height, n = NEAR_M, f = FAR_M;
  camera.projectionMatrix.set(
    2 * c.fx / w, 0, 1 - 2 * (c.cx + 0.5) / w, 0,
    0, 2 * c.fy / h, 2 * (c.cy + 0.5) / h - 1, 0,
    0, 0, -(f + n) / (f - n), -2 * f * n / (f - n),
    0, 0, -1, 0);
  camera.projectionMatrixInverse.copy(camera.projectionMatrix).invert();
  // p_camera = R p_plane + t, so camera (x right, y down, z forward) -> plane is R^T (p - t);
  // three.js's camera axes are x right, y up, z backward: diag(1, -1, -1) first.
  const [r, t] = [view.plane.plane_to_camera.rotation, view.plane.plane_to_camera.translation];
  const toCamera = new THREE.Matrix4().set(
    r[0][0], r[0][1], r[0][2], t[0], r[1][0], r[1][1], r[1][2], t[1],
    r[2][0], r[2][1], r[2][2], t[2], 0, 0, 0, 1);
  const flip = new THREE.Matrix4().makeScale(1, -1, -1);
  camera.matrix.copy(PLANE_TO_SH).multiply(toCamera.invert()).multiply(flip);
  camera.updateMatrixWorld(true);
  renderer.setSize(w, h, false);
  canvas.style.width = `${w}px`;
  canvas.style.height = `${h}px`;
}

// scene.json's objects (plane frame, metres): each stands on the plane at its position.
function buildObjects(list) {
  objects.clear();
  for (const item of list) {
    const [sx, sy, sz] = item.size;
    let geometry;
    if (item.shape === 'box') geometry = new THREE.BoxGeometry(sx, sy, sz);
    else if (item.shape === 'sphere') geometry = new THREE.SphereGeometry(sx / 2, 48, 24);
    else geometry = new THREE.CapsuleGeometry(sx / 2, sz - sx, 12, 48);
    if (item.shape !== 'box') geometry.rotateX(Math.PI / 2); // three.js's round shapes are y-up
    const color = new THREE.Color().setRGB(...item.albedo, THREE.LinearSRGBColorSpace);
    const mesh = new THREE.Mesh(geometry, new THREE.MeshLambertMaterial({ color }));
    mesh.castShadow = mesh.receiveShadow = true;
    mesh.position.set(item.position[0], item.position[1], sz / 2);
    mesh.rotation.z = THREE.MathUtils.degToRad(item.yaw_deg);
    objects.add(mesh);
  }
}

// The radiance harmonics of the message less the lights drawn as PointLights (every light
// but the primary is in them as a delta of its irradiance at normal incidence, docs/topics.md).
function ambientHarmonics(message) {
  const sh = message.ambient_spherical_harmonics.slice();
  const primary = message.lights.reduce((best, l) => (best && best.intensity >= l.intensity ? best : l), null);
  for (const light of message.lights) {
    if (light === primary) continue;
    const d = new THREE.Vector3(...light.position_plane).normalize();
    const cosine = Math.max(d.z, SH_MIN_COSINE);
    const [x, y, z] = [d.x, d.z, -d.y]; // SH frame
    const basis = [0.282095, 0.488603 * y, 0.488603 * z, 0.488603 * x, 1.092548 * x * y,
      1.092548 * y * z, 0.315392 * (3 * z * z - 1), 1.092548 * x * z, 0.546274 * (x * x - y * y)];
    for (let i = 0; i < 9; i++) {
      for (let c = 0; c < 3; c++) sh[3 * i + c] -= basis[i] * light.intensity * light.color[c] / cosine;
    }
  }
  return sh;
}

// One PointLight per light: its share of the plane centre's irradiance becomes a power whose
// cos / r^2 falloff gives that share there (as lightest render), times pi (three.js's Lambert
// divides by it) and the exposure. The lights are kept from frame to frame (a new one would
// be a new shadow map, and a change of count a new shader).
function applyLights(message) {
  const total = message.lights.reduce((sum, l) => sum + l.intensity, message.ambient) || 1;
  const usable = [...message.lights]
    .sort((a, b) => b.intensity - a.intensity)
    .map((entry) => ({ entry, p: new THREE.Vector3(...entry.position_plane) }))
    .filter(({ entry, p }) => entry.intensity > 0 && p.z / p.length() > MIN_COSINE);
  while (lights.length > usable.length) {
    const light = lights.pop();
    onPlane.remove(light);
    light.dispose();
  }
  while (lights.length < usable.length) {
    const light = new THREE.PointLight(0xffffff, 1, 0, 2);
    light.castShadow = lights.length < SHADOW_LIGHTS;
    light.shadow.mapSize.set(1024, 1024);
    // Depth compares in perspective depth, whose step per metre is about near / distance^2:
    // with these, the bias is a few millimetres at 1-3 m from the light.
    light.shadow.camera.near = 0.1;
    light.shadow.camera.far = 30;
    light.shadow.bias = -0.0002;
    lights.push(light);
    onPlane.add(light);
  }
  usable.forEach(({ entry, p }, i) => {
    const light = lights[i];
    light.position.copy(p);
    light.color.setRGB(...entry.color, THREE.LinearSRGBColorSpace);
    light.intensity = Math.PI * view.exposure * entry.intensity * p.lengthSq() / (p.z / p.length());
    // Its shadow leaves the rest of the light at the plane centre, 1 - share / total in
    // linear light; ShadowMaterial darkens the sRGB picture, by about that to the 1/2.2.
    light.shadow.intensity = 1 - Math.pow(Math.max(1 - entry.intensity / total, 0), 1 / 2.2);
  });
  view.ambientHarmonics = ambientHarmonics(message);
  probe.sh.fromArray(view.ambientHarmonics);
  probe.intensity = Math.PI * view.exposure;
  view.lights = message.lights.map((l) => ({
    id: l.id, position_plane: l.position_plane, intensity: l.intensity, color: l.color,
  }));
}

function draw(frame, image, message) {
  if (scene.background) scene.background.dispose();
  if (image) {
    const texture = new THREE.Texture(image);
    texture.colorSpace = THREE.SRGBColorSpace;
    texture.minFilter = texture.magFilter = THREE.NearestFilter;
    texture.generateMipmaps = false;
    texture.needsUpdate = true;
    scene.background = texture;
  } else {
    scene.background = null;
  }
  applyLights(message);
  renderer.render(scene, camera);
  view.frame = frame;
  view.pictured = Boolean(image); // its camera picture drawn, not its lights alone
}

// Draw frame ``frame`` if its lights have come too, and forget what came before it (frame
// numbers start again when a looped recording wraps: arrival order, not number, says older).
function drawPair(frame) {
  if (!view.camera || !view.plane || !stream.frames.has(frame) || !stream.lightsByFrame.has(frame)) return;
  draw(frame, stream.frames.get(frame), stream.lightsByFrame.get(frame));
  for (const store of [stream.frames, stream.lightsByFrame]) {
    for (const key of [...store.keys()]) {
      store.delete(key);
      if (key === frame) break;
    }
  }
}

function keep(store, key, value) {
  store.delete(key); // a looped recording's frame numbers come again: keep arrival order
  store.set(key, value);
  while (store.size > KEPT) store.delete(store.keys().next().value);
}

function refresh() {
  const name = view.stream;
  let status, message;
  if (!stream.connected) { // connected: the relay's hello has come on this connection
    status = stream.everConnected ? 'disconnected' : 'connecting';
    message = stream.everConnected
      ? `lost the connection to lightest web at ${location.host}; reconnecting…`
      : `connecting to lightest web at ${location.host}…`;
  } else if (stream.schemaError) {
    [status, message] = ['schema', stream.schemaError];
  } else if (!view.camera || !view.plane) {
    status = 'waiting';
    message = `stream '${name}' has not started: no lightest/${name}/camera and plane yet (is lightest serve --stream ${name} running?)`;
  } else if (!stream.lastLights) {
    [status, message] = ['waiting', `stream '${name}': waiting for the first lights`];
  } else if (!stream.sawFrame) {
    status = 'noframes';
    message = `stream '${name}' sends lights but no frames: start lightest serve with --publish-frames`;
  } else if (performance.now() - stream.lastMessageAt > 1000 * STALE_S) {
    status = 'stale';
    message = `stream '${name}' has sent nothing for ${STALE_S} s (last frame ${view.frame}); lightest serve stopped?`;
  } else {
    const count = view.lights.length;
    status = 'live';
    message = `stream '${name}': frame ${view.frame}, ${count} light${count === 1 ? '' : 's'}`;
  }
  if (view.dropped) message += ` (${view.dropped} bad messages dropped)`;
  view.status = status;
  view.message = message;
  statusLine.dataset.status = status;
  statusLine.textContent = message;
}

function handle(topic, text) {
  try {
    const message = read(topic, text);
    if (topic === 'camera') {
      checkCamera(message);
      view.camera = message;
    } else if (topic === 'plane') {
      checkPlane(message);
      view.plane = message;
    } else {
      checkLights(message);
      stream.lastLights = message;
      keep(stream.lightsByFrame, message.frame, message);
    }
    stream.schemaError = null;
    stream.lastMessageAt = performance.now();
    if (topic !== 'lights' && view.camera && view.plane) placeCamera();
    if (!stream.sawFrame && stream.lastLights && view.camera && view.plane) {
      draw(stream.lastLights.frame, null, stream.lastLights);
    }
    if (topic === 'lights') drawPair(message.frame);
  } catch (error) {
    if (error instanceof UnknownSchema) stream.schemaError = error.message;
    else if (error instanceof BadMessage) view.dropped += 1;
    else throw error;
  } finally {
    refresh();
  }
}

async function handleFrame(text) {
  const { frame, jpeg } = JSON.parse(text);
  const ticket = ++stream.decoding;
  const image = new Image();
  image.src = `data:image/jpeg;base64,${jpeg}`;
  try {
    await image.decode();
  } catch {
    view.dropped += 1;
    return;
  }
  if (ticket !== stream.decoding) return; // a newer frame came while this one decoded
  if (view.camera && (image.naturalWidth !== view.camera.width || image.naturalHeight !== view.camera.height)) {
    view.dropped += 1;
    return;
  }
  stream.sawFrame = true;
  stream.lastMessageAt = performance.now();
  keep(stream.frames, frame, image);
  drawPair(frame);
  refresh();
}

function connect() {
  const source = new EventSource('/events');
  source.onerror = () => {
    stream.connected = false;
    refresh();
    if (source.readyState === EventSource.CLOSED) { // refused outright: try again ourselves
      setTimeout(connect, 2000);
    }
  };
  source.addEventListener('hello', (e) => {
    const hello = JSON.parse(e.data);
    stream.connected = stream.everConnected = true;
    Object.assign(view, { stream: hello.stream, exposure: hello.exposure, camera: null, plane: null });
    Object.assign(stream, { lastLights: null, sawFrame: false, schemaError: null });
    stream.frames.clear();
    stream.lightsByFrame.clear();
    buildObjects(hello.objects);
    refresh();
  });
  for (const topic of ['camera', 'plane', 'lights']) {
    source.addEventListener(topic, (e) => handle(topic, e.data));
  }
  source.addEventListener('frame', (e) => handleFrame(e.data));
}

setInterval(refresh, 1000);
connect();
