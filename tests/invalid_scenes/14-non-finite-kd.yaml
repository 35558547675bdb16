# expect: material 'wall': Kd has a non-finite value
# at: files/nan-kd.mtl:2
materials:
  white: {albedo: 0.7}
  lamp: {emission: [17, 12, 4]}
objects:
  - {mesh: files/nan-kd.obj}
  - {name: lamp, quad: {corners: [[0.4, 0.9, 0.4], [0.6, 0.9, 0.4], [0.6, 0.9, 0.6], [0.4, 0.9, 0.6]]}, material: lamp}
camera:
  keys: [{time: 0, position: [0.5, 0.5, -1.5], target: [0.5, 0.5, 0.5]}]
