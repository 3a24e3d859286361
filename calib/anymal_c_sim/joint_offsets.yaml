# Joint zero offsets (rad), added after the board's sign: q = sign * q_drive + offset.
# Simulation: small, different per joint, so that every run exercises the offset path (the
# simulated drives report q_drive = sign * (q_urdf - offset)). |offset| <= 0.5.
joint_zero_offsets_rad:
  LF_HAA: 0.012
  LF_HFE: -0.021
  LF_KFE: 0.027
  RF_HAA: -0.008
  RF_HFE: 0.017
  RF_KFE: -0.025
  LH_HAA: 0.005
  LH_HFE: -0.014
  LH_KFE: 0.022
  RH_HAA: -0.019
  RH_HFE: 0.010
  RH_KFE: -0.029
