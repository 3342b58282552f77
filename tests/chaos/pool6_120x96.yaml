%YAML:1.0
# pool6 (deploy/rigs/pool6.yaml) at 120x96: same poses and distortion, pinhole scaled
# (made with tests/net/scale_rig.py deploy/rigs/pool6.yaml OUT 120 96). Six rendered sim
# cameras of this size fit the fault matrix on two shared cores.
---
rig_format_version: 1
cameras:
   -
      name: lat-1
      image_width: 120
      image_height: 96
      camera_matrix: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [86.66666666666666, 0.0, 60.61666666666666, 0.0, 94.54545454545453, 47.39999999999999, 0.0, 0.0, 1.0]
      distortion_coefficients: !!opencv-matrix
         rows: 1
         cols: 5
         dt: d
         data: [ -1.6000000000000000e-01, 4.4999999999999998e-02,
             4.0000000000000002e-04, -2.9999999999999997e-04, 0. ]
      cam_from_world_rotation: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [ 9.6230940310719915e-01, -2.7195700522594757e-01, 0.,
             -5.6880333892336439e-03, -2.0126887377288280e-02,
             -9.9978125341529833e-01, 2.7189751555986869e-01,
             9.6209890121184316e-01, -2.0915193504605283e-02 ]
      cam_from_world_translation: !!opencv-matrix
         rows: 3
         cols: 1
         dt: d
         data: [ 1.9246188062143987e-01, -4.5103917071473099e-01,
             2.4355742836112855e+00 ]
   -
      name: lat-2
      image_width: 120
      image_height: 96
      camera_matrix: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [86.66666666666666, 0.0, 60.03333333333333, 0.0, 94.54545454545453, 47.73333333333333, 0.0, 0.0, 1.0]
      distortion_coefficients: !!opencv-matrix
         rows: 1
         cols: 5
         dt: d
         data: [ -1.4999999999999999e-01, 4.4999999999999998e-02,
             4.0000000000000002e-04, -2.9999999999999997e-04, 0. ]
      cam_from_world_rotation: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [ 9.6230940310719926e-01, 2.7195700522594762e-01, 0., 0.,
             0., -1.0000000000000002e+00, -2.7195700522594762e-01,
             9.6230940310719926e-01, 0. ]
      cam_from_world_translation: !!opencv-matrix
         rows: 3
         cols: 1
         dt: d
         data: [ -1.9246188062143987e-01, -4.5000000000000012e-01,
             2.4444750815886138e+00 ]
   -
      name: lat-3
      image_width: 120
      image_height: 96
      camera_matrix: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [86.66666666666666, 0.0, 61.03333333333333, 0.0, 94.54545454545453, 47.14999999999999, 0.0, 0.0, 1.0]
      distortion_coefficients: !!opencv-matrix
         rows: 1
         cols: 5
         dt: d
         data: [ -1.7000000000000001e-01, 4.4999999999999998e-02,
             4.0000000000000002e-04, -2.9999999999999997e-04, 0. ]
      cam_from_world_rotation: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [ -9.6230940310719915e-01, 2.7195700522594757e-01, 0.,
             5.6880333892336439e-03, 2.0126887377288280e-02,
             -9.9978125341529833e-01, -2.7189751555986869e-01,
             -9.6209890121184316e-01, -2.0915193504605283e-02 ]
      cam_from_world_translation: !!opencv-matrix
         rows: 3
         cols: 1
         dt: d
         data: [ 1.9246188062143987e-01, -4.5103917071473099e-01,
             2.4355742836112855e+00 ]
   -
      name: lat-4
      image_width: 120
      image_height: 96
      camera_matrix: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [86.66666666666666, 0.0, 60.449999999999996, 0.0, 94.54545454545453, 47.89999999999999, 0.0, 0.0, 1.0]
      distortion_coefficients: !!opencv-matrix
         rows: 1
         cols: 5
         dt: d
         data: [ -1.5500000000000000e-01, 4.4999999999999998e-02,
             4.0000000000000002e-04, -2.9999999999999997e-04, 0. ]
      cam_from_world_rotation: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [ -9.6230940310719926e-01, -2.7195700522594762e-01, 0.,
             0., 0., -1.0000000000000002e+00, 2.7195700522594762e-01,
             -9.6230940310719926e-01, 0. ]
      cam_from_world_translation: !!opencv-matrix
         rows: 3
         cols: 1
         dt: d
         data: [ -1.9246188062143987e-01, -4.5000000000000012e-01,
             2.4444750815886138e+00 ]
   -
      name: bottom-1
      image_width: 120
      image_height: 96
      camera_matrix: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [86.66666666666666, 0.0, 60.86666666666666, 0.0, 94.54545454545453, 47.56666666666666, 0.0, 0.0, 1.0]
      distortion_coefficients: !!opencv-matrix
         rows: 1
         cols: 5
         dt: d
         data: [ -1.6500000000000001e-01, 4.4999999999999998e-02,
             4.0000000000000002e-04, -2.9999999999999997e-04, 0. ]
      cam_from_world_rotation: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [ -4.4721359549995787e-01, -8.9442719099991586e-01, 0.,
             8.7929196653677411e-01, -4.3964598326838700e-01,
             -1.8318582636182792e-01, 1.6384638410380811e-01,
             -8.1923192051904042e-02, 9.8307830462284862e-01 ]
      cam_from_world_translation: !!opencv-matrix
         rows: 3
         cols: 1
         dt: d
         data: [ -1.1180339887498950e-01, 1.3738936977137095e-01,
             2.3143301754662895e+00 ]
   -
      name: bottom-2
      image_width: 120
      image_height: 96
      camera_matrix: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [86.66666666666666, 0.0, 60.28333333333333, 0.0, 94.54545454545453, 46.98333333333333, 0.0, 0.0, 1.0]
      distortion_coefficients: !!opencv-matrix
         rows: 1
         cols: 5
         dt: d
         data: [ -1.6000000000000000e-01, 4.4999999999999998e-02,
             4.0000000000000002e-04, -2.9999999999999997e-04, 0. ]
      cam_from_world_rotation: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [ 4.4721359549995787e-01, 8.9442719099991586e-01, 0.,
             -8.7929196653677411e-01, 4.3964598326838700e-01,
             -1.8318582636182792e-01, -1.6384638410380811e-01,
             8.1923192051904042e-02, 9.8307830462284862e-01 ]
      cam_from_world_translation: !!opencv-matrix
         rows: 3
         cols: 1
         dt: d
         data: [ -1.1180339887498950e-01, 1.3738936977137095e-01,
             2.3143301754662895e+00 ]
volume:
   min: [ -1.0349999999999999e+00, -5.3500000000000003e-01,
       -1.3999999999999999e+00 ]
   max: [ 1.0349999999999999e+00, 5.3500000000000003e-01, 0. ]
