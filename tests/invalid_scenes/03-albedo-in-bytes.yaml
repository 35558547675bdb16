# expect: albedo [200, 190, 180] is above 1: a surface cannot reflect more light than it receives (these look like 0-255 values; divided by 255 they are [0.7843, 0.7451, 0.7059])
# at: 03-albedo-in-bytes.yaml:4
materials:
  white: {albedo: [200, 190, 180]}
  lamp: {emission: [17, 12, 4]}
objects:
  - {name: floor, quad: {corners: [[0, 0, 0], [0, 0, 1], [1, 0, 1], [1, 0, 0]]}, material: white}
  - {name: lamp, quad: {corners: [[0.4, 0.9, 0.4], [0.6, 0.9, 0.4], [0.6, 0.9, 0.6], [0.4, 0.9, 0.6]]}, material: lamp}
camera:
  keys: [{time: 0, position: [0.5, 0.5, -1.5], target: [0.5, 0.5, 0.5]}]
