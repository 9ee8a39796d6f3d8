// The report's 3-D viewer: each configuration's GLB scene, turned with the mouse (left
// drag), zoomed (wheel) and moved (right drag) with three.js's OrbitControls. Scenes are
// embedded in the page as base64 (a <script type="application/octet-stream">), so nothing
// is fetched. A viewer starts when it scrolls into view and draws only when the camera
// moves. Its <canvas> gets data-state: "drawn", "no-webgl" or "error", and data-camera,
// the camera position after the last draw.
import * as THREE from "three";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";

function bytes(id) {
  const text = document.getElementById(id).textContent.trim();
  const raw = atob(text);
  const out = new Uint8Array(raw.length);
  for (let i = 0; i < raw.length; i += 1) out[i] = raw.charCodeAt(i);
  return out.buffer;
}

function fail(box, canvas, state, message) {
  canvas.dataset.state = state;
  canvas.style.display = "none";
  const note = document.createElement("p");
  note.className = "viewer-fallback";
  note.textContent = message;
  box.appendChild(note);
}

function start(box) {
  const canvas = box.querySelector("canvas");
  if (canvas.dataset.state) return;
  canvas.dataset.state = "loading";
  let renderer;
  try {
    renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
  } catch (error) {
    fail(box, canvas, "no-webgl", "The 3-D view needs WebGL, which this browser does not offer; the pictures above show the configuration.");
    return;
  }
  const width = box.clientWidth || 640;
  const height = Math.round(width * 0.6);
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  renderer.setSize(width, height, true);
  renderer.setClearColor(0xffffff, 1);
  const scene = new THREE.Scene();
  scene.add(new THREE.HemisphereLight(0xffffff, 0x8a8a8a, 2.2));
  const sun = new THREE.DirectionalLight(0xffffff, 1.6);
  sun.position.set(0.6, 1.0, 0.8);
  scene.add(sun);
  const camera = new THREE.PerspectiveCamera(35, width / height, 0.1, 100000);
  const controls = new OrbitControls(camera, canvas);
  const draw = () => {
    renderer.render(scene, camera);
    const p = camera.position;
    canvas.dataset.camera = [p.x, p.y, p.z].map((v) => v.toFixed(2)).join(",");
  };
  controls.addEventListener("change", draw);
  new GLTFLoader().parse(
    bytes(box.dataset.scene),
    "",
    (gltf) => {
      gltf.scene.traverse((node) => {
        if (node.isMesh && node.material) {
          // glTF's default metalness is 1, which shows black without an environment.
          node.material.metalness = 0.0;
          node.material.roughness = 0.75;
          node.material.side = THREE.DoubleSide;
        }
      });
      scene.add(gltf.scene);
      const bounds = new THREE.Box3().setFromObject(gltf.scene);
      const centre = bounds.getCenter(new THREE.Vector3());
      const size = bounds.getSize(new THREE.Vector3()).length();
      camera.position.copy(centre).add(new THREE.Vector3(0.55, 0.35, 0.9).multiplyScalar(size));
      camera.near = size / 100;
      camera.far = size * 100;
      camera.updateProjectionMatrix();
      controls.target.copy(centre);
      controls.update();
      draw();
      canvas.dataset.state = "drawn";
    },
    (error) => fail(box, canvas, "error", `The 3-D view could not be read: ${error}`),
  );
}

function boot() {
  const boxes = Array.from(document.querySelectorAll(".viewer[data-scene]"));
  if (!("IntersectionObserver" in window)) {
    boxes.forEach(start);
    return;
  }
  const seen = new IntersectionObserver((entries) => {
    for (const entry of entries) {
      if (entry.isIntersecting) {
        seen.unobserve(entry.target);
        try {
          start(entry.target);
        } catch (error) {
          fail(entry.target, entry.target.querySelector("canvas"), "error", `${error}`);
        }
      }
    }
  });
  boxes.forEach((box) => seen.observe(box));
}

boot();
