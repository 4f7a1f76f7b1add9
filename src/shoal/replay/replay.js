// shoal's replay of one run: the water, the plan and the school over time, with play, pause,
// speed and a time slider, fading trails, each follower's formation errors with a cursor,
// and a fish's gears and errors on hover. Everything it shows comes from the JSON block
// "shoal-data" that `shoal view` wrote into this file; it loads nothing from anywhere.
"use strict";

(function () {
  const data = JSON.parse(document.getElementById("shoal-data").textContent);
  const n = data.colours.length;
  const samples = data.times.length;
  const [xmin, ymin, xmax, ymax] = data.bounds;
  const unit = data.unit;
  const TRAIL_SECONDS = 20;
  const MIN_FISH_PIXELS = 14;
  const MARGIN = 14;

  const map = document.getElementById("map");
  const errors = document.getElementById("errors");
  const slider = document.getElementById("slider");
  const play = document.getElementById("play");
  const speed = document.getElementById("speed");
  const clock = document.getElementById("clock");
  const tooltip = document.getElementById("tooltip");

  let frame = 0;
  let playing = false;
  let last = null;
  let clockTime = 0; // the time being shown, between samples while playing
  let view = null; // {scale, ox, oy, width, height} of the map
  let errorBackground = null;

  document.getElementById("title").textContent = data.name;
  document.getElementById("summary").textContent =
    `${n} fish, ${data.shape} formation, ${data.controller} controller: ${data.status} in ` +
    `${data.mission_time.toFixed(1)} s, ${data.collisions} collisions` +
    (data.every > 1 ? ` (every ${data.every}th step shown)` : "");
  const legend = document.getElementById("legend");
  data.colours.forEach((colour, i) => {
    const item = document.createElement("span");
    item.style.setProperty("--colour", colour);
    item.textContent = i === 0 ? "leader" : `follower ${i}`;
    legend.appendChild(item);
  });
  slider.max = String(samples - 1);

  // ---- geometry -------------------------------------------------------------------------
  function layout() {
    const width = Math.max(320, document.getElementById("views").clientWidth - 2);
    const spanX = xmax - xmin;
    const spanY = ymax - ymin;
    const height = Math.min(
      Math.round((width - 2 * MARGIN) * (spanY / spanX) + 2 * MARGIN),
      Math.round(window.innerHeight * 0.7)
    );
    const scale = Math.min((width - 2 * MARGIN) / spanX, (height - 2 * MARGIN) / spanY);
    const ox = (width - scale * spanX) / 2;
    const oy = (height - scale * spanY) / 2;
    view = { scale, ox, oy, width, height };
    sizeCanvas(map, width, height);
    sizeCanvas(errors, width, 240);
    errorBackground = null;
  }

  function sizeCanvas(canvas, width, height) {
    const ratio = window.devicePixelRatio || 1;
    canvas.width = Math.round(width * ratio);
    canvas.height = Math.round(height * ratio);
    canvas.style.width = `${width}px`;
    canvas.style.height = `${height}px`;
    canvas.getContext("2d").setTransform(ratio, 0, 0, ratio, 0, 0);
  }

  function px(x, y) {
    return [view.ox + (x - xmin) * view.scale, view.height - (view.oy + (y - ymin) * view.scale)];
  }

  // ---- the map ----------------------------------------------------------------------------
  function drawStar(ctx, x, y, radius, fill) {
    ctx.beginPath();
    for (let k = 0; k < 10; k++) {
      const r = k % 2 === 0 ? radius : radius * 0.45;
      const a = -Math.PI / 2 + (k * Math.PI) / 5;
      ctx.lineTo(x + r * Math.cos(a), y + r * Math.sin(a));
    }
    ctx.closePath();
    ctx.fillStyle = fill;
    ctx.fill();
    ctx.strokeStyle = "#000";
    ctx.lineWidth = 0.7;
    ctx.stroke();
  }

  function drawWater(ctx, t) {
    ctx.clearRect(0, 0, view.width, view.height);
    const [x0, y0] = px(xmin, ymax);
    ctx.fillStyle = "#eef6fb";
    ctx.fillRect(x0, y0, (xmax - xmin) * view.scale, (ymax - ymin) * view.scale);
    ctx.strokeStyle = "#000";
    ctx.lineWidth = 2;
    ctx.strokeRect(x0, y0, (xmax - xmin) * view.scale, (ymax - ymin) * view.scale);
    ctx.fillStyle = "#8c8c8c";
    ctx.strokeStyle = "#4d4d4d";
    ctx.lineWidth = 1;
    for (const o of data.obstacles) {
      ctx.beginPath();
      if (o.circle) {
        const [cx, cy] = px(o.circle[0], o.circle[1]);
        ctx.arc(cx, cy, o.circle[2] * view.scale, 0, 2 * Math.PI);
      } else {
        o.polygon.forEach(([x, y]) => ctx.lineTo(...px(x, y)));
        ctx.closePath();
      }
      ctx.fill();
      ctx.stroke();
    }
    ctx.setLineDash([6, 4]);
    ctx.strokeStyle = "#000";
    ctx.lineWidth = 1;
    ctx.beginPath();
    data.plan.forEach(([x, y]) => ctx.lineTo(...px(x, y)));
    ctx.stroke();
    ctx.setLineDash([]);
    const [sx, sy] = px(data.start[0], data.start[1]);
    ctx.fillStyle = "#2ca02c";
    ctx.fillRect(sx - 5, sy - 5, 10, 10);
    ctx.strokeRect(sx - 5, sy - 5, 10, 10);
    data.targets.forEach(([x, y], k) => {
      const reached = data.reach[k] !== null && data.reach[k] <= t + 1e-9;
      const [tx, ty] = px(x, y);
      drawStar(ctx, tx, ty, 9, reached ? "#2ca02c" : "#d62728");
      ctx.fillStyle = "#000";
      ctx.font = "11px sans-serif";
      ctx.fillText(String(k + 1), tx + 8, ty - 7);
    });
  }

  function drawTrails(ctx, k) {
    const dt = samples > 1 ? data.times[1] - data.times[0] : 1;
    const first = Math.max(0, k - Math.round(TRAIL_SECONDS / dt));
    const stride = Math.max(1, Math.floor((k - first) / 60));
    ctx.lineWidth = 1.4;
    for (let i = 0; i < n; i++) {
      const xs = data.x[i];
      const ys = data.y[i];
      for (let j = first; j + stride <= k; j += stride) {
        ctx.globalAlpha = 0.5 * ((j - first) / Math.max(1, k - first));
        ctx.strokeStyle = data.colours[i];
        ctx.beginPath();
        ctx.moveTo(...px(xs[j], ys[j]));
        ctx.lineTo(...px(xs[j + stride], ys[j + stride]));
        ctx.stroke();
      }
    }
    ctx.globalAlpha = 1;
  }

  function fishLength() {
    return Math.max(data.fish_length * view.scale, MIN_FISH_PIXELS);
  }

  function drawFish(ctx, k) {
    const length = fishLength();
    for (let i = n - 1; i >= 0; i--) {
      const [cx, cy] = px(data.x[i][k], data.y[i][k]);
      const a = (data.heading[i][k] * Math.PI) / 180;
      const c = Math.cos(a);
      const s = Math.sin(a);
      ctx.beginPath();
      for (const [u, v] of data.outline) {
        // body frame -> world (y up) -> canvas (y down)
        ctx.lineTo(cx + length * (u * c - v * s), cy - length * (u * s + v * c));
      }
      ctx.closePath();
      ctx.fillStyle = data.colours[i];
      ctx.fill();
      ctx.strokeStyle = "#000";
      ctx.lineWidth = 0.8;
      ctx.stroke();
    }
  }

  // ---- the errors plot ---------------------------------------------------------------------
  function errorAxes() {
    const width = errors.clientWidth;
    const panel = (240 - 30) / 2;
    return { left: 58, right: width - 12, tops: [8, 8 + panel + 6], height: panel - 6 };
  }

  function drawErrorBackground() {
    // drawn once into a canvas of its own, copied under the cursor at every frame
    errorBackground = document.createElement("canvas");
    sizeCanvas(errorBackground, errors.clientWidth, 240);
    errorBackground.style.width = "";
    errorBackground.style.height = "";
    const ctx = errorBackground.getContext("2d");
    const axes = errorAxes();
    const t0 = data.times[0];
    const t1 = data.times[samples - 1] || 1;
    const panels = [
      [data.distance_error, `l - l_d (${unit})`],
      [data.bearing_error, "psi - psi_d (deg)"],
    ];
    panels.forEach(([series, label], p) => {
      const top = axes.tops[p];
      let low = 0;
      let high = 0;
      for (let i = 1; i < n; i++) {
        for (const v of series[i]) {
          if (v !== null) {
            low = Math.min(low, v);
            high = Math.max(high, v);
          }
        }
      }
      if (high - low < 1e-9) {
        high = low + 1;
      }
      const y = (v) => top + axes.height * (1 - (v - low) / (high - low));
      const x = (t) => axes.left + ((t - t0) / (t1 - t0 || 1)) * (axes.right - axes.left);
      ctx.strokeStyle = "#c9d1d9";
      ctx.lineWidth = 1;
      ctx.strokeRect(axes.left, top, axes.right - axes.left, axes.height);
      ctx.beginPath();
      ctx.moveTo(axes.left, y(0));
      ctx.lineTo(axes.right, y(0));
      ctx.stroke();
      ctx.fillStyle = "#4b5a6a";
      ctx.font = "10px sans-serif";
      ctx.fillText(label, 4, top + 10);
      ctx.fillText(high.toPrecision(3), 4, top + 22);
      ctx.fillText(low.toPrecision(3), 4, top + axes.height);
      for (let i = 1; i < n; i++) {
        ctx.strokeStyle = data.colours[i];
        ctx.lineWidth = 1;
        ctx.beginPath();
        let open = false;
        const stride = Math.max(1, Math.floor(samples / (axes.right - axes.left)));
        for (let k = 0; k < samples; k += stride) {
          const v = series[i][k];
          if (v === null) {
            open = false;
            continue;
          }
          if (open) {
            ctx.lineTo(x(data.times[k]), y(v));
          } else {
            ctx.moveTo(x(data.times[k]), y(v));
            open = true;
          }
        }
        ctx.stroke();
      }
    });
    ctx.fillStyle = "#4b5a6a";
    ctx.fillText("time (s)", axes.right - 40, 236);
  }

  function drawErrorCursor(t) {
    if (n < 2) {
      return;
    }
    if (errorBackground === null) {
      drawErrorBackground();
    }
    const ctx = errors.getContext("2d");
    ctx.clearRect(0, 0, errors.clientWidth, 240);
    ctx.drawImage(errorBackground, 0, 0, errors.clientWidth, 240);
    const axes = errorAxes();
    const t0 = data.times[0];
    const t1 = data.times[samples - 1] || 1;
    const x = axes.left + ((t - t0) / (t1 - t0 || 1)) * (axes.right - axes.left);
    ctx.strokeStyle = "#d62728";
    ctx.lineWidth = 1.5;
    ctx.beginPath();
    ctx.moveTo(x, axes.tops[0]);
    ctx.lineTo(x, axes.tops[1] + axes.height);
    ctx.stroke();
  }

  // ---- time -------------------------------------------------------------------------------
  function render() {
    const t = data.times[frame];
    const ctx = map.getContext("2d");
    drawWater(ctx, t);
    drawTrails(ctx, frame);
    drawFish(ctx, frame);
    drawErrorCursor(t);
    slider.value = String(frame);
    clock.textContent = `t = ${t.toFixed(1)} s of ${data.times[samples - 1].toFixed(1)} s`;
  }

  function show(k) {
    frame = Math.min(samples - 1, Math.max(0, Math.round(k)));
    clockTime = data.times[frame];
    render();
  }

  function frameAt(t) {
    let low = 0;
    let high = samples - 1;
    while (low < high) {
      const mid = (low + high + 1) >> 1;
      if (data.times[mid] <= t + 1e-9) {
        low = mid;
      } else {
        high = mid - 1;
      }
    }
    return low;
  }

  function tick(now) {
    if (!playing) {
      return;
    }
    if (last !== null) {
      clockTime += ((now - last) / 1000) * Number(speed.value);
    }
    last = now;
    const k = frameAt(clockTime);
    if (k !== frame) {
      frame = k;
      render();
    }
    if (frame >= samples - 1) {
      setPlaying(false);
      return;
    }
    requestAnimationFrame(tick);
  }

  function setPlaying(on) {
    playing = on && frame < samples - 1;
    play.textContent = playing ? "Pause" : "Play";
    last = null;
    if (playing) {
      requestAnimationFrame(tick);
    }
  }

  // ---- hover ------------------------------------------------------------------------------
  function fishPixels() {
    return data.colours.map((_, i) => px(data.x[i][frame], data.y[i][frame]));
  }

  function describe(i) {
    const name = i === 0 ? "leader" : `follower ${i}`;
    const lines = [
      name,
      `speed gear ${data.speed_gear[i][frame]}, direction gear ${data.direction_gear[i][frame]}`,
    ];
    const e = data.distance_error[i][frame];
    const b = data.bearing_error[i][frame];
    if (e !== null && b !== null) {
      lines.push(`l - l_d ${e.toFixed(3)} ${unit}, psi - psi_d ${b.toFixed(1)} deg`);
    }
    return lines.join("\n");
  }

  map.addEventListener("mousemove", (event) => {
    const box = map.getBoundingClientRect();
    const mx = event.clientX - box.left;
    const my = event.clientY - box.top;
    let best = -1;
    let bestDistance = Math.max(12, fishLength() * 0.6);
    fishPixels().forEach(([x, y], i) => {
      const d = Math.hypot(x - mx, y - my);
      if (d < bestDistance) {
        best = i;
        bestDistance = d;
      }
    });
    if (best < 0) {
      tooltip.hidden = true;
      return;
    }
    tooltip.textContent = describe(best);
    tooltip.style.left = `${event.clientX + 14}px`;
    tooltip.style.top = `${event.clientY + 10}px`;
    tooltip.hidden = false;
  });
  map.addEventListener("mouseleave", () => {
    tooltip.hidden = true;
  });

  // ---- wiring -----------------------------------------------------------------------------
  slider.addEventListener("input", () => {
    setPlaying(false);
    show(Number(slider.value));
  });
  play.addEventListener("click", () => {
    if (frame >= samples - 1) {
      show(0);
    }
    setPlaying(!playing);
  });
  document.addEventListener("keydown", (event) => {
    if (event.key === " " && event.target === document.body) {
      event.preventDefault();
      play.click();
    }
  });
  window.addEventListener("resize", () => {
    layout();
    render();
  });

  // What a test (or a curious reader at the console) can ask the page.
  window.shoalReplay = {
    samples,
    times: data.times,
    frame: () => frame,
    time: () => data.times[frame],
    setFrame: show,
    setTime: (t) => show(frameAt(t)),
    playing: () => playing,
    fishWorld: () => data.colours.map((_, i) => [data.x[i][frame], data.y[i][frame], data.heading[i][frame]]),
    fishPixels,
    colours: data.colours,
  };

  layout();
  show(0);
  window.shoalReplay.ready = true;
})();
