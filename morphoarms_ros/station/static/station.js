// MorphoArms operator station: draws /api/events snapshots. No libraries, nothing remote.
"use strict";
(function () {
  const params = new URLSearchParams(location.search);
  if (params.get("token")) {
    sessionStorage.setItem("station-token", params.get("token"));
    history.replaceState(null, "", location.pathname);  // keep the token out of the address bar
  }
  const token = sessionStorage.getItem("station-token") || "";
  const headers = token ? {"X-Station-Token": token} : {};
  const $ = (id) => document.getElementById(id);
  // Text from the robot (reasons, command words, port names) never becomes markup.
  const esc = (value) => String(value).replace(/[&<>"']/g, (c) => `&#${c.charCodeAt(0)};`);
  // Markup is rebuilt only when it differs from what the element shows: the link and the
  // decisions stay the same through most of the 30 snapshots a second.
  const shown = {};
  const showHTML = (id, html) => { if (shown[id] !== html) { shown[id] = html; $(id).innerHTML = html; } };
  const SVG = "http://www.w3.org/2000/svg";
  const LIMB_COLOURS = {front: "#d8572a", right: "#3a78d8", back: "#5a9a32", left: "#9b4dca"};

  // What the page has shown, for people and for the browser tests.
  const station = window.station = {
    model: null, snapshot: null, events: 0, authorized: false,
    rendered: {joints: {}, stamp: 0, base: [0, 0, 0, 0]},
    crossings: {left: 0, right: 0}, beyond: {left: false, right: false},
    arrivals: {},  // recognised command number -> {latency (s), stamp}
  };

  // ---------------------------------------------------------------- 3D view
  const canvas = $("robot3d"), ctx = canvas.getContext("2d");
  const DEFAULT_VIEW = {azimuth: -2.3, elevation: 0.45, distance: 1.9};
  const camera = Object.assign({focal: 620}, DEFAULT_VIEW);
  const trail = [];  // the body's path on the ground (world frame)
  let drag = null;
  canvas.addEventListener("mousedown", (e) => { drag = [e.clientX, e.clientY]; });
  window.addEventListener("mouseup", () => { drag = null; });
  window.addEventListener("mousemove", (e) => {
    if (!drag) return;
    camera.azimuth -= (e.clientX - drag[0]) * 0.01;
    camera.elevation = Math.max(0.05, Math.min(1.5, camera.elevation + (e.clientY - drag[1]) * 0.01));
    drag = [e.clientX, e.clientY];
    draw3d();
  });
  document.getElementById("view-seat").addEventListener("click", () => viewFromOperatorSeat());
  document.getElementById("view-reset").addEventListener("click", () => { Object.assign(camera, DEFAULT_VIEW); draw3d(); });
  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    camera.distance = Math.max(0.6, Math.min(8, camera.distance * (e.deltaY > 0 ? 1.1 : 0.9)));
    draw3d();
  });

  const matMul = (a, b) => a.map((row) => [0, 1, 2].map((j) => row[0] * b[0][j] + row[1] * b[1][j] + row[2] * b[2][j]));
  const apply = (m, v) => m.map((row) => row[0] * v[0] + row[1] * v[1] + row[2] * v[2]);
  function rpyMatrix([r, p, y]) {
    const cr = Math.cos(r), sr = Math.sin(r), cp = Math.cos(p), sp = Math.sin(p), cy = Math.cos(y), sy = Math.sin(y);
    return [[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr]];
  }
  function axisAngle(axis, q) {
    const n = Math.hypot(...axis) || 1, [x, y, z] = axis.map((a) => a / n);
    const c = Math.cos(q), s = Math.sin(q), t = 1 - c;
    return [[t * x * x + c, t * x * y - s * z, t * x * z + s * y],
            [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
            [t * x * z - s * y, t * y * z + s * x, t * z * z + c]];
  }
  function jointValue(joint, angles) {
    if (joint.mimic) return (angles[joint.mimic.joint] || 0) * joint.mimic.multiplier + joint.mimic.offset;
    return angles[joint.name] || 0;
  }
  // Every link's frame in the world: the URDF's forward kinematics (robot_model.py does the same).
  function forward(tree, angles, base) {
    const frames = {};
    frames[tree.root] = {rot: rpyMatrix([0, 0, base[3]]), pos: base.slice(0, 3)};
    for (const joint of tree.joints) {
      const parent = frames[joint.parent];
      let pos = apply(parent.rot, joint.xyz).map((d, i) => parent.pos[i] + d);
      let rot = matMul(parent.rot, rpyMatrix(joint.rpy));
      const q = jointValue(joint, angles);
      if (joint.type === "revolute" || joint.type === "continuous") rot = matMul(rot, axisAngle(joint.axis, q));
      else if (joint.type === "prismatic") pos = apply(rot, joint.axis).map((d, i) => pos[i] + d * q);
      frames[joint.child] = {rot, pos};
    }
    return frames;
  }
  function project(p, target) {
    const ca = Math.cos(camera.azimuth), sa = Math.sin(camera.azimuth);
    const ce = Math.cos(camera.elevation), se = Math.sin(camera.elevation);
    const x = p[0] - target[0], y = p[1] - target[1], z = p[2] - target[2];
    const right = -sa * x + ca * y;
    const depthIn = ca * x + sa * y;
    const up = -se * depthIn + ce * z;
    const depth = camera.distance + ce * depthIn + se * z;
    const scale = camera.focal / Math.max(0.05, depth);
    return [canvas.width / 2 - right * scale, canvas.height * 0.55 - up * scale, depth];
  }
  function line(a, b, colour, width) {
    ctx.strokeStyle = colour; ctx.lineWidth = width;
    ctx.beginPath(); ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0], b[1]); ctx.stroke();
  }
  function limbOf(name) { return (name.match(/^(front|right|back|left)_/) || [])[1]; }
  const addv = (a, b) => a.map((v, i) => v + b[i]);
  const subv = (a, b) => a.map((v, i) => v - b[i]);
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];

  // Solid shapes: each a list of faces (world points) with a colour; drawn far to near.
  function shapeFaces(shape, frame, colour) {
    const rot = matMul(frame.rot, rpyMatrix(shape.rpy));
    const at = addv(frame.pos, apply(frame.rot, shape.xyz));
    const world = (p) => addv(at, apply(rot, p));
    if (shape.type === "sphere") return [{sphere: world([0, 0, 0]), radius: shape.size[0], colour}];
    let rings;
    if (shape.type === "box") {
      const [x, y, z] = shape.size.map((v) => v / 2);
      rings = [[[-x, -y, -z], [x, -y, -z], [x, y, -z], [-x, y, -z]], [[-x, -y, z], [x, -y, z], [x, y, z], [-x, y, z]]];
    } else {  // cylinder along its local z
      const [r, l] = shape.size, n = 12;
      rings = [-l / 2, l / 2].map((z) => Array.from({length: n}, (_, i) =>
        [r * Math.cos(2 * Math.PI * i / n), r * Math.sin(2 * Math.PI * i / n), z]));
    }
    const [bottom, top] = rings.map((ring) => ring.map(world));
    const faces = [{points: bottom, colour}, {points: top, colour}];
    bottom.forEach((p, i) => { const j = (i + 1) % bottom.length;
      faces.push({points: [p, bottom[j], top[j], top[i]], colour}); });
    return faces;
  }
  function drawFaces(faces, target) {
    const light = [0.4, 0.3, 0.87];
    faces.map((f) => {
      if (f.sphere) { const p = project(f.sphere, target); return {f, depth: p[2], p}; }
      const pts = f.points.map((q) => project(q, target));
      return {f, pts, depth: pts.reduce((d, q) => d + q[2], 0) / pts.length};
    }).sort((a, b) => b.depth - a.depth).forEach(({f, pts, p}) => {
      ctx.fillStyle = f.colour; ctx.strokeStyle = "rgba(20,25,35,0.25)"; ctx.lineWidth = 0.5;
      if (f.sphere) {
        ctx.beginPath(); ctx.arc(p[0], p[1], Math.max(2, f.radius * camera.focal / p[2]), 0, 2 * Math.PI);
        ctx.fill(); ctx.stroke(); return;
      }
      const n = cross(subv(f.points[1], f.points[0]), subv(f.points[2], f.points[0]));
      const len = Math.hypot(...n) || 1, shade = 0.55 + 0.45 * Math.abs((n[0] * light[0] + n[1] * light[1] + n[2] * light[2]) / len);
      ctx.globalAlpha = f.alpha || 1;
      ctx.fillStyle = shadeColour(f.colour, shade);
      ctx.beginPath(); pts.forEach((q, i) => (i ? ctx.lineTo(q[0], q[1]) : ctx.moveTo(q[0], q[1])));
      ctx.closePath(); ctx.fill(); ctx.stroke();
      ctx.globalAlpha = 1;
    });
  }
  function shadeColour(hex, k) {
    const v = parseInt(hex.slice(1), 16), r = (v >> 16) & 255, g = (v >> 8) & 255, b = v & 255;
    return `rgb(${Math.round(r * k)},${Math.round(g * k)},${Math.round(b * k)})`;
  }
  function viewFromOperatorSeat() {
    // The operator sits opposite the robot's front (mirror: true), looking at it.
    const snap = station.snapshot, yaw = snap && snap.body ? snap.body.yaw : 0;
    Object.assign(camera, {azimuth: yaw + Math.PI, elevation: 0.3, distance: 1.6});
    draw3d();
  }

  function draw3d() {
    const model = station.model, snap = station.snapshot;
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    if (!model) return;
    if (!snap || !snap.joints.source) {  // no joint ever arrived: draw no made-up pose
      ctx.fillStyle = "#667"; ctx.font = "18px system-ui";
      ctx.fillText("waiting for the robot", canvas.width / 2 - 90, canvas.height / 2);
      station.rendered = {joints: {}, stamp: 0, base: [0, 0, 0, 0], frames: {}};
      return;
    }
    const angles = snap ? snap.joints.positions : {};
    const body = snap && snap.body ? snap.body : {position: [0, 0, 0], yaw: 0};
    const base = [body.position[0], body.position[1], body.position[2], body.yaw];
    const frames = forward(model.robot, angles, base);
    const target = [base[0], base[1], Math.max(0, base[2] - 0.1)];
    // A grid fixed in the world (10 cm, every metre darker), so walking shows against it,
    // and the world's axes at its origin (x red, y green, z blue).
    const gx = Math.round(base[0] * 10) / 10, gy = Math.round(base[1] * 10) / 10;
    for (let i = -12; i <= 12; i++) {
      const x = gx + i / 10, y = gy + i / 10;
      line(project([x, gy - 1.2, 0], target), project([x, gy + 1.2, 0], target), Math.abs(Math.round(x * 10) % 10) === 0 ? "#b9c1cc" : "#dde2e8", 1);
      line(project([gx - 1.2, y, 0], target), project([gx + 1.2, y, 0], target), Math.abs(Math.round(y * 10) % 10) === 0 ? "#b9c1cc" : "#dde2e8", 1);
    }
    [[[0.25, 0, 0], "#d33"], [[0, 0.25, 0], "#3a3"], [[0, 0, 0.25], "#33d"]].forEach(([axis, c]) =>
      line(project([0, 0, 0], target), project(axis, target), c, 2));
    // The body's trail on the ground.
    const last = trail[trail.length - 1];
    if (!last || Math.hypot(base[0] - last[0], base[1] - last[1]) > 0.005) { trail.push([base[0], base[1]]); if (trail.length > 2000) trail.shift(); }
    ctx.strokeStyle = "rgba(58,120,216,0.6)"; ctx.lineWidth = 2; ctx.beginPath();
    trail.forEach((q, i) => { const p = project([q[0], q[1], 0], target); i ? ctx.lineTo(p[0], p[1]) : ctx.moveTo(p[0], p[1]); });
    ctx.stroke();
    const faces = [];
    const scene = model.scene;
    if (scene && snap && snap.ball) {  // the task scene is known when the twin runs: the box as a box
      const [bx, by] = scene.box.xy, h = scene.box.inner / 2, top = scene.box.height;
      const c = [[-h, -h], [h, -h], [h, h], [-h, h]].map(([x, y]) => [bx + x, by + y]);
      faces.push({points: c.map(([x, y]) => [x, y, 0]), colour: "#8a6a3a", alpha: 0.9});
      c.forEach((p, i) => { const q = c[(i + 1) % 4];
        faces.push({points: [[p[0], p[1], 0], [q[0], q[1], 0], [q[0], q[1], top], [p[0], p[1], top]], colour: "#b08850", alpha: 0.55}); });
      faces.push({sphere: snap.ball.position, radius: scene.ball.radius, colour: "#c8dc2a"});
    }
    for (const shape of model.robot.shapes || []) {
      const frame = frames[shape.link];
      if (frame) faces.push(...shapeFaces(shape, frame, LIMB_COLOURS[limbOf(shape.link)] || "#5a6478"));
    }
    drawFaces(faces, target);
    // Segments: each joint from its parent link's origin to its own, painted far to near.
    const segments = [];
    for (const joint of model.robot.joints) {
      segments.push([frames[joint.parent].pos, frames[joint.child].pos, limbOf(joint.name)]);
    }
    for (const tip of model.robot.tips) {
      const f = frames[tip.link];
      if (f) segments.push([f.pos, apply(f.rot, tip.to).map((d, i) => f.pos[i] + d), limbOf(tip.link)]);
    }
    const shoulders = model.robot.joints.filter((j) => j.parent === model.robot.root && limbOf(j.name))
      .map((j) => project(frames[j.child].pos, target));
    if (shoulders.length > 2 && !(model.robot.shapes || []).length) {  // the body disk through the shoulder joints
      ctx.fillStyle = "rgba(60,70,90,0.25)"; ctx.beginPath();
      shoulders.forEach((p, i) => (i ? ctx.lineTo(p[0], p[1]) : ctx.moveTo(p[0], p[1])));
      ctx.closePath(); ctx.fill();
    }
    const solid = (model.robot.shapes || []).length > 0;
    segments.map(([a, b, limb]) => [project(a, target), project(b, target), limb])
      .sort((s, t) => (t[0][2] + t[1][2]) - (s[0][2] + s[1][2]))
      .forEach(([a, b, limb]) => {
        line(a, b, solid ? "rgba(29,35,48,0.55)" : LIMB_COLOURS[limb] || "#444", solid ? 1.5 : 5);
        ctx.fillStyle = "#1d2330"; ctx.beginPath(); ctx.arc(b[0], b[1], solid ? 2 : 3, 0, 2 * Math.PI); ctx.fill();
      });
    // The front marker, drawn last so that no leg hides it: an arrow from the body centre
    // along the body's heading, above the body.
    const lift = base[2] + 0.12, dir = [Math.cos(base[3]), Math.sin(base[3])];
    const from = project([base[0], base[1], lift], target), to = project([base[0] + 0.3 * dir[0], base[1] + 0.3 * dir[1], lift], target);
    line(from, to, "#d8572a", 3);
    const ang = Math.atan2(to[1] - from[1], to[0] - from[0]);
    ctx.fillStyle = "#d8572a"; ctx.beginPath(); ctx.moveTo(to[0], to[1]);
    ctx.lineTo(to[0] - 10 * Math.cos(ang - 0.4), to[1] - 10 * Math.sin(ang - 0.4));
    ctx.lineTo(to[0] - 10 * Math.cos(ang + 0.4), to[1] - 10 * Math.sin(ang + 0.4)); ctx.fill();
    ctx.font = "bold 12px system-ui"; ctx.fillText("front", to[0] + 6, to[1] - 4);
    station.rendered = {joints: Object.assign({}, angles), stamp: snap ? snap.joints.stamp : 0, base,
                        frames: Object.fromEntries(Object.entries(frames).map(([k, v]) => [k, v.pos]))};
  }

  function jointTable(snap) {
    const rows = [];
    const angles = snap.joints.positions;
    for (const limb of ["front", "right", "back", "left"]) {
      const cells = ["shoulder", "upper_arm", "forearm", "gripper"].map((k) => {
        const v = angles[`${limb}_${k}`];
        return `<td>${v === undefined ? "–" : (v * 180 / Math.PI).toFixed(1) + "°"}</td>`;
      });
      rows.push(`<tr><td><b>${limb}</b></td>${cells.join("")}</tr>`);
    }
    showHTML("joint-table", "<tr><td></td><td>shoulder</td><td>upper arm</td><td>forearm</td><td>gripper</td></tr>" + rows.join(""));
    $("joints-source").textContent = snap.joints.source
      ? `joints from /${snap.joints.source}` + (snap.body ? `, body from ${snap.body.source === "twin" ? "/twin/body_pose" : "/body_pose"}` : "")
        + (snap.joints.source === "joint_commands" && snap.link ? " (the goals: no /joint_states from the bridge for over 1 s)" : "")
      : "waiting for the robot";
  }

  // ---------------------------------------------------------------- joysticks
  function el(name, attrs, text) {
    const node = document.createElementNS(SVG, name);
    for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
    if (text !== undefined) node.textContent = text;
    return node;
  }
  const joy = {};
  function buildJoystick(hand) {
    const g = station.model.gestures, svg = $(`joystick-${hand}`);
    const scale = 80 / g.threshold;  // the threshold circle has a radius of 80 px
    svg.innerHTML = "";
    svg.append(el("line", {x1: -110, y1: 0, x2: 110, y2: 0, stroke: "#ccd", id: `axis-${hand}-y`}),
               el("line", {x1: 0, y1: -110, x2: 0, y2: 110, stroke: "#ccd", id: `axis-${hand}-x`}),
               el("circle", {r: 80, fill: "none", stroke: "#c44", "stroke-dasharray": "5 4"}),
               el("circle", {r: g.release * scale, fill: "none", stroke: "#4a4"}));
    const labels = el("g", {"font-size": 10, "text-anchor": "middle", fill: "#556", id: `labels-${hand}`});
    const zbar = el("rect", {x: 104, y: 0, width: 8, height: 0, fill: "#3a78d8"});
    const hold = el("circle", {r: 12, fill: "none", stroke: "#e09a00", "stroke-width": 4,
                               "stroke-dasharray": `0 ${2 * Math.PI * 12}`, transform: "rotate(-90)"});
    const dot = el("g", {});
    dot.append(hold, el("circle", {r: 6, fill: "#1d2330"}));
    svg.append(labels, el("line", {x1: 100, y1: -80, x2: 116, y2: -80, stroke: "#c44"}),
               el("line", {x1: 100, y1: 80, x2: 116, y2: 80, stroke: "#c44"}), zbar, dot);
    joy[hand] = {svg, scale, dot, hold, zbar, labels};
  }
  function drawBindings(mode) {
    const sheet = station.model.gestures.bindings[mode] || {};
    $("sheet-mode").textContent = mode;
    const arrows = (s) => s[2] > 0 ? "⤒ up" : s[2] < 0 ? "⤓ down" : s[1] > 0 ? "↑" : s[1] < 0 ? "↓" : s[0] > 0 ? "→" : "←";
    $("binding-sheet").innerHTML = '<div class="sheet">' + ["left", "right"].map((hand) =>
      `<table><tr><td colspan="2">${hand} hand</td></tr>` +
      (sheet[hand] || []).map((b) => `<tr><td>${arrows(b.screen)}</td><td>${esc(b.command)}</td></tr>`).join("") +
      "</table>").join("") + "</div>";
    for (const hand of ["left", "right"]) {
      const labels = joy[hand].labels;
      labels.innerHTML = "";
      for (const b of sheet[hand] || []) {
        const [sx, sy, sz] = b.screen;
        const x = sz ? 96 : sx * 116, y = sz ? -sz * 100 : -sy * 96 + 3;
        const anchor = sz ? "end" : sx > 0 ? "end" : sx < 0 ? "start" : "middle";
        labels.append(el("text", {x, y, "text-anchor": anchor, "data-command": b.command},
                         b.command.replace("_", " ")));
      }
    }
  }
  function drawHand(hand, h) {
    const g = station.model.gestures, j = joy[hand];
    const [dx, dy, dz] = h.displacement;
    const right = g.mirror ? dy : -dy;  // displacement is after mirroring; draw it as the hand moved
    j.dot.setAttribute("transform", `translate(${Math.max(-115, Math.min(115, right * j.scale))},${Math.max(-115, Math.min(115, -dx * j.scale))})`);
    j.hold.setAttribute("stroke-dasharray", `${h.hold * 2 * Math.PI * 12} ${2 * Math.PI * 12}`);
    const z = Math.max(-115, Math.min(115, dz * j.scale));
    j.zbar.setAttribute("y", Math.min(0, -z)); j.zbar.setAttribute("height", Math.abs(z));
    const mags = [Math.abs(dx), Math.abs(dy), Math.abs(dz)], big = Math.max(...mags);
    // The dominant axis is worth showing only once the hand is out of the release circle.
    const dominant = big > g.release ? "xyz"[mags.indexOf(big)] : "";
    $(`axis-${hand}-x`).setAttribute("stroke", dominant === "x" ? "#e09a00" : "#ccd");
    $(`axis-${hand}-y`).setAttribute("stroke", dominant === "y" ? "#e09a00" : "#ccd");
    j.zbar.setAttribute("fill", dominant === "z" ? "#e09a00" : "#3a78d8");
    const beyond = big > g.threshold;
    if (beyond && !station.beyond[hand]) station.crossings[hand] += 1;
    station.beyond[hand] = beyond;
    j.svg.dataset.beyond = beyond; j.svg.dataset.crossings = station.crossings[hand];
    j.svg.dataset.dominant = dominant; j.svg.dataset.reach = big.toFixed(4);
    const status = $(`hand-${hand}-status`);
    const [text, cls] = h.lost ? ["lost", "bad"] : !h.calibrated ? ["calibrating", "warn"]
      : h.firing ? [`holding ${h.candidate || ""} ${Math.round(h.hold * 100)}%`, "warn"]
      : h.armed ? ["armed", "good"] : ["disarmed: return to centre", "warn"];
    status.textContent = text; status.className = `badge ${cls}`;
  }

  // ---------------------------------------------------------------- panels
  // ---------------------------------------------------------------- ages
  // Every value carries the age the station measured, plus the time since this page got
  // it (so a silent station ages everything too). Past its threshold a panel goes stale.
  function ageNow(age) {
    return age === null || age === undefined ? null : age + (performance.now() - station.arrived) / 1000;
  }
  function ageText(age) {
    if (age === null) return "never";
    return age < 1 ? `${Math.round(age * 1000)} ms ago` : `${age.toFixed(1)} s ago`;
  }
  function markPanel(id, ageId, age, limit) {
    const now = ageNow(age), stale = now === null || now > limit;
    $(id).classList.toggle("stale", stale);
    $(id).dataset.stale = stale;
    $(ageId).textContent = now === null ? "no data yet" : stale ? `stale: ${ageText(now)}` : ageText(now);
    return stale;
  }
  function drawAges() {
    const snap = station.snapshot;
    if (!snap) return;
    const limits = snap.stale_after;
    const gaitStale = markPanel("gait-panel", "gait-age", snap.gait ? snap.gait.age : null, limits.gait);
    const linkStale = markPanel("link-panel", "link-age", snap.link ? snap.link.age : null, limits.link);
    const handAges = ["left", "right"].map((h) => snap.hands[h].age).filter((a) => a !== null);
    markPanel("hands-panel", "hands-age", handAges.length ? Math.min(...handAges) : null, limits.hands);
    for (const hand of ["left", "right"]) {
      const age = ageNow(snap.hands[hand].age);
      if (age === null || age > limits.hands) {
        const status = $(`hand-${hand}-status`);
        status.textContent = age === null ? "no data" : `stale: ${ageText(age)}`;
        status.className = "badge stale";
      }
    }
    // The 3D view is as fresh as the source of its joints.
    const jointsLimit = snap.joints.source === "joint_states" ? limits.link : limits.gait;
    const jointsStale = markPanel("view", "joints-age", snap.joints.age, jointsLimit);
    const state = $("link-state");
    if (snap.link && linkStale) {
      state.textContent = `stale (${ageText(ageNow(snap.link.age))})`; state.className = "stale";
      $("torque-state").textContent = `${snap.link.torque.state}?`; $("torque-state").className = "stale";  // not heard lately
    } else {
      $("torque-state").className = "";
    }
    const busy = $("busy");
    if (snap.gait && gaitStale) { busy.textContent = `stale: ${ageText(ageNow(snap.gait.age))}`; busy.className = "badge stale"; }
    station.stale = {gait: gaitStale, link: linkStale, joints: jointsStale};
  }

  function drawGait(gait) {
    $("waiting").hidden = !station.snapshot.waiting;
    if (!gait) { $("busy").textContent = "waiting for the robot"; $("busy").className = "badge warn"; return; }
    $("mode").textContent = gait.mode;
    const busy = $("busy");
    busy.textContent = gait.busy ? "busy" : "idle"; busy.className = `badge ${gait.busy ? "warn" : "good"}`;
    $("primitive").textContent = gait.primitive || "nothing";
    $("progress").style.width = `${Math.round((gait.busy ? gait.progress : 0) * 100)}%`;
    $("btn-gait-type").disabled = !station.canPress || gait.busy;
    $("last-command").textContent = gait.last_command || "none";
    const result = $("last-result");
    if (gait.last_command) {
      result.textContent = gait.last_accepted ? "accepted" : `rejected: ${gait.last_reason}`;
      result.className = `badge ${gait.last_accepted ? "good" : "bad"}`;
    }
    $("btn-mode").textContent = gait.mode === "manipulation" ? "Switch to locomotion" : "Switch to manipulation";
    $("btn-mode").dataset.target = gait.mode === "manipulation" ? "locomotion" : "manipulation";
    if (gait.mode !== station.sheetMode && gait.mode !== "transition") { station.sheetMode = gait.mode; drawBindings(gait.mode); }
  }
  function drawDecisions(decisions) {
    showHTML("decisions", decisions.map((d) =>
      `<li class="${d.accepted ? "accepted" : "rejected"}" data-reason="${esc(d.reason)}">${esc(d.command)}: ` +
      `${d.accepted ? "accepted" : "rejected, " + esc(d.reason)}</li>`).join(""));
  }
  function drawRecognised(list) {
    if (!list.length) return;
    const now = Date.now() / 1000;
    for (const r of list) {
      if (!(r.number in station.arrivals)) station.arrivals[r.number] = {latency: now - r.stamp, stamp: r.stamp};
    }
    const numbers = Object.keys(station.arrivals);  // bounded: a long session keeps the last 5000
    if (numbers.length > 5000) for (const n of numbers.slice(0, numbers.length - 5000)) delete station.arrivals[n];
    const r = list[0];
    $("recognised").textContent = `${r.command} (${r.hand} hand, ${r.mode})`;
  }
  function drawIgnored(list) {
    const latest = list && list[0];
    $("ignored").textContent = latest ? `ignored: ${latest.reason} (${latest.hand} hand ${latest.direction}, ${list.length} so far)` : "";
    $("ignored").dataset.count = latest ? latest.number : 0;
  }
  function drawTorque(link) {
    const torque = link ? link.torque : {state: "unknown", why: "no link yet"};
    $("torque-state").textContent = torque.state;
    $("torque-state").title = torque.why;
    // Offer torque off only where the firmware has it (morphogear's has no such command).
    $("btn-torque-off").hidden = !(link && link.torque_off);
  }
  function drawGaitTypes(types) {
    const box = $("gait-type"), select = $("gait-type-choice");
    if (!types || !types.choices || !types.choices.length) { box.hidden = true; return; }
    box.hidden = false;
    const key = types.choices.join(",");
    if (select.dataset.key !== key) {
      select.innerHTML = types.choices.map((c) => `<option value="${esc(c)}">${esc(c)}</option>`).join("");
      select.dataset.key = key;
      if (types.value) select.value = types.value;
    }
    if (types.value !== station.gaitType) { station.gaitType = types.value; if (types.value) select.value = types.value; }
    box.title = `${types.parameter} on gait_node: ${types.value || "?"}`;
  }
  function drawLink(link) {
    const state = $("link-state");
    if (!link) { state.textContent = "waiting for the bridge"; state.className = ""; showHTML("link", ""); return; }
    state.textContent = link.state;
    state.className = link.state === "disconnected" ? "bad-text" : "";
    const loads = Object.entries(link.upper_arm_loads || {}).map(([k, v]) => `${k.split("_")[0]} ${v === null ? "–" : v.toFixed(2)}`).join(", ");
    const rows = [["profile", link.profile], ["port", link.port], ["state", link.state],
      ["frames/s", link.frames_per_s.toFixed(1)], ["errors", `${link.errors} (missing ${link.replies_missing}, checksum ${link.checksum_errors})`],
      ["reconnects", link.reconnects], ["state changes seen", link.changes], ["goals refused", link.goals_rejected],
      ["round trip", link.round_trip_ms === null ? "–" : link.round_trip_ms.toFixed(1) + " ms"],
      ["upper-arm loads", loads || "–"]];
    showHTML("link", rows.map(([k, v]) => `<tr><td>${k}</td><td>${esc(v)}</td></tr>`).join(""));
  }

  function update(snap) {
    station.snapshot = snap;
    station.arrived = performance.now();
    station.events += 1;
    draw3d();
    jointTable(snap);
    for (const hand of ["left", "right"]) drawHand(hand, snap.hands[hand]);
    drawGait(snap.gait);
    drawDecisions(snap.decisions);
    drawRecognised(snap.recognised);
    drawIgnored(snap.ignored);
    drawLink(snap.link);
    drawTorque(snap.link);
    drawGaitTypes(snap.gait_types);
    drawAges();
  }
  setInterval(drawAges, 250);

  // ---------------------------------------------------------------- buttons
  const ACTIONS = {
    "stop": {path: "stop", body: () => ({}), confirm: null},  // never asks: it must act at once
    "gait-type": {path: "gait_type", body: () => ({type: $("gait-type-choice").value}), confirm: null},
    "calibrate": {path: "calibrate", body: () => ({hand: "both"}), confirm: null},
    "mode": {path: "mode", body: () => ({mode: $("btn-mode").dataset.target || "manipulation"}),
             confirm: () => `Switch to ${$("btn-mode").dataset.target || "manipulation"}? The robot will move its limbs.`},
    "torque-off": {path: "torque", body: () => ({on: false}),
                   confirm: () => "Turn the servos' torque off? The robot goes limp and may sag or fall."},
    "torque-on": {path: "torque", body: () => ({on: true}),
                  confirm: () => "Turn the servos' torque on? The limbs will move to their goals."},
  };
  function post(action) {
    const spec = ACTIONS[action];
    $("action-result").textContent = `${action}: waiting…`;
    fetch(`/api/${spec.path}`, {method: "POST", headers: Object.assign({"Content-Type": "application/json"}, headers),
                               body: JSON.stringify(spec.body())})
      .then((r) => r.json().catch(() => ({ok: false, message: `HTTP ${r.status}`})).then((data) => ({status: r.status, data})))
      .then(({data}) => {
        const result = $("action-result");
        result.textContent = `${action}: ${data.ok ? "done" : "failed"}: ${data.message}`;
        result.dataset.ok = data.ok;
      })
      .catch((err) => { $("action-result").textContent = `${action}: ${err}`; });
  }
  let pending = null;
  for (const button of document.querySelectorAll("button[data-action]")) {
    button.addEventListener("click", () => {
      const spec = ACTIONS[button.dataset.action];
      if (!spec.confirm) return post(button.dataset.action);
      pending = button.dataset.action;
      $("confirm-text").textContent = spec.confirm();
      $("confirm").hidden = false;
    });
  }
  $("confirm-yes").addEventListener("click", () => { $("confirm").hidden = true; if (pending) post(pending); pending = null; });
  $("confirm-no").addEventListener("click", () => { $("confirm").hidden = true; pending = null;
                                                    $("action-result").textContent = "cancelled"; });

  // ---------------------------------------------------------------- start
  // The model (robot tree, joystick geometry, bindings) is fetched again when the station
  // says it changed (the gesture node's parameters were changed at run time).
  let loading = null;
  function loadModel() {
    loading = fetch("/api/model", {headers}).then((r) => r.json()).then((model) => {
      station.model = model;
      // Whether the token is right is asked once, by POST (counted by the station).
      if (!model.requires_token) return {ok: true, local: true};
      if (!token) return {ok: false, message: "no token"};
      return fetch("/api/token", {method: "POST", headers: Object.assign({"Content-Type": "application/json"}, headers),
                                  body: "{}"}).then((r) => r.json()).catch(() => ({ok: false}));
    }).then((answer) => {
      const model = station.model;
      station.authorized = station.canPress = answer.ok;
      const access = $("access");
      if (!answer.ok) {
        access.textContent = token ? "view-only (wrong token)" : "view-only (no token)"; access.className = "badge warn";
        for (const b of document.querySelectorAll("button[data-action]")) b.disabled = true;
      } else {
        access.textContent = model.requires_token ? "token accepted" : "loopback";
        access.className = "badge good";
      }
      buildJoystick("left"); buildJoystick("right");
      station.sheetMode = station.snapshot && station.snapshot.gait && station.snapshot.gait.mode !== "transition"
        ? station.snapshot.gait.mode : "locomotion";
      drawBindings(station.sheetMode);
      draw3d();
      loading = null;
    });
    return loading;
  }

  // The browser's EventSource retries by itself after a dropped stream but gives up for
  // good after an error status (a 503, a station restarting): then the page opens a new
  // one itself, after 1 s, 2 s, ... at most 5 s, for as long as it is open.
  let retry = 1000;
  function connect() {
    const events = station.source = new EventSource("/api/events");
    events.onopen = () => { $("connection").textContent = "live"; $("connection").className = "badge good"; retry = 1000; };
    events.onerror = () => {
      $("connection").textContent = "reconnecting…"; $("connection").className = "badge bad";
      if (events.readyState === EventSource.CLOSED) {
        station.reconnects = (station.reconnects || 0) + 1;
        setTimeout(connect, retry); retry = Math.min(5000, retry * 2);
      }
    };
    // At most one drawing per frame the browser paints: a snapshot that arrives while the
    // previous one waits to be drawn replaces it (the latest wins, as on the server).
    events.onmessage = (e) => {
      const first = latest === null;
      latest = e.data;
      if (first) requestAnimationFrame(drawLatest);
    };
  }
  let latest = null;
  function drawLatest() {
    const snap = JSON.parse(latest);
    latest = null;
    if (snap.model_version !== station.model.model_version && !loading) loadModel().then(() => update(snap));
    else if (!loading) update(snap);
  }
  loadModel().then(connect);
})();
