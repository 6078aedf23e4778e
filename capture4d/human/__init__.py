"""The human branch: triangulation, the SMPL fit, and its evaluation."""
