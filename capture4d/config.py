"""Workflow configuration: validation against ``schemas/config.schema.yaml``."""
from __future__ import annotations

from typing import Any

from .io import InputError
from .schema import load_schema, validate


def check_config(config: dict[str, Any], source: str = "config") -> dict[str, Any]:
    """Validate the merged configuration; raise one message naming the source and field."""
    validate(config, load_schema("config.schema.yaml"), source)
    tsdf = config["scene"]["tsdf"]
    if tsdf["sdf_trunc_m"] < 2 * tsdf["voxel_m"]:
        raise InputError(f"{source}, field 'scene.tsdf.sdf_trunc_m': must be at least twice voxel_m "
                         f"({tsdf['sdf_trunc_m']} < 2 x {tsdf['voxel_m']})")
    return config
