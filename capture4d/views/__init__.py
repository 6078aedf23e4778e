"""Per-phone views: frames upright, the phone's trajectory, synchronisation."""

VIEWS = ("v1", "v2")  # the two phones of a sequence
