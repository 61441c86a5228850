# shaker_twin defaults: the geometry of Korendiy et al. (2025), section 3, and its 10 Hz point.
# SI units (REP 103): metres, radians, seconds. Use a copy with --ros-args --params-file FILE
# (nodes) or --params-file FILE (shaker_twin's own commands). The names, units and meanings are
# those of shaker_twin.model.geometry.GEOMETRY_PARAMETERS; test_params_file.py keeps them equal.
/**:
  ros__parameters:
    geometry:
      l_oa: 0.002      # crank OA
      l_ab: 0.2612     # connecting rod AB
      l_bc: 0.0        # hinge C behind hinge B on the lower tray (0: coincident)
      l_cf: 0.0728     # rocker arm CF
      l_bb1: 0.0728    # radius of B's path about the virtual pivot B1 (= l_cf)
      l_kf: 0.0904     # rocker arm KF
      l_lq: 0.285      # upper guide LQ
      x_b1: 0.2132     # virtual pivot B1 (= F + (l_bc, 0))
      y_b1: 0.1627
      x_f: 0.2132      # fixed rocker pivot F
      y_f: 0.1627
      x_l: 0.1382      # fixed upper-guide pivot L
      y_l: 0.1627
      branch: lower    # solution of eq. (4): lower reproduces the paper, upper is the other
