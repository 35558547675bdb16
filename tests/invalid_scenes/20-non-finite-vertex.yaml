# expect: vertex 3 has a non-finite coordinate
# at: files/nan-vertex.obj:3
materials:
  white: {albedo: 0.7}
  lamp: {emission: [17, 12, 4]}
objects:
  - {mesh: files/nan-vertex.obj, material: white}
  - {name: lamp, quad: {corners: [[0.4, 0.9, 0.4], [0.6, 0.9, 0.4], [0.6, 0.9, 0.6], [0.4, 0.9, 0.6]]}, material: lamp}
camera:
  keys: [{time: 0, position: [0.5, 0.5, -1.5], target: [0.5, 0.5, 0.5]}]
