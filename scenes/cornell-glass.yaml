# cornell-glass: the Cornell box of cornell-box.yaml with a mirror sphere in place of the short
# box, a glass ball rolling across the floor in front of it, and a glossy floor: eye paths
# through mirrors and glass (nodes/camera/specular_chain.h) -- the mirror shows the box, the
# glass ball shows it refracted, upside down -- and a Blinn-Phong highlight in the direct light.
# The photons and shadow rays see only the diffuse parts (no caustics; the glass casts a full
# shadow). Self-contained. 60 frames at 30 fps cover 0 .. 2 s.
scene: cornell-glass
time: {start: 0, end: 2}

materials:
  white: {albedo: [0.73, 0.73, 0.73]}
  red:   {albedo: [0.63, 0.065, 0.05]}
  green: {albedo: [0.14, 0.45, 0.091]}
  light: {albedo: [0.78, 0.78, 0.78], emission: [17, 12, 4]}
  # A glossy floor: a Blinn-Phong lobe over the checker (in the direct light only; the loader
  # says so).
  floor:
    checker: {scale: 8, colors: [[0.80, 0.80, 0.78], [0.25, 0.25, 0.27]]}
    glossy: {specular: 0.15, shininess: 80}
  back:
    noise: {scale: 6, octaves: 5, seed: 7, colors: [[0.55, 0.55, 0.60], [0.85, 0.83, 0.78]]}
  # An ideal mirror (reflectance 0.9 at every angle) and clear glass (a dielectric of index
  # 1.5: Fresnel reflection, the rest refracted).
  chrome: {albedo: 0, mirror: 0.9}
  glass:  {albedo: 0, transmission: 1, ior: 1.5}

objects:
  - name: floor
    quad: {corners: [[0, 0, 0], [0, 0, 1], [1, 0, 1], [1, 0, 0]]}
    material: floor
  - name: ceiling
    quad: {corners: [[0, 1, 0], [1, 1, 0], [1, 1, 1], [0, 1, 1]]}
    material: white
  - name: back_wall
    quad: {corners: [[0, 0, 1], [0, 1, 1], [1, 1, 1], [1, 0, 1]]}
    material: back
  - name: red_wall
    quad: {corners: [[1, 0, 0], [1, 0, 1], [1, 1, 1], [1, 1, 0]]}
    material: red
  - name: green_wall
    quad: {corners: [[0, 0, 0], [0, 1, 0], [0, 1, 1], [0, 0, 1]]}
    material: green
  - name: ceiling_light
    quad: {corners: [[0.3838, 0.999, 0.4090], [0.6180, 0.999, 0.4090], [0.6180, 0.999, 0.5982], [0.3838, 0.999, 0.5982]]}
    material: light
  - name: mirror_ball
    sphere: {radius: 0.15, segments: 64, rings: 32}
    material: chrome
    transform: {translate: [0.3333, 0.15, 0.3050]}
  - name: tall_box
    box: {size: [0.2973, 0.5946, 0.2973]}
    material: white
    transform: {translate: [0.6631, 0.2973, 0.6324], rotate: {axis: [0, 1, 0], degrees: 17}}
  - name: rolling_ball
    sphere: {radius: 0.09, segments: 48, rings: 24}
    material: glass
    dynamic: true
    animation:
      wrap: clamp
      keys:
        # Rolling without slipping along -x: the angle is distance / radius (0.6 / 0.09 rad).
        - {time: 0, translate: [0.80, 0.09, 0.13], rotate: {axis: [0, 0, 1], degrees: 0}}
        - {time: 1, translate: [0.50, 0.09, 0.13], rotate: {axis: [0, 0, 1], degrees: 190.99}}
        - {time: 2, translate: [0.20, 0.09, 0.13], rotate: {axis: [0, 0, 1], degrees: 381.97}}

camera:
  interpolation: catmull_rom
  keys:
    - {time: 0, position: [0.47, 0.50, -1.44], target: [0.50, 0.48, 0], fov: 39.3}
    - {time: 1, position: [0.50, 0.52, -1.42], target: [0.50, 0.48, 0], fov: 39.3}
    - {time: 2, position: [0.53, 0.53, -1.40], target: [0.50, 0.48, 0], fov: 39.3}
