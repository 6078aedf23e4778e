"""2D keypoint detectors, one person per view: the 23 keypoints of ``body.skeleton.KEYPOINTS``
(COCO-17, then each foot's big toe, small toe and heel) as (x, y, confidence) in pixels."""
