// gaitexport's browser view: plays the walk's glb (embedded in the page as base64) with three.js.
// The page is self-contained: nothing is read from the network or the disk.
// URL fragment "#t=<seconds>": show the walk at that time, paused (for links and screenshots).
(function () {
  "use strict";
  const status = document.getElementById("status");
  function report(state, text) {
    document.body.dataset.status = state;
    status.textContent = text;
    if (state === "error") console.error("gaitexport viewer: " + text);
  }
  window.addEventListener("error", function (event) { report("error", "error: " + event.message); });

  function glbBytes() {
    const text = atob(document.getElementById("walk-glb").textContent.trim());
    const bytes = new Uint8Array(text.length);
    for (let i = 0; i < text.length; i++) bytes[i] = text.charCodeAt(i);
    return bytes.buffer;
  }

  function fixedTime() {
    const match = /[#&]t=([0-9.]+)/.exec(window.location.hash);
    return match ? parseFloat(match[1]) : null;
  }

  const canvas = document.getElementById("view");
  const renderer = new THREE.WebGLRenderer({ canvas: canvas, antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(1);
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0xf4f4f0);
  scene.add(new THREE.AmbientLight(0xffffff, 1.2));
  const sun = new THREE.DirectionalLight(0xffffff, 1.8);
  sun.position.set(2, 4, 1);
  scene.add(sun);
  const camera = new THREE.PerspectiveCamera(35, 1, 0.01, 200);
  const controls = new THREE.OrbitControls(camera, canvas);

  function resize() {
    const width = canvas.clientWidth, height = canvas.clientHeight;
    renderer.setSize(width, height, false);
    camera.aspect = width / Math.max(height, 1);
    camera.updateProjectionMatrix();
  }
  window.addEventListener("resize", resize);

  new THREE.GLTFLoader().parse(glbBytes(), "", function (gltf) {
    scene.add(gltf.scene);
    const leg = Number(document.body.dataset.leg);
    const pelvis = gltf.scene.getObjectByName("Poulaines");  // follows the pelvis centre
    const lineColours = { PoulaineLeft: 0xd1495b, PoulaineRight: 0x00798c };
    gltf.scene.traverse(function (node) {
      if (lineColours[node.name] !== undefined) node.material = new THREE.LineBasicMaterial({ color: lineColours[node.name] });
      else if (node.isMesh) node.material = new THREE.MeshStandardMaterial({ color: 0xb8a58c, roughness: 0.8 });
    });
    const extent = new THREE.Box3().setFromObject(gltf.scene).getSize(new THREE.Vector3());
    const grid = new THREE.GridHelper(Math.ceil(Math.max(extent.z, 2 * leg) + 4 * leg), 40, 0x888888, 0xcccccc);
    scene.add(grid);
    const mixer = new THREE.AnimationMixer(gltf.scene);
    const clip = gltf.animations[0];
    mixer.clipAction(clip).play();
    const fixed = fixedTime();
    const timer = new THREE.Timer();
    let elapsed = 0;
    camera.position.set(4 * leg, 1.2 * leg, 0);
    function frame(now) {
      timer.update(now);
      elapsed = fixed !== null ? Math.min(fixed, clip.duration) : (elapsed + timer.getDelta()) % clip.duration;
      mixer.setTime(elapsed);
      const target = pelvis.position;
      camera.position.z += target.z - controls.target.z;  // the camera travels with the walk
      controls.target.set(target.x, 0.6 * target.y, target.z);
      controls.update();
      grid.position.z = Math.round(target.z);
      renderer.render(scene, camera);
      document.getElementById("time").textContent = elapsed.toFixed(3) + " s / " + clip.duration.toFixed(3) + " s";
      requestAnimationFrame(frame);
    }
    resize();
    frame();
    report("ready", "ready");
  }, function (error) { report("error", "error: " + (error && error.message ? error.message : error)); });
})();
