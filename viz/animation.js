(function () {
  "use strict";
  var payload = JSON.parse(document.getElementById("irod-scene").textContent);
  var meta = payload.meta;
  var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
  window.viewer = viewer;
  function bytes(b64) {
    var bin = atob(b64), out = new Uint8Array(bin.length);
    for (var i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
    return out;
  }
  // Replay the recorded meshcat commands in order, synchronously.
  payload.commands.forEach(function (c) { viewer.handle_command_bytearray(bytes(c)); });
  // Orbit about (and look at) the scene centre, not the world origin.
  if (meta.camera_target) {
    viewer.controls.target.set(meta.camera_target[0], meta.camera_target[1], meta.camera_target[2]);
    viewer.controls.update();
  }
  // Orthographic side view: keep the scene centred and inside the view for any window aspect
  // (meshcat's own resize only moves the right edge of an orthographic camera).
  if (meta.ortho) {
    var resize = viewer.set_3d_pane_size.bind(viewer);
    viewer.set_3d_pane_size = function (w, h) {
      resize(w, h);
      var cam = viewer.camera;
      if (cam.type !== "OrthographicCamera") return;
      var W = w !== undefined ? w : viewer.dom_element.offsetWidth;
      var H = h !== undefined ? h : window.innerHeight;
      var aspect = (W > 0 && H > 0) ? W / H : 4 / 3;
      var hy = Math.max(meta.ortho.half_height, meta.ortho.half_width / aspect);
      cam.top = hy; cam.bottom = -hy; cam.left = -hy * aspect; cam.right = hy * aspect;
      cam.updateProjectionMatrix();
      viewer.set_dirty();
    };
    viewer.set_3d_pane_size();
  }
  var animator = viewer.animator;
  if (animator.actions.length > 0) animator.mixer.timeScale = meta.speed;

  function clipTime() {
    return animator.actions.reduce(function (a, x) { return Math.max(a, x.time); }, 0);
  }
  var clock = document.getElementById("irod-clock");
  function updateClock() {
    var t = meta.t0 + clipTime();
    clock.textContent = "t = " + t.toFixed(2) + " s  [" + meta.t0.toFixed(2) + ", " +
      (meta.t0 + meta.duration).toFixed(2) + "]" + (animator.playing ? "" : "  (paused)");
    clock.setAttribute("data-t", String(t));
  }
  var api = {
    t0: meta.t0, duration: meta.duration, labels: meta.labels,
    time: function () { return meta.t0 + clipTime(); },
    play: function () { animator.play(); },
    pause: function () { animator.pause(); updateClock(); },
    seek: function (t) {
      animator.pause();
      if (animator.actions.length > 0) animator.seek(Math.max(0, Math.min(meta.duration, t - meta.t0)));
      updateClock();
    },
    setDesignsVisible: function (v) { viewer.set_property(["meshcat", "designs"], "visible", !!v); }
  };
  window.irodAnimation = api;

  function applyUrl() {
    var s = (window.location.hash || "").replace(/^#/, "") + "&" +
            (window.location.search || "").replace(/^\?/, "");
    var opts = {};
    s.split("&").forEach(function (kv) {
      if (!kv) return;
      var i = kv.indexOf("=");
      if (i < 0) opts[decodeURIComponent(kv)] = true;
      else opts[decodeURIComponent(kv.slice(0, i))] = decodeURIComponent(kv.slice(i + 1));
    });
    if (opts.speed !== undefined && isFinite(parseFloat(opts.speed)) && animator.actions.length > 0)
      animator.mixer.timeScale = parseFloat(opts.speed);
    api.setDesignsVisible(!opts.nodesigns);
    if (opts.t !== undefined && isFinite(parseFloat(opts.t))) api.seek(parseFloat(opts.t));
    else if (opts.paused) api.seek(meta.t0);
    if (opts.probe) probe();
  }
  // Poses of every drawn geometry as three.js evaluates them, in meshcat's
  // world frame (z up): written as JSON into a hidden PRE element, id irod-probe.
  function probe() {
    var root = viewer.scene_tree.find(["meshcat"]).object, out = {t: api.time(), poses: {}};
    var qRootInv = root.getWorldQuaternion(new MeshCat.THREE.Quaternion()).invert();
    meta.labels.forEach(function (label, i) {
      out.poses[label] = {};
      meta.geoms[i].forEach(function (g) {
        var obj = viewer.scene_tree.find(["meshcat", "designs", meta.slugs[i], "visuals", g]).object;
        var p = root.worldToLocal(obj.getWorldPosition(new MeshCat.THREE.Vector3()));
        var q = qRootInv.clone().multiply(obj.getWorldQuaternion(new MeshCat.THREE.Quaternion()));
        out.poses[label][g] = [p.x, p.y, p.z, q.x, q.y, q.z, q.w];
      });
    });
    var el = document.getElementById("irod-probe");
    if (!el) { el = document.createElement("pre"); el.id = "irod-probe"; el.style.display = "none"; document.body.appendChild(el); }
    el.textContent = JSON.stringify(out);
  }
  api.probe = probe;
  applyUrl();
  window.addEventListener("hashchange", applyUrl);

  // Legend and floating labels.
  var legend = document.getElementById("irod-legend");
  var V3 = MeshCat.THREE.Vector3;
  var labels = meta.labels.map(function (name, i) {
    var row = document.createElement("div");
    row.textContent = (i + 1) + ". " + name;
    legend.appendChild(row);
    var el = document.createElement("div");
    el.className = "irod-label";
    el.textContent = name;
    document.body.appendChild(el);
    return {el: el, node: viewer.scene_tree.find(["meshcat", "designs", meta.slugs[i], "label_anchor"])};
  });
  function overlay() {
    requestAnimationFrame(overlay);
    updateClock();
    var canvas = viewer.renderer.domElement, w = canvas.clientWidth, h = canvas.clientHeight;
    var visible = viewer.scene_tree.find(["meshcat", "designs"]).object.visible;
    labels.forEach(function (lb) {
      var p = lb.node.object.getWorldPosition(new V3()).project(viewer.camera);
      var show = visible && p.z < 1 && p.z > -1 && Math.abs(p.x) <= 1 && Math.abs(p.y) <= 1;
      lb.el.style.display = show ? "block" : "none";
      lb.el.style.left = ((p.x + 1) / 2 * w) + "px";
      lb.el.style.top = ((1 - p.y) / 2 * h) + "px";
    });
  }
  overlay();
  document.body.setAttribute("data-irod-ready", "1");
})();
