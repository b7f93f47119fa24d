// sparedof's player on top of meshcat's viewer: play/pause, a time slider, the
// current time, the run's events on the timeline (announced when reached), the
// cameras' image planes following the current time, toggles for the ghosts and the
// cameras. `viewer` is meshcat's Viewer; the run's data is in the JSON blocks.
(function () {
  "use strict";
  const info = JSON.parse(document.getElementById("sparedof-playback").textContent);
  const insetBlock = document.getElementById("sparedof-inset");
  const inset = insetBlock ? JSON.parse(insetBlock.textContent) : null;
  const animator = viewer.animator;
  const t0 = info.t[0];
  const duration = info.t[info.t.length - 1] - t0; // s of run time
  const $ = (id) => document.getElementById(id);
  const slider = $("sparedof-slider");
  const button = $("sparedof-play");
  const clock = $("sparedof-time");
  const banner = $("sparedof-banner");
  let now = 0; // s of run time since the start
  let playing = false;
  let wall = null;
  let bannerTimer = null;

  // meshcat's own animator stays paused: this player sets the time of its actions
  animator.play();
  animator.pause();
  // ... and its own controls for it (Open Controls, Animations) are hidden: one player
  for (const title of document.querySelectorAll(".dg li.title")) {
    const folder = title.closest("li.folder");
    if (title.textContent === "Animations" && folder) folder.style.display = "none";
  }
  slider.max = duration.toFixed(3);

  function describe(e) {
    const what = e.count === 1 ? "1 redundant direction" : e.count + " redundant directions";
    return e.kind === "detect"
      ? e.task + " found " + what + " at " + e.t.toFixed(2) + " s"
      : e.task + " released its redundancy at " + e.t.toFixed(2) + " s (" + what + " left)";
  }

  function announce(e) {
    banner.textContent = describe(e);
    banner.dataset.announced = (banner.dataset.announced ? banner.dataset.announced + "|" : "") +
      describe(e);
    banner.className = "sparedof-shown sparedof-" + e.kind;
    clearTimeout(bannerTimer);
    bannerTimer = setTimeout(() => { banner.className = ""; }, 4000);
  }

  function status(t) {
    // the redundancy held by each task at run time t
    const held = {};
    for (const e of info.events) if (e.t <= t) held[e.task] = e;
    const parts = Object.values(held).map((e) =>
      e.task + ": " + (e.kind === "detect" ? e.count : 0) + " redundant direction" +
      ((e.kind === "detect" ? e.count : 0) === 1 ? "" : "s") + " since " + e.t.toFixed(2) + " s");
    $("sparedof-status").textContent = parts.length ? parts.join("; ") : "no redundancy found yet";
  }

  function show(t, announceCrossed) {
    const before = now;
    now = Math.max(0, Math.min(duration, t));
    animator.seek(now / info.speed);
    slider.value = now.toFixed(3);
    clock.textContent = "t = " + (now + t0).toFixed(2) + " s / " + (duration + t0).toFixed(2) + " s";
    clock.dataset.t = (now + t0).toFixed(3);
    if (announceCrossed) {
      for (const e of info.events) {
        if (before < e.t - t0 && e.t - t0 <= now) announce(e);
      }
    }
    status(now + t0);
    drawInset(now + t0);
  }

  function setPlaying(on) {
    playing = on;
    wall = null;
    button.textContent = on ? "\u275a\u275a pause" : "\u25b6 play";
    button.setAttribute("aria-pressed", on ? "true" : "false");
  }

  function tick(ms) {
    if (playing) {
      if (wall !== null) show(now + ((ms - wall) / 1000) * info.speed, true);
      wall = ms;
      if (now >= duration) setPlaying(false);
    }
    requestAnimationFrame(tick);
  }

  button.addEventListener("click", () => {
    if (!playing && now >= duration) show(0, false);
    setPlaying(!playing);
  });
  slider.addEventListener("input", () => {
    const target = parseFloat(slider.value);
    show(target, target > now && target - now < 0.5);
  });
  document.addEventListener("keydown", (ev) => {
    if (ev.code === "Space" && ev.target === document.body) {
      ev.preventDefault();
      button.click();
    }
  });

  // the events on the timeline: a mark each, a click seeks there
  const marks = $("sparedof-marks");
  for (const e of info.events) {
    const m = document.createElement("button");
    m.className = "sparedof-mark sparedof-" + e.kind;
    m.style.left = (duration > 0 ? (100 * (e.t - t0)) / duration : 0) + "%";
    m.title = describe(e);
    m.setAttribute("aria-label", describe(e));
    m.addEventListener("click", () => { show(e.t - t0, false); announce(e); });
    marks.appendChild(m);
  }

  // toggles of scene groups (the ghosts, the cameras)
  for (const box of document.querySelectorAll("input[data-sparedof-group]")) {
    const apply = () => {
      const node = viewer.scene_tree.find(["meshcat", box.dataset.sparedofGroup]);
      node.object.visible = box.checked;
      viewer.set_dirty();
    };
    box.addEventListener("change", apply);
    apply();
  }

  // ------------------------------------------------------------ image planes
  const canvas = $("sparedof-planes-canvas");
  const frameOf = (t) => {
    if (!inset) return 0;
    let lo = 0, hi = inset.t.length - 1;
    while (lo < hi) {
      const mid = (lo + hi + 1) >> 1;
      if (inset.t[mid] <= t + 1e-9) lo = mid; else hi = mid - 1;
    }
    return lo;
  };

  function panelBox(c) {
    // the trails' extent (features and targets), padded, in px
    let u0 = Infinity, u1 = -Infinity, v0 = Infinity, v1 = -Infinity;
    for (const series of [inset.x, inset.xd]) {
      for (const row of series) {
        for (let p = 0; p < inset.points; p++) {
          const k = 2 * (c * inset.points + p);
          const u = row[k], v = row[k + 1];
          if (u === null || v === null) continue;
          u0 = Math.min(u0, u); u1 = Math.max(u1, u); v0 = Math.min(v0, v); v1 = Math.max(v1, v);
        }
      }
    }
    const pad = 0.08 * Math.max(u1 - u0, v1 - v0, 20);
    return [u0 - pad, u1 + pad, v0 - pad, v1 + pad];
  }

  const boxes = inset ? inset.cameras.map((_, c) => panelBox(c)) : [];

  function trail(ctx, series, k, upto, map) {
    ctx.beginPath();
    let pen = false;
    for (let f = 0; f <= upto; f++) {
      const u = series[f][k], v = series[f][k + 1];
      if (u === null || v === null) { pen = false; continue; }
      const [X, Y] = map(u, v);
      if (pen) ctx.lineTo(X, Y); else ctx.moveTo(X, Y);
      pen = true;
    }
    ctx.stroke();
  }

  function drawPanel(ctx, c, x0, w, h, f) {
    const [u0, u1, v0, v1] = boxes[c];
    const top = 18, bottom = 16;
    const s = Math.min((w - 12) / (u1 - u0), (h - top - bottom) / (v1 - v0));
    const ox = x0 + (w - s * (u1 - u0)) / 2, oy = top + (h - top - bottom - s * (v1 - v0)) / 2;
    const map = (u, v) => [ox + s * (u - u0), oy + s * (v - v0)]; // v down, as in the image
    ctx.strokeStyle = "#bbb"; ctx.lineWidth = 1; ctx.setLineDash([]);
    ctx.strokeRect(ox, oy, s * (u1 - u0), s * (v1 - v0));
    ctx.fillStyle = "#222"; ctx.font = "12px sans-serif"; ctx.textAlign = "center";
    ctx.fillText(inset.cameras[c].name, x0 + w / 2, 13);
    ctx.font = "10px sans-serif"; ctx.fillStyle = "#555";
    ctx.fillText("u " + u0.toFixed(0) + "\u2013" + u1.toFixed(0) + " px, v " + v0.toFixed(0) +
      "\u2013" + v1.toFixed(0) + " px", x0 + w / 2, h - 4);
    const last = inset.t.length - 1;
    for (let p = 0; p < inset.points; p++) {
      const k = 2 * (c * inset.points + p);
      const fc = inset.feature_colors[p % inset.feature_colors.length];
      const tc = inset.target_colors[p % inset.target_colors.length];
      for (const [series, color, dash, width] of [[inset.x, fc, [], 1.6], [inset.xd, tc, [5, 4], 1.3]]) {
        ctx.strokeStyle = color; ctx.setLineDash(dash);
        ctx.globalAlpha = 0.25; ctx.lineWidth = width; trail(ctx, series, k, last, map);
        ctx.globalAlpha = 1.0; trail(ctx, series, k, f, map);
      }
      ctx.setLineDash([]);
      const [tu, tv] = [inset.xd[f][k], inset.xd[f][k + 1]];
      if (tu !== null && tv !== null) {
        const [X, Y] = map(tu, tv);
        ctx.strokeStyle = tc; ctx.lineWidth = 2; ctx.strokeRect(X - 5, Y - 5, 10, 10);
      }
      const [u, v] = [inset.x[f][k], inset.x[f][k + 1]];
      if (u !== null && v !== null) {
        const [X, Y] = map(u, v);
        ctx.fillStyle = fc; ctx.beginPath(); ctx.arc(X, Y, 4.5, 0, 2 * Math.PI); ctx.fill();
      }
      if (inset.detect_frame !== null && inset.detect_frame <= f) {
        const d = inset.detect_frame;
        const [du, dv] = [inset.x[d][k], inset.x[d][k + 1]];
        if (du !== null && dv !== null) {
          const [X, Y] = map(du, dv);
          ctx.strokeStyle = "#000"; ctx.lineWidth = 1.5; ctx.beginPath();
          ctx.moveTo(X - 5, Y - 5); ctx.lineTo(X + 5, Y + 5);
          ctx.moveTo(X + 5, Y - 5); ctx.lineTo(X - 5, Y + 5); ctx.stroke();
        }
      }
    }
  }

  function drawInset(t) {
    if (!inset || !canvas) return;
    const ratio = window.devicePixelRatio || 1;
    const W = canvas.clientWidth, H = canvas.clientHeight;
    if (canvas.width !== Math.round(W * ratio)) {
      canvas.width = Math.round(W * ratio); canvas.height = Math.round(H * ratio);
    }
    const ctx = canvas.getContext("2d");
    ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
    ctx.clearRect(0, 0, W, H);
    const f = frameOf(t);
    const n = inset.cameras.length;
    for (let c = 0; c < n; c++) drawPanel(ctx, c, (c * W) / n, W / n, H, f);
    canvas.dataset.t = inset.t[f].toFixed(3);
  }

  window.addEventListener("resize", () => drawInset(now + t0));

  // page.html#t=12.5 opens paused at 12.5 s of run time (a link to a moment): the
  // slider is moved there, as a user would; #t=12.5&play=1 plays on from there
  const m = /(?:^#|&)t=([0-9.]+)/.exec(window.location.hash);
  if (m) {
    slider.value = Math.max(0, parseFloat(m[1]) - t0).toFixed(3);
    slider.dispatchEvent(new Event("input"));
    setPlaying(/(?:^#|&)play=1/.test(window.location.hash));
  } else {
    show(0, false);
    setPlaying(Boolean(info.autoplay));
  }
  // page.html#ui=0: the 3-D view alone (for pictures of the scene); the h key toggles it
  const toggleUi = (on) => document.body.classList.toggle("sparedof-no-ui", !on);
  if (/(?:^#|&)ui=0/.test(window.location.hash)) toggleUi(false);
  document.addEventListener("keydown", (ev) => {
    if (ev.key === "h" && ev.target === document.body) {
      toggleUi(document.body.classList.contains("sparedof-no-ui"));
    }
  });
  requestAnimationFrame(tick);
  window.sparedofPlayer = { show: (t) => show(t - t0, false), play: setPlaying };
})();
