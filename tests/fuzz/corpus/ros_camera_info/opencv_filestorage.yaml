%YAML:1.0
---
image_width: 640
image_height: 480
M1: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1., 0., 2., 0., 1., 2., 0., 0., 1. ]
