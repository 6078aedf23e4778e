"""The scene branch: scan frames, sparse COLMAP model, TSDF fusion, meshing, evaluation."""
