"""The observation layout of HexapodTip-v0 / HexapodWalk-v0: named blocks of a flat vector.

The layout is built from the list of (block, element names), so the slices follow the names: a block
is read or written as ``o[layout["force"]]`` and nothing holds a hard-coded index.
"""
from __future__ import annotations

LEGS = range(1, 7)
JOINTS = ("theta", "x", "z")


class ObsLayout:
    """Named contiguous blocks of a flat observation; ``names`` lists every element in order."""

    def __init__(self, blocks: list[tuple[str, list[str]]]):
        self.names: list[str] = []
        self._slices: dict[str, slice] = {}
        for block, names in blocks:
            if block in self._slices:
                raise ValueError(f"observation block {block!r} appears twice")
            self._slices[block] = slice(len(self.names), len(self.names) + len(names))
            self.names.extend(names)
        if len(set(self.names)) != len(self.names):
            raise ValueError("observation element names must be unique")

    def __getitem__(self, block: str) -> slice:
        return self._slices[block]

    def __contains__(self, block: str) -> bool:
        return block in self._slices

    def __len__(self) -> int:
        return len(self.names)

    @property
    def blocks(self) -> list[str]:
        return list(self._slices)

    def slices(self) -> dict[str, slice]:
        """{block: slice}: a plain dict, for code that writes every block on every tick."""
        return dict(self._slices)


def _per_leg(prefix: str) -> list[str]:
    return [f"{prefix}{n}" for n in LEGS]


def observation_layout(privileged: bool) -> ObsLayout:
    """The robot's own sensors and estimate; with ``privileged`` the ground truth is appended."""
    blocks = [
        ("imu_quat", ["imu_qw", "imu_qx", "imu_qy", "imu_qz"]),
        ("gyro", ["gyro_x", "gyro_y", "gyro_z"]),
        ("acc", ["acc_x", "acc_y", "acc_z"]),
        ("q", [f"q_{j}{n}" for n in LEGS for j in JOINTS]),
        ("qd", [f"qd_{j}{n}" for n in LEGS for j in JOINTS]),
        ("force", [f"force_{a}{n}" for n in LEGS for a in "xyz"]),
        ("contact", _per_leg("contact")),
        ("stance", _per_leg("stance")),
        ("swinging", _per_leg("swinging")),
        ("fasm_est", ["fasm_est_deg"]),
        ("tip_axis", _per_leg("tip_axis")),
    ]
    if privileged:
        blocks += [
            ("fasm_true", ["fasm_true_deg"]),
            ("cog", ["cog_x", "cog_y", "cog_z"]),
            ("platform_tilt", ["platform_tilt_deg"]),
            ("true_contact", _per_leg("true_contact")),
        ]
    return ObsLayout(blocks)
