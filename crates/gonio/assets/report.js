// The interactive view of `gonio report`: the table embedded in the page is evaluated here,
// by the same steps as gonio's scalar reference (Table::eval_reference): normalise, the
// specular angles (DESIGN.md 1) in double precision, each angle rounded to single precision,
// wrapped or folded and located on its axis's grid in single precision as Axis::locate does,
// then 16-corner multilinear interpolation in double precision, clamped to >= 0 and rounded to
// single precision (divided by cos θo for a cosine-weighted table). A value shown here is the
// value `gonio eval` prints for the same directions.
"use strict";

const DATA = JSON.parse(document.getElementById("brdf-data").textContent);
const f32 = Math.fround;
const TWO_PI = f32(2 * Math.PI);
const PI = f32(Math.PI);
const INV_TWO_PI = f32(1 / TWO_PI);

function decodeF32(b64) {
  const bin = atob(b64);
  const bytes = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
  // Little-endian, as gonio writes it (and as every browser's typed arrays are on x86 and ARM).
  const view = new DataView(bytes.buffer);
  const out = new Float32Array(bytes.length / 4);
  for (let i = 0; i < out.length; i++) out[i] = view.getFloat32(4 * i, true);
  return out;
}

const VALUES = decodeF32(DATA.values);
const AXES = DATA.axes.map((a) => ({ kind: a.kind, grid: Float64Array.from(a.grid.map(f32)) }));
const STRIDES = DATA.strides;
const NCH = DATA.channels.length;

// t mod 2π into [0, 2π), in single precision, as gonio's wrap_turn.
function wrapTurn(t) {
  let r = f32(t - f32(TWO_PI * Math.floor(f32(t * INV_TWO_PI))));
  if (r < 0) r = f32(r + TWO_PI);
  if (r >= TWO_PI) r = f32(r - TWO_PI);
  return r;
}

function wrap(ax, x) {
  if (ax.kind === "periodic") {
    const k0 = ax.grid[0];
    return f32(k0 + wrapTurn(f32(x - k0)));
  }
  if (ax.kind === "plane-symmetric") {
    const t = wrapTurn(x);
    return t > PI ? f32(TWO_PI - t) : t;
  }
  return x;
}

// The cell [index, weight of the upper knot] of angle x (single precision) on an axis.
function locate(ax, x) {
  if (ax.kind === "constant") return [0, 0];
  const g = ax.grid;
  x = wrap(ax, x);
  const n = g.length;
  if (!(x > g[0])) return [0, 0];
  if (x >= g[n - 1]) return [n - 2, 1];
  let lo = 0;
  let hi = n - 1;
  while (hi - lo > 1) {
    const mid = (lo + hi) >> 1;
    if (g[mid] <= x) lo = mid;
    else hi = mid;
  }
  return [lo, (x - g[lo]) / (g[lo + 1] - g[lo])];
}

function normalize(v) {
  const l = Math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  return isFinite(l) && l > 0 ? [v[0] / l, v[1] / l, v[2] / l] : null;
}

function turn(a) {
  return a < 0 ? a + 2 * Math.PI : a;
}

// The specular angles [ψ, σ, φ, θ] of unit directions (gonio's to_specular).
function specular(wi, wo) {
  const rho = Math.sqrt(wi[0] * wi[0] + wi[1] * wi[1]);
  const sigma = Math.atan2(rho, wi[2]);
  const psi = rho > 0 ? turn(Math.atan2(wi[1], wi[0])) : 0;
  const [cp, sp] = rho > 0 ? [wi[0] / rho, wi[1] / rho] : [1, 0];
  const cs = wi[2];
  const r = [-wi[0], -wi[1], wi[2]];
  const e1 = [cs * cp, cs * sp, rho];
  const e2 = [-sp, cp, 0];
  const cx = wo[1] * r[2] - wo[2] * r[1];
  const cy = wo[2] * r[0] - wo[0] * r[2];
  const cz = wo[0] * r[1] - wo[1] * r[0];
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const theta = Math.atan2(Math.sqrt(cx * cx + cy * cy + cz * cz), dot(wo, r));
  const phi = turn(Math.atan2(dot(wo, e2), dot(wo, e1)));
  return [psi, sigma, phi, theta];
}

// f (1/sr) per channel for directions wi (to the light) and wo (to the viewer), +z the normal.
function evalBrdf(wiRaw, woRaw) {
  const out = new Float64Array(NCH);
  const wi = normalize(wiRaw);
  let wo = normalize(woRaw);
  if (!wi || !wo) return out;
  if (DATA.transmission) wo = [wo[0], wo[1], -wo[2]];
  if (wi[2] <= 0 || wo[2] <= 0) return out;
  const angles = specular(wi, wo);
  const cells = angles.map((a, k) => locate(AXES[k], f32(a)));
  let base = 0;
  for (let k = 0; k < 4; k++) base += cells[k][0] * STRIDES[k];
  for (let corner = 0; corner < 16; corner++) {
    let w = 1;
    let off = base;
    for (let k = 0; k < 4; k++) {
      if ((corner >> (3 - k)) & 1) {
        w *= cells[k][1];
        off += STRIDES[k];
      } else {
        w *= 1 - cells[k][1];
      }
    }
    if (w === 0) continue;
    for (let c = 0; c < NCH; c++) out[c] += w * VALUES[off + c];
  }
  for (let c = 0; c < NCH; c++) {
    let v = f32(Math.max(out[c], 0));
    if (DATA.cosine_weighted) v = f32(v / wo[2]);
    out[c] = v;
  }
  return out;
}

function dir(thetaDeg, phiDeg) {
  const t = (thetaDeg * Math.PI) / 180;
  const p = (phiDeg * Math.PI) / 180;
  return [Math.sin(t) * Math.cos(p), Math.sin(t) * Math.sin(p), Math.cos(t)];
}

// The value shown: a channel, or luminance Y of RGB (gonio's color::luminance, in single
// precision), or the channel nearest 555 nm of a spectral table.
function picked(v) {
  const sel = document.getElementById("channel").value;
  if (sel !== "y") return v[Number(sel)];
  if (DATA.luminance === "rgb") {
    return f32(f32(f32(f32(0.2126729) * f32(v[0])) + f32(f32(0.7151522) * f32(v[1]))) + f32(f32(0.072175) * f32(v[2])));
  }
  return v[DATA.luminance];
}

function viridis(u) {
  const lut = DATA.viridis;
  const i = Math.max(0, Math.min(lut.length - 1, Math.round(u * (lut.length - 1))));
  return lut[i];
}

// Value → [0, 1]: log over LOG_DECADES decades below the largest value, or linear from 0.
function mapping(max) {
  const hi = max > 0 && isFinite(max) ? max : 1;
  if (document.getElementById("scale").value === "log") {
    const top = Math.log10(hi);
    const lo = top - DATA.log_decades;
    return {
      unit: (v) => (v > 0 ? Math.min(1, Math.max(0, (Math.log10(v) - lo) / (top - lo))) : 0),
      ticks: Array.from({ length: Math.floor(top) - Math.ceil(lo) + 1 }, (_, k) => 10 ** (Math.ceil(lo) + k)),
    };
  }
  return { unit: (v) => Math.min(1, Math.max(0, v / hi)), ticks: [0.25, 0.5, 0.75, 1].map((x) => x * hi) };
}

function fmt(v) {
  return v === 0 ? "0" : Math.abs(v) >= 1e-3 && Math.abs(v) < 1e5 ? String(Number(v.toPrecision(4))) : v.toExponential(0);
}

// The grid of the heat map and the angles of the polar curve: those of `gonio plot`.
const HEAT = DATA.heat;

function drawHeat(wi, inc) {
  const cv = document.getElementById("heat");
  const ctx = cv.getContext("2d");
  const grid = new Float64Array(HEAT.rows * HEAT.cols);
  let max = 0;
  for (let r = 0; r < HEAT.rows; r++) {
    for (let c = 0; c < HEAT.cols; c++) {
      const v = picked(evalBrdf(wi, dir(((r + 0.5) * 90) / HEAT.rows, ((c + 0.5) * 360) / HEAT.cols)));
      grid[r * HEAT.cols + c] = v;
      max = Math.max(max, v);
    }
  }
  const m = mapping(max);
  const [x0, y0, w, h] = [50, 10, cv.width - 60, cv.height - 40];
  ctx.fillStyle = "#fff";
  ctx.fillRect(0, 0, cv.width, cv.height);
  const cw = w / HEAT.cols;
  const ch = h / HEAT.rows;
  for (let r = 0; r < HEAT.rows; r++) {
    for (let c = 0; c < HEAT.cols; c++) {
      const [R, G, B] = viridis(m.unit(grid[r * HEAT.cols + c]));
      ctx.fillStyle = `rgb(${R},${G},${B})`;
      // θo = 0 at the bottom, as in the PNG figure.
      ctx.fillRect(x0 + c * cw, y0 + h - (r + 1) * ch, cw + 0.5, ch + 0.5);
    }
  }
  ctx.fillStyle = "#000";
  ctx.font = "12px sans-serif";
  for (let p = 0; p <= 360; p += 60) ctx.fillText(`${p}°`, x0 + (p / 360) * w - 8, y0 + h + 15);
  for (let t = 0; t <= 90; t += 30) ctx.fillText(`${t}°`, 12, y0 + h - (t / 90) * h + 4);
  ctx.fillText("φo", x0 + w / 2, y0 + h + 30);
  ctx.fillText("θo", 12, y0 + 12);
  // The mirror direction.
  const mx = x0 + ((((inc.phi + 180) % 360) + 360) % 360 / 360) * w;
  const my = y0 + h - (inc.theta / 90) * h;
  ctx.strokeStyle = "#fff";
  ctx.lineWidth = 2;
  ctx.beginPath();
  ctx.moveTo(mx - 6, my - 6);
  ctx.lineTo(mx + 6, my + 6);
  ctx.moveTo(mx + 6, my - 6);
  ctx.lineTo(mx - 6, my + 6);
  ctx.stroke();
  cv.dataset.max = String(max);
  document.getElementById("heat-legend").textContent = `largest ${fmt(max)} /sr; colour ${document.getElementById("scale").value} scale (${m.ticks.map(fmt).join(", ")})`;
  return { x0, y0, w, h };
}

function drawPolar(wi, inc) {
  const cv = document.getElementById("polar");
  const ctx = cv.getContext("2d");
  const pts = [];
  let max = 0;
  for (const t of DATA.plane_angles) {
    const wo = t >= 0 ? dir(t, inc.phi + 180) : dir(-t, inc.phi);
    const v = picked(evalBrdf(wi, wo));
    pts.push([t, v]);
    max = Math.max(max, v);
  }
  const m = mapping(max);
  const cx = cv.width / 2;
  const cy = cv.height - 25;
  const R = Math.min(cv.width / 2 - 30, cv.height - 50);
  ctx.fillStyle = "#fff";
  ctx.fillRect(0, 0, cv.width, cv.height);
  ctx.strokeStyle = "#ccc";
  ctx.fillStyle = "#333";
  ctx.font = "11px sans-serif";
  ctx.lineWidth = 1;
  for (const v of m.ticks) {
    const r = m.unit(v) * R;
    ctx.beginPath();
    ctx.arc(cx, cy, r, Math.PI, 2 * Math.PI);
    ctx.stroke();
    ctx.fillText(fmt(v), cx + r - 8, cy + 14);
  }
  for (let k = -3; k <= 3; k++) {
    const a = (k * 30 * Math.PI) / 180;
    ctx.beginPath();
    ctx.moveTo(cx, cy);
    ctx.lineTo(cx + R * Math.sin(a), cy - R * Math.cos(a));
    ctx.stroke();
  }
  ctx.strokeStyle = "#000";
  ctx.beginPath();
  ctx.moveTo(cx - R - 10, cy);
  ctx.lineTo(cx + R + 10, cy);
  ctx.stroke();
  const a = (-inc.theta * Math.PI) / 180;
  ctx.setLineDash([6, 4]);
  ctx.strokeStyle = "#888";
  ctx.beginPath();
  ctx.moveTo(cx, cy);
  ctx.lineTo(cx + R * Math.sin(a), cy - R * Math.cos(a));
  ctx.stroke();
  ctx.setLineDash([]);
  ctx.strokeStyle = "rgb(59,82,139)";
  ctx.lineWidth = 2;
  ctx.beginPath();
  pts.forEach(([t, v], i) => {
    const r = m.unit(v) * R;
    const ang = (t * Math.PI) / 180;
    const x = cx + r * Math.sin(ang);
    const y = cy - r * Math.cos(ang);
    if (i === 0) ctx.moveTo(x, y);
    else ctx.lineTo(x, y);
  });
  ctx.stroke();
  cv.dataset.max = String(max);
}

function incidence() {
  return {
    theta: Number(document.getElementById("theta-i").value),
    phi: Number(document.getElementById("phi-i").value),
  };
}

// The probe: f at (θo, φo) for the current incidence, every channel, with the exact
// directions used (so that `gonio eval` can be given the same numbers).
function probe() {
  const inc = incidence();
  const wi = dir(inc.theta, inc.phi);
  const wo = dir(Number(document.getElementById("theta-o").value), Number(document.getElementById("phi-o").value));
  const v = Array.from(evalBrdf(wi, wo));
  const el = document.getElementById("probe-value");
  el.dataset.wi = wi.join(",");
  el.dataset.wo = wo.join(",");
  el.dataset.values = v.join(",");
  el.textContent = DATA.channels.map((c, i) => `${c} ${v[i].toPrecision(6)}`).join(", ") + " /sr";
}

let layout = null;

function update() {
  const inc = incidence();
  document.getElementById("theta-i-label").textContent = `${inc.theta}°`;
  document.getElementById("phi-i-label").textContent = `${inc.phi}°`;
  const wi = dir(inc.theta, inc.phi);
  layout = drawHeat(wi, inc);
  drawPolar(wi, inc);
  probe();
}

document.getElementById("heat").addEventListener("mousemove", (e) => {
  if (!layout) return;
  const rect = e.target.getBoundingClientRect();
  const x = ((e.clientX - rect.left) * e.target.width) / rect.width;
  const y = ((e.clientY - rect.top) * e.target.height) / rect.height;
  const p = ((x - layout.x0) / layout.w) * 360;
  const t = ((layout.y0 + layout.h - y) / layout.h) * 90;
  if (p < 0 || p > 360 || t < 0 || t > 90) return;
  document.getElementById("theta-o").value = t.toFixed(1);
  document.getElementById("phi-o").value = p.toFixed(1);
  probe();
});
for (const id of ["theta-i", "phi-i", "channel", "scale"]) {
  document.getElementById(id).addEventListener("input", update);
}
for (const id of ["theta-o", "phi-o"]) {
  document.getElementById(id).addEventListener("input", probe);
}
update();
