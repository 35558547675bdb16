# expect: parameter 'qscale' of node 'encode' (ffmpeg_encode) is 0, outside its range 1..112
pipeline: invalid
scene: ../../scenes/cornell-box.yaml
frames: 4
nodes:
  scene: {type: scene_source}
  accel: {type: accel_update}
  eye: {type: eye_rays}
  direct: {type: direct_light}
  frame: {type: tonemap}
  encode: {type: ffmpeg_encode, qscale: 0}
  out: {type: mux, path: video.mpg}
edges:
  - scene -> accel
  - accel -> eye, direct
  - scene -> eye
  - eye.gbuffer -> direct
  - direct -> frame.direct
  - frame -> encode
  - encode -> out
