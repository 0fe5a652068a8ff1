camera_matrix: &a [*a, &b {x: *b}]
image_width: &w *w
