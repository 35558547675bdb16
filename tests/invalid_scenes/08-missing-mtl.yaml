# expect: mtllib 'gone.mtl' not found
# at: files/missing-mtl.obj:1
objects:
  - {mesh: files/missing-mtl.obj}
camera:
  keys: [{time: 0, position: [0.5, 0.5, -1.5], target: [0.5, 0.5, 0.5]}]
