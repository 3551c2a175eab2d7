// The teleoperation canvas, an anywidget module (also loaded by `ilcourse teleop`'s page, with a
// model that speaks HTTP). It draws the frame it is given and sends ONE step message per control
// step: {kind: "step", keys: [held keys], target: [x, y] | null}. With clock "key" each key press
// (or click) is one step; with clock "realtime" a timer sends a step at the env's rate while you
// drive (or, in HG-DAgger mode, all the time), never with a step still unanswered.
const DRIVING = ["ArrowUp", "ArrowDown", "ArrowLeft", "ArrowRight", "w", "a", "s", "d"];
const TAKEOVER = " ", STEP = "n", END = "Enter";
const norm = (k) => (k.length === 1 ? k.toLowerCase() : k);

function render({ model, el }) {
  const size = model.get("size") || 400;
  const root = document.createElement("div");
  root.className = "ilc-teleop";
  const canvas = document.createElement("canvas");
  canvas.width = canvas.height = size;
  canvas.tabIndex = 0;
  canvas.className = "ilc-teleop-canvas";
  canvas.setAttribute("data-lm-suppress-shortcuts", "true"); // JupyterLab: keys stay here
  const status = document.createElement("div");
  status.className = "ilc-teleop-status";
  root.append(canvas, status);
  el.appendChild(root);
  const ctx = canvas.getContext("2d");

  const held = new Set();
  let target = null, pending = null, sent = {}, latencies = [];
  canvas.latencies = latencies; // key press (or click) to drawn step, ms: read by the benchmark

  const toPx = (p, b) => [((p[0] - b[0]) / (b[1] - b[0])) * size, ((b[1] - p[1]) / (b[1] - b[0])) * size];
  const toArena = (ev, b) => {
    const r = canvas.getBoundingClientRect();
    const x = ((ev.clientX - r.left) / r.width) * (b[1] - b[0]) + b[0];
    const y = b[1] - ((ev.clientY - r.top) / r.height) * (b[1] - b[0]);
    return [x, y];
  };
  const disk = (p, radius, colour, b) => {
    const [x, y] = toPx(p, b);
    ctx.beginPath();
    ctx.arc(x, y, (radius / (b[1] - b[0])) * size, 0, 2 * Math.PI);
    ctx.fillStyle = colour;
    ctx.fill();
  };

  function draw() {
    const f = model.get("frame") || {};
    const s = f.scene;
    if (!s) return;
    const b = s.bounds;
    ctx.fillStyle = "#f4f4ef";
    ctx.fillRect(0, 0, size, size);
    disk(s.goal, s.goal_tolerance, "#3cb44b", b);
    if (s.obstacle) disk(s.obstacle, s.obstacle_radius, "#8c8c8c", b);
    if (s.wall) {
      ctx.beginPath();
      ctx.moveTo(...toPx(s.wall[0], b));
      ctx.lineTo(...toPx(s.wall[1], b));
      ctx.strokeStyle = "#8c8c8c";
      ctx.lineWidth = 4;
      ctx.stroke();
    }
    if (f.trail && f.trail.length > 1) {
      ctx.beginPath();
      ctx.moveTo(...toPx(f.trail[0], b));
      for (const p of f.trail.slice(1)) ctx.lineTo(...toPx(p, b));
      ctx.strokeStyle = "#d0a0a0";
      ctx.lineWidth = 2;
      ctx.stroke();
    }
    if (target) disk(target, 0.02, "#4363d8", b);
    disk(f.agent, s.agent_radius, f.human ? "#dc3c3c" : "#f58231", b);
    const who = f.mode === "hg" ? (f.human ? " | YOU drive" : " | learner drives (hold space to take over)") : "";
    const lat = latencies.length ? ` | round trip ${latencies[latencies.length - 1].toFixed(0)} ms` : "";
    status.textContent = `episode ${f.episode + 1}, step ${f.t}${who} | ${f.status || ""}` +
      ` | labels ${f.labels}${f.mode === "hg" ? `, steps watched ${f.watched}` : ""}${lat}`;
    if (sent[f.seq] !== undefined) {
      latencies.push(performance.now() - sent[f.seq]);
      delete sent[f.seq];
    }
    canvas.dataset.seq = String(f.seq); // the last step drawn
  }

  let seq = (model.get("frame") || {}).seq || 0;
  function step(extraKeys = []) {
    const keys = [...new Set([...held, ...extraKeys])];
    seq += 1;
    sent[seq] = performance.now();
    pending = seq;
    model.send({ kind: "step", keys, target });
  }

  model.on("change:frame", () => {
    const f = model.get("frame");
    if (f && f.seq >= pending) pending = null;
    draw();
  });

  canvas.addEventListener("keydown", (ev) => {
    const k = norm(ev.key);
    ev.preventDefault();
    ev.stopPropagation(); // not a notebook shortcut (arrows, a, d, s ...)
    if (ev.repeat) return;
    if (k === END) return step([END]);
    held.add(k);
    if (model.get("clock") === "key" && (DRIVING.includes(k) || k === STEP)) {
      step();
      if (k === STEP) held.delete(k);
    }
  });
  canvas.addEventListener("keyup", (ev) => {
    ev.preventDefault();
    ev.stopPropagation();
    held.delete(norm(ev.key));
  });
  canvas.addEventListener("blur", () => held.clear());
  canvas.addEventListener("mousedown", (ev) => {
    canvas.focus();
    target = toArena(ev, model.get("frame").scene.bounds);
    if (model.get("clock") === "key") step();
    draw();
  });
  canvas.addEventListener("mousemove", (ev) => {
    if (target !== null && ev.buttons) target = toArena(ev, model.get("frame").scene.bounds);
  });
  window.addEventListener("mouseup", () => { target = null; });

  const timer = setInterval(() => {
    if (model.get("clock") !== "realtime" || pending !== null || document.activeElement !== canvas) return;
    const f = model.get("frame") || {};
    const driving = target !== null || [...held].some((k) => DRIVING.includes(k));
    if (driving || f.mode === "hg") step();
  }, 1000 / (model.get("fps") || 10));
  draw();
  return () => clearInterval(timer);
}

export default { render };
