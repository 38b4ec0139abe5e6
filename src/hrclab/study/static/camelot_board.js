// The Camelot puzzle page (a study with "puzzles", docs/camelot.md "The page"): the board drawn in
// SVG from the server's state, the cube tray, click-then-click, drag-and-drop and the keyboard.
// The page decides nothing: it sends {type: "place", cube, x, y} or {type: "skip"} or
// {type: "begin"}, and draws whatever state the server sends back. Every text on screen is made
// from the latest state, so no stale sentence stays once the board changed.
"use strict";
window.hrcPuzzle = (() => {
  const NS = "http://www.w3.org/2000/svg";
  const CS = 56;         // a cell, in px
  const WATER = 22;      // the water strip under row 0
  const $ = (id) => document.getElementById(id);
  const t = (key, params) => i18n.t(key, params);  // the study's language (participant.js)
  // a cube's colour name (the server names cubes by colour, in English) in the study's language
  const colour = (name) => (i18n.has("camelot.colour." + name) ? t("camelot.colour." + name) : name);
  // a server line with a catalogue key ({key, params}), its cube's colour translated
  const line = (key, params, fallback) => {
    if (!key || !i18n.has(key)) return fallback;
    const p = { ...(params || {}) };
    if (p.cube) p.cube = colour(p.cube);
    if (key.startsWith("camelot.fit.")) p.cube = p.cube ? t("camelot.fit.this", { cube: p.cube }) : t("camelot.fit.that");
    return t(key, p);
  };
  let send = null, state = null, flags = {}, selected = null, cursor = [0, 0], hover = null, error = "";
  let drag = null;  // a cube being dragged from the tray: {id, x0, y0, moved}
  let shownCubes = {}, turnLeft = null, turnLeftAt = 0, doneMsg = null, lastRound = -1;

  function el(tag, attrs, text) {
    const e = document.createElementNS(NS, tag);
    for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, String(v));
    if (text !== undefined) e.textContent = text;
    return e;
  }
  function cubeInfo(id) { return (state && state.puzzle ? state.puzzle.cubes : []).find((c) => c.id === id); }
  function px(x, y) { const h = state.puzzle.height; return [x * CS, (h - 1 - y) * CS]; }
  // one cell of kind "#", "/" or "\" at board cell (x, y)
  function cell(g, x, y, kind, fill, stroke) {
    const [X, Y] = px(x, y);
    if (kind === "#") { g.appendChild(el("rect", { x: X + 1, y: Y + 1, width: CS - 2, height: CS - 2, rx: 3, fill, stroke, "stroke-width": 2 })); return; }
    const s = CS / 4; const pts = [];
    // a staircase of 4 steps: "/" rises to the right, "\" to the left
    if (kind === "/") { pts.push([X, Y + CS]); for (let i = 0; i < 4; i++) { pts.push([X + i * s, Y + CS - (i + 1) * s], [X + (i + 1) * s, Y + CS - (i + 1) * s]); } pts.push([X + CS, Y + CS]); }
    else { pts.push([X + CS, Y + CS]); for (let i = 0; i < 4; i++) { pts.push([X + CS - i * s, Y + CS - (i + 1) * s], [X + CS - (i + 1) * s, Y + CS - (i + 1) * s]); } pts.push([X, Y + CS]); }
    g.appendChild(el("polygon", { points: pts.map((p) => p.join(",")).join(" "), fill, stroke, "stroke-width": 2 }));
  }
  function cubeCells(c, pos) { return c.cells.map(([dx, dy, k]) => [pos[0] + dx, pos[1] + dy, k]); }
  function outline(g, c, pos, cls, colour) {
    for (const [x, y] of cubeCells(c, pos)) {
      const [X, Y] = px(x, y);
      g.appendChild(el("rect", { x: X + 3, y: Y + 3, width: CS - 6, height: CS - 6, rx: 4, class: cls, stroke: colour, fill: colour, "data-cube": c.id }));
    }
  }
  function figure(g, pos, letter, label, colour) {
    const [X, Y] = px(pos[0], pos[1]);
    const cx = X + CS / 2;
    g.appendChild(el("circle", { cx, cy: Y + CS * 0.3, r: CS * 0.16, fill: colour }));
    g.appendChild(el("rect", { x: cx - CS * 0.2, y: Y + CS * 0.45, width: CS * 0.4, height: CS * 0.5, rx: 6, fill: colour }));
    g.appendChild(el("text", { x: cx, y: Y + CS * 0.82, "text-anchor": "middle", "font-size": 16, "font-weight": 700, fill: "#fff" }, letter));
    g.appendChild(el("text", { x: cx, y: Y - 4, "text-anchor": "middle", "font-size": 12, fill: "#1d2330", class: "figure-label" }, label));
  }

  function drawBoard() {
    if (!state || state.phase !== "play" || !state.puzzle) return;
    const svg = $("pz-board"), pz = state.puzzle;
    const W = pz.width * CS, H = pz.height * CS + WATER;
    svg.setAttribute("viewBox", `0 -16 ${W} ${H + 16}`);
    svg.setAttribute("width", W); svg.setAttribute("height", H + 16);
    svg.replaceChildren();
    const g = el("g");
    for (let x = 0; x < pz.width; x++) for (let y = 0; y < pz.height; y++) {
      const [X, Y] = px(x, y);
      g.appendChild(el("rect", { x: X, y: Y, width: CS, height: CS, fill: "none", stroke: "#e3e6ee" }));
    }
    g.appendChild(el("rect", { x: 0, y: pz.height * CS, width: W, height: WATER, fill: "#9cc7e8" }));
    g.appendChild(el("text", { x: 6, y: pz.height * CS + 15, "font-size": 12, fill: "#1d4f7a" }, t("camelot.play.water")));
    for (const [x, y, k] of pz.fixed) cell(g, x, y, k, "#8a8f99", "#5d626b");
    const board = state.board.cubes;
    const rl = state.robot_last || {};
    for (const [id, pos] of Object.entries(board)) {
      const c = cubeInfo(id); const cg = el("g", { class: "cube-on-board", "data-cube": id });
      for (const [x, y, k] of cubeCells(c, pos)) cell(cg, x, y, k, c.colour, "#1d2330");
      if (!(id in shownCubes) && rl.action === "good" && rl.cube === id) cg.classList.add("arrive");
      g.appendChild(cg);
    }
    figure(g, pz.knight, "K", t("camelot.play.knight"), "#2c3e75");
    figure(g, pz.princess, "P", t("camelot.play.princess"), "#b0307a");
    const r = state.turn === "robot" ? state.robot : null;
    if (r && r.cube && r.action === "correct" && board[r.cube]) outline(g, cubeInfo(r.cube), board[r.cube], "highlight", "#d1241a");
    if (r && r.cube && r.action === "good") outline(g, cubeInfo(r.cube), [r.x, r.y], "ghost robot-ghost", cubeInfo(r.cube).colour);
    if (canAct() && selected) {
      const at = hover || cursor;
      outline(g, cubeInfo(selected), at, "ghost preview", cubeInfo(selected).colour);
    }
    if (canAct() && selected && !hover) {  // the keyboard's square: where the cube's bottom-left goes
      const [X, Y] = px(cursor[0], cursor[1]);
      g.appendChild(el("rect", { x: X + 1, y: Y + 1, width: CS - 2, height: CS - 2, fill: "none", stroke: "#2357c6", "stroke-width": 2, "stroke-dasharray": "3 3", class: "cursor" }));
    }
    if (state.board.path && state.board.path.length) {
      const pts = state.board.path.map(([x, y]) => { const [X, Y] = px(x, y); return [X + CS / 2, Y + CS * 0.95].join(","); });
      g.appendChild(el("polyline", { points: pts.join(" "), fill: "none", stroke: "#1b7f3b", "stroke-width": 4, "stroke-dasharray": "2 6", class: "path" }));
    }
    for (let x = 0; x < pz.width; x++) for (let y = 0; y < pz.height; y++) {
      const [X, Y] = px(x, y);
      g.appendChild(el("rect", { x: X, y: Y, width: CS, height: CS, class: "cell-hit", "data-x": x, "data-y": y }));
    }
    svg.appendChild(g);
    svg.dataset.cursor = cursor.join(",");
    shownCubes = { ...board };
  }

  function shapeIcon(c) {
    const w = Math.max(...c.cells.map((q) => q[0])) + 1, h = Math.max(...c.cells.map((q) => q[1])) + 1, s = 22;
    const svg = el("svg", { width: w * s, height: h * s, viewBox: `0 0 ${w * CS} ${h * CS}` });
    const g = el("g");
    const saved = state.puzzle.height;
    // draw in the icon's own frame: height h
    state.puzzle.height = h;
    for (const [dx, dy, k] of c.cells) cell(g, dx, dy, k, c.colour, "#1d2330");
    state.puzzle.height = saved;
    svg.appendChild(g);
    return svg;
  }
  function drawTray() {
    const tray = $("pz-tray");
    const reserve = state.board.reserve;
    if (selected && !reserve.includes(selected)) selected = null;
    tray.replaceChildren(...reserve.map((id) => {
      const c = cubeInfo(id), i = state.puzzle.cubes.indexOf(c) + 1;
      const b = document.createElement("button");
      b.type = "button"; b.className = "tray-cube" + (id === selected ? " selected" : "");
      b.dataset.cube = id; b.draggable = false; b.disabled = !canAct();
      b.setAttribute("aria-label", t("camelot.play.cube_label", { cube: colour(c.name), key: i }));
      b.appendChild(shapeIcon(c));
      const l = document.createElement("span"); l.className = "label"; l.textContent = `${colour(c.name)} (${i})`;
      b.appendChild(l);
      b.addEventListener("click", () => { select(id); $("pz-board").focus(); });
      // drag and drop by pointer events (mouse, pen, touch): press on a cube, release it on a square
      b.addEventListener("pointerdown", (ev) => { if (canAct()) drag = { id, x0: ev.clientX, y0: ev.clientY, moved: false }; });
      return b;
    }));
    if (!reserve.length) tray.textContent = t("camelot.play.tray_empty");
    $("pz-skip").disabled = !canAct();
  }
  function canAct() { return !!state && state.phase === "play" && state.turn === "human" && !flags.pending && flags.connected && !doneMsg; }
  function select(id) { if (!canAct()) return; selected = id; error = ""; renderAll(); }

  function robotText() {
    if (state.phase !== "play") return "";
    if (state.turn === "robot" && state.robot) return line(state.robot.say_key, state.robot.say_params, state.robot.say);
    if (state.turn === "done") return t("camelot.say.solved");
    if (state.robot_last) return line(state.robot_last.text_key, state.robot_last.text_params, state.robot_last.text);
    if (state.iteration === 0) return t("camelot.play.hello");
    return t("camelot.play.your_turn");
  }
  function turnText() {
    if (state.turn === "robot") return t("camelot.turn.robot");
    if (state.turn === "done") return t("camelot.turn.solved");
    if (flags.pending) return t("camelot.turn.sending");
    return t("camelot.turn.human");
  }
  function roundName(i, prefix) {  // "Practice puzzle 1 of 2"; with prefix "camelot.intro.start_": "Start ..."
    const rounds = state.rounds, r = rounds[i];
    if (!r) return "";
    const same = rounds.filter((q) => q.practice === r.practice), k = same.indexOf(r) + 1;
    return t((prefix || "camelot.round.") + (r.practice ? "practice" : "study"), { k, n: same.length });
  }

  function renderIntro() {
    const i = state.round, r = state.rounds[i];
    $("intro-title").textContent = i === 0 ? t("camelot.intro.title") : t("camelot.intro.well_done");
    $("instructions").classList.toggle("hidden", i !== 0);
    const prev = state.results[state.results.length - 1];
    $("intro-result").classList.toggle("hidden", !prev);
    if (prev) $("intro-result").textContent = t("camelot.intro.result", { round: roundName(prev.round), title: prev.title, turns: prev.iterations });
    const nPractice = state.rounds.filter((q) => q.practice).length, nStudy = state.rounds.length - nPractice;
    const count = (kind, n) => t("camelot.count." + kind + (n === 1 ? ".one" : ".many"), { n });
    $("intro-plan").textContent = t("camelot.intro.plan", { practice: count("practice", nPractice), study: count("study", nStudy) });
    $("intro-limit").classList.toggle("hidden", state.turn_limit == null);
    if (state.turn_limit != null) $("intro-limit").textContent = t("camelot.intro.limit", { seconds: Math.round(state.turn_limit) });
    const afterPractice = prev && prev.practice && !r.practice;
    $("next-note").textContent = t(afterPractice ? "camelot.intro.next_counts" : "camelot.intro.next", { round: roundName(i) });
    $("begin").textContent = roundName(i, "camelot.intro.start_");
    $("begin").disabled = !!flags.pending || !flags.connected;
    if (!$("begin").disabled && document.activeElement !== $("begin")) $("begin").focus();
  }
  function renderPlay() {
    if (state.round !== lastRound) { lastRound = state.round; selected = null; hover = null; cursor = [0, 0]; shownCubes = {}; error = ""; }
    $("pz-title").textContent = roundName(state.round) + ": " + state.puzzle.title;
    drawBoard(); drawTray();
    const say = robotText();
    const box = $("pz-robot");
    box.replaceChildren();
    if (say) {
      const who = document.createElement("span"); who.className = "who";
      who.textContent = state.turn === "robot" || state.robot_last ? t("camelot.play.robot_says") : "";
      box.append(who, document.createTextNode(say));
    }
    $("pz-error").textContent = error;
    $("pz-hint").textContent = selected ? t("camelot.play.hint_picked", { cube: colour(cubeInfo(selected).name) }) : t("camelot.play.hint");
    tick();
  }
  function renderAll() {
    if (!state) return;
    const phase = doneMsg ? "done" : state.phase;
    $("intro").classList.toggle("hidden", phase !== "intro");
    $("play").classList.toggle("hidden", phase !== "play");
    $("pz-done").classList.toggle("hidden", phase !== "done");
    if (phase === "intro") renderIntro();
    else if (phase === "play") renderPlay();
    else renderDone();
  }
  function secs(s) { const m = Math.floor(s / 60), rest = (s - 60 * m).toFixed(0); return m ? t("camelot.mins_secs", { m, s: rest }) : t("camelot.secs", { s: rest }); }
  function renderDone() {
    const rows = (doneMsg ? doneMsg.puzzles : state.results) || [];
    const table = document.createElement("table");
    const head = document.createElement("thead"), hr = document.createElement("tr");
    for (const k of ["camelot.done.puzzle", "camelot.done.turns", "camelot.done.time"]) { const th = document.createElement("th"); th.textContent = t(k); hr.appendChild(th); }
    head.appendChild(hr); table.appendChild(head);
    const tb = document.createElement("tbody");
    for (const r of rows) {
      const tr = document.createElement("tr");
      for (const v of [roundName(r.round), String(r.iterations), secs(r.measured_time)]) { const td = document.createElement("td"); td.textContent = v; tr.appendChild(td); }
      tb.appendChild(tr);
    }
    table.appendChild(tb);
    $("pz-results").replaceChildren(table);
  }

  function place(id, x, y) {
    if (!canAct() || !id) return;
    error = "";
    if (send({ type: "place", cube: id, x, y })) { flags.pending = true; renderAll(); }
  }
  function skip() { if (canAct() && send({ type: "skip" })) { flags.pending = true; selected = null; error = ""; renderAll(); } }
  function cellAt(ev) {
    if (!state || state.phase !== "play" || !state.puzzle) return null;
    const svg = $("pz-board"), pt = svg.createSVGPoint();
    pt.x = ev.clientX; pt.y = ev.clientY;
    const p = pt.matrixTransform(svg.getScreenCTM().inverse());
    const x = Math.floor(p.x / CS), y = state.puzzle.height - 1 - Math.floor(p.y / CS);
    if (x < 0 || y < 0 || x >= state.puzzle.width || y >= state.puzzle.height) return null;
    return [x, y];
  }

  function init(sendFn) {
    send = sendFn;
    const svg = $("pz-board");
    svg.addEventListener("click", (ev) => { const c = cellAt(ev); if (c && selected) { cursor = c; place(selected, c[0], c[1]); } });
    svg.addEventListener("mousemove", (ev) => { const c = cellAt(ev); if (selected && c && (!hover || c[0] !== hover[0] || c[1] !== hover[1])) { hover = c; drawBoard(); } });
    svg.addEventListener("mouseleave", () => { if (hover) { hover = null; drawBoard(); } });
    document.addEventListener("pointermove", (ev) => {
      if (!drag) return;
      if (!drag.moved && Math.hypot(ev.clientX - drag.x0, ev.clientY - drag.y0) < 6) return;
      if (!drag.moved) { drag.moved = true; selected = drag.id; error = ""; for (const o of $("pz-tray").children) o.classList.toggle("selected", o.dataset.cube === drag.id); }
      ev.preventDefault();
      const c = cellAt(ev);
      if (String(c) !== String(hover)) { hover = c; drawBoard(); }
    });
    document.addEventListener("pointerup", (ev) => {
      const d = drag; drag = null;
      if (!d || !d.moved) return;  // a plain click: the button's click handler picks the cube
      const c = cellAt(ev);
      hover = null;
      if (c) place(d.id, c[0], c[1]); else renderAll();
    });
    $("pz-skip").addEventListener("click", skip);
    $("begin").addEventListener("click", () => { if (send({ type: "begin" })) { flags.pending = true; renderAll(); } });
    document.addEventListener("keydown", (ev) => {
      if (!state || state.phase !== "play") return;
      const k = ev.key;
      if (k === "w" || k === "W") { ev.preventDefault(); skip(); return; }
      if (/^[1-5]$/.test(k)) {
        const c = state.puzzle.cubes[Number(k) - 1];
        if (c && state.board.reserve.includes(c.id)) { ev.preventDefault(); select(c.id); $("pz-board").focus(); }
        return;
      }
      const moves = { ArrowLeft: [-1, 0], ArrowRight: [1, 0], ArrowUp: [0, 1], ArrowDown: [0, -1] };
      if (moves[k]) {
        ev.preventDefault(); hover = null;
        cursor = [Math.max(0, Math.min(state.puzzle.width - 1, cursor[0] + moves[k][0])), Math.max(0, Math.min(state.puzzle.height - 1, cursor[1] + moves[k][1]))];
        drawBoard(); return;
      }
      if (k === "Enter" && document.activeElement === $("pz-board") && selected) { ev.preventDefault(); place(selected, cursor[0], cursor[1]); }
    });
  }
  function render(s, f) {
    const boardChanged = !state || JSON.stringify((state.board || {}).cubes) !== JSON.stringify((s.board || {}).cubes) || state.turn !== s.turn;
    if (boardChanged) error = "";
    state = s; flags = f;
    turnLeft = s.phase === "play" && s.turn === "human" && typeof s.turn_left === "number" ? s.turn_left : null;
    turnLeftAt = performance.now();
    renderAll();
  }
  function tick() {
    if (!state || state.phase !== "play" || doneMsg) return;
    let text = turnText();
    if (turnLeft !== null && state.turn === "human" && !flags.pending) {  // in the study's language
      const left = Math.max(0, turnLeft - (performance.now() - turnLeftAt) / 1000);
      text = t("camelot.turn.left", { turn: text, seconds: Math.ceil(left) });
    }
    $("pz-turn").textContent = text;
    $("pz-turn").className = "pz-turn " + state.turn;
  }
  function showError(m) { error = typeof m === "string" ? m : line(m.key, m.params, i18n.reason(m)); flags.pending = false; renderAll(); }
  function done(m) { doneMsg = m; renderAll(); }
  return { init, render, tick, error: showError, done };
})();
