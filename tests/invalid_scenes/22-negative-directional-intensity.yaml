# expect: light 'sun': intensity [6, -5.6, 5] is negative
# at: 22-negative-directional-intensity.yaml:10
materials:
  white: {albedo: 0.7}
  lamp: {emission: [17, 12, 4]}
objects:
  - {name: floor, quad: {corners: [[0, 0, 0], [0, 0, 1], [1, 0, 1], [1, 0, 0]]}, material: white}
  - {name: lamp, quad: {corners: [[0.4, 0.9, 0.4], [0.6, 0.9, 0.4], [0.6, 0.9, 0.6], [0.4, 0.9, 0.6]]}, material: lamp}
lights:
  - {name: sun, type: directional, direction: [0, -1, 0], intensity: [6, -5.6, 5]}
camera:
  keys: [{time: 0, position: [0.5, 0.5, -1.5], target: [0.5, 0.5, 0.5]}]
