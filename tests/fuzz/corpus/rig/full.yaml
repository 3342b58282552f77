%YAML:1.0
---
rig_format_version: 1
cameras:
   -
      name: uw1
      image_width: 720
      image_height: 576
      camera_matrix: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [ 1.1005000000000000e+03, 0., 3.5950000000000000e+02, 0.,
             1.1022500000000000e+03, 2.8750000000000000e+02, 0., 0., 1. ]
      distortion_coefficients: !!opencv-matrix
         rows: 1
         cols: 5
         dt: d
         data: [ -2.0999999999999999e-01, 4.0000000000000001e-02,
             5.0000000000000001e-04, -2.9999999999999997e-04, 0. ]
      cam_from_world_rotation: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [ 1., 0., 0., 0., 3.6235775447667362e-01,
             -9.3203908596722629e-01, 0., 9.3203908596722629e-01,
             3.6235775447667362e-01 ]
      cam_from_world_translation: !!opencv-matrix
         rows: 3
         cols: 1
         dt: d
         data: [ 1.0000000000000001e-01, -5.0000000000000000e-01,
             2.5000000000000000e+00 ]
volume:
   min: [ -1.0349999999999999e+00, -5.3500000000000003e-01,
       -1.3999999999999999e+00 ]
   max: [ 1.0349999999999999e+00, 5.3500000000000003e-01, 0. ]
