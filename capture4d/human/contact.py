"""Contact-marker alignment (paper, supplementary 1.2).

The performer starts on one marker and stops on another. A rigid transform in the
ground plane, M = [R_z(phi) | T], moves the body and both cameras together so that the
feet's contact point (``capture4d.body.soles``: the centre of both feet, or one foot when
the sheet's contact says so) at each annotated frame meets its marker. Body and cameras
move as one, so every projection into the images is unchanged.

The paper fits M by gradient descent on its contact loss; the same least-squares
problem has an exact solution (translation from the centroids, yaw from the 2D
cross-covariance), which is the default here; the gradient-descent form is kept for
comparison.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from ..body.soles import FEET, contact_point, foot_points
from ..geometry import rigid, fit_yaw_translation, rot_z
from ..io import InputError

MIN_YAW_SPREAD_M = 0.5  # contacts closer together than this cannot fix the yaw: translation only


def resolve_contacts(contacts: list[dict], markers: dict[int, np.ndarray], frames: int, where: str) -> list[dict]:
    """The sheet's contacts (``capture4d.sheet``: frame, marker or point, foot) as frame, target point and foot."""
    resolved = []
    for i, item in enumerate(contacts):
        field = f"{where}, field 'contacts[{i}]'"
        frame, marker = item["frame"], item.get("marker")
        if not 0 <= frame < frames:
            raise InputError(f"{field}: frame {frame} is outside the sequence's {frames} frames")
        if marker is not None and marker not in markers:
            raise InputError(
                f"{field}: marker {marker} is neither in markers.tsv nor detected in the scan "
                f"(known: {sorted(markers)})"
            )
        target = markers[marker] if marker is not None else item["point"]
        resolved.append(
            {"frame": frame, "marker": marker, "target": np.asarray(target, float), "foot": item.get("foot", "both")}
        )
    return resolved


def contact_transform(points: np.ndarray, targets: np.ndarray) -> tuple[float, np.ndarray]:
    """The exact minimiser of sum ||R_z(phi) p_i + T - c_i||^2 over phi and T
    (``geometry.fit_yaw_translation``).

    With the contacts all within MIN_YAW_SPREAD_M of each other (one contact, say) the
    yaw is not observable and stays 0: translation only.
    """
    centre_p = points.mean(0)
    if np.linalg.norm(points[:, :2] - centre_p[:2], axis=1).max() * 2 < MIN_YAW_SPREAD_M:
        return 0.0, targets.mean(0) - centre_p
    _, phi, shift = fit_yaw_translation(points, targets)
    return phi, shift


def contact_transform_gd(
    points: np.ndarray, targets: np.ndarray, iterations: int = 2000, learning_rate: float = 0.01
) -> tuple[float, np.ndarray]:
    """The paper's formulation: Adam on (phi, T) over the mean squared contact distance.

    The paper's printed loss keeps only the height term; the height alone fixes neither
    the yaw nor the ground-plane translation, so the full 3D distance is minimised.
    """
    p = torch.as_tensor(points, dtype=torch.float64)
    c = torch.as_tensor(targets, dtype=torch.float64)
    phi = torch.zeros((), dtype=torch.float64, requires_grad=True)
    shift = torch.zeros(3, dtype=torch.float64, requires_grad=True)
    optimiser = torch.optim.Adam([phi, shift], lr=learning_rate)
    fixed_yaw = contact_transform(points, targets)[0] == 0.0
    for _ in range(iterations):
        optimiser.zero_grad()
        cos, sin = torch.cos(phi), torch.sin(phi)
        x = cos * p[:, 0] - sin * p[:, 1]
        y = sin * p[:, 0] + cos * p[:, 1]
        moved = torch.stack([x, y, p[:, 2]], 1) + shift
        loss = ((moved - c) ** 2).sum(1).mean()
        loss.backward()
        if fixed_yaw and phi.grad is not None:
            phi.grad.zero_()
        optimiser.step()
    return float(phi.detach()), shift.detach().numpy()


def yaw_transform(phi: float, translation: np.ndarray) -> np.ndarray:
    """M = [R_z(phi) | T] as a 4x4 matrix (paper eq. 1)."""
    return rigid(rot_z(phi), translation)


def transform_points(M: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points @ M[:3, :3].T + M[:3, 3]


def transform_body(
    M: np.ndarray, global_orient: np.ndarray, transl: np.ndarray, pelvis_rest: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The paper's body update: theta_g' = R_c theta_g; P_w' = R_c P_w + T_c; gamma' = P_w' - P_l'.

    SMPL's global orientation turns the body about its root joint, so the pelvis offset
    P_l' of the re-posed model is the shaped rest pelvis ``pelvis_rest`` whatever
    theta_g' is, and the pelvis world position is P_w = pelvis_rest + transl.
    """
    R_c = M[:3, :3]
    orient = Rotation.from_matrix(R_c[None] @ Rotation.from_rotvec(global_orient).as_matrix()).as_rotvec()
    pelvis_world = transform_points(M, pelvis_rest + transl)
    return orient, pelvis_world - pelvis_rest


def transform_cameras(M: np.ndarray, c2w: np.ndarray) -> np.ndarray:
    """Camera-to-world poses after M: c2w' = M c2w, i.e. the paper's R_v' = R_v R_c^T and
    T_v' = T_v - R_v R_c^T T_c for the world-to-camera (R_v, T_v)."""
    return M @ c2w


def rms_distance(points: np.ndarray, targets: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((points - targets) ** 2, axis=-1))))


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) frame of each run of True."""
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1))


def propose_contacts(
    feet: np.ndarray,
    markers: dict[int, np.ndarray],
    fps: float,
    still_speed_mps: float,
    near_m: float,
    min_still_s: float,
    window_s: float,
) -> list[dict]:
    """Contact frames proposed from the motion: the performer still for ``min_still_s`` on a
    marker (within ``near_m`` in the ground plane), in the first and the last ``window_s``.

    ``feet`` (T, 4, 3) are the heels and big toes (``capture4d.body.soles``). Per frame the
    stance is the one of both feet (centre), the left or the right foot whose point, with that
    foot (or both) still, lies nearest a marker; the proposal says which (``foot``). The start
    proposal is the first frame of the first such run on one marker, the end proposal the last
    frame of the last.
    """
    if not markers or len(feet) < 2:
        return []
    points = foot_points(feet)
    still = np.linalg.norm(np.gradient(points, 1.0 / fps, axis=0), axis=-1) < still_speed_mps  # (T, 2)
    stances = np.stack([points.mean(1), points[:, 0], points[:, 1]], 1)  # (T, 3: FEET, 3)
    stance_still = np.stack([still.all(1), still[:, 0], still[:, 1]], 1)
    ids = sorted(markers)
    positions = np.array([markers[i] for i in ids])
    distance = np.linalg.norm(stances[:, :, None, :2] - positions[None, None, :, :2], axis=-1)  # (T, 3, M)
    distance = np.where(stance_still[..., None], distance, np.inf)
    best = distance.reshape(len(feet), -1).argmin(1)
    foot, nearest = np.unravel_index(best, distance.shape[1:])
    closest = distance.reshape(len(feet), -1).min(1)
    runs = [
        (a, b)
        for a, b in _runs(closest < near_m)
        if b - a + 1 >= min_still_s * fps and (nearest[a : b + 1] == nearest[a]).all()
    ]
    last = len(feet) - 1
    proposals = []
    if runs and runs[0][0] <= window_s * fps:
        proposals.append((runs[0][0], "start"))
    if runs and runs[-1][1] >= last - window_s * fps and (not proposals or runs[-1] != runs[0]):
        proposals.append((runs[-1][1], "end"))
    return [
        {
            "frame": int(frame),
            "marker": int(ids[nearest[frame]]),
            "foot": FEET[foot[frame]],
            "where": where,
            "distance_m": float(closest[frame]),
        }
        for frame, where in proposals
    ]


def _fit(method: str):
    return contact_transform if method == "closed_form" else contact_transform_gd


def _other_stances(feet: np.ndarray, contacts: list[dict], index: int, method: str) -> dict:
    """The residual (RMS over all contacts, m) of a refit with contact ``index`` on each other stance
    (one foot, the other, or both)."""
    targets = np.array([c["target"] for c in contacts])
    out = {}
    for foot in FEET:
        if foot == contacts[index]["foot"]:
            continue
        feet_of = [foot if i == index else c["foot"] for i, c in enumerate(contacts)]
        points = np.array([contact_point(feet[c["frame"]], f) for c, f in zip(contacts, feet_of)])
        phi, shift = _fit(method)(points, targets)
        out[foot] = rms_distance(transform_points(yaw_transform(phi, shift), points), targets)
    return out


_STANCE_WORDS = {"both": "both feet", "left": "the left foot", "right": "the right foot"}


def _advice(report: dict, gate_m: float) -> str:
    """What a rejected alignment tells the user: the contact that is off most, and the one
    change of stance (a contact on one foot, say) that would have matched, if any."""
    worst = report["off_contact"]
    off = report["contacts"][worst]
    target = f"marker {off['marker']}" if off["marker"] is not None else "its point"
    text = (
        f"contact {worst} (frame {off['frame']}, {target}, on {_STANCE_WORDS[off['foot']]}) is "
        f"{off['distance_after_m']:.3f} m off after the best fit (gate {gate_m:.3f} m); "
    )
    residual, index, foot = min(
        (r, i, f) for i, c in enumerate(report["contacts"]) for f, r in c["other_stances_m"].items()
    )
    if residual <= gate_m:
        return text + (
            f"with contact {index} on {_STANCE_WORDS[foot]} it would match ({residual:.3f} m): "
            f"set that contact's foot to {foot!r} in the sheet"
        )
    return text + f"no contact on another stance would match either (best {residual:.3f} m)"


def _status(before: float, after: float, scan: dict, tolerance_m: float, gate_m: float, scan_gate_px: float) -> str:
    """decide_alignment's verdict on a fitted M from the residuals before and after it and the scan's check."""
    if before <= tolerance_m:
        return "within_tolerance"
    if after > gate_m:
        return "rejected"
    if scan and scan["scan_px_after"] > max(scan_gate_px, scan["scan_px_before"]):
        return "scan_disagrees"
    return "aligned"


def _contact_entries(contacts: list[dict], points: np.ndarray, moved: np.ndarray, targets: np.ndarray) -> list[dict]:
    """Each contact with its feet point before and after M and its distances to its marker."""
    return [
        {
            "frame": c["frame"],
            "marker": c["marker"],
            "foot": c["foot"],
            "target": c["target"],
            "feet_before": p,
            "feet_after": m,
            "distance_before_m": float(np.linalg.norm(p - t)),
            "distance_after_m": float(np.linalg.norm(m - t)),
        }
        for c, p, m, t in zip(contacts, points, moved, targets)
    ]


def decide_alignment(
    feet: np.ndarray,
    contacts: list[dict],
    method: str,
    tolerance_m: float,
    gate_m: float,
    scan_px: Callable[[np.ndarray], float] | None,
    scan_gate_px: float,
) -> tuple[np.ndarray, dict]:
    """Fit M to the resolved ``contacts`` for the feet (T, 4, 3: heels and big toes) and decide
    whether to apply it.

    Returns the transform to apply (identity unless the status is "aligned") and the
    report: "within_tolerance" when the feet already meet their markers within
    ``tolerance_m`` (a performer stands on a marker to a few centimetres, so aligning any
    closer would fit the stance rather than a registration error); "rejected" when the
    fitted M still leaves more than ``gate_m``; else "aligned". Each contact reports its
    distance before and after M; a rejection names the contact that is off most
    (``off_contact``) and, per contact, the residual a refit would leave had the performer
    stood on it otherwise (one foot, the other, both: ``other_stances_m``); ``advice`` says
    which, if any, would have matched.

    ``scan_px(M)`` is the median reprojection (px) of the scan points the registered frames
    matched, with the cameras moved by M. The cameras were registered against the scan, so a
    move the scan disagrees with (it would put the scan's points more than ``scan_gate_px``
    off) shows the feet, not the cameras, are off (the fit's feet or the performer's stance):
    the status is then "scan_disagrees" and the registration is kept. Had the registration
    been off instead, moving the cameras onto the markers would bring the scan closer, not
    further.
    """
    points = np.array([contact_point(feet[c["frame"]], c["foot"]) for c in contacts])
    targets = np.array([c["target"] for c in contacts])
    phi, shift = _fit(method)(points, targets)
    candidate = yaw_transform(phi, shift)
    moved = transform_points(candidate, points)
    before = rms_distance(points, targets)
    after = rms_distance(moved, targets)
    scan = {} if scan_px is None else {"scan_px_before": scan_px(np.eye(4)), "scan_px_after": scan_px(candidate)}
    status = _status(before, after, scan, tolerance_m, gate_m, scan_gate_px)
    report = {
        "status": status,
        "residual_before_m": before,
        "residual_after_m": after,
        **scan,
        "yaw_deg": float(np.degrees(phi)),
        "translation_m": shift,
        "transform": candidate,
        "contacts": _contact_entries(contacts, points, moved, targets),
    }
    if status == "rejected":
        for i, entry in enumerate(report["contacts"]):
            entry["other_stances_m"] = _other_stances(feet, contacts, i, method)
        report["off_contact"] = int(np.argmax([c["distance_after_m"] for c in report["contacts"]]))
        report["advice"] = _advice(report, gate_m)
    return (candidate if status == "aligned" else np.eye(4)), report


def explain_kept(decision: dict, tolerance_m: float, gate_m: float, scan_gate_px: float) -> str:
    """Why ``decide_alignment`` kept the registration, in a sentence for the log."""
    if decision["status"] == "within_tolerance":
        return (
            f"the feet already meet the markers within {tolerance_m:.3f} m "
            f"({decision['residual_before_m']:.3f} m); moving the registered cameras would fit the performer's "
            "stance, not a registration error: kept"
        )
    if decision["status"] == "rejected":
        return (
            f"foot-to-marker residual {decision['residual_after_m']:.3f} m after alignment exceeds the gate "
            f"{gate_m:.3f} m; keeping the unaligned body and cameras. {decision['advice']}"
        )
    offsets = ", ".join(
        f"contact {i} {c['distance_before_m']:.3f} m from its target" for i, c in enumerate(decision["contacts"])
    )
    return (
        f"the contacts would move the cameras by {np.linalg.norm(decision['translation_m']):.3f} m and "
        f"{decision['yaw_deg']:.2f} deg of yaw, which puts the scan's points "
        f"{decision['scan_px_after']:.1f} px off in the registered frames ({decision['scan_px_before']:.1f} px "
        f"as registered, gate {scan_gate_px:.1f} px): the feet, not the cameras, are off ({offsets}); "
        "keeping the registration"
    )


def move_body(
    M: np.ndarray, body: dict, pelvis_rest: np.ndarray, world_points: tuple[str, ...] = ("joints", "keypoints", "feet")
) -> dict:
    """A copy of a fitted body (body.npz arrays) moved by M: parameters and world points."""
    moved = dict(body)
    moved["global_orient"], moved["transl"] = transform_body(M, body["global_orient"], body["transl"], pelvis_rest)
    for key in world_points:
        if key in body:
            moved[key] = transform_points(M, body[key])
    return moved
