image_width: 720
image_height: 576
camera_name: davinci_left
camera_matrix:
  rows: 3
  cols: 3
  data: [630.500000, 0.000000, 361.250000, 0.000000, 628.750000, 289.500000, 0.000000, 0.000000, 1.000000]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.250000, 0.080000, 0.001000, -0.000500, 0.012500]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.000000, 0.000000, 0.000000, 0.000000, 1.000000, 0.000000, 0.000000, 0.000000, 1.000000]
projection_matrix:
  rows: 3
  cols: 4
  data: [600.000000, 0.000000, 360.000000, 0.000000, 0.000000, 600.000000, 288.000000, 0.000000, 0.000000, 0.000000, 1.000000, 0.000000]
