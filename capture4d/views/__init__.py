"""Per-phone views: frames upright, the phone's trajectory, synchronisation."""
