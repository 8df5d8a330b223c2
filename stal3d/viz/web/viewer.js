// The 3-D frame viewer of `stal3d viz --html`: reads window.STAL3D_SCENE (written by
// stal3d/viz/html_scene.cpp) and draws it with three.js. LiDAR frame: x forward, y left, z up.
// Left drag orbits, right drag (or shift + left) pans, the wheel zooms; the panel toggles layers.
(function () {
  'use strict';
  const S = window.STAL3D_SCENE;
  const status = document.getElementById('status');

  function bytesOf(base64) {
    const bin = atob(base64);
    const out = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; ++i) out[i] = bin.charCodeAt(i);
    return out;
  }

  // Points: int16 centimetres (little endian) and uint8 intensity.
  const n = S.points.count;
  const xyz = new DataView(bytesOf(S.points.xyz_cm).buffer);
  const intensity = bytesOf(S.points.intensity);
  const positions = new Float32Array(3 * n);
  for (let i = 0; i < 3 * n; ++i) positions[i] = xyz.getInt16(2 * i, true) / 100;

  // Counts come from the decoded scene, so the page shows what it really holds.
  document.getElementById('count-points').textContent = String(n);
  S.boxes.forEach(function (set, k) {
    document.getElementById('count-boxes-' + k).textContent = String(set.boxes.length);
  });

  let renderer;
  try {
    renderer = new THREE.WebGLRenderer({antialias: true, preserveDrawingBuffer: true});
  } catch (e) {
    status.textContent = 'WebGL is not available in this browser: ' + e.message;
    document.body.dataset.ready = 'no-webgl';
    return;
  }
  const view = document.getElementById('view');
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  renderer.setClearColor(0x101010);
  view.appendChild(renderer.domElement);

  const scene = new THREE.Scene();
  const camera = new THREE.PerspectiveCamera(55, 1, 0.1, 2000);
  camera.up.set(0, 0, 1);

  // Colour ramps: height as the BEV pictures (blue low, yellow high), intensity dark to bright.
  function ramp(t, out, at) {
    t = Math.min(1, Math.max(0, t));
    out[at] = Math.min(1, 2 * t);
    out[at + 1] = Math.min(1, 0.3 + 0.9 * t);
    out[at + 2] = Math.max(0, 1 - 1.6 * t);
  }
  const colours = new Float32Array(3 * n);
  function colourPoints(mode) {
    for (let i = 0; i < n; ++i) {
      const t = mode === 'intensity' ? intensity[i] / 255 : (positions[3 * i + 2] - S.z_range[0]) / (S.z_range[1] - S.z_range[0]);
      ramp(t, colours, 3 * i);
    }
  }
  colourPoints('height');
  const pointGeometry = new THREE.BufferGeometry();
  pointGeometry.setAttribute('position', new THREE.BufferAttribute(positions, 3));
  const colourAttribute = new THREE.BufferAttribute(colours, 3);
  pointGeometry.setAttribute('color', colourAttribute);
  const cloud = new THREE.Points(pointGeometry, new THREE.PointsMaterial({size: 2, sizeAttenuation: false, vertexColors: true}));
  scene.add(cloud);

  // Boxes: the 12 edges and a heading tick from the centre to the front face.
  const layers = {points: cloud};
  S.boxes.forEach(function (set, k) {
    const v = [];
    set.boxes.forEach(function (b) {
      const c = Math.cos(b[6]), s = Math.sin(b[6]);
      const hx = b[3] / 2, hy = b[4] / 2, hz = b[5] / 2;
      const corner = function (ux, uy, uz) {
        return [b[0] + ux * hx * c - uy * hy * s, b[1] + ux * hx * s + uy * hy * c, b[2] + uz * hz];
      };
      const bottom = [corner(1, 1, -1), corner(-1, 1, -1), corner(-1, -1, -1), corner(1, -1, -1)];
      const top = [corner(1, 1, 1), corner(-1, 1, 1), corner(-1, -1, 1), corner(1, -1, 1)];
      for (let e = 0; e < 4; ++e) {
        const f = (e + 1) % 4;
        v.push.apply(v, bottom[e].concat(bottom[f], top[e], top[f], bottom[e], top[e]));
      }
      v.push(b[0], b[1], b[2], b[0] + hx * c, b[1] + hx * s, b[2]);
    });
    const g = new THREE.BufferGeometry();
    g.setAttribute('position', new THREE.BufferAttribute(new Float32Array(v), 3));
    const lines = new THREE.LineSegments(g, new THREE.LineBasicMaterial({color: new THREE.Color(set.colour[0] / 255, set.colour[1] / 255, set.colour[2] / 255)}));
    scene.add(lines);
    layers['boxes-' + k] = lines;
  });

  // The optional ground overlay (the FRS map): values in [0, 1] as a black-red-yellow-white ramp.
  if (S.overlay) {
    const o = S.overlay;
    const data = new Uint8Array(4 * o.width * o.height);
    const values = bytesOf(o.values);
    for (let i = 0; i < o.width * o.height; ++i) {
      const t = values[i] / 255;
      data[4 * i] = Math.round(255 * Math.min(1, 3 * t));
      data[4 * i + 1] = Math.round(255 * Math.min(1, Math.max(0, 3 * t - 1)));
      data[4 * i + 2] = Math.round(255 * Math.max(0, 3 * t - 2));
      data[4 * i + 3] = Math.round(255 * Math.min(1, 0.25 + t));
    }
    const texture = new THREE.DataTexture(data, o.width, o.height, THREE.RGBAFormat);
    texture.needsUpdate = true;
    // Row i spans y, column j spans x: the texture's u runs along x, v along y.
    const plane = new THREE.Mesh(new THREE.PlaneGeometry(o.x_max - o.x_min, o.y_max - o.y_min),
                                 new THREE.MeshBasicMaterial({map: texture, transparent: true, opacity: 0.7, side: THREE.DoubleSide, depthWrite: false}));
    plane.position.set((o.x_min + o.x_max) / 2, (o.y_min + o.y_max) / 2, o.z);
    scene.add(plane);
    layers.overlay = plane;
  }

  // Orbit camera around a target: azimuth, elevation, distance.
  const target = new THREE.Vector3(S.target[0], S.target[1], S.target[2]);
  let azimuth = Math.PI, elevation = 0.6, distance = S.distance;
  function place() {
    const ce = Math.cos(elevation);
    camera.position.set(target.x + distance * ce * Math.cos(azimuth), target.y + distance * ce * Math.sin(azimuth),
                        target.z + distance * Math.sin(elevation));
    camera.lookAt(target);
  }
  function render() {
    place();
    renderer.render(scene, camera);
  }
  function resize() {
    const w = view.clientWidth || window.innerWidth, h = view.clientHeight || window.innerHeight;
    renderer.setSize(w, h);
    camera.aspect = w / h;
    camera.updateProjectionMatrix();
    render();
  }
  let drag = null;
  const canvas = renderer.domElement;
  canvas.addEventListener('contextmenu', function (e) { e.preventDefault(); });
  canvas.addEventListener('pointerdown', function (e) {
    drag = {x: e.clientX, y: e.clientY, pan: e.button === 2 || e.shiftKey};
    canvas.setPointerCapture(e.pointerId);
  });
  canvas.addEventListener('pointerup', function () { drag = null; });
  canvas.addEventListener('pointermove', function (e) {
    if (!drag) return;
    const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
    drag.x = e.clientX;
    drag.y = e.clientY;
    if (drag.pan) {
      // Move the target in the view's ground plane, by the metres one pixel covers at the target.
      const scale = distance / canvas.clientHeight;
      const right = new THREE.Vector3(Math.sin(azimuth), -Math.cos(azimuth), 0);
      const forward = new THREE.Vector3(-Math.cos(azimuth), -Math.sin(azimuth), 0);
      target.addScaledVector(right, -dx * scale).addScaledVector(forward, dy * scale);
    } else {
      azimuth -= dx * 0.008;
      elevation = Math.min(1.55, Math.max(0.02, elevation + dy * 0.008));
    }
    render();
  });
  canvas.addEventListener('wheel', function (e) {
    e.preventDefault();
    distance = Math.min(1500, Math.max(1, distance * Math.exp(e.deltaY * 0.001)));
    render();
  }, {passive: false});
  window.addEventListener('resize', resize);

  document.querySelectorAll('input[data-layer]').forEach(function (box) {
    box.addEventListener('change', function () {
      const layer = layers[box.dataset.layer];
      if (layer) layer.visible = box.checked;
      render();
    });
  });
  document.getElementById('colour-by').addEventListener('change', function (e) {
    colourPoints(e.target.value);
    colourAttribute.needsUpdate = true;
    render();
  });
  document.getElementById('top-view').addEventListener('click', function () {
    elevation = 1.55;
    render();
  });

  resize();
  status.textContent = n + ' points rendered';
  document.body.dataset.ready = '1';
})();
