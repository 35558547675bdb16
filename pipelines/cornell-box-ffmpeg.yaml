# cornell-box-ffmpeg: the Cornell box's direct light alone (no VPLs, no indirect light) coded by
# FFmpeg's mpeg2video, which searches for its own motion vectors: FFmpeg's encoder on rendered
# frames in seconds per run, at the default pipeline's qscale (quantiser_scale) and GOP. It is
# not the decoupled baseline of the coupled pipeline, which renders as the 2 % reference does:
# that is cornell-box-decoupled.yaml.
pipeline: cornell-box-ffmpeg
scene: ../scenes/cornell-box.yaml
frames: 60
fps: 30
resolution: [512, 512]
max_frames_in_flight: 2
nodes:
  scene:  {type: scene_source}
  accel:  {type: accel_update, update: refit}
  eye:    {type: eye_rays, mode: packet}
  direct: {type: direct_light, area_samples: 64}
  frame:  {type: tonemap, exposure: 1.0, gamma: 2.2}
  encode: {type: ffmpeg_encode, standard: mpeg2, qscale: 16, gop: {n: 12, m: 3}}
  out:    {type: mux, path: video.mpg}
edges:
  - scene -> accel
  - accel -> eye, direct
  - scene -> eye
  - eye.gbuffer -> direct
  - direct -> frame.direct
  - frame -> encode
  - encode -> out
