// Probe of a flexmm playback page, injected into a copy of the page by
// tests/test_viz_browser.py; never part of a page flexmm writes.
//
// HOOK runs right after the page creates its viewer: every command the viewer applies is
// logged (type, path, whether an animation was already loaded) and kept for a replay.
// REPORT runs after the page's commands. It plays the animation ten times faster (the
// page's own timeScale control: fewer frames to draw in software); once the autoplay has
// run to its end it reads the world placement (three.js matrixWorld, in meshcat's z-up
// world: relative to the /meshcat node) of every object of the scene tree
//   * as the autoplay left it,
//   * after the scene's commands are applied again, as meshcat replays a scene to a
//     browser that connects to a running server while (or after) its animation plays,
//   * at two animation times (the page's own time slider: animator.seek),
// and writes them, with the log, the path of each animation's target and the centre of
// each mesh's bounding box (its geometry's own frame), as JSON into <pre id="flexmm-probe">.

//! HOOK
var flexmm_probe = {log: [], commands: [], handle: viewer.handle_command.bind(viewer)};
viewer.handle_command = function (cmd) {
    flexmm_probe.log.push([cmd.type, cmd.path || "", viewer.animator.actions.length > 0]);
    flexmm_probe.commands.push(cmd);
    flexmm_probe.handle(cmd);
};

//! REPORT
(function () {
    var probe = flexmm_probe, animator = viewer.animator;
    animator.mixer.timeScale = 10;
    function nodes() {
        var found = [];
        (function walk(node, path) {
            found.push([path, node]);
            for (var name in node.children) walk(node.children[name], path + "/" + name);
        })(viewer.scene_tree, "");
        return found;
    }
    function placements() {
        viewer.scene.updateMatrixWorld(true);
        var world = viewer.scene_tree.find(["meshcat"]).object.matrixWorld.clone().invert();
        var out = {};
        for (var [path, node] of nodes()) {
            var o = node.object;
            if (o.isMesh || o.isPoints || o.isLine)
                out[path] = Array.from(world.clone().multiply(o.matrixWorld).elements);
        }
        return out;
    }
    var wait = setInterval(function () {
        if (!animator.actions.length || animator.playing) return;  // not loaded, or playing
        clearInterval(wait);
        var report = {after_autoplay: placements(), log: probe.log, seek: [], centres: {}};
        for (var [path, node] of nodes()) {
            var geometry = node.object.isMesh && node.object.geometry;
            if (!geometry) continue;
            geometry.computeBoundingBox();
            var box = geometry.boundingBox;
            report.centres[path] = ["x", "y", "z"].map(function (axis) {
                return 0.5 * (box.min[axis] + box.max[axis]);
            });
        }
        var targets = new Map(nodes().map(function (entry) { return [entry[1].object, entry[0]]; }));
        report.targets = animator.actions.map(function (a) { return targets.get(a._localRoot) || null; });
        for (var cmd of probe.commands) if (cmd.type !== "set_animation") probe.handle(cmd);
        report.after_replay = placements();
        for (var t of FLEXMM_SEEK_TIMES) {
            animator.seek(t);
            report.seek.push(placements());
        }
        var pre = document.createElement("pre");
        pre.id = "flexmm-probe";
        pre.textContent = JSON.stringify(report);
        document.body.appendChild(pre);
    }, 50);
})();
