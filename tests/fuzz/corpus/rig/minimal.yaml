%YAML:1.0
---
cameras:
  -
    name: cam0
    image_width: 720
    image_height: 576
    camera_matrix: !!opencv-matrix
      rows: 3
      cols: 3
      dt: d
      data: [ 800., 0., 360., 0., 800., 288., 0., 0., 1. ]
    distortion_coefficients: !!opencv-matrix
      rows: 5
      cols: 1
      dt: f
      data: [ -0.2, 0.05, 0.001, 0.001, 0. ]
    cam_from_world_rotation: !!opencv-matrix
      rows: 3
      cols: 3
      dt: d
      data: [ 0.707106781, -0.707106781, 0, 0.707106781, 0.707106781, 0, 0, 0, 1 ]
    cam_from_world_translation: !!opencv-matrix
      rows: 1
      cols: 3
      dt: d
      data: [ 0., 0., 3. ]
