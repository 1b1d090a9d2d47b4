// GC-SLAM view: the page. Reads the server's frames (modules/view/include/gcslam/view/protocol.hpp
// has their layouts) from the WebSocket /ws, or once from /snapshot for a picture (?shot=1), and
// draws them with three.js. Read-only: it sends nothing to the stack.
(function () {
  'use strict';
  const scriptStartMs = performance.now();
  const params = new URLSearchParams(location.search);
  const SHOT = params.get('shot') === '1';
  const BENCH = params.get('bench') === '1';
  const MAGIC = 0x31564347;
  const COLOURS = { odometry: 0xff8c00, path: 0x00e5ff, keyframes: 0x00e5ff, loops: 0xff3cdc, gps: 0x9cff3c,
                    scan: 0xf2f2f2, pose: 0xffffff, placed: 0xff3030 };
  const SHOT_MARGIN = 1.25, SHOT_PAD_M = 5;  // a picture from above frames the trajectories so (test_view_browser)

  if (SHOT) document.body.classList.add('shot');
  // Connected first: the data streams in while WebGL starts (a second or two in software). Its
  // handlers are attached at the end of this script, before any event can reach them.
  const wsUrl = (location.protocol === 'https:' ? 'wss://' : 'ws://') + location.host + '/ws';
  const firstWs = SHOT ? null : new WebSocket(wsUrl);
  if (firstWs) firstWs.binaryType = 'arraybuffer';
  const container = document.getElementById('view');
  const renderer = new THREE.WebGLRenderer({ antialias: !SHOT, preserveDrawingBuffer: SHOT });
  renderer.setPixelRatio(SHOT ? 1 : window.devicePixelRatio);
  renderer.setClearColor(0x111418);
  container.appendChild(renderer.domElement);
  const rendererMs = performance.now();

  const scene = new THREE.Scene();
  const world = new THREE.Group();  // z scaled in the side view
  scene.add(world);
  const persp = new THREE.PerspectiveCamera(60, 1, 0.1, 1e6);
  persp.up.set(0, 0, 1);
  persp.position.set(-30, -30, 40);
  const ortho = new THREE.OrthographicCamera(-50, 50, 50, -50, -1e6, 1e6);
  let camera = persp;
  let viewMode = SHOT ? (params.get('view') || 'top') : '3d';
  const controls = new THREE.OrbitControls(persp, renderer.domElement);
  controls.screenSpacePanning = true;
  // Top and side: pan and zoom, no rotation. Framed on the trajectories until the user moves
  // the view (then 'fit' frames it again).
  const orthoControls = new THREE.OrbitControls(ortho, renderer.domElement);
  orthoControls.enableRotate = false;
  orthoControls.screenSpacePanning = true;
  orthoControls.enabled = false;
  let orthoTouched = false;
  orthoControls.addEventListener('start', () => { orthoTouched = true; });
  let orthoCentre = new THREE.Vector3(), orthoHalf = 50;

  // ---- map: one THREE.Points per chunk, coloured in the shader by world height or intensity
  // A saved map's keyframes (a session of --map) and a merged folder's earlier sessions (chunk
  // layer 1) are drawn in greys by the same height or intensity, the run's own in colour.
  const mapUniforms = { zmin: { value: -2 }, zmax: { value: 8 }, imax: { value: 1 }, mode: { value: 0 },
                        size: { value: 2 }, zscale: { value: 1 }, prior: { value: 0 } };
  const mapShader = {
    vertexShader: `
      attribute float intensity;
      uniform float zmin, zmax, imax, mode, size, zscale, prior;
      varying vec3 vColour;
      vec3 ramp(float t) {  // dark blue, teal, green, yellow: never the trajectories' colours
        vec3 a = vec3(0.27, 0.00, 0.33), b = vec3(0.13, 0.57, 0.55), c = vec3(0.37, 0.79, 0.38), d = vec3(0.99, 0.91, 0.14);
        return t < 0.33 ? mix(a, b, t / 0.33) : t < 0.66 ? mix(b, c, (t - 0.33) / 0.33) : mix(c, d, (t - 0.66) / 0.34);
      }
      void main() {
        vec4 w = modelMatrix * vec4(position, 1.0);
        float t = mode < 0.5 ? (w.z / zscale - zmin) / max(zmax - zmin, 1e-3) : intensity / max(imax, 1e-6);
        vColour = prior > 0.5 ? mix(vec3(0.28), vec3(0.78), clamp(t, 0.0, 1.0)) : ramp(clamp(t, 0.0, 1.0));
        gl_Position = projectionMatrix * viewMatrix * w;
        gl_PointSize = size;
      }`,
    fragmentShader: `
      varying vec3 vColour;
      void main() { gl_FragColor = vec4(vColour, 1.0); }`,
  };
  const mapMaterial = new THREE.ShaderMaterial(Object.assign({ uniforms: mapUniforms }, mapShader));
  const priorMaterial = new THREE.ShaderMaterial(
    Object.assign({ uniforms: Object.assign({}, mapUniforms, { prior: { value: 1 } }) }, mapShader));
  const mapGroup = new THREE.Group(), priorGroup = new THREE.Group();
  world.add(mapGroup);
  world.add(priorGroup);
  const chunks = new Map();  // id -> { obj, utime, T (default pose) }
  let zSamples = [], intensityMax = 1;

  // ---- trajectories, keyframes, loops, GPS, scan
  function growingLine(colour, order) {
    const geom = new THREE.BufferGeometry();
    geom.setAttribute('position', new THREE.BufferAttribute(new Float32Array(3 * 1024), 3));
    geom.setDrawRange(0, 0);
    const line = new THREE.Line(geom, new THREE.LineBasicMaterial({ color: colour, depthTest: false }));
    line.renderOrder = order;
    line.frustumCulled = false;
    world.add(line);
    return { line, geom, utimes: [], n: 0 };
  }
  function setLine(tr, first, utimes, xyz) {
    const n = first + utimes.length;
    let attr = tr.geom.getAttribute('position');
    if (attr.array.length < 3 * n) {
      let cap = attr.array.length / 3;
      while (cap < n) cap *= 2;
      const a = new Float32Array(3 * cap);
      a.set(attr.array.subarray(0, 3 * Math.min(first, tr.n)));
      tr.geom.setAttribute('position', new THREE.BufferAttribute(a, 3));
      attr = tr.geom.getAttribute('position');
    }
    for (let i = 0; i < utimes.length; ++i) {
      attr.array[3 * (first + i)] = xyz[3 * i];
      attr.array[3 * (first + i) + 1] = xyz[3 * i + 1];
      attr.array[3 * (first + i) + 2] = xyz[3 * i + 2];
    }
    tr.utimes.length = first;
    for (const t of utimes) tr.utimes.push(t);
    tr.n = n;
    attr.needsUpdate = true;
  }
  const odometry = growingLine(COLOURS.odometry, 10);
  const corrected = { utimes: [], xyz: [] };  // the newest corrected pose: the vehicle, the follow camera
  const path = growingLine(COLOURS.path, 12);
  const kfGeom = new THREE.BufferGeometry();
  kfGeom.setAttribute('position', new THREE.BufferAttribute(new Float32Array(3), 3));
  const kfPoints = new THREE.Points(kfGeom, new THREE.PointsMaterial({ color: COLOURS.keyframes, size: 5, sizeAttenuation: false, depthTest: false }));
  kfPoints.renderOrder = 13;
  kfPoints.frustumCulled = false;
  world.add(kfPoints);
  let keyframes = { ids: [], utimes: [], pose: new Map() };  // id -> {p, q}
  const loopGeom = new THREE.BufferGeometry();
  const loopLines = new THREE.LineSegments(loopGeom, new THREE.LineBasicMaterial({ color: COLOURS.loops, depthTest: false }));
  loopLines.renderOrder = 11;
  loopLines.frustumCulled = false;
  world.add(loopLines);
  let loops = [];
  const gpsGroup = new THREE.Group();  // its matrix: the ENU -> map alignment
  gpsGroup.matrixAutoUpdate = false;
  world.add(gpsGroup);
  const gps = { utimes: [], enu: [], aligned: false };
  const gpsGeom = new THREE.BufferGeometry();
  const gpsPoints = new THREE.Points(gpsGeom, new THREE.PointsMaterial({ color: COLOURS.gps, size: 4, sizeAttenuation: false, depthTest: false }));
  gpsPoints.renderOrder = 9;
  gpsPoints.frustumCulled = false;
  gpsGroup.add(gpsPoints);
  let scanObj = null;
  /// One screen-sized dot at the origin, moved by its position (the vehicle, the placement mark).
  function dot(colour, size, order) {
    const geom = new THREE.BufferGeometry();
    geom.setAttribute('position', new THREE.BufferAttribute(new Float32Array(3), 3));
    const obj = new THREE.Points(geom, new THREE.PointsMaterial({ color: colour, size, sizeAttenuation: false, depthTest: false }));
    obj.frustumCulled = false;
    obj.renderOrder = order;
    obj.visible = false;
    world.add(obj);
    return obj;
  }
  const vehicle = dot(COLOURS.pose, 11, 14);
  // Where a session of --map was placed in the saved map: at the keyframe that confirmed it
  // (the scancontext module's relocalised_at_utime), from that moment on.
  const placedMarker = dot(COLOURS.placed, 15, 15);
  const placed = { utime: null };
  function placeMarker() {
    if (placed.utime === null || keyframes.ids.length === 0) return;
    let best = 0;
    for (let i = 1; i < keyframes.utimes.length; ++i)
      if (Math.abs(keyframes.utimes[i] - placed.utime) < Math.abs(keyframes.utimes[best] - placed.utime)) best = i;
    const m = keyframes.pose.get(keyframes.ids[best]).m.elements;
    placedMarker.position.set(m[12], m[13], m[14]);
  }

  // ---- frames
  function poseMatrix(f64, o) {
    const m = new THREE.Matrix4();
    m.compose(new THREE.Vector3(f64[o], f64[o + 1], f64[o + 2]),
              new THREE.Quaternion(f64[o + 4], f64[o + 5], f64[o + 6], f64[o + 3]).normalize(), new THREE.Vector3(1, 1, 1));
    return m;
  }
  function int64s(buf, off, n) {
    const a = new BigInt64Array(buf, off, n), out = new Array(n);
    for (let i = 0; i < n; ++i) out[i] = Number(a[i]);
    return out;
  }
  function pointsObject(buf, off, n, material) {
    const data = new Float32Array(buf, off, 4 * n);
    const ib = new THREE.InterleavedBuffer(data, 4);
    const geom = new THREE.BufferGeometry();
    geom.setAttribute('position', new THREE.InterleavedBufferAttribute(ib, 3, 0));
    geom.setAttribute('intensity', new THREE.InterleavedBufferAttribute(ib, 1, 3));
    const obj = new THREE.Points(geom, material);
    obj.matrixAutoUpdate = false;
    obj.frustumCulled = false;
    return { obj, data };
  }
  function onChunk(buf, n) {
    const head = new Float64Array(buf, 16, 9);
    const id = Number(new BigInt64Array(buf, 16, 1)[0]), utime = Number(new BigInt64Array(buf, 24, 1)[0]);
    const layer = new Uint8Array(buf, 5, 1)[0];
    const old = chunks.get(id);
    if (old) { (old.layer ? priorGroup : mapGroup).remove(old.obj); old.obj.geometry.dispose(); }
    const { obj, data } = pointsObject(buf, 88, n, layer ? priorMaterial : mapMaterial);
    obj.renderOrder = layer ? 1 : 2;  // the run's own map over the saved one where they coincide
    const c = { obj, utime, T: poseMatrix(head, 2), n, layer };
    chunks.set(id, c);
    placeChunk(id, c);
    (layer ? priorGroup : mapGroup).add(obj);
    for (let i = 0; i < n; i += Math.max(1, Math.floor(n / 200))) {
      const p = new THREE.Vector3(data[4 * i], data[4 * i + 1], data[4 * i + 2]).applyMatrix4(obj.matrix);
      zSamples.push(p.z);
      if (data[4 * i + 3] > intensityMax) intensityMax = data[4 * i + 3];
    }
    if (zSamples.length > 40000) zSamples = zSamples.filter((_, i) => i % 2 === 0);
    colourRangeDirty = true;
  }
  function placeChunk(id, c) {
    const k = keyframes.pose.get(id);
    c.obj.matrix.copy(k ? k.m : c.T);
    c.obj.matrixWorldNeedsUpdate = true;
  }
  function onKeyframes(buf, n) {
    const ids = int64s(buf, 16, n), utimes = int64s(buf, 16 + 8 * n, n);
    const poses = new Float64Array(buf, 16 + 16 * n, 7 * n);
    const pose = new Map(), xyz = new Float32Array(3 * n);
    for (let i = 0; i < n; ++i) {
      pose.set(ids[i], { m: poseMatrix(poses, 7 * i) });
      xyz.set([poses[7 * i], poses[7 * i + 1], poses[7 * i + 2]], 3 * i);
    }
    keyframes = { ids, utimes, pose };
    setLine(path, 0, utimes, xyz);
    kfGeom.setAttribute('position', new THREE.BufferAttribute(xyz, 3));
    for (const [id, c] of chunks) placeChunk(id, c);
    placeMarker();
    rebuildLoops();
  }
  function onTrajectory(buf, n) {
    const head = new Uint32Array(buf, 16, 2);
    const utimes = int64s(buf, 24, n), xyz = new Float64Array(buf, 24 + 8 * n, 3 * n);
    if (head[0] === 0) setLine(odometry, head[1], utimes, xyz);
    else {
      corrected.utimes.length = head[1];
      corrected.xyz.length = 3 * head[1];
      for (let i = 0; i < n; ++i) { corrected.utimes.push(utimes[i]); corrected.xyz.push(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]); }
    }
  }
  function onScan(buf, n) {
    const head = new Float64Array(buf, 16, 8);
    if (scanObj) { world.remove(scanObj.obj); scanObj.obj.geometry.dispose(); }
    scanObj = pointsObject(buf, 80, n, new THREE.PointsMaterial({ color: COLOURS.scan, size: 2, sizeAttenuation: false }));
    scanObj.utime = Number(new BigInt64Array(buf, 16, 1)[0]);
    scanObj.obj.matrix.copy(poseMatrix(head, 1));
    scanObj.obj.renderOrder = 8;
    world.add(scanObj.obj);
  }
  function onLoops(buf, n) {
    const from = int64s(buf, 16, n), to = int64s(buf, 16 + 8 * n, n), utimes = int64s(buf, 16 + 16 * n, n);
    loops = from.map((f, i) => ({ from: f, to: to[i], utime: utimes[i] }));
    rebuildLoops();
  }
  function rebuildLoops() {
    const xyz = [];
    for (const l of loops) {
      const a = keyframes.pose.get(l.from), b = keyframes.pose.get(l.to);
      if (!a || !b || l.utime > tCut) continue;
      const pa = new THREE.Vector3().setFromMatrixPosition(a.m), pb = new THREE.Vector3().setFromMatrixPosition(b.m);
      xyz.push(pa.x, pa.y, pa.z, pb.x, pb.y, pb.z);
    }
    loopGeom.setAttribute('position', new THREE.BufferAttribute(new Float32Array(xyz), 3));
  }
  function onGps(buf, n) {
    const u = new Uint32Array(buf, 16, 2), a = new Float64Array(buf, 24, 4);
    const utimes = int64s(buf, 56, n), enu = new Float64Array(buf, 56 + 8 * n, 3 * n);
    gps.utimes.length = u[0];
    gps.enu.length = 3 * u[0];
    for (let i = 0; i < n; ++i) { gps.utimes.push(utimes[i]); gps.enu.push(enu[3 * i], enu[3 * i + 1], enu[3 * i + 2]); }
    gps.aligned = u[1] === 1;
    // p_enu = Rz(yaw) p_map + t, so p_map = Rz(-yaw) (p_enu - t)
    const m = new THREE.Matrix4().makeRotationZ(-a[0]).multiply(new THREE.Matrix4().makeTranslation(-a[1], -a[2], -a[3]));
    gpsGroup.matrix.copy(m);
    gpsGroup.matrixWorldNeedsUpdate = true;
    gpsGeom.setAttribute('position', new THREE.BufferAttribute(new Float32Array(gps.enu), 3));
  }

  let info = {}, status = null, framesIn = 0, bytesIn = 0;
  function onText(text) {
    const j = JSON.parse(text);
    if (j.type === 'info') info = j;
    else if (j.type === 'status') status = j;
    panelDirty = true;
  }
  function onBinary(buf) {
    const h = new Uint32Array(buf, 0, 4);
    if (h[0] !== MAGIC) return;
    const type = new Uint8Array(buf, 4, 1)[0], n = h[2];
    ++framesIn;
    bytesIn += buf.byteLength;
    if (type === 1) onChunk(buf, n);
    else if (type === 2) onKeyframes(buf, n);
    else if (type === 3) onTrajectory(buf, n);
    else if (type === 4) onScan(buf, n);
    else if (type === 5) onLoops(buf, n);
    else if (type === 6) onGps(buf, n);
    dataDirty = true;
  }
  function unpackSnapshot(buf) {  // u32 length, u8 text, 3 x u8 0, the frame, zeros to a multiple of 8
    const dec = new TextDecoder();
    let pos = 0;
    while (pos + 8 <= buf.byteLength) {
      const len = new DataView(buf).getUint32(pos, true), text = new Uint8Array(buf, pos + 4, 1)[0] === 1;
      pos += 8;
      const frame = buf.slice(pos, pos + len);
      if (text) onText(dec.decode(frame)); else onBinary(frame);
      pos += len + ((8 - ((pos + len) % 8)) % 8);
    }
  }

  // ---- time: the slider's right end is "live" (everything, newest first)
  let tCut = Infinity, dataDirty = true, panelDirty = true, colourRangeDirty = true;
  const slider = document.getElementById('slider'), tlabel = document.getElementById('tlabel');
  function timeSpan() {
    let t0 = Infinity, t1 = -Infinity;
    for (const arr of [odometry.utimes, path.utimes, corrected.utimes, gps.utimes])
      if (arr.length) { t0 = Math.min(t0, arr[0]); t1 = Math.max(t1, arr[arr.length - 1]); }
    return [t0, t1];
  }
  function upper(arr, t) { let lo = 0, hi = arr.length; while (lo < hi) { const m = (lo + hi) >> 1; if (arr[m] <= t) lo = m + 1; else hi = m; } return lo; }
  slider.addEventListener('input', () => {
    const [t0, t1] = timeSpan();
    const v = Number(slider.value);
    tCut = v >= 1000 || !isFinite(t0) ? Infinity : t0 + (t1 - t0) * v / 1000;
    tlabel.textContent = tCut === Infinity ? 'live' : ((tCut - t0) / 1e6).toFixed(1) + ' s';
    rebuildLoops();
    dataDirty = true;
  });
  function applyTime() {
    const live = tCut === Infinity;
    odometry.geom.setDrawRange(0, live ? odometry.n : upper(odometry.utimes, tCut));
    path.geom.setDrawRange(0, live ? path.n : upper(path.utimes, tCut));
    kfGeom.setDrawRange(0, live ? keyframes.ids.length : upper(keyframes.utimes, tCut));
    gpsGeom.setDrawRange(0, live ? gps.utimes.length : upper(gps.utimes, tCut));
    for (const c of chunks.values()) c.obj.visible = live || c.layer > 0 || c.utime <= tCut;
    placedMarker.visible = placed.utime !== null && (live || placed.utime <= tCut);
    if (scanObj) scanObj.obj.visible = live && layerOn('scan');
    const k = live ? corrected.utimes.length : upper(corrected.utimes, tCut);
    if (k > 0) { vehicle.position.set(corrected.xyz[3 * k - 3], corrected.xyz[3 * k - 2], corrected.xyz[3 * k - 1]); vehicle.visible = true; }
    else if (odometry.n > 0) {
      const a = odometry.geom.getAttribute('position').array, j = (live ? odometry.n : Math.max(1, upper(odometry.utimes, tCut))) - 1;
      vehicle.position.set(a[3 * j], a[3 * j + 1], a[3 * j + 2]);
      vehicle.visible = true;
    }
  }

  // ---- layers, views, colour
  const layerBoxes = {};
  document.querySelectorAll('#layers input').forEach((b) => { layerBoxes[b.dataset.layer] = b; b.addEventListener('change', () => { dataDirty = true; }); });
  if (params.get('layers')) {
    const want = new Set(params.get('layers').split(','));
    for (const [k, b] of Object.entries(layerBoxes)) b.checked = want.has(k);
  }
  function layerOn(k) { return layerBoxes[k].checked; }
  function applyLayers() {
    mapGroup.visible = layerOn('map');
    priorGroup.visible = layerOn('saved');
    odometry.line.visible = layerOn('odometry');
    path.line.visible = layerOn('path');
    kfPoints.visible = layerOn('keyframes');
    loopLines.visible = layerOn('loops');
    gpsGroup.visible = layerOn('gps') && gps.aligned;
  }
  document.querySelectorAll('#bar button[data-view]').forEach((b) => b.addEventListener('click', () => {
    document.querySelectorAll('#bar button[data-view]').forEach((o) => o.classList.toggle('on', o === b));
    viewMode = b.dataset.view;
    orthoTouched = false;
    frameOrtho();
  }));
  document.getElementById('fit').addEventListener('click', () => { orthoTouched = false; frameOrtho(); });
  const zscaleSel = document.getElementById('zscale'), followBox = document.getElementById('follow');
  zscaleSel.addEventListener('change', () => { frameOrtho(); });
  document.getElementById('colour').addEventListener('change', (e) => { mapUniforms.mode.value = Number(e.target.value); });
  document.getElementById('psize').addEventListener('input', (e) => { mapUniforms.size.value = Number(e.target.value); });

  /// The trajectories' horizontal bounds (the keyframes' when there is no trajectory).
  function trajectoryBounds() {
    const b = { xmin: Infinity, xmax: -Infinity, ymin: Infinity, ymax: -Infinity, zmin: Infinity, zmax: -Infinity };
    const add = (x, y, z) => { b.xmin = Math.min(b.xmin, x); b.xmax = Math.max(b.xmax, x); b.ymin = Math.min(b.ymin, y);
                               b.ymax = Math.max(b.ymax, y); b.zmin = Math.min(b.zmin, z); b.zmax = Math.max(b.zmax, z); };
    for (const tr of [odometry, path]) {
      const a = tr.geom.getAttribute('position').array;
      for (let i = 0; i < tr.n; ++i) add(a[3 * i], a[3 * i + 1], a[3 * i + 2]);
    }
    for (let i = 0; i < corrected.utimes.length; ++i) add(corrected.xyz[3 * i], corrected.xyz[3 * i + 1], corrected.xyz[3 * i + 2]);
    if (!isFinite(b.xmin)) Object.assign(b, { xmin: -10, xmax: 10, ymin: -10, ymax: 10, zmin: 0, zmax: 0 });
    return b;
  }
  function viewSize() { return [container.clientWidth || 1, container.clientHeight || 1]; }
  function frameOrtho() {
    const [w, h] = viewSize(), aspect = w / h, b = trajectoryBounds();
    const zs = viewMode === 'side' ? Number(zscaleSel.value) : 1;
    world.scale.set(1, 1, zs);
    mapUniforms.zscale.value = zs;
    world.updateMatrixWorld(true);
    controls.enabled = viewMode === '3d';
    orthoControls.enabled = viewMode !== '3d';
    if (viewMode === '3d') { camera = persp; return; }
    camera = ortho;
    if (orthoTouched) return;
    // From above: x right, y up. From the side: x right, height up (looking along +y).
    let hx = (b.xmax - b.xmin) / 2 * SHOT_MARGIN + SHOT_PAD_M;
    let hy = viewMode === 'top' ? (b.ymax - b.ymin) / 2 * SHOT_MARGIN + SHOT_PAD_M : ((b.zmax - b.zmin) * zs / 2) * SHOT_MARGIN + SHOT_PAD_M;
    if (hx / hy < aspect) hx = hy * aspect; else hy = hx / aspect;
    const cx = (b.xmin + b.xmax) / 2, cy = viewMode === 'top' ? (b.ymin + b.ymax) / 2 : (b.zmin + b.zmax) / 2 * zs;
    Object.assign(ortho, { left: -hx, right: hx, top: hy, bottom: -hy });
    ortho.zoom = 1;
    if (viewMode === 'top') { ortho.up.set(0, 1, 0); ortho.position.set(cx, cy, 1e5); orthoControls.target.set(cx, cy, 0); }
    else { ortho.up.set(0, 0, 1); ortho.position.set(cx, -1e5, cy); orthoControls.target.set(cx, 0, cy); }
    ortho.lookAt(orthoControls.target);
    ortho.updateProjectionMatrix();
  }
  function resize() {
    const [w, h] = viewSize();
    renderer.setSize(w, h);
    persp.aspect = w / h;
    persp.updateProjectionMatrix();
    frameOrtho();
  }
  window.addEventListener('resize', resize);

  let followed = null;
  function follow() {
    if (!followBox.checked || viewMode !== '3d' || !vehicle.visible) return;
    const p = vehicle.position;
    if (!followed) { followed = p.clone(); persp.position.set(p.x - 25, p.y - 25, p.z + 30); controls.target.copy(p); return; }
    const d = p.clone().sub(followed);
    persp.position.add(d);
    controls.target.add(d);
    followed.copy(p);
  }
  function updateColourRange() {
    if (!colourRangeDirty || zSamples.length < 10) return;
    const s = zSamples.slice().sort((a, b) => a - b);
    mapUniforms.zmin.value = s[Math.floor(0.02 * (s.length - 1))];
    mapUniforms.zmax.value = s[Math.floor(0.98 * (s.length - 1))];
    mapUniforms.imax.value = intensityMax;
    colourRangeDirty = false;
  }

  // ---- panel
  const esc = (s) => String(s).replace(/[&<>"]/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;' }[c]));
  const num = (v, d) => (v === undefined || v === null || !isFinite(v) ? '–' : Number(v).toFixed(d));
  /// A session of --map: the saved map, whether and when the session was placed in it.
  function sessionLine() {
    const sc = (status.modules.find((m) => m.module === 'scancontext') || {}).values || {};
    const map = info.map ? `saved map ${esc(info.map.dir)} (${info.map.keyframes} keyframes, grey)` : '';
    if (sc.relocalised === undefined) return map || (info.sessions ? `${info.sessions} sessions merged (the earlier ones grey)` : '');
    const was = placed.utime;
    placed.utime = sc.relocalised ? Number(sc.relocalised_at_utime) : null;
    if (placed.utime !== was) { placeMarker(); dataDirty = true; }
    const t0 = info.first_utime || 0;
    const where = sc.relocalised
      ? `placed in the map at t = ${num((placed.utime - t0) / 1e6, 1)} s after ${num(sc.relocalised_after_m, 1)} m (red), ` +
        `${num(sc.map_matches, 0)} matches` + (sc.on_map ? '' : '; now off the map, on odometry')
      : 'not placed in the map yet: in its own frame';
    return (map ? map + '<br>' : '') + where;
  }
  /// The odometry's LiDAR elevation self-calibration: the estimate, and the correction the scans get.
  function elevationLine(v) {
    if (v.elevation_applied_deg === undefined) return '';
    if (v.elevation_offset_deg === undefined) return `LiDAR elevation correction ${num(v.elevation_applied_deg, 3)} deg (configured)`;
    const t0 = info.first_utime || 0;
    const when = v.elevation_applied_utime
      ? `${num(v.elevation_applied_deg, 3)} deg applied from t = ${num((v.elevation_applied_utime - t0) / 1e6, 1)} s`
      : 'not applied yet (not confident)';
    const rings = v.elevation_ring_rms_deg !== undefined ? `, rings ${num(v.elevation_ring_rms_deg, 3)} deg rms about it` : '';
    return `LiDAR elevation offset ${num(v.elevation_offset_deg, 3)} &plusmn; ${num(v.elevation_offset_sigma_deg, 3)} deg ` +
           `(${num(v.elevation_pairs, 0)} pairs${rings}); ${when}`;
  }
  function updatePanel() {
    if (!panelDirty) return;
    panelDirty = false;
    document.getElementById('source').innerHTML = esc((info.mode || '') + ': ' + (info.source || '')) +
      (info.complete ? '' : info.mode === 'live' ? '' : ' (loading)');
    if (!status) return;
    const rows = [], msgs = [];
    let tilt = '', elevation = '';
    for (const m of status.modules) {
      const p = m.latency_p50_ms || m.latency_p99_ms ? num(m.latency_p50_ms, 1) + ' / ' + num(m.latency_p99_ms, 1) : '–';
      rows.push(`<tr><td><span class="dot h${m.health}"></span></td><td>${esc(m.module)}</td><td>${m.messages_in}</td>` +
                `<td>${num(m.rate_in_hz, 1)}</td><td>${m.drops}</td><td>${m.errors}</td><td>${p}</td></tr>`);
      if (m.message) msgs.push(`<div>${esc(m.module)}: ${esc(m.message)}</div>`);
      const v = m.values || {};
      if (m.module === 'odometry') elevation = elevationLine(v);
      if (v.tilt_offset_x_rad !== undefined)
        tilt = `graph tilt offset: x ${num(1e3 * v.tilt_offset_x_rad, 2)} &plusmn; ${num(1e3 * v.tilt_offset_sigma_x_rad, 2)} mrad, ` +
               `y ${num(1e3 * v.tilt_offset_y_rad, 2)} &plusmn; ${num(1e3 * v.tilt_offset_sigma_y_rad, 2)} mrad` +
               (v.tilt_offset_observed ? ' (observed)' : ' (held at its prior)') +
               `<br>factors: ${num(v.gravity_factors, 0)} gravity, ${num(v.gps_factors, 0)} GPS, ${num(v.loops_added, 0)} loops`;
    }
    document.querySelector('#modules tbody').innerHTML = rows.join('');
    document.getElementById('tilt').innerHTML = tilt;
    document.getElementById('elevation').innerHTML = elevation;
    document.getElementById('session').innerHTML = sessionLine();
    document.getElementById('messages').innerHTML = msgs.join('');
    const v = status.view || {};
    let pts = 0;
    for (const c of chunks.values()) pts += c.n;
    document.getElementById('viewer').innerHTML = `view: ${pts} map points (budget ${v.point_budget}, 1 in ${v.map_stride} kept), ` +
      `${keyframes.ids.length} keyframes, ${loops.length} loops, ${gps.utimes.length} GPS fixes` +
      (v.scans_skipped ? `, ${v.scans_skipped} scans skipped for slow pages` : '');
  }

  function render() {
    if (dataDirty) {
      applyTime();
      applyLayers();
      if (viewMode !== '3d') frameOrtho();
      dataDirty = false;
      panelDirty = true;
    }
    updateColourRange();
    follow();
    if (viewMode === '3d') controls.update();
    updatePanel();
    renderer.render(scene, camera);
  }
  // Drawing can be slow (a million points in software WebGL take about a second): a frame is
  // drawn when something changed, at most half of the time, and not while a finished run is still
  // streaming in (once a second then, to show progress), so the data is not held up by drawing.
  let lastDraw = -Infinity, drawCost = 0, moved = true;
  controls.addEventListener('change', () => { moved = true; });
  orthoControls.addEventListener('change', () => { moved = true; });
  function loading() { return info.complete && (chunks.size < (info.chunks || 0) || keyframes.ids.length < (info.keyframes || 0)); }
  function loop(now) {
    const due = now - lastDraw >= (loading() ? 1000 : drawCost);
    if (due && (dataDirty || panelDirty || moved || followBox.checked)) {
      const t = performance.now();
      render();
      drawCost = performance.now() - t;
      lastDraw = now;
      moved = false;
    }
    requestAnimationFrame(loop);
  }

  resize();
  if (SHOT) {
    // A picture: everything at once over HTTP (Chromium's virtual time waits for it), drawn once.
    fetch('snapshot').then((r) => r.arrayBuffer()).then((buf) => {
      unpackSnapshot(buf);
      panelDirty = true;
      resize();
      requestAnimationFrame(loop);  // the compositor takes the picture from a frame it drew
      document.title = 'GC-SLAM view: ready';
    });
  } else {
    let allIn = false, wsOpenMs = -1, firstFrameMs = -1;
    window.gcslamTimes = () => ({ wsOpenMs, firstFrameMs });
    const onMessage = (data) => {
      if (firstFrameMs < 0) firstFrameMs = performance.now();
      if (typeof data === 'string') onText(data); else onBinary(data);
      if (BENCH && !allIn && info.complete && !loading()) {
        allIn = true;
        benchReport();
      }
    };
    const attach = (ws) => {
      ws.onopen = () => { if (wsOpenMs < 0) wsOpenMs = performance.now(); };
      ws.onmessage = (e) => onMessage(e.data);
      ws.onclose = () => { document.getElementById('source').textContent = 'disconnected: reconnecting…'; setTimeout(connect, 1000); };
    };
    const connect = () => {
      const ws = new WebSocket(wsUrl);
      ws.binaryType = 'arraybuffer';
      attach(ws);
    };
    attach(firstWs);
    requestAnimationFrame(loop);
  }
  function benchReport() {
    // The first picture with everything in: drawn, and read back so the GPU has finished it.
    const dataMs = performance.now();
    render();
    const gl = renderer.getContext(), px = new Uint8Array(4);
    gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px);
    let pts = 0;
    for (const c of chunks.values()) pts += c.n;
    const mem = performance.memory ? performance.memory.usedJSHeapSize / 1048576 : -1;
    fetch(`timing?first_render_ms=${performance.now().toFixed(1)}&data_ms=${dataMs.toFixed(1)}&script_ms=${scriptStartMs.toFixed(1)}&three_loaded_ms=${((performance.getEntriesByType('resource').find((e) => e.name.endsWith('three.min.js')) || {}).responseEnd || -1).toFixed(1)}&dom_ms=${(performance.getEntriesByType('navigation')[0] || {}).responseEnd?.toFixed(1)}&renderer_ms=${rendererMs.toFixed(1)}&ws_open_ms=${window.gcslamTimes().wsOpenMs.toFixed(1)}&first_frame_ms=${window.gcslamTimes().firstFrameMs.toFixed(1)}&points=${pts}&chunks=${chunks.size}` +
          `&frames=${framesIn}&mb_in=${(bytesIn / 1048576).toFixed(2)}&js_heap_mb=${mem.toFixed(1)}`);
  }
})();
