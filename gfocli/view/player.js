// gfo view: the grasp over the trajectory, on meshcat's three.js viewer (bundled in this page).
// Data: the JSON in <script id="gfo-data">; float arrays are base64 little-endian float32.
(function () {
  "use strict";
  const D = JSON.parse(document.getElementById("gfo-data").textContent);
  const THREE = MeshCat.THREE;

  function f32(b64) {
    const bin = atob(b64);
    const u8 = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) u8[i] = bin.charCodeAt(i);
    return new Float32Array(u8.buffer);
  }
  function u32(b64) {
    const bin = atob(b64);
    const u8 = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) u8[i] = bin.charCodeAt(i);
    return new Uint32Array(u8.buffer);
  }
  // use in [0, 1] -> green, yellow, red; beyond 1 stays red
  function useColor(u, out) {
    const c = out || new THREE.Color();
    if (!(u >= 0)) return c.setRGB(D.colors.robot[0], D.colors.robot[1], D.colors.robot[2]);
    u = Math.min(u, 1);
    if (u < 0.5) c.setRGB(0.1 + 1.7 * u, 0.75, 0.15);
    else c.setRGB(0.95, 0.75 - 1.3 * (u - 0.5), 0.15);
    return c;
  }
  // torque use in [0, 1] -> the robot's grey, violet (0.7), magenta (1); no limit: grey
  function torqueColor(u, out) {
    const c = out || new THREE.Color(), g = D.colors.robot;
    if (!(u >= 0)) return c.setRGB(g[0], g[1], g[2]);
    u = Math.min(u, 1);
    if (u < 0.7) { const w = u / 0.7; return c.setRGB(g[0] + w * (0.55 - g[0]), g[1] + w * (0.3 - g[1]), g[2] + w * (0.9 - g[2])); }
    const w = (u - 0.7) / 0.3;
    return c.setRGB(0.55 + 0.4 * w, 0.3 - 0.2 * w, 0.9 - 0.3 * w);
  }

  const F = D.frames.count;
  const n = D.contacts.names.length;
  const viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
  viewer.set_property(["Background"], "top_color", D.colors.background_top);
  viewer.set_property(["Background"], "bottom_color", D.colors.background_bottom);
  viewer.set_property(["Axes"], "visible", false);

  // -- robot ----------------------------------------------------------------------------------------
  const robot = new THREE.Group();
  const linkGroups = D.robot.links.map(() => {
    const g = new THREE.Group();
    g.matrixAutoUpdate = false;
    robot.add(g);
    return g;
  });
  const meshMaterials = [];
  D.robot.meshes.forEach((m) => {
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute("position", new THREE.BufferAttribute(f32(m.vertices), 3));
    geometry.setIndex(new THREE.BufferAttribute(u32(m.faces), 1));
    geometry.computeVertexNormals();
    const material = new THREE.MeshPhongMaterial({ color: new THREE.Color().fromArray(D.colors.robot),
      flatShading: true, shininess: 20 });
    linkGroups[m.link].add(new THREE.Mesh(geometry, material));
    meshMaterials.push({ material: material, joint: m.joint });
  });
  viewer.scene_tree.find(["gfo", "robot"]).set_object(robot);
  const placements = D.robot.placements ? f32(D.robot.placements) : null;  // (F, L, 12)
  const torqueUse = D.robot.torque_use ? f32(D.robot.torque_use) : null;  // (F, N), NaN: no limit
  const N = D.robot.torque_joints;

  // -- object ---------------------------------------------------------------------------------------
  const object = new THREE.Group();
  object.add(new THREE.AxesHelper(D.sizes.axes));
  if (D.object.shape) {
    const s = D.object.shape;
    let geometry = null;
    if (s.type === "cylinder") {
      geometry = new THREE.CylinderGeometry(s.radius, s.radius, s.length, 40, 1, false);
      geometry.rotateX(Math.PI / 2);  // three's cylinders are along y; the object's along z
    } else if (s.type === "sphere") {
      geometry = new THREE.SphereGeometry(s.radius, 32, 16);
    } else if (s.type === "box") {
      geometry = new THREE.BoxGeometry(s.size[0], s.size[1], s.size[2]);
    } else if (s.type === "capsule") {
      // a lathe of its profile (three's CapsuleGeometry is newer than meshcat's three.js): two quarter
      // circles joined by the straight side, turned about y
      const profile = [];
      for (let i = 0; i <= 8; i++) {
        const a = -Math.PI / 2 + (i / 8) * (Math.PI / 2);
        profile.push(new THREE.Vector2(s.radius * Math.cos(a), -s.length / 2 + s.radius * Math.sin(a)));
      }
      for (let i = 0; i <= 8; i++) {
        const a = (i / 8) * (Math.PI / 2);
        profile.push(new THREE.Vector2(s.radius * Math.cos(a), s.length / 2 + s.radius * Math.sin(a)));
      }
      geometry = new THREE.LatheGeometry(profile, 32);
      geometry.rotateX(Math.PI / 2);  // three's lathes are about y; the object's capsule along z
    } else if (s.type === "mesh" && s.vertices) {
      geometry = new THREE.BufferGeometry();
      geometry.setAttribute("position", new THREE.Float32BufferAttribute(s.vertices, 3));
      geometry.setIndex(s.faces);
      geometry.computeVertexNormals();
    }
    if (geometry) {
      const mat = new THREE.MeshPhongMaterial({ color: new THREE.Color().fromArray(D.colors.object),
        transparent: true, opacity: 0.2, depthWrite: false, side: THREE.DoubleSide });
      const body = new THREE.Mesh(geometry, mat);
      body.renderOrder = 1;
      object.add(body);
      object.add(new THREE.LineSegments(new THREE.EdgesGeometry(geometry, 30),
        new THREE.LineBasicMaterial({ color: new THREE.Color().fromArray(D.colors.object).multiplyScalar(0.6) })));
    }
  }
  viewer.scene_tree.find(["gfo", "object"]).set_object(object);
  const objPos = f32(D.object.position), objRot = f32(D.object.rotation);

  // -- contacts: points, friction cones (apex at the point, opening along the inward normal) and forces --
  const Y = new THREE.Vector3(0, 1, 0);
  const points = new THREE.Group(), cones = new THREE.Group(), forces = new THREE.Group();
  const coneGroups = [], pointMeshes = [], arrows = [];
  // sizes per contact (its hand's scale: gfocli/view/sizes.py)
  const S = D.sizes, heads = [];
  for (let i = 0; i < n; i++) {
    const h = S.cone_height[i], ra = S.arrow_radius[i], hl = S.arrow_head[i];
    heads.push(hl);
    const p = new THREE.Mesh(new THREE.SphereGeometry(S.point[i], 16, 8),
      new THREE.MeshPhongMaterial({ color: new THREE.Color().fromArray(D.colors.point) }));
    points.add(p);
    pointMeshes.push(p);
    // the exact circular cone ||c_t|| <= mu c_z (for SFC its force part: c_t = 0), height h, radius mu h
    const g = new THREE.Group();
    const r = D.contacts.mu[i] * h;
    const coneGeom = new THREE.ConeGeometry(r, h, 48, 1, true);
    coneGeom.rotateX(Math.PI);
    coneGeom.translate(0, h / 2, 0);
    const coneMesh = new THREE.Mesh(coneGeom, new THREE.MeshPhongMaterial({ color: new THREE.Color().fromArray(D.colors.cone),
      transparent: true, opacity: 0.5, depthWrite: false, side: THREE.DoubleSide }));
    coneMesh.renderOrder = 2;  // after the translucent object, so that a cone inside it keeps its colour
    g.add(coneMesh);
    const ring = [];
    for (let a = 0; a <= 64; a++) ring.push(new THREE.Vector3(r * Math.cos(a * Math.PI / 32), h, r * Math.sin(a * Math.PI / 32)));
    const edge = new THREE.BufferGeometry().setFromPoints(ring.concat([new THREE.Vector3(0, 0, 0), new THREE.Vector3(r, h, 0),
      new THREE.Vector3(0, 0, 0), new THREE.Vector3(-r, h, 0)]));
    g.add(new THREE.Line(edge, new THREE.LineBasicMaterial({ color: new THREE.Color().fromArray(D.colors.cone_edge) })));
    cones.add(g);
    coneGroups.push(g);
    // arrow along +y: shaft from 0, head at the end
    const a = new THREE.Group();
    const material = new THREE.MeshPhongMaterial({ color: 0x33aa33, shininess: 40 });
    const shaftGeom = new THREE.CylinderGeometry(ra, ra, 1, 12);
    shaftGeom.translate(0, 0.5, 0);
    const headGeom = new THREE.ConeGeometry(2.4 * ra, hl, 16);
    headGeom.translate(0, hl / 2, 0);
    const shaft = new THREE.Mesh(shaftGeom, material), head = new THREE.Mesh(headGeom, material);
    a.add(shaft);
    a.add(head);
    forces.add(a);
    arrows.push({ group: a, shaft: shaft, head: head, material: material });
  }
  viewer.scene_tree.find(["gfo", "contact points"]).set_object(points);
  viewer.scene_tree.find(["gfo", "friction cones"]).set_object(cones);
  viewer.scene_tree.find(["gfo", "forces"]).set_object(forces);
  const cPos = f32(D.contacts.position), cNormal = f32(D.contacts.normal);
  const cForce = D.contacts.force ? f32(D.contacts.force) : null;
  const cUse = D.contacts.friction_use ? f32(D.contacts.friction_use) : null;

  // -- camera: world z up (meshcat's camera lives in a y-up frame: (x, y, z) -> (x, z, -y)) ---------
  // D.camera frames the whole robot and the object, D.camera_grasp the contacts (gfocli/view/sizes.py)
  const cam = viewer.camera;
  function setCamera(c) {
    const cp = c.position, ct = c.target;
    cam.fov = c.fov;
    cam.updateProjectionMatrix();
    cam.position.set(cp[0], cp[2], -cp[1]);
    viewer.controls.target.set(ct[0], ct[2], -ct[1]);
    viewer.controls.update();
    viewer.set_dirty();
  }
  setCamera(D.camera);
  const cameraButton = document.getElementById("gfo-camera");
  let onGrasp = false;
  function toggleCamera() {
    onGrasp = !onGrasp;
    setCamera(onGrasp ? D.camera_grasp : D.camera);
    cameraButton.textContent = onGrasp ? "robot" : "grasp";
  }
  cameraButton.addEventListener("click", toggleCamera);

  // -- one frame ------------------------------------------------------------------------------------
  const m4 = new THREE.Matrix4(), q = new THREE.Quaternion(), v = new THREE.Vector3(), color = new THREE.Color();
  const pane = document.getElementById("meshcat-pane");
  let current = 0;
  function setFrame(k) {
    k = Math.max(0, Math.min(F - 1, k | 0));
    current = k;
    if (placements) {
      const L = linkGroups.length;
      for (let l = 0; l < L; l++) {
        const o = (k * L + l) * 12, P = placements;
        linkGroups[l].matrix.set(P[o], P[o + 1], P[o + 2], P[o + 9], P[o + 3], P[o + 4], P[o + 5], P[o + 10],
          P[o + 6], P[o + 7], P[o + 8], P[o + 11], 0, 0, 0, 1);
        linkGroups[l].matrixWorldNeedsUpdate = true;
      }
    }
    meshMaterials.forEach((mm) => {
      const u = torqueUse && mm.joint >= 0 ? torqueUse[k * N + mm.joint] : NaN;
      torqueColor(u, mm.material.color);
    });
    const R = objRot, o9 = k * 9;
    m4.set(R[o9], R[o9 + 1], R[o9 + 2], objPos[k * 3], R[o9 + 3], R[o9 + 4], R[o9 + 5], objPos[k * 3 + 1],
      R[o9 + 6], R[o9 + 7], R[o9 + 8], objPos[k * 3 + 2], 0, 0, 0, 1);
    object.matrixAutoUpdate = false;
    object.matrix.copy(m4);
    object.matrixWorldNeedsUpdate = true;
    const infeasible = D.frames.status[k] === "infeasible";
    for (let i = 0; i < n; i++) {
      const o = (k * n + i) * 3;
      const p = new THREE.Vector3(cPos[o], cPos[o + 1], cPos[o + 2]);
      pointMeshes[i].position.copy(p);
      coneGroups[i].position.copy(p);
      coneGroups[i].quaternion.setFromUnitVectors(Y, v.set(cNormal[o], cNormal[o + 1], cNormal[o + 2]).normalize());
      const a = arrows[i];
      const fx = cForce ? cForce[o] : NaN, fy = cForce ? cForce[o + 1] : NaN, fz = cForce ? cForce[o + 2] : NaN;
      const norm = Math.sqrt(fx * fx + fy * fy + fz * fz);
      if (!(norm > 0)) { a.group.visible = false; continue; }
      a.group.visible = true;
      const len = norm * S.force_scale[i], hl = heads[i];
      a.group.position.copy(p);
      a.group.quaternion.setFromUnitVectors(Y, v.set(fx / norm, fy / norm, fz / norm));
      const head = Math.min(hl, 0.5 * len);
      a.head.scale.set(head / hl, head / hl, head / hl);
      a.head.position.y = len - head;
      a.shaft.scale.y = Math.max(len - head, 1e-6);
      useColor(cUse ? cUse[k * n + i] : NaN, a.material.color);
    }
    pane.style.outline = infeasible ? "6px solid #d62728" : "none";
    pane.style.outlineOffset = "-6px";
    slider.value = k;
    const t = D.frames.time[k];
    label.textContent = `t = ${t.toFixed(3)} s   step ${D.frames.step[k]} (${k + 1}/${F})   ${D.frames.status[k]}`;
    label.style.color = D.frames.status[k] === "optimal" || D.frames.status[k] === "not solved" ? "#222" :
      (infeasible ? "#d62728" : "#c76b00");
    viewer.set_dirty();
  }

  // -- controls -------------------------------------------------------------------------------------
  const slider = document.getElementById("gfo-slider");
  const label = document.getElementById("gfo-label");
  const button = document.getElementById("gfo-play");
  slider.max = F - 1;
  slider.addEventListener("input", () => { stop(); setFrame(parseInt(slider.value, 10)); });
  let playing = false, t0 = 0, k0 = 0;
  function tick(now) {
    if (!playing) return;
    const speed = parseFloat(document.getElementById("gfo-speed").value);
    const tWanted = D.frames.time[k0] + (now - t0) / 1000 * speed;
    let k = current;
    while (k < F - 1 && D.frames.time[k + 1] <= tWanted) k++;
    if (k !== current) setFrame(k);
    if (k >= F - 1) { stop(); return; }
    requestAnimationFrame(tick);
  }
  function play() {
    if (current >= F - 1) setFrame(0);
    playing = true; button.textContent = "pause"; t0 = performance.now(); k0 = current;
    requestAnimationFrame(tick);
  }
  function stop() { playing = false; button.textContent = "play"; }
  button.addEventListener("click", () => (playing ? stop() : play()));
  document.addEventListener("keydown", (e) => {
    if (e.key === " ") { e.preventDefault(); playing ? stop() : play(); }
    if (e.key === "ArrowRight") { stop(); setFrame(current + 1); }
    if (e.key === "ArrowLeft") { stop(); setFrame(current - 1); }
    if (e.key === "g") toggleCamera();
  });
  if (F < 2) { button.disabled = true; slider.disabled = true; }

  // status strip: one column per frame (green optimal, orange not converged, red infeasible)
  const strip = document.getElementById("gfo-strip");
  const sctx = strip.getContext("2d");
  strip.width = Math.max(F, 1);
  for (let k = 0; k < F; k++) {
    const s = D.frames.status[k];
    sctx.fillStyle = s === "optimal" ? "#4caf50" : s === "infeasible" ? "#d62728" : s === "not solved" ? "#999" : "#ff9800";
    sctx.fillRect(k, 0, 1, strip.height);
  }

  const start = /frame=(\d+)/.exec(window.location.hash);
  setFrame(start ? parseInt(start[1], 10) : 0);
  if (/camera=grasp/.test(window.location.hash)) toggleCamera();
  window.gfoView = { setFrame: setFrame, frames: F, viewer: viewer, toggleCamera: toggleCamera };
})();
