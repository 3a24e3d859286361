# Sensor mounting in the base frame: xyz in m, rpy in rad (fixed axes X, Y, Z, as in URDF).
# camera_in_base is the optical frame (z forward, x right, y down): at the front of the base,
# looking forward and pitched 20 degrees down to see the ground and obstacles ahead. Its rpy is
# the plain optical rotation (-pi/2, 0, -pi/2) with the roll decreased by the 20 degree tilt.
camera_in_base:
  xyz: [0.30, 0.0, 0.05]
  rpy: [-1.9198621771937625, 0.0, -1.5707963267948966]
imu_in_base:
  xyz: [0.0, 0.0, 0.03]
  rpy: [0.0, 0.0, 0.0]
