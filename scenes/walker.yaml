# walker: a skinned, breathing figure walks across a room past a sliding crate, under a ceiling
# lamp and a low sun. The figure (walker/walker.gltf) is written by tests/write_walker from
# tests/walker_figure.h: a skin with a looping one-second walk cycle and a morph target; the scene
# moves it forward. The crate, rigid, wears the figure's material, so that the exactness of the
# renderer's motion compares surface for surface (nodes/camera/camera_test.cpp).
scene: walker
time: {start: 0, end: 2}
materials:
  floor: {checker: {scale: 1, colors: [[0.78, 0.76, 0.72], [0.3, 0.33, 0.38]]}}
  wall: {noise: {scale: 3, octaves: 4, seed: 5, colors: [[0.5, 0.46, 0.42], [0.82, 0.78, 0.7]]}}
  suit: {noise: {scale: 4, octaves: 3, seed: 11, colors: [[0.85, 0.55, 0.3], [0.2, 0.3, 0.62]]}}
  lamp: {albedo: 0.78, emission: [12, 10.5, 8]}
objects:
  - name: floor
    quad: {corners: [[-3, 0, -2], [-3, 0, 3], [3, 0, 3], [3, 0, -2]], uv_scale: [6, 5]}
    material: floor
  - name: back_wall
    quad: {corners: [[-3, 0, -2], [3, 0, -2], [3, 2.6, -2], [-3, 2.6, -2]], uv_scale: [2, 1]}
    material: wall
  - name: left_wall
    quad: {corners: [[-3, 0, 3], [-3, 0, -2], [-3, 2.6, -2], [-3, 2.6, 3]], uv_scale: [2, 1]}
    material: wall
  - name: ceiling
    quad: {corners: [[-3, 2.6, -2], [3, 2.6, -2], [3, 2.6, 3], [-3, 2.6, 3]], uv_scale: [2, 2]}
    material: wall
  - name: lamp
    quad: {corners: [[-0.6, 2.59, -0.4], [0.6, 2.59, -0.4], [0.6, 2.59, 0.4], [-0.6, 2.59, 0.4]]}
    material: lamp
  - name: walker
    mesh: walker/walker.gltf
    wrap: loop                       # the file's walk cycle repeats
    materials: {skin: suit}
    animation:
      keys:
        - {time: 0, translate: [-1.0, 0, 0.2], rotate: {axis: [0, 1, 0], degrees: 90}}
        - {time: 2, translate: [1.0, 0, 0.2], rotate: {axis: [0, 1, 0], degrees: 90}}
  - name: crate
    box: {size: 0.45}
    material: suit
    animation:
      keys:
        - {time: 0, translate: [1.3, 0.225, -0.9], rotate: {axis: [0, 1, 0], degrees: 10}}
        - {time: 2, translate: [-0.9, 0.225, -0.9], rotate: {axis: [0, 1, 0], degrees: 70}}
lights:
  - {name: sun, type: directional, direction: [0.45, -0.8, -0.4], intensity: [2.2, 2.0, 1.7]}
camera:
  interpolation: catmull_rom
  keys:
    - {time: 0, position: [-0.15, 1.2, 3.0], target: [-0.1, 0.85, 0], fov: 50}
    - {time: 2, position: [0.15, 1.15, 2.9], target: [0.1, 0.85, 0], fov: 50}
