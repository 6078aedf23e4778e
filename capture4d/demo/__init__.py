"""The built-in demo capture: a procedural room, its scan, and a two-phone sequence."""
