"""One line per figure: what it shows and what good looks like.

The report's caption files (``report/qc_<name>.rst``, ``report/dataset_<name>.rst``)
repeat these lines; tests/test_qc.py keeps them in step.
"""

SEQUENCE_CAPTIONS = {
    "registration": "Registered frames per view and their reprojection residuals; "
    "good: at least 50% of the sampled frames registered, trajectory residuals at most 2 px.",
    "keypoints": "Per-joint 2D confidence and reprojection error of the fitted body over time per view, and the "
    "median error of the fitted and triangulated joints; good: confidence mostly above 0.6, "
    "median error at most 8 px without long bright bands.",
    "fit_losses": "The SMPL fit's loss at the start and end of each stage, and its final weighted terms; "
    "good: every stage ends below where it started, no single term dominating.",
    "feet": "Foot contact of heels and toes over time, found from the triangulated keypoints' speed and height "
    "(not from the fit), and how far the fitted body's contact points slide per frame on those frames "
    "(where the fit was asked to hold them still: stance the keypoints miss, mostly each contact's first "
    "and last frames, is not counted); good: contact during stance phases, mean sliding at most 5 mm per frame.",
    "top_view": "Top view of both camera paths and the body's pelvis path over the scene's height map, "
    "with the contact markers; good: paths stay on the scanned floor, the pelvis path meets the markers.",
    "sync": "The laser dot's strength per view, with the frame after its last sighting and the sheet's start; "
    "below, the performer's two-view epipolar distance over the offset v2 - v1, with the keypoints' "
    "and the cue's offsets; good: the dot seen up to the start and never after, one sharp minimum of "
    "the keypoints' curve, both offsets and the sheet within a frame or two.",
    "overview": "The sequence at a glance: every QC figure and the key numbers of QC, contact alignment, "
    "simulation replay and (with ground truth) evaluation; good: every check passes.",
}

DATASET_CAPTIONS = {
    "figure3": "Histograms over the dataset, after the paper's Figure 3: (a) camera trajectory length, "
    "(b) human trajectory length, (c) scene floor area, (d) sequence duration.",
    "sequences": "One row per sequence of the sheet: duration, trajectory lengths, floor area and QC status, "
    "with failed sequences and the checks that warn; good: no warnings.",
}
