"image_width": &w 1280
'image_height': "1024"
camera_name: "it's \"left\"\t\u00e9"
camera_matrix: &K {rows: &three 3, cols: *three, data: [1035.3, &z 0, 597, *z, 1035.1, 520.4, *z, *z, &one 1]}
distortion_model: &m ''
distortion_coefficients: {rows: *one, cols: 4, data: [-0.0006, -0.0005, *z, *z]}
rectification_matrix: {rows: *three, cols: *three, data: [*one, *z, *z, *z, *one, *z, *z, *z, *one]}
projection_matrix: {rows: *three, cols: 4, data: [1120.2, 0, 642.2, -4641.6, 0, 1120.2, 520.7, 0, 0, 0, 1, 0]}
again: *K
