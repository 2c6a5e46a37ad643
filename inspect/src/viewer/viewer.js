// The lsmdp viewer: loads /episode, draws frame k (0 = the start, k = the
// state after tick k - 1) on the canvas, the beliefs after that tick, and
// belief curves over the whole episode; in live mode /events streams ticks,
// then one event saying why no more will come: the episode ended, the run
// stopped before its end, or this viewer stopped (the run may go on).
"use strict";

const CELL = 48;
const ROBOT = ["yellow", "red"];
const ROBOT_RGB = ["rgb(245,200,20)", "rgb(215,30,45)"];
const LANDMARK_RGB = { tree: "rgb(46,139,60)", saw: "rgb(130,130,140)", fire: "rgb(235,90,20)" };
const KIND_RGB = ["#969696", "#3caa5a", "#e67828", "#5a5ac8", "#963caa", "#1eaab4"];
const ACTIONS = ["stay", "up", "down", "left", "right"];

let meta = null;
let ticks = [];
let frame = 0;
let playing = null;
const $ = (id) => document.getElementById(id);

function frameCount() {
  let n = 0;
  while (n < ticks.length && ticks[n]) n++;
  return n === 0 ? 0 : n + 1;
}

function stateAt(k) {
  if (k === 0) return ticks[0] ? ticks[0].state : null;
  return ticks[k - 1] ? ticks[k - 1].next_state : null;
}

function drawGrid(state, tick) {
  const c = $("grid");
  c.width = meta.width * CELL + 1;
  c.height = meta.height * CELL + 1;
  const g = c.getContext("2d");
  g.fillStyle = "rgb(250,250,246)";
  g.fillRect(0, 0, c.width, c.height);
  g.strokeStyle = "rgb(200,200,195)";
  for (let x = 0; x <= meta.width; x++) { g.beginPath(); g.moveTo(x * CELL + 0.5, 0); g.lineTo(x * CELL + 0.5, c.height); g.stroke(); }
  for (let y = 0; y <= meta.height; y++) { g.beginPath(); g.moveTo(0, y * CELL + 0.5); g.lineTo(c.width, y * CELL + 0.5); g.stroke(); }
  g.textAlign = "center";
  g.textBaseline = "middle";
  g.font = "bold 20px sans-serif";
  for (const l of meta.landmarks) {
    g.fillStyle = LANDMARK_RGB[l.name];
    g.fillRect(l.x * CELL + 3, l.y * CELL + 3, CELL - 5, CELL - 5);
    g.fillStyle = "#fff";
    g.fillText(l.letter, l.x * CELL + CELL / 2, l.y * CELL + CELL / 2);
  }
  if (!state) return;
  const at = (i) => [state[2 * i] * CELL, state[2 * i + 1] * CELL];
  const [wx, wy] = at(2);
  g.fillStyle = "rgb(40,110,220)";
  g.beginPath(); g.arc(wx + CELL / 2, wy + CELL / 2, CELL / 4, 0, 2 * Math.PI); g.fill();
  const [lx, ly] = at(3);
  g.fillStyle = "rgb(140,90,40)";
  g.fillRect(lx + 8, ly + CELL / 2 - 7, CELL - 16, 14);
  for (let r = 0; r < 2; r++) {
    const [x, y] = at(r);
    if (tick && tick.clash) {
      g.strokeStyle = "rgb(200,0,200)"; g.lineWidth = 3;
      g.strokeRect(x + 3, y + 3, CELL - 6, CELL - 6); g.lineWidth = 1;
    }
    g.fillStyle = ROBOT_RGB[r];
    g.beginPath(); g.arc(x + CELL / 2, y + CELL / 2, CELL / 3, 0, 2 * Math.PI); g.fill();
  }
}

function pixel(x, y) {
  const d = $("grid").getContext("2d").getImageData(x * CELL + CELL / 2, y * CELL + CELL / 2, 1, 1).data;
  return d[0] + "," + d[1] + "," + d[2];
}

function describeTick(t) {
  if (!t) return "start";
  const parts = [0, 1].map((r) => ROBOT[r] + " " + (ACTIONS[t.actions[r]] || "?") +
    (t.defaulted[r] ? " <span class=defaulted>(no answer: stays)</span>" : ""));
  if (t.clash) parts.push("<span class=clash>clash</span>");
  parts.push("solves " + t.solves[0].asked + "+" + t.solves[1].asked +
    " (" + (t.solves[0].cached + t.solves[1].cached) + " cached)");
  return "tick " + t.tick + ": " + parts.join(", ");
}

function beliefTable(t) {
  const rows = ["<tr><th></th>" + meta.goals.map((g) => "<th>" + g + "</th>").join("") + "</tr>"];
  for (let r = 0; r < 2; r++) {
    const b = t && t.beliefs[r];
    if (!b) { rows.push("<tr><th>" + ROBOT[r] + "</th><td colspan=3>" + (meta.levels[r] === 0 ? "level 0: no belief" : "no belief") + "</td></tr>"); continue; }
    rows.push("<tr><th>" + ROBOT[r] + " on " + ROBOT[1 - r] + " goals</th>" +
      meta.goals.map((g) => "<td data-robot=" + r + " data-goal=" + g + ">" + (b.goals[g] ?? 0).toFixed(3) + "</td>").join("") + "</tr>");
    for (const k of meta.kinds) {
      rows.push("<tr><th>&nbsp;&nbsp;" + k + "</th>" +
        meta.goals.map((g) => "<td>" + ((b.interactions[g] || {})[k] || 0).toFixed(3) + "</td>").join("") + "</tr>");
    }
  }
  return rows.join("");
}

function show(k) {
  const n = frameCount();
  frame = Math.max(0, Math.min(k, n - 1));
  const state = stateAt(frame);
  const tick = frame > 0 ? ticks[frame - 1] : null;
  drawGrid(state, tick);
  $("slider").max = Math.max(0, n - 1);
  $("slider").value = frame;
  $("frame").textContent = frame + " / " + Math.max(0, n - 1);
  $("tickinfo").innerHTML = describeTick(tick);
  $("beliefs").innerHTML = beliefTable(tick);
  const s = $("status");
  s.dataset.frame = frame;
  if (state) {
    s.dataset.yellow = state[0] + "," + state[1];
    s.dataset.red = state[2] + "," + state[3];
    s.dataset.canvasYellow = pixel(state[0], state[1]);
    s.dataset.canvasRed = pixel(state[2], state[3]);
  }
  s.dataset.clash = tick ? String(tick.clash) : "false";
  s.dataset.ready = "1";
  for (const [i, div] of Array.from($("ticks").children).entries()) {
    div.className = i + 1 === frame ? "current" : "";
  }
  drawCursor();
}

function tickList() {
  const n = frameCount() - 1;
  const list = $("ticks");
  list.innerHTML = "";
  for (let i = 0; i < n; i++) {
    const div = document.createElement("div");
    div.innerHTML = describeTick(ticks[i]);
    div.onclick = () => show(i + 1);
    list.appendChild(div);
  }
}

// One SVG line chart: series of values per tick, a cursor at the shown frame.
function chart(title, series, colours, labels) {
  const w = 420, h = 90, n = Math.max(1, series[0].length - 1);
  const x = (i) => 30 + (i / n) * (w - 40);
  const y = (v) => h - 12 - v * (h - 22);
  const legend = labels.map((l, s) => "<span style='color:" + colours[s] + "'>&#9632; " + l + "</span>").join(" ");
  let svg = "<h3>" + title + "</h3><div class=legend>" + legend + "</div><svg class=chart width=" + w + " height=" + h + ">";
  svg += "<text x=2 y=" + (y(1) + 4) + " font-size=10>1</text><text x=2 y=" + (y(0) + 4) + " font-size=10>0</text>";
  series.forEach((values, s) => {
    const pts = values.map((v, i) => x(i).toFixed(1) + "," + y(v).toFixed(1)).join(" ");
    svg += "<polyline fill=none stroke='" + colours[s] + "' stroke-width=1.5 points='" + pts + "'><title>" + labels[s] + "</title></polyline>";
  });
  svg += "<line class=cursor x1=0 x2=0 y1=4 y2=" + (h - 10) + " stroke='#888' stroke-dasharray=3></line>";
  return svg + "</svg>";
}

function charts() {
  const n = frameCount() - 1;
  const done = ticks.slice(0, Math.max(0, n));
  let html = "";
  for (let r = 0; r < 2; r++) {
    if (!done.some((t) => t.beliefs[r])) continue;
    const b = (t) => t.beliefs[r];
    const goalSeries = meta.goals.map((g) => done.map((t) => (b(t) ? b(t).goals[g] : 0)));
    html += chart(ROBOT[r] + "'s belief in " + ROBOT[1 - r] + "'s goals",
      goalSeries, ["#2e8b3c", "#eb5a14", "#82828c"], meta.goals);
    for (const g of meta.goals) {
      const kindSeries = meta.kinds.map((k) => done.map((t) => (b(t) && b(t).interactions[g] ? b(t).interactions[g][k] || 0 : 0)));
      html += chart(ROBOT[r] + ": interaction on " + g, kindSeries, KIND_RGB, meta.kinds);
    }
  }
  const asked = [0, 1].map((r) => done.map((t) => t.solves[r].asked));
  const most = Math.max(1, ...asked.flat());
  html += chart("solve requests per tick (max " + most + ")", asked.map((a) => a.map((v) => v / most)), ROBOT_RGB, ROBOT);
  $("charts").innerHTML = html;
  drawCursor();
}

function drawCursor() {
  const n = Math.max(1, frameCount() - 2);
  const at = 30 + (Math.max(0, frame - 1) / n) * 380;
  for (const line of document.querySelectorAll("line.cursor")) {
    line.setAttribute("x1", at); line.setAttribute("x2", at);
  }
}

function refresh() {
  tickList();
  charts();
}

function togglePlay() {
  if (playing) { clearInterval(playing); playing = null; $("play").textContent = "play"; return; }
  if (frame >= frameCount() - 1) show(0);
  $("play").textContent = "pause";
  playing = setInterval(() => {
    if (frame >= frameCount() - 1) { if (!meta.live) togglePlay(); return; }
    show(frame + 1);
  }, 400);
}

// The frame the URL asks for (`?frame=K`, or `last`); null when it asks for none.
function asked() {
  const k = new URLSearchParams(location.search).get("frame");
  return k === null || k === "last" ? null : parseInt(k, 10) || 0;
}

const ENDINGS = ["episode-ended", "run-stopped", "viewer-stopped"];

// Says why no more ticks will come; `data-ending` names the event.
function showEnding(ending) {
  $("status").dataset.ending = ending.event;
  $("note").textContent = {
    "episode-ended": "the episode has ended" + (ending.reason ? " (" + ending.reason + ")" : ""),
    "run-stopped": "the run stopped: " + ending.why,
    "viewer-stopped": "the viewer has stopped: no more ticks will come here (the run may go on)",
  }[ending.event] || "";
}

async function start() {
  const response = await fetch("/episode");
  const episode = await response.json();
  meta = episode.meta;
  ticks = episode.ticks;
  $("title").textContent = meta.title;
  $("sub").textContent = meta.subtitle;
  if (episode.ending) showEnding(episode.ending);
  $("play").onclick = togglePlay;
  $("slider").oninput = (e) => { $("follow").checked = false; show(parseInt(e.target.value, 10)); };
  refresh();
  // A frame asked for stays shown as ticks arrive; otherwise the newest is.
  if (asked() !== null) $("follow").checked = false;
  show(asked() === null ? frameCount() - 1 : asked());
  if (!meta.live || episode.ending) { $("follow").parentElement.style.display = "none"; return; }
  const events = new EventSource("/events?from=" + episode.seq);
  let streamed = 0;
  events.addEventListener("tick", (e) => {
    const t = JSON.parse(e.data);
    $("status").dataset.streamed = ++streamed;
    ticks[t.tick] = t;
    refresh();
    show($("follow").checked ? frameCount() - 1 : asked() !== null && frame < asked() ? asked() : frame);
  });
  for (const name of ENDINGS) {
    events.addEventListener(name, (e) => {
      events.close();
      showEnding(JSON.parse(e.data));
    });
  }
  // The stream broke without a word: the viewer's process is gone.
  events.onerror = () => {
    events.close();
    showEnding({ event: "viewer-stopped" });
  };
}

start().catch((e) => { $("note").textContent = "cannot load the episode: " + e; });
