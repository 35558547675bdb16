# expect: materials: 'lamp' matches no material of
# at: 07-materials-key-matches-nothing.yaml:7
materials:
  white: {albedo: 0.7}
objects:
  - mesh: files/box.obj
    materials: {lamp: white}
camera:
  keys: [{time: 0, position: [0.5, 0.5, -1.5], target: [0.5, 0.5, 0.5]}]
