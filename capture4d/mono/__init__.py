"""The paper's monocular baseline (supplementary section 2): one phone's video to a metric,
world-grounded body and scene.

A scene estimator gives, per overlapping chunk of frames, camera poses and depth (point)
maps in that chunk's own arbitrary scale (``formats.read_scene_chunk``; built in:
``sfm``, structure from motion with pycolmap); the chunks are chained into one frame by
robust Procrustes on their overlap (``align``, eq. 3-4). A human estimator gives SMPL per
frame in the camera with a weak-perspective camera (``formats.read_human``, eq. 5; built in:
``human``, a single-view fit to the 2D keypoints); the metric scale is the median ratio of
the point map's depth to the body's depth (``scale``, eq. 6); ``world`` puts body and
cameras into the scan's world.
"""
