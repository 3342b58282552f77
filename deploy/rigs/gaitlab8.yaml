%YAML:1.0
---
rig_format_version: 1
cameras:
   -
      name: gait-1
      image_width: 640
      image_height: 480
      camera_matrix: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [ 560., 0., 3.1850000000000000e+02, 0., 560.,
             2.3950000000000000e+02, 0., 0., 1. ]
      distortion_coefficients: !!opencv-matrix
         rows: 1
         cols: 5
         dt: d
         data: [ -1.1000000000000000e-01, 2.0000000000000000e-02, 0., 0.,
             0. ]
      cam_from_world_rotation: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [ -2.9667389312970660e-01, 9.5497884852768511e-01, 0.,
             2.3893239455913629e-01, 7.4226778737505328e-02,
             -9.6819507133040639e-01, -9.2460581436929157e-01,
             -2.8723820112058568e-01, -2.5019653045457957e-01 ]
      cam_from_world_translation: !!opencv-matrix
         rows: 3
         cols: 1
         dt: d
         data: [ 0., 8.7137556419736573e-01, 4.6217206584176802e+00 ]
   -
      name: gait-2
      image_width: 640
      image_height: 480
      camera_matrix: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [ 560., 0., 3.1950000000000000e+02, 0., 560.,
             2.4050000000000000e+02, 0., 0., 1. ]
      distortion_coefficients: !!opencv-matrix
         rows: 1
         cols: 5
         dt: d
         data: [ -1.1000000000000000e-01, 2.0000000000000000e-02, 0., 0.,
             0. ]
      cam_from_world_rotation: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [ -8.7537003283804704e-01, 4.8345351959533434e-01, 0.,
             2.1206200259068500e-01, 3.8397222203882253e-01,
             -8.9866291776160290e-01, -4.3446175052165947e-01,
             -7.8666258783130960e-01, -4.3863989813992360e-01 ]
      cam_from_world_translation: !!opencv-matrix
         rows: 3
         cols: 1
         dt: d
         data: [ 2.2204460492503131e-16, 8.0879662598544266e-01,
             4.2703923472521277e+00 ]
   -
      name: gait-3
      image_width: 640
      image_height: 480
      camera_matrix: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [ 560., 0., 3.2050000000000000e+02, 0., 560.,
             2.3850000000000000e+02, 0., 0., 1. ]
      distortion_coefficients: !!opencv-matrix
         rows: 1
         cols: 5
         dt: d
         data: [ -1.1000000000000000e-01, 2.0000000000000000e-02, 0., 0.,
             0. ]
      cam_from_world_rotation: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [ -8.7537003283804715e-01, -4.8345351959533434e-01, 0.,
             -1.4560052479119512e-01, 2.6363307122965746e-01,
             -9.5357123013152356e-01, 4.6100736739193754e-01,
             -8.3472767903364875e-01, -3.0116757638473146e-01 ]
      cam_from_world_translation: !!opencv-matrix
         rows: 3
         cols: 1
         dt: d
         data: [ 0., 8.5821410711837132e-01, 3.9235024312491498e+00 ]
   -
      name: gait-4
      image_width: 640
      image_height: 480
      camera_matrix: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [ 560., 0., 3.1850000000000000e+02, 0., 560.,
             2.3950000000000000e+02, 0., 0., 1. ]
      distortion_coefficients: !!opencv-matrix
         rows: 1
         cols: 5
         dt: d
         data: [ -1.1000000000000000e-01, 2.0000000000000000e-02, 0., 0.,
             0. ]
      cam_from_world_rotation: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [ -2.9667389312970666e-01, -9.5497884852768511e-01, 0.,
             -3.5418797367935784e-01, 1.1003209674557615e-01,
             -9.2867853264016109e-01, 8.8686835575308132e-01,
             -2.7551467574433997e-01, -3.7088567377740184e-01 ]
      cam_from_world_translation: !!opencv-matrix
         rows: 3
         cols: 1
         dt: d
         data: [ 2.2204460492503131e-16, 8.3581067937614506e-01,
             4.9174198241116063e+00 ]
   -
      name: gait-5
      image_width: 640
      image_height: 480
      camera_matrix: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [ 560., 0., 3.1950000000000000e+02, 0., 560.,
             2.4050000000000000e+02, 0., 0., 1. ]
      distortion_coefficients: !!opencv-matrix
         rows: 1
         cols: 5
         dt: d
         data: [ -1.1000000000000000e-01, 2.0000000000000000e-02, 0., 0.,
             0. ]
      cam_from_world_rotation: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [ 2.9667389312970655e-01, -9.5497884852768522e-01, 0.,
             -2.3893239455913626e-01, -7.4226778737505286e-02,
             -9.6819507133040639e-01, 9.2460581436929157e-01,
             2.8723820112058557e-01, -2.5019653045457951e-01 ]
      cam_from_world_translation: !!opencv-matrix
         rows: 3
         cols: 1
         dt: d
         data: [ 4.4408920985006262e-16, 8.7137556419736573e-01,
             4.6217206584176811e+00 ]
   -
      name: gait-6
      image_width: 640
      image_height: 480
      camera_matrix: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [ 560., 0., 3.2050000000000000e+02, 0., 560.,
             2.3850000000000000e+02, 0., 0., 1. ]
      distortion_coefficients: !!opencv-matrix
         rows: 1
         cols: 5
         dt: d
         data: [ -1.1000000000000000e-01, 2.0000000000000000e-02, 0., 0.,
             0. ]
      cam_from_world_rotation: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [ 8.7537003283804682e-01, -4.8345351959533500e-01, 0.,
             -2.1206200259068528e-01, -3.8397222203882236e-01,
             -8.9866291776160301e-01, 4.3446175052166003e-01,
             7.8666258783130927e-01, -4.3863989813992355e-01 ]
      cam_from_world_translation: !!opencv-matrix
         rows: 3
         cols: 1
         dt: d
         data: [ 0., 8.0879662598544311e-01, 4.2703923472521286e+00 ]
   -
      name: gait-7
      image_width: 640
      image_height: 480
      camera_matrix: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [ 560., 0., 3.1850000000000000e+02, 0., 560.,
             2.3950000000000000e+02, 0., 0., 1. ]
      distortion_coefficients: !!opencv-matrix
         rows: 1
         cols: 5
         dt: d
         data: [ -1.1000000000000000e-01, 2.0000000000000000e-02, 0., 0.,
             0. ]
      cam_from_world_rotation: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [ 8.7537003283804693e-01, 4.8345351959533456e-01, 0.,
             1.4560052479119517e-01, -2.6363307122965735e-01,
             -9.5357123013152334e-01, -4.6100736739193776e-01,
             8.3472767903364853e-01, -3.0116757638473141e-01 ]
      cam_from_world_translation: !!opencv-matrix
         rows: 3
         cols: 1
         dt: d
         data: [ -2.2204460492503131e-16, 8.5821410711837087e-01,
             3.9235024312491498e+00 ]
   -
      name: gait-8
      image_width: 640
      image_height: 480
      camera_matrix: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [ 560., 0., 3.1950000000000000e+02, 0., 560.,
             2.4050000000000000e+02, 0., 0., 1. ]
      distortion_coefficients: !!opencv-matrix
         rows: 1
         cols: 5
         dt: d
         data: [ -1.1000000000000000e-01, 2.0000000000000000e-02, 0., 0.,
             0. ]
      cam_from_world_rotation: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [ 2.9667389312970704e-01, 9.5497884852768500e-01, 0.,
             3.5418797367935784e-01, -1.1003209674557630e-01,
             -9.2867853264016098e-01, -8.8686835575308109e-01,
             2.7551467574434030e-01, -3.7088567377740184e-01 ]
      cam_from_world_translation: !!opencv-matrix
         rows: 3
         cols: 1
         dt: d
         data: [ 2.2204460492503131e-16, 8.3581067937614506e-01,
             4.9174198241116054e+00 ]
volume:
   min: [ -2., -7.5000000000000000e-01, 0. ]
   max: [ 2., 7.5000000000000000e-01, 2. ]
