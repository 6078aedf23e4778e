"""Body models in SMPL's layout: the built-in stand-in, real SMPL files, and LBS in PyTorch."""
