%YAML:1.0
---
rig_format_version: 1
cameras:
   -
      name: lat-1
      image_width: 720
      image_height: 576
      camera_matrix: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [ 520., 0., 3.6369999999999999e+02, 0.,
             5.6727272727272725e+02, 2.8439999999999998e+02, 0., 0., 1. ]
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
      image_width: 720
      image_height: 576
      camera_matrix: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [ 520., 0., 3.6019999999999999e+02, 0.,
             5.6727272727272725e+02, 2.8639999999999998e+02, 0., 0., 1. ]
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
      image_width: 720
      image_height: 576
      camera_matrix: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [ 520., 0., 3.6619999999999999e+02, 0.,
             5.6727272727272725e+02, 2.8289999999999998e+02, 0., 0., 1. ]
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
      image_width: 720
      image_height: 576
      camera_matrix: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [ 520., 0., 3.6269999999999999e+02, 0.,
             5.6727272727272725e+02, 2.8739999999999998e+02, 0., 0., 1. ]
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
      image_width: 720
      image_height: 576
      camera_matrix: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [ 520., 0., 3.6519999999999999e+02, 0.,
             5.6727272727272725e+02, 2.8539999999999998e+02, 0., 0., 1. ]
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
      image_width: 720
      image_height: 576
      camera_matrix: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [ 520., 0., 3.6169999999999999e+02, 0.,
             5.6727272727272725e+02, 2.8189999999999998e+02, 0., 0., 1. ]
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
