// The replay player of a glance report: the map is drawn once by glance; each
// frame the lights, the field of view, the attended cells, the other road
// users (cars, pedestrians) and the agent are drawn here from the frame data. The current step is kept in the body's
// data-replay-step (for tests); `#play` in the address starts playback.
(function () {
  "use strict";
  const data = document.getElementById("replay-data");
  if (!data) {
    return;
  }
  const R = JSON.parse(data.textContent);
  const canvas = document.getElementById("replay-canvas");
  const ctx = canvas.getContext("2d");
  const $ = (id) => document.getElementById(id);
  const play = $("replay-play");
  const slider = $("replay-slider");
  const speed = $("replay-speed");
  const counter = $("replay-step");
  const caption = $("replay-caption");
  const load = (src) =>
    new Promise((resolve, reject) => {
      const img = new Image();
      img.onload = () => resolve(img);
      img.onerror = () => reject(new Error("a replay image does not load"));
      img.src = src;
    });
  let base = null;
  let lights = [];
  let t = 0;
  let timer = null;
  let shown = 0;

  function rect(x0, y0, x1, y1, colour, alpha, width) {
    ctx.globalAlpha = alpha;
    ctx.fillStyle = colour;
    ctx.fillRect(x0, y0, x1 - x0, y1 - y0);
    ctx.globalAlpha = 1;
    ctx.strokeStyle = colour;
    ctx.lineWidth = width;
    ctx.strokeRect(x0 + width / 2, y0 + width / 2, x1 - x0 - width, y1 - y0 - width);
  }

  function agent(x, y, fx, fy) {
    // An arrow-head along the heading: tip ahead, base behind (as glance draws it).
    const c = R.tile / 2;
    const reach = Math.floor((R.tile * 2) / 5);
    const half = reach * 0.8;
    const cx = x + c, cy = y + c;
    const rx = -fy, ry = fx;
    ctx.beginPath();
    ctx.moveTo(cx + fx * reach, cy + fy * reach);
    ctx.lineTo(cx - fx * reach + rx * half, cy - fy * reach + ry * half);
    ctx.lineTo(cx - fx * reach - rx * half, cy - fy * reach - ry * half);
    ctx.closePath();
    ctx.fillStyle = R.colours.agent;
    ctx.fill();
    ctx.lineWidth = 1.5;
    ctx.strokeStyle = R.colours.outline;
    ctx.stroke();
  }

  function car(x, y, fx, fy) {
    // A smaller arrow-head along the car's heading, shifted to its lane (the right of the middle).
    const c = R.tile / 2;
    const reach = Math.floor((R.tile * 3) / 10);
    const half = reach * 0.8;
    const rx = -fy, ry = fx;
    const shift = Math.floor(R.tile / 6);
    const cx = x + c + rx * shift, cy = y + c + ry * shift;
    ctx.beginPath();
    ctx.moveTo(cx + fx * reach, cy + fy * reach);
    ctx.lineTo(cx - fx * reach + rx * half, cy - fy * reach + ry * half);
    ctx.lineTo(cx - fx * reach - rx * half, cy - fy * reach - ry * half);
    ctx.closePath();
    ctx.fillStyle = R.colours.car;
    ctx.fill();
    ctx.lineWidth = 1;
    ctx.strokeStyle = R.colours.outline;
    ctx.stroke();
  }

  function pedestrian(x, y) {
    const a = Math.floor((R.tile * 3) / 8), b = Math.floor((R.tile * 5) / 8);
    ctx.fillStyle = R.colours.outline;
    ctx.fillRect(x + a - 1, y + a - 1, b - a + 2, b - a + 2);
    ctx.fillStyle = R.colours.pedestrian;
    ctx.fillRect(x + a, y + a, b - a, b - a);
  }

  function draw(k) {
    t = Math.max(0, Math.min(R.steps, k));
    const f = R.frames[t];
    if (base) {
      ctx.drawImage(base, 0, 0);
      lights.forEach((l, i) => ctx.drawImage(f.lights[i] ? l.green : l.red, l.x, l.y));
      const [x0, y0, x1, y1] = f.fov;
      rect(x0, y0, x1, y1, R.colours.fov, 0.12, 2);
      (f.att || []).forEach((a) =>
        rect(a[0] - 1, a[1] - 1, a[0] + R.tile + 1, a[1] + R.tile + 1, R.colours.attend, 0.3, 3));
      (f.cars || []).forEach((c) => car(c[0], c[1], c[2], c[3]));
      (f.pedestrians || []).forEach((p) => pedestrian(p[0], p[1]));
      agent(f.agent[0], f.agent[1], f.agent[2], f.agent[3]);
    }
    counter.textContent = String(t);
    slider.value = String(t);
    caption.textContent = f.caption;
    caption.classList.toggle("red", f.red || f.collision === true);
    shown += 1;
    document.body.dataset.replayStep = String(t);
    document.body.dataset.replayDrawn = String(shown);
  }

  function stop() {
    if (timer !== null) {
      clearInterval(timer);
      timer = null;
    }
    play.textContent = "▶ play";
    document.body.dataset.replayPlaying = "0";
  }

  function start() {
    stop();
    if (t >= R.steps) {
      draw(0);
    }
    timer = setInterval(() => {
      if (t >= R.steps) {
        stop();
      } else {
        draw(t + 1);
      }
    }, 1000 / Number(speed.value));
    play.textContent = "❚❚ pause";
    document.body.dataset.replayPlaying = "1";
  }

  play.addEventListener("click", () => (timer === null ? start() : stop()));
  $("replay-prev").addEventListener("click", () => { stop(); draw(t - 1); });
  $("replay-next").addEventListener("click", () => { stop(); draw(t + 1); });
  $("replay-first").addEventListener("click", () => { stop(); draw(0); });
  $("replay-last").addEventListener("click", () => { stop(); draw(R.steps); });
  slider.addEventListener("input", () => { stop(); draw(Number(slider.value)); });
  speed.addEventListener("change", () => { if (timer !== null) { start(); } });
  document.addEventListener("keydown", (e) => {
    if (e.target && ["INPUT", "SELECT", "TEXTAREA"].includes(e.target.tagName)) {
      return;
    }
    const keys = { " ": () => (timer === null ? start() : stop()), ArrowLeft: () => { stop(); draw(t - 1); },
      ArrowRight: () => { stop(); draw(t + 1); }, Home: () => { stop(); draw(0); }, End: () => { stop(); draw(R.steps); } };
    if (keys[e.key]) {
      e.preventDefault();
      keys[e.key]();
    }
  });

  // A small map is shown larger (its pixels kept sharp), a large one fits the page.
  canvas.style.width = Math.max(R.width, Math.min(720, R.width * 2)) + "px";
  draw(0);
  Promise.all([load(R.base), ...R.lights.map((l) => Promise.all([load(l[2]), load(l[3])]))])
    .then(([b, ...ls]) => {
      base = b;
      lights = ls.map(([red, green], i) => ({ x: R.lights[i][0], y: R.lights[i][1], red, green }));
      draw(t);
      document.body.dataset.replayReady = "1";
      if (/(^|[#&?])play\b/.test(location.hash + location.search)) {
        start();
      }
    })
    .catch((e) => console.error(String(e)));
})();
