"""In-the-wild 4D human-scene capture."""
