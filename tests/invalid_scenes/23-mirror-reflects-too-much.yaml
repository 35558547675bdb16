# expect: albedo + mirror + transmission is 1.2, above 1
# at: 23-mirror-reflects-too-much.yaml:5
materials:
  white: {albedo: 0.7}
  chrome: {albedo: 0.6, mirror: 0.6}
  lamp: {emission: [17, 12, 4]}
objects:
  - {name: floor, quad: {corners: [[0, 0, 0], [0, 0, 1], [1, 0, 1], [1, 0, 0]]}, material: chrome}
  - {name: lamp, quad: {corners: [[0.4, 0.9, 0.4], [0.6, 0.9, 0.4], [0.6, 0.9, 0.6], [0.4, 0.9, 0.6]]}, material: lamp}
camera:
  keys: [{time: 0, position: [0.5, 0.5, -1.5], target: [0.5, 0.5, 0.5]}]
