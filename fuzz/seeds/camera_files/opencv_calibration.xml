<?xml version="1.0"?>
<opencv_storage>
<calibration_time>"Wed Dec 16 18:30:00 2026"</calibration_time>
<image_width>720</image_width>
<image_height>576</image_height>
<flags>0</flags>
<camera_matrix type_id="opencv-matrix">
  <rows>3</rows>
  <cols>3</cols>
  <dt>d</dt>
  <data>
    6.3050000000000000e+02 0.0000000000000000e+00 3.6125000000000000e+02 0.0000000000000000e+00
    6.2875000000000000e+02 2.8950000000000000e+02 0.0000000000000000e+00 0.0000000000000000e+00
    1.0000000000000000e+00</data></camera_matrix>
<distortion_coefficients type_id="opencv-matrix">
  <rows>5</rows>
  <cols>1</cols>
  <dt>d</dt>
  <data>
    -2.5000000000000000e-01 8.0000000000000002e-02 1.0000000000000000e-03 -5.0000000000000001e-04
    1.2500000000000001e-02</data></distortion_coefficients>
<avg_reprojection_error>2.5000000000000000e-01</avg_reprojection_error>
</opencv_storage>
