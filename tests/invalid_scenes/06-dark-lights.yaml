# expect: the scene has no light source: no material emits (emission, MTL Ke, glTF emissiveFactor) and its 1 light has zero intensity
materials:
  white: {albedo: 0.7}
objects:
  - {name: floor, quad: {corners: [[0, 0, 0], [0, 0, 1], [1, 0, 1], [1, 0, 0]]}, material: white}
lights:
  - {type: point, position: [0.5, 0.8, 0.5], intensity: 0}
camera:
  keys: [{time: 0, position: [0.5, 0.5, -1.5], target: [0.5, 0.5, 0.5]}]
