# expect warning: 11-one-light-faces-away.yaml:4), 2 triangles lights nothing
materials:
  white: {albedo: 0.7}
  lamp: {emission: [17, 12, 4]}
objects:
  - {name: floor, quad: {corners: [[0, 0, 0], [0, 0, 1], [1, 0, 1], [1, 0, 0]]}, material: white}
  - {name: lamp, quad: {corners: [[0.4, 0.9, 0.4], [0.4, 0.9, 0.6], [0.6, 0.9, 0.6], [0.6, 0.9, 0.4]]}, material: lamp}
lights:
  - {type: point, position: [0.5, 0.8, 0.5], intensity: 1}
camera:
  keys: [{time: 0, position: [0.5, 0.5, -1.5], target: [0.5, 0.5, 0.5]}]
