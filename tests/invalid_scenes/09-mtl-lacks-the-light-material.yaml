# expect: usemtl 'light': no MTL defines it
# at: files/lacking.obj:12
materials:
  lamp: {emission: 5}
objects:
  - {mesh: files/lacking.obj}
  - {name: spare, quad: {corners: [[0.4, 0.8, 0.4], [0.6, 0.8, 0.4], [0.6, 0.8, 0.6], [0.4, 0.8, 0.6]]}, material: lamp}
camera:
  keys: [{time: 0, position: [0.5, 0.5, -1.5], target: [0.5, 0.5, 0.5]}]
