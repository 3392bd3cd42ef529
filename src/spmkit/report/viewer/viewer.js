// spmkit report viewer: the mechanism in WebGL (three.js, inlined as SPMKIT_THREE).
// Every vector comes from window.SPMKIT_DATA (exact kinematics, base frame, unit sphere).
(function () {
  "use strict";
  const T = window.SPMKIT_THREE;
  const D = window.SPMKIT_DATA;
  const n = D.time.length;
  // legs in colours no other item uses (path blue, keep-outs red / purple, vias green)
  const LEG = [0xff7f0e, 0x8c564b, 0x17becf];
  const R_PROX = 1.25, R_DIST = 1.05, R_PLAT = 0.85, R_MOTOR = 1.6, R_POINT = 1.9;
  const canvas = document.getElementById("spmkit-robot");
  const slider = document.getElementById("spmkit-slider");
  const button = document.getElementById("spmkit-play");
  const label = document.getElementById("spmkit-time");
  const state = { frame: 0, playing: false, webgl: false };
  // the links' spheres: the body's (scaled, one per link) or two drawing radii
  const BODY = D.body, JOINTS = D.joints;
  const RP = BODY ? BODY.proximal : [R_PROX, R_PROX, R_PROX];
  const RD = BODY ? BODY.distal : [R_DIST, R_DIST, R_DIST];
  const TUBE = BODY ? Math.max(BODY.tube, 0.004) : 0.032;
  const RPL = BODY ? Math.min(R_PLAT, 0.8 * Math.min(...RD)) : R_PLAT;
  const RTOP = Math.max(...RP);

  const vec = (a) => new T.Vector3(a[0], a[1], a[2]);
  // points of the great arc from unit a to unit b at radius r
  function arc(a, b, r, steps) {
    const pa = vec(a).normalize(), pb = vec(b).normalize();
    const ang = Math.acos(Math.max(-1, Math.min(1, pa.dot(pb))));
    const pts = [];
    for (let k = 0; k <= steps; k++) {
      const t = k / steps;
      let p;
      if (ang < 1e-9) p = pa.clone();
      else {
        const s = Math.sin(ang);
        p = pa.clone().multiplyScalar(Math.sin((1 - t) * ang) / s)
          .add(pb.clone().multiplyScalar(Math.sin(t * ang) / s));
      }
      pts.push(p.multiplyScalar(r));
    }
    return pts;
  }
  class Polyline extends T.Curve {
    constructor(points) { super(); this.points = points; }
    getPoint(t, target) {
      const out = target || new T.Vector3();
      const x = t * (this.points.length - 1), i = Math.min(Math.floor(x), this.points.length - 2);
      return out.copy(this.points[i]).lerp(this.points[i + 1], x - i);
    }
  }
  const tube = (points, radius) => new T.TubeGeometry(new Polyline(points), 32, radius, 8, false);
  // a cylinder of radius rad along the unit direction d, from radius r0 to r1
  function placeRod(mesh, d, r0, r1) {
    const dir = vec(d).normalize();
    mesh.position.copy(dir.clone().multiplyScalar(0.5 * (r0 + r1)));
    mesh.quaternion.setFromUnitVectors(new T.Vector3(0, 1, 0), dir);
    mesh.scale.set(1, r1 - r0, 1);
  }
  function circleOnSphere(dir, angle, r, steps) {
    const c = vec(dir).normalize();
    const helper = Math.abs(c.x) < 0.9 ? new T.Vector3(1, 0, 0) : new T.Vector3(0, 1, 0);
    const e1 = helper.clone().cross(c).normalize(), e2 = c.clone().cross(e1);
    const pts = [];
    for (let k = 0; k < steps; k++) {
      const t = 2 * Math.PI * k / steps;
      pts.push(c.clone().multiplyScalar(Math.cos(angle)).add(
        e1.clone().multiplyScalar(Math.sin(angle) * Math.cos(t))).add(
        e2.clone().multiplyScalar(Math.sin(angle) * Math.sin(t))).multiplyScalar(r));
    }
    return pts;
  }

  let renderer = null;
  try {
    renderer = new T.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
    state.webgl = !!renderer.getContext();
  } catch (err) {
    const p = document.createElement("p");
    p.textContent = "This browser has no WebGL: the 3D view is not available (" + err.message + ").";
    canvas.replaceWith(p);
  }
  const scene = new T.Scene();
  scene.background = new T.Color(0xffffff);
  const width = canvas.width, height = canvas.height;
  const camera = new T.PerspectiveCamera(38, width / height, 0.05, 50);
  const up = vec(D.pointer[0]).normalize();
  const side = new T.Vector3(1, 0, 0).cross(up).lengthSq() > 1e-6
    ? new T.Vector3(1, 0, 0).cross(up).normalize() : new T.Vector3(0, 1, 0);
  camera.up.copy(up);
  const target = up.clone().multiplyScalar(0.55);
  camera.position.copy(up.clone().multiplyScalar(4.6).add(side.clone().multiplyScalar(4.4))
    .add(up.clone().cross(side).multiplyScalar(2.6)));
  camera.lookAt(target);
  scene.add(new T.AmbientLight(0xffffff, 0.55));
  const sun = new T.DirectionalLight(0xffffff, 1.6);
  sun.position.copy(camera.position).add(up.clone().multiplyScalar(3));
  scene.add(sun);

  // the static parts: reference sphere, centre, actuators, paths, keep-out circles
  scene.add(new T.Mesh(new T.SphereGeometry(1, 32, 20),
    new T.MeshBasicMaterial({ color: 0x999999, wireframe: true, transparent: true, opacity: 0.10 })));
  scene.add(new T.Mesh(new T.SphereGeometry(0.045, 16, 12),
    new T.MeshStandardMaterial({ color: 0x222222 })));
  const grey = new T.MeshStandardMaterial({ color: 0x555555, metalness: 0.3, roughness: 0.5 });
  const rodGeom = new T.CylinderGeometry(1, 1, 1, 16);
  const motorRing = [];
  for (let i = 0; i < 3; i++) {
    const motor = new T.Mesh(new T.CylinderGeometry(0.075, 0.075, 1, 24), grey);
    placeRod(motor, D.u[i], RTOP + 0.03, R_MOTOR);
    scene.add(motor);
    const shaft = new T.Mesh(rodGeom, new T.MeshStandardMaterial({ color: LEG[i] }));
    shaft.scale.set(0.03, 1, 0.03);
    placeRod(shaft, D.u[i], 0.0, RP[i]);
    shaft.scale.x = shaft.scale.z = 0.022;
    scene.add(shaft);
    motorRing.push(vec(D.u[i]).multiplyScalar(R_MOTOR));
  }
  const baseGeom = new T.BufferGeometry().setFromPoints(motorRing);
  baseGeom.computeVertexNormals();
  scene.add(new T.Mesh(baseGeom, new T.MeshBasicMaterial({ color: 0x777777, side: T.DoubleSide,
    transparent: true, opacity: 0.18 })));
  const line = (pts, material) => new T.Line(new T.BufferGeometry().setFromPoints(pts), material);
  const ghost = line(D.base_pointer.map((p) => vec(p).multiplyScalar(R_POINT)),
    new T.LineDashedMaterial({ color: 0x888888, dashSize: 0.04, gapSize: 0.03 }));
  ghost.computeLineDistances();
  scene.add(ghost);
  scene.add(line(D.pointer.map((p) => vec(p).multiplyScalar(R_POINT)),
    new T.LineBasicMaterial({ color: 0x1f77b4 })));
  for (const b of D.balls) {
    const color = b.kind === "singular point" ? 0x9467bd : 0xd62728;
    const angle = Math.min(b.radius, Math.PI / 2);
    scene.add(new T.LineLoop(new T.BufferGeometry().setFromPoints(
      circleOnSphere(b.dir, angle, R_POINT, 48)), new T.LineBasicMaterial({ color })));
  }
  for (const p of D.via_pointer) {
    const m = new T.Mesh(new T.SphereGeometry(0.03, 12, 8), new T.MeshStandardMaterial({ color: 0x2ca02c }));
    m.position.copy(vec(p).multiplyScalar(R_POINT));
    scene.add(m);
  }

  // the moving parts, rebuilt or moved at each frame
  const legMat = (c) => new T.MeshStandardMaterial({ color: c, metalness: 0.2, roughness: 0.45 });
  const prox = [], dist = [], jw = [], jv = [];
  for (let i = 0; i < 3; i++) {
    prox.push(new T.Mesh(new T.BufferGeometry(), legMat(LEG[i])));
    dist.push(new T.Mesh(new T.BufferGeometry(), legMat(LEG[i])));
    jw.push(new T.Mesh(rodGeom, grey));
    jv.push(new T.Mesh(rodGeom, grey));
    scene.add(prox[i], dist[i], jw[i], jv[i]);
  }
  const platGeom = new T.BufferGeometry();
  platGeom.setAttribute("position", new T.Float32BufferAttribute(new Float32Array(9), 3));
  const platform = new T.Mesh(platGeom, new T.MeshStandardMaterial({
    color: 0xe0b000, side: T.DoubleSide, transparent: true, opacity: 0.85 }));
  scene.add(platform);
  const pointerRod = new T.Mesh(rodGeom, new T.MeshStandardMaterial({ color: 0x333333 }));
  const pointerTip = new T.Mesh(new T.ConeGeometry(0.06, 0.16, 20), new T.MeshStandardMaterial({ color: 0x1f77b4 }));
  const tipDot = new T.Mesh(new T.SphereGeometry(0.035, 16, 12), new T.MeshBasicMaterial({ color: 0x1f77b4 }));
  scene.add(pointerRod, pointerTip, tipDot);
  // a moving target (spmkit track): a pink ring where the target points
  const TARGET = D.target_pointer || null;
  const targetMark = TARGET ? new T.Mesh(new T.TorusGeometry(0.06, 0.014, 8, 24),
    new T.MeshBasicMaterial({ color: 0xe377c2 })) : null;
  if (targetMark) scene.add(targetMark);

  let controls = null;
  if (renderer) {
    renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
    renderer.setSize(width, height, false);
    controls = new T.OrbitControls(camera, canvas);
    controls.enableDamping = false;
    controls.target.copy(target);
    controls.update();
    controls.minDistance = 2.2;
    controls.maxDistance = 12;
    controls.addEventListener("change", () => renderer.render(scene, camera));
  }

  function pose(k) {
    for (let i = 0; i < 3; i++) {
      prox[i].geometry.dispose();
      prox[i].geometry = tube(arc(D.u[i], D.w[k][i], RP[i], 24), TUBE);
      dist[i].geometry.dispose();
      dist[i].geometry = tube(arc(D.w[k][i], D.v[k][i], RD[i], 24), TUBE);
      placeRod(jw[i], D.w[k][i], Math.min(RP[i], RD[i]) - 0.02, Math.max(RP[i], RD[i]) + 0.02);
      jw[i].scale.x = jw[i].scale.z = 0.04;
      placeRod(jv[i], D.v[k][i], RPL, RD[i] + 0.02);
      jv[i].scale.x = jv[i].scale.z = 0.04;
      prox[i].material.emissive.setHex(0x000000);
      dist[i].material.emissive.setHex(0x000000);
      const p = vec(D.v[k][i]).multiplyScalar(RPL);
      platGeom.attributes.position.setXYZ(i, p.x, p.y, p.z);
    }
    if (BODY) {  // the closest pair of links: red where nearer than the clearance
      const hot = BODY.interference[k] < BODY.clearance ? 0xcc0000 : 0x3a3a00;
      for (const [leg, link] of BODY.pairs[BODY.pair[k]])
        (link === 0 ? prox : dist)[leg].material.emissive.setHex(hot);
    }
    platGeom.attributes.position.needsUpdate = true;
    platGeom.computeVertexNormals();
    platGeom.computeBoundingSphere();
    const d = vec(D.pointer[k]).normalize();
    placeRod(pointerRod, D.pointer[k], 0.0, R_POINT - 0.12);
    pointerRod.scale.x = pointerRod.scale.z = 0.018;
    pointerTip.position.copy(d.clone().multiplyScalar(R_POINT - 0.08));
    pointerTip.quaternion.setFromUnitVectors(new T.Vector3(0, 1, 0), d);
    tipDot.position.copy(d.clone().multiplyScalar(R_POINT));
    if (targetMark) {
      const g = vec(TARGET[k]).normalize();
      targetMark.position.copy(g.clone().multiplyScalar(R_POINT));
      targetMark.quaternion.setFromUnitVectors(new T.Vector3(0, 0, 1), g);
    }
  }

  // the KCI strip (2-D canvas): planned (blue), base path (grey), bound, detours, cursor
  const kc = document.getElementById("spmkit-kci");
  const kctx = kc.getContext("2d");
  function drawKci(k) {
    const W = kc.width, H = kc.height, L = 46, R = 10, TOP = 12, B = 24;
    kctx.clearRect(0, 0, W, H);
    const t0 = D.time[0], t1 = D.time[n - 1] || 1;
    const top = Math.max(0.05, ...D.kci, ...D.base_kci);
    const X = (t) => L + (W - L - R) * (t - t0) / ((t1 - t0) || 1);
    const Y = (v) => H - B - (H - B - TOP) * v / top;
    kctx.fillStyle = "rgba(214,39,40,0.08)";
    for (const [a, b] of D.detours) kctx.fillRect(X(a), TOP, X(b) - X(a), H - B - TOP);
    kctx.strokeStyle = "#bbb"; kctx.lineWidth = 1;
    kctx.strokeRect(L, TOP, W - L - R, H - B - TOP);
    const curve = (ys, color, dash) => {
      kctx.strokeStyle = color; kctx.setLineDash(dash); kctx.lineWidth = 1.5;
      kctx.beginPath();
      ys.forEach((v, j) => (j ? kctx.lineTo(X(D.time[j]), Y(v)) : kctx.moveTo(X(D.time[j]), Y(v))));
      kctx.stroke(); kctx.setLineDash([]);
    };
    curve(D.base_kci, "#999", [5, 4]);
    curve(D.kci, "#1f77b4", []);
    if (D.min_kci !== null) {
      kctx.strokeStyle = "#d62728"; kctx.beginPath();
      kctx.moveTo(L, Y(D.min_kci)); kctx.lineTo(W - R, Y(D.min_kci)); kctx.stroke();
    }
    kctx.strokeStyle = "#000"; kctx.beginPath();
    kctx.moveTo(X(D.time[k]), TOP); kctx.lineTo(X(D.time[k]), H - B); kctx.stroke();
    kctx.fillStyle = "#333"; kctx.font = "12px system-ui, sans-serif";
    kctx.fillText("KCI " + D.kci_definition, L + 6, TOP + 14);
    kctx.fillText(top.toFixed(2), 4, TOP + 8);
    kctx.fillText("0", 30, H - B);
    kctx.fillText(t0.toFixed(1) + " s", L, H - 6);
    kctx.fillText(t1.toFixed(1) + " s", W - R - 40, H - 6);
  }

  function setFrame(k) {
    k = Math.max(0, Math.min(n - 1, Math.floor(Number(k)) || 0));
    state.frame = k;
    slider.value = String(k);
    let text = "t = " + D.time[k].toFixed(3) + " s, KCI " + D.kci[k].toFixed(3);
    if (BODY) text += ", interference " + BODY.interference[k].toPrecision(3) + " " + BODY.unit
      + " (" + BODY.labels[BODY.pair[k]] + ")";
    if (JOINTS) text += ", joint margin " + JOINTS.margin[k].toFixed(3) + " rad (joint "
      + JOINTS.joint[k] + ")";
    label.textContent = text;
    pose(k);
    drawKci(k);
    if (renderer) renderer.render(scene, camera);
  }
  let startWall = 0, startFrame = 0;
  function tick(now) {
    if (!state.playing) return;
    if (!startWall) startWall = now;
    const k = (startFrame + Math.floor((now - startWall) / 1000 * D.fps)) % n;
    if (k !== state.frame) setFrame(k);
    requestAnimationFrame(tick);
  }
  function play() {
    if (state.playing) return;
    state.playing = true; startWall = 0; startFrame = state.frame;
    button.textContent = "pause";
    requestAnimationFrame(tick);
  }
  function pause() {
    state.playing = false;
    button.textContent = "play";
  }
  button.addEventListener("click", () => (state.playing ? pause() : play()));
  slider.max = String(n - 1);
  slider.addEventListener("input", () => { pause(); setFrame(slider.value); });
  document.getElementById("spmkit-mode").textContent = "| " + D.robot_label + ", " + D.mode_text;
  const legend = document.getElementById("spmkit-legend");
  const items = [["#ff7f0e", "leg 1"], ["#8c564b", "leg 2"], ["#17becf", "leg 3"],
    ["#e0b000", "platform"], ["#1f77b4", "pointer path (planned)"], ["#888", "base path (dashed)"],
    ["#d62728", "obstacle keep-out"], ["#9467bd", "singular keep-out"]];
  if (D.via_pointer.length) items.push(["#2ca02c", "via poses (green)"]);
  if (TARGET) items.push(["#e377c2", "target (pink ring)"]);
  for (const [color, text] of items) {
    const row = document.createElement("div");
    const sw = document.createElement("span");
    sw.className = "spmkit-swatch"; sw.style.background = color;
    row.append(sw, document.createTextNode(" " + text));
    legend.append(row);
  }
  const note = document.createElement("div");
  note.className = "spmkit-note";
  note.textContent = "links: arcs of " + D.arcs_deg[0].toFixed(1) + " and " + D.arcs_deg[1].toFixed(1)
    + " deg" + (BODY ? ", each on its sphere with its tube radius (to scale; highlighted: the"
      + " closest pair, red when nearer than the clearance)" : "")
    + (JOINTS ? "; joint ranges [" + JOINTS.lower.map((x) => x.toFixed(2)).join(", ") + "] to ["
      + JOINTS.upper.map((x) => x.toFixed(2)).join(", ") + "] rad" : "") + "; circles: each ball's pointing-direction shadow (" + D.balls.length + " of "
    + D.balls_total + " balls, the closest); drag to orbit, wheel to zoom";
  legend.append(note);
  // the links drawn highlighted now, as [leg, link] (link 0 proximal, 1 distal)
  function highlighted() {
    const out = [];
    for (let i = 0; i < 3; i++) {
      if (prox[i].material.emissive.getHex()) out.push([i, 0]);
      if (dist[i].material.emissive.getHex()) out.push([i, 1]);
    }
    return out;
  }
  window.spmkitViewer = { state, setFrame, play, pause, highlighted, frames: n, renderer };
  setFrame(0);
})();
