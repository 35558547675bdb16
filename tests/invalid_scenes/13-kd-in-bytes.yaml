# expect: material 'wall': Kd [200, 190, 180] is above 1: a surface cannot reflect more light than it receives (these look like 0-255 values
# at: files/bytes-kd.mtl:3
materials:
  white: {albedo: 0.7}
  lamp: {emission: [17, 12, 4]}
objects:
  - {mesh: files/bytes-kd.obj}
  - {name: lamp, quad: {corners: [[0.4, 0.9, 0.4], [0.6, 0.9, 0.4], [0.6, 0.9, 0.6], [0.4, 0.9, 0.6]]}, material: lamp}
camera:
  keys: [{time: 0, position: [0.5, 0.5, -1.5], target: [0.5, 0.5, 0.5]}]
