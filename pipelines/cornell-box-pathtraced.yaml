# cornell-box-pathtraced: the unbiased reference for the renderer's true error: path tracing with
# next-event estimation and multiple importance sampling from the same visible points as the
# other pipelines (eye_rays), nothing clamped. Scene: the textured Cornell box with the rolling ball (self-contained).
# Four indirect bounces, as photon_trace's bounces: 4 in cornell-box.yaml and cornell-box-groundtruth.yaml, so
# that the two sum the same light paths. 256 paths per pixel per frame; a static picture keeps
# accumulating (progressive), and --dump aux writes each pixel's variance (aux/NNNN_variance.pfm):
# raise reference.samples for a reference whose own noise is below the error it is to measure.
pipeline: cornell-box-pathtraced
scene: ../scenes/cornell-box.yaml
frames: 60
fps: 30
resolution: [512, 512]
max_frames_in_flight: 1
nodes:
  scene:     {type: scene_source}
  accel:     {type: accel_update, update: refit}
  eye:       {type: eye_rays, mode: packet}
  reference: {type: path_trace, samples: 256, bounces: 4}
  frame:     {type: tonemap, exposure: 1.0, gamma: 2.2}
  encode:    {type: mpeg_encode, standard: mpeg2, qscale: 16, gop: {n: 12, m: 3}}
  out:       {type: mux, path: video.mpg}
edges:
  - scene -> accel
  - accel -> eye, reference
  - scene -> eye
  - eye.gbuffer -> reference.gbuffer
  - reference -> frame.direct
  - frame -> encode.frame
  - eye.motion -> encode.motion
  - encode -> out
