export { AmbientLight, AnimationMixer, Box3, Color, DirectionalLight, GridHelper, PerspectiveCamera, Scene, Vector3,
         WebGLRenderer, LineBasicMaterial, MeshStandardMaterial, Timer } from 'three';
export { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';
export { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';
