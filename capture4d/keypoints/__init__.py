"""2D keypoint detectors, one person per view, COCO-17 (x, y, confidence) in pixels."""
