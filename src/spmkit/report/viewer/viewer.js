// spmkit viewer: the Agile Eye on its sphere, the Euler-space path, and the KCI along time.
// Self-contained (no libraries, no network). Data: window.SPMKIT_DATA (see viewer/__init__.py).
(function () {
  "use strict";
  const D = window.SPMKIT_DATA;
  const n = D.time.length;
  const legColors = ["#1f77b4", "#ff7f0e", "#2ca02c"];
  const state = { frame: 0, playing: false, yaw: 0.8, pitch: 0.5, timer: null };
  const $ = (id) => document.getElementById(id);
  const robotCanvas = $("spmkit-robot"), pathCanvas = $("spmkit-path"), kciCanvas = $("spmkit-kci");
  const slider = $("spmkit-slider"), button = $("spmkit-play"), label = $("spmkit-time");
  slider.max = String(n - 1);

  function rotate(p) { // camera: yaw about z, then pitch about x
    const cy = Math.cos(state.yaw), sy = Math.sin(state.yaw);
    const cp = Math.cos(state.pitch), sp = Math.sin(state.pitch);
    const x = cy * p[0] - sy * p[1], y = sy * p[0] + cy * p[1], z = p[2];
    return [x, cp * y - sp * z, sp * y + cp * z];
  }
  function project(canvas, p, scale, center) {
    const q = rotate([p[0] - center[0], p[1] - center[1], p[2] - center[2]]);
    return [canvas.width / 2 + scale * q[0], canvas.height / 2 - scale * q[2]];
  }
  function slerp(a, b, t) {
    const dot = Math.max(-1, Math.min(1, a[0] * b[0] + a[1] * b[1] + a[2] * b[2]));
    const om = Math.acos(dot);
    if (om < 1e-9) return a.slice();
    const s0 = Math.sin((1 - t) * om) / Math.sin(om), s1 = Math.sin(t * om) / Math.sin(om);
    return [s0 * a[0] + s1 * b[0], s0 * a[1] + s1 * b[1], s0 * a[2] + s1 * b[2]];
  }
  function arc(ctx, canvas, a, b, scale, width, color) {
    ctx.strokeStyle = color; ctx.lineWidth = width; ctx.beginPath();
    for (let k = 0; k <= 24; k++) {
      const p = project(canvas, slerp(a, b, k / 24), scale, [0, 0, 0]);
      if (k === 0) ctx.moveTo(p[0], p[1]); else ctx.lineTo(p[0], p[1]);
    }
    ctx.stroke();
  }
  function drawRobot() {
    const c = robotCanvas, ctx = c.getContext("2d"), s = 0.38 * Math.min(c.width, c.height);
    const f = state.frame, u = D.u, v = D.v[f], w = D.w[f];
    ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, c.width, c.height);
    ctx.strokeStyle = "#ddd"; ctx.lineWidth = 1; ctx.beginPath();
    ctx.arc(c.width / 2, c.height / 2, s, 0, 2 * Math.PI); ctx.stroke();
    const o = project(c, [0, 0, 0], s, [0, 0, 0]);
    for (let i = 0; i < 3; i++) {
      const pu = project(c, u[i], s, [0, 0, 0]);
      ctx.strokeStyle = "#999"; ctx.lineWidth = 1; ctx.beginPath();
      ctx.moveTo(o[0], o[1]); ctx.lineTo(pu[0], pu[1]); ctx.stroke();
      ctx.fillStyle = "#555"; ctx.fillRect(pu[0] - 4, pu[1] - 4, 8, 8);      // base joint
      arc(ctx, c, u[i], w[i], s, 4, legColors[i]);                          // proximal link
      arc(ctx, c, w[i], v[i], s, 2.5, legColors[i]);                        // distal link
      const pw = project(c, w[i], s, [0, 0, 0]);
      ctx.fillStyle = legColors[i]; ctx.beginPath(); ctx.arc(pw[0], pw[1], 4, 0, 7); ctx.fill();
    }
    for (let i = 0; i < 3; i++) arc(ctx, c, v[i], v[(i + 1) % 3], s, 2, "#d62728"); // platform
    ctx.fillStyle = "rgba(214,39,40,0.15)"; ctx.beginPath();
    for (let i = 0; i < 3; i++) { const p = project(c, v[i], s, [0, 0, 0]); i ? ctx.lineTo(p[0], p[1]) : ctx.moveTo(p[0], p[1]); }
    ctx.closePath(); ctx.fill();
    ctx.fillStyle = "#222"; ctx.font = "12px sans-serif";
    ctx.fillText((D.robot_label || "Agile Eye") + " (drag to rotate); base: grey, legs 1-3, platform: red", 8, 16);
  }
  function drawPath() {
    const c = pathCanvas, ctx = c.getContext("2d"), P = D.pose;
    const lo = [0, 1, 2].map((j) => Math.min(...P.map((p) => p[j])));
    const hi = [0, 1, 2].map((j) => Math.max(...P.map((p) => p[j])));
    const center = lo.map((x, j) => (x + hi[j]) / 2);
    const span = Math.max(...hi.map((x, j) => x - lo[j])) + 0.3, s = 0.8 * Math.min(c.width, c.height) / span;
    ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, c.width, c.height);
    for (const b of D.balls) {
      const p = project(c, b.center, s, center);
      ctx.strokeStyle = b.kind === "obstacle" ? "#d62728" : "#9467bd"; ctx.lineWidth = 1;
      ctx.beginPath(); ctx.arc(p[0], p[1], Math.max(1, s * b.radius), 0, 7); ctx.stroke();
    }
    for (const [key, color, width] of [["base_pose", "#aaa", 1], ["pose", "#1f77b4", 2]]) {
      ctx.strokeStyle = color; ctx.lineWidth = width; ctx.beginPath();
      D[key].forEach((q, k) => { const p = project(c, q, s, center); k ? ctx.lineTo(p[0], p[1]) : ctx.moveTo(p[0], p[1]); });
      ctx.stroke();
    }
    for (const q of D.via_pose || []) {  // via poses: green diamonds
      const p = project(c, q, s, center);
      ctx.fillStyle = "#2ca02c"; ctx.beginPath();
      ctx.moveTo(p[0], p[1] - 6); ctx.lineTo(p[0] + 6, p[1]); ctx.lineTo(p[0], p[1] + 6);
      ctx.lineTo(p[0] - 6, p[1]); ctx.closePath(); ctx.fill();
    }
    const cur = project(c, P[state.frame], s, center);
    ctx.fillStyle = "#000"; ctx.beginPath(); ctx.arc(cur[0], cur[1], 5, 0, 7); ctx.fill();
    ctx.fillStyle = "#222"; ctx.font = "12px sans-serif";
    ctx.fillText("Euler space (phi, theta, psi): planned (blue), straight (grey)" +
                 ((D.via_pose || []).length ? ", via poses (green)" : ""), 8, 16);
  }
  function drawKci() {
    const c = kciCanvas, ctx = c.getContext("2d"), K = D.kci, T = D.time;
    const kmax = Math.max(...K, ...D.base_kci) * 1.1, pad = 30;
    const x = (t) => pad + (c.width - 2 * pad) * (t - T[0]) / (T[n - 1] - T[0]);
    const y = (k) => c.height - pad - (c.height - 2 * pad) * k / kmax;
    ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, c.width, c.height);
    for (const [arr, color] of [[D.base_kci, "#aaa"], [K, "#1f77b4"]]) {
      ctx.strokeStyle = color; ctx.lineWidth = 1.5; ctx.beginPath();
      arr.forEach((k, i) => (i ? ctx.lineTo(x(T[i]), y(k)) : ctx.moveTo(x(T[i]), y(k))));
      ctx.stroke();
    }
    ctx.strokeStyle = "#2ca02c"; ctx.setLineDash([4, 4]);
    for (const tv of D.via_time || []) {
      ctx.beginPath(); ctx.moveTo(x(tv), pad); ctx.lineTo(x(tv), c.height - pad); ctx.stroke();
    }
    ctx.setLineDash([]);
    ctx.strokeStyle = "#d62728"; ctx.beginPath();
    ctx.moveTo(x(T[state.frame]), pad); ctx.lineTo(x(T[state.frame]), c.height - pad); ctx.stroke();
    ctx.fillStyle = "#222"; ctx.font = "12px sans-serif";
    ctx.fillText("KCI along the path (" + D.kci_definition + ")", 8, 16);
    ctx.fillText("KCI = " + K[state.frame].toFixed(4), x(T[state.frame]) + 4, pad + 12);
  }
  function draw() {
    drawRobot(); drawPath(); drawKci();
    slider.value = String(state.frame);
    label.textContent = "t = " + D.time[state.frame].toFixed(3) + " s";
  }
  function setFrame(f) { state.frame = Math.max(0, Math.min(n - 1, f | 0)); draw(); }
  function play() {
    if (state.playing) return;
    state.playing = true; button.textContent = "pause";
    state.timer = setInterval(() => { setFrame((state.frame + 1) % n); }, 1000 / D.fps);
  }
  function pause() { state.playing = false; button.textContent = "play"; clearInterval(state.timer); }
  button.addEventListener("click", () => (state.playing ? pause() : play()));
  slider.addEventListener("input", () => { pause(); setFrame(Number(slider.value)); });
  let drag = null;
  robotCanvas.addEventListener("mousedown", (e) => { drag = [e.clientX, e.clientY]; });
  window.addEventListener("mouseup", () => { drag = null; });
  window.addEventListener("mousemove", (e) => {
    if (!drag) return;
    state.yaw += 0.01 * (e.clientX - drag[0]); state.pitch += 0.01 * (e.clientY - drag[1]);
    drag = [e.clientX, e.clientY]; draw();
  });
  window.spmkitViewer = { state, setFrame, play, pause, frames: n };
  draw();
})();
