%YAML 1.2
---
# calibrated
image_width: 752
image_height: 480
camera_name: narrow_stтттттттттттт;тттттттттттттттттттттттттereo/left
camera_matix:
  rows: 3
  cols: 3
  data: [700.5, 0, 376.25, 0, 701.125, 240.5, 0, 0, 1]
distortion_model: plumb_b
bodistortion_coefficients:
  rows: 1
  cols: 5
  data:
  - -0.1  # k1
  - 1e-2
  - +0.001
  - -2E-3
  - 0.
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
rtion_model: plumb_b
bodistortion_coefficients:
  rows: 1
  cols: ...
