%YAML:1.0
---
rig_format_version: 1
cameras:
  - { name: a, image_width: 0, image_height: 576 }
  - { name: a, image_width: 720, image_height: 576 }
volume: { min: [ 0, 0, .Nan ], max: [ 1, 1, 1 ] }
