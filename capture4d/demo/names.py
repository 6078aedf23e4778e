"""The names of a demo dataset's scenes and sequences (light: the workflow imports it to plan)."""


def numbered(name: str, index: int) -> str:
    """The index-th name of a series that starts with ``name``: demo, demo1, demo2; seq0, seq1."""
    return name if index == 0 else f"{name.rstrip('0123456789') or name}{index}"


def demo_rows(scene: str, sequence: str, scenes: int, sequences: int) -> list[tuple[str, str]]:
    """(scene, sequence) of every sequence the demo generates, in the sheet's order."""
    return [(numbered(scene, i), numbered(sequence, j)) for i in range(scenes) for j in range(sequences)]
