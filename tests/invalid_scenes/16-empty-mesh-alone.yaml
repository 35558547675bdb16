# expect: the scene has no (non-degenerate) triangles: object 'empty' (
materials:
  white: {albedo: 0.7}
  lamp: {emission: [17, 12, 4]}
objects:
  - {name: empty, mesh: files/empty.obj, material: white}
camera:
  keys: [{time: 0, position: [0.5, 0.5, -1.5], target: [0.5, 0.5, 0.5]}]
