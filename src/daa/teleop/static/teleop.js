// daa teleop page: shows the head camera, sends the operator's input and gaze.
// Standard web APIs only (WebSocket, Canvas, createImageBitmap, Gamepad API).
// Protocol: see daa/teleop/server.py. window.daaStats keeps the latencies the page
// measured (daa bench teleop reads them).
"use strict";

const token = new URLSearchParams(location.search).get("token") || "";
const canvas = document.getElementById("screen");
const ctx = canvas.getContext("2d");
const $ = (id) => document.getElementById(id);
const SCALE = 2;  // canvas pixels per image pixel

const stats = window.daaStats = { frames: [], frameToScreen: [], keyToMotion: [], stepMs: [], errors: [] };
let ws = null;
let status = null;        // the last frame's header
let bitmap = null;        // the last frame's image
let pointer = null;       // [x, y] normalised on the left image, or null
let pointerSent = undefined;
let selected = ["left"];  // arms the keyboard drives
let seq = 0;
let lastInput = "";
const held = new Set();
const pendingKeys = [];   // {seq, t}: motion keys waiting for their first frame
let pad = { axes: "", buttons: [] };

const wallNow = () => performance.timeOrigin + performance.now();

function connect() {
  ws = new WebSocket(`ws://${location.host}/ws?token=${encodeURIComponent(token)}`);
  ws.binaryType = "arraybuffer";
  ws.onopen = () => { $("connection").textContent = "connected"; $("connection").className = "good"; };
  ws.onclose = () => {
    $("connection").textContent = "disconnected: reconnecting…"; $("connection").className = "bad";
    setTimeout(connect, 1000);
  };
  ws.onmessage = (event) => {
    if (typeof event.data === "string") {
      const msg = JSON.parse(event.data);
      if (msg.type === "error") { stats.errors.push(msg.message); $("message").textContent = msg.message; }
      return;
    }
    const view = new DataView(event.data);
    const n = view.getUint32(0);
    const header = JSON.parse(new TextDecoder().decode(new Uint8Array(event.data, 4, n)));
    const jpeg = new Blob([new Uint8Array(event.data, 4 + n)], { type: "image/jpeg" });
    createImageBitmap(jpeg).then((bmp) => requestAnimationFrame(() => show(header, bmp)));
  };
}

function send(msg) {
  if (ws && ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify(msg));
}

// --- drawing -------------------------------------------------------------------------------

function show(header, bmp) {
  status = header;
  if (bitmap) bitmap.close();
  bitmap = bmp;
  draw();
  const now = wallNow();
  if (header.phase === "recording" || header.step > 0) {
    stats.frames.push(now);
    stats.frameToScreen.push(now - header.t * 1000);
    stats.stepMs.push(header.step_ms);
  }
  while (pendingKeys.length && header.input_seq >= pendingKeys[0].seq && header.step > 0) {
    stats.keyToMotion.push(performance.now() - pendingKeys.shift().t);
  }
  showStatus(header);
}

function draw() {
  if (!bitmap || !status) return;
  const w = bitmap.width * SCALE, h = bitmap.height * SCALE;
  if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
  ctx.drawImage(bitmap, 0, 0, w, h);
  const [imgW, imgH] = status.size;
  const side = status.fovea * imgW * SCALE;  // the fovea square, in canvas pixels
  const leftW = imgW * SCALE, leftH = imgH * SCALE;
  const local = status.mode === "local";
  const g = status.gaze;
  // The fovea around the gaze being recorded: the pointer's (drawn where it is now), or
  // the assisting expert's (the last step's).
  const centre = status.gaze_source === "pointer" ? pointer : (g && g[0] !== null ? g : null);
  if (centre) {
    ctx.strokeStyle = local ? "#f0c674" : "#5fd7ff";
    ctx.lineWidth = 2;
    ctx.strokeRect(centre[0] * leftW - side / 2, centre[1] * leftH - side / 2, side, side);
  }
  if (g && g[0] !== null) {  // the gaze recorded with the last step
    ctx.fillStyle = "#ff5f5f";
    ctx.beginPath(); ctx.arc(g[0] * leftW, g[1] * leftH, 4, 0, 2 * Math.PI); ctx.fill();
    if (status.both && g[2] !== null) {
      ctx.beginPath(); ctx.arc(leftW + g[2] * leftW, g[3] * leftH, 4, 0, 2 * Math.PI); ctx.fill();
    }
  }
}

function showStatus(s) {
  $("instruction").textContent = s.instruction;
  $("task").textContent = `${s.task} (seed ${s.seed}; ${s.variation.lighting} light, ${s.variation.background} cloth)`;
  $("phase").textContent = s.phase; $("phase").className = s.phase;
  $("step").textContent = `${s.step} / ${s.max_steps} (${s.step_ms} ms a step)`;
  $("mode").textContent = s.mode; $("mode").className = s.mode;
  $("gaze").textContent = s.gaze[0] === null ? "—" : `${s.gaze[0].toFixed(3)}, ${s.gaze[1].toFixed(3)} (${s.gaze_source})`;
  $("episodes").textContent = `${s.episodes} in the dataset; this session ${s.kept} kept (${s.successes} successes), ${s.discarded} discarded`;
  $("assist").textContent = s.assist;
  if (s.assist === "expert") $("device").textContent = "scripted expert (you gaze)";
  if (s.message) $("message").textContent = s.message;
}

// --- input ---------------------------------------------------------------------------------

const MOVE = { w: [0, 1], s: [0, -1], a: [1, 1], d: [1, -1], r: [2, 1], f: [2, -1] };
const ROTATE = { z: [0, 1], x: [0, -1], c: [1, 1], v: [1, -1], q: [2, 1], e: [2, -1] };
const CONTROL_KEYS = { Enter: "start", p: "pause", Escape: "end", k: "keep", Backspace: "discard", Home: "reset" };

function keyboardArms() {
  const move = [0, 0, 0], rotate = [0, 0, 0];
  for (const key of held) {
    if (MOVE[key]) move[MOVE[key][0]] += MOVE[key][1];
    if (ROTATE[key]) rotate[ROTATE[key][0]] += ROTATE[key][1];
  }
  const arms = {};
  for (const arm of selected) arms[arm] = { move, rotate };
  return arms;
}

function padState() {
  const pads = navigator.getGamepads ? [...navigator.getGamepads()].filter(Boolean) : [];
  if (!pads.length) return null;
  const p = pads[0];
  const dz = (v) => (Math.abs(v) < 0.15 ? 0 : v);
  const ax = (i) => dz(p.axes[i] || 0);
  const b = (i) => (p.buttons[i] ? p.buttons[i].value : 0);
  const yaw = b(14) - b(15), pitch = b(12) - b(13);
  return {
    arms: {
      left: { move: [-ax(1), -ax(0), b(4) - b(6)], rotate: [0, pitch, yaw] },
      right: { move: [-ax(3), -ax(2), b(5) - b(7)], rotate: [0, pitch, yaw] },
    },
    pressed: p.buttons.map((x) => x.pressed),
  };
}

function sendInput(device, arms, toggle = []) {
  const msg = { type: "input", device, arms, toggle, fine: held.has("Shift") };
  const key = JSON.stringify([device, arms, msg.fine]);
  if (key === lastInput && !toggle.length) return false;
  lastInput = key;
  msg.seq = ++seq;
  send(msg);
  return true;
}

window.addEventListener("keydown", (e) => {
  if (e.target.tagName === "INPUT") return;
  const key = e.key.length === 1 ? e.key.toLowerCase() : e.key;
  if (CONTROL_KEYS[key]) { e.preventDefault(); if (!e.repeat) send({ type: "control", action: CONTROL_KEYS[key] }); return; }
  if (key === "1" || key === "2" || key === "3") {
    selected = { 1: ["left"], 2: ["right"], 3: ["left", "right"] }[key];
    $("arm").textContent = selected.join(" + ");
    return;
  }
  if (key === " ") { e.preventDefault(); if (!e.repeat) sendInput("keyboard", keyboardArms(), selected); return; }
  if (e.repeat) return;
  held.add(key);
  const moving = MOVE[key] || ROTATE[key] || key === "Shift";
  if (moving && sendInput("keyboard", keyboardArms()) && (MOVE[key] || ROTATE[key])) {
    pendingKeys.push({ seq, t: performance.now() });
  }
  if (!status || status.assist !== "expert") $("device").textContent = "keyboard";
});

window.addEventListener("keyup", (e) => {
  const key = e.key.length === 1 ? e.key.toLowerCase() : e.key;
  held.delete(key);
  sendInput("keyboard", keyboardArms());
});
window.addEventListener("blur", () => { held.clear(); sendInput("keyboard", keyboardArms()); });

canvas.addEventListener("pointermove", (e) => {
  if (!status) return;
  const rect = canvas.getBoundingClientRect();
  const leftW = rect.width / (status.both ? 2 : 1);
  const x = (e.clientX - rect.left) / leftW, y = (e.clientY - rect.top) / rect.height;
  pointer = x >= 0 && x <= 1 && y >= 0 && y <= 1 ? [x, y] : null;
});
canvas.addEventListener("pointerleave", () => { pointer = null; });

document.querySelectorAll("button[data-control]").forEach((b) =>
  b.addEventListener("click", () => { send({ type: "control", action: b.dataset.control }); canvas.focus(); }));
$("both").addEventListener("change", (e) => send({ type: "view", both: e.target.checked }));

// Each animation frame: send the pointer (the gaze) when it moved, poll the gamepad, redraw.
function tick() {
  const key = pointer ? pointer.map((v) => v.toFixed(4)).join() : null;
  if (key !== pointerSent) {
    send({ type: "gaze", x: pointer ? pointer[0] : null, y: pointer ? pointer[1] : null });
    pointerSent = key;
  }
  const p = padState();
  if (p) {
    const toggle = [];
    const edge = (i) => p.pressed[i] && !pad.buttons[i];
    if (edge(2)) toggle.push("left");
    if (edge(1)) toggle.push("right");
    if (edge(9)) send({ type: "control", action: status && status.phase === "ready" ? "start" : "pause" });
    if (edge(8)) send({ type: "control", action: "end" });
    if (edge(0)) send({ type: "control", action: "keep" });
    if (edge(3)) send({ type: "control", action: "discard" });
    const axes = JSON.stringify(p.arms);
    if (axes !== pad.axes || toggle.length) {
      sendInput("gamepad", p.arms, toggle);
      if (!status || status.assist !== "expert") $("device").textContent = "gamepad";
    }
    pad = { axes, buttons: p.pressed };
  }
  draw();
  requestAnimationFrame(tick);
}

connect();
canvas.focus();
requestAnimationFrame(tick);
