# expect warning: material 'varnish': the eye rays follow one lobe of a surface, the strongest, here the diffuse one: its mirror reflection (0.1) is not seen
# at: 24-weak-mirror-warned.yaml:5
materials:
  white: {albedo: 0.7}
  varnish: {albedo: 0.8, mirror: 0.1}
  lamp: {emission: [17, 12, 4]}
objects:
  - {name: floor, quad: {corners: [[0, 0, 0], [0, 0, 1], [1, 0, 1], [1, 0, 0]]}, material: varnish}
  - {name: lamp, quad: {corners: [[0.4, 0.9, 0.4], [0.6, 0.9, 0.4], [0.6, 0.9, 0.6], [0.4, 0.9, 0.6]]}, material: lamp}
camera:
  keys: [{time: 0, position: [0.5, 0.5, -1.5], target: [0.5, 0.5, 0.5]}]
