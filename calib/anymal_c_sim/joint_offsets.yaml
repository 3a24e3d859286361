# Joint zero offsets (rad), added after the board's sign: q = sign * q_drive + offset.
# All zero in simulation; |offset| <= 0.5.
joint_zero_offsets_rad:
  LF_HAA: 0.0
  LF_HFE: 0.0
  LF_KFE: 0.0
  RF_HAA: 0.0
  RF_HFE: 0.0
  RF_KFE: 0.0
  LH_HAA: 0.0
  LH_HFE: 0.0
  LH_KFE: 0.0
  RH_HAA: 0.0
  RH_HFE: 0.0
  RH_KFE: 0.0
