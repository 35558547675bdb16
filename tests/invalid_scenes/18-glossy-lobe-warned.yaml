# expect warning: material 'shiny': its glossy lobe (Ks 0.5, Ns 100) is shaded in direct light only (indirect light sees a diffuse surface); 'bumps.png' is ignored (bump maps: shading uses the mesh's normals)
# at: files/shiny.mtl:3
materials:
  white: {albedo: 0.7}
  lamp: {emission: [17, 12, 4]}
objects:
  - {mesh: files/shiny.obj}
  - {name: lamp, quad: {corners: [[0.4, 0.9, 0.4], [0.6, 0.9, 0.4], [0.6, 0.9, 0.6], [0.4, 0.9, 0.6]]}, material: lamp}
camera:
  keys: [{time: 0, position: [0.5, 0.5, -1.5], target: [0.5, 0.5, 0.5]}]
