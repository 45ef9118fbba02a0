"""A scene's cases and how they are grouped into tasks.

A case is one point of the outer product of the scene's axes (C order of its dimensions:
axes, then direction). Without continuation a few cases make a task; with
`continuation.direction` the cases of one line along U (the other axes fixed) form one task,
run in order, each starting from the previous case's settled state, so that hysteresis
shows, and different lines run in parallel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import Scene


@dataclass(frozen=True)
class Case:
    """One case of a scene: its flat index (C order of the dimensions) and axis values."""

    flat: int
    index: tuple
    values: dict
    direction: str = ""

    def label(self) -> str:
        def text(v):
            if isinstance(v, str):
                return v
            return "uniform" if v == math.inf else f"{v:g}"

        parts = [f"{k}={text(v)}" for k, v in self.values.items()]
        if self.direction:
            parts.append(f"direction={self.direction}")
        return ", ".join(parts)


def case_at(scene: Scene, flat: int) -> Case:
    """The case of a flat index (C order of the dimensions: axes, then direction)."""
    shape = scene.shape
    idx = np.unravel_index(flat, shape) if shape else ()
    names = list(scene.axes)
    values = {k: scene.axes[k][int(i)] for k, i in zip(names, idx[: len(names)], strict=True)}
    direction = scene.directions[int(idx[-1])] if scene.directions else ""
    return Case(flat, tuple(int(i) for i in idx), values, direction)


def cases(scene: Scene):
    """Every case of the scene, in C order of its dimensions (made as they are needed)."""
    return (case_at(scene, flat) for flat in range(scene.n_cases))


def tasks(scene: Scene, todo):
    """Group cases into tasks: a few cases together (more where each is cheap: a scene
    without U), or lines along U for continuation (each line one task, run in order)."""
    direction = scene.config["continuation"]["direction"]
    if scene.stability_only or direction == "none":
        size = LINEAR_BATCH if scene.stability_only else STEADY_BATCH
        batch: list[Case] = []
        for c in todo:
            batch.append(c)
            if len(batch) == size:
                yield batch
                batch = []
        if batch:
            yield batch
        return
    lines: dict = {}
    for c in todo:
        key = tuple((k, v) for k, v in c.values.items() if k != "U") + (c.direction,)
        lines.setdefault(key, []).append(c)
    for line in lines.values():
        down = (line[0].direction or direction) == "down"
        yield sorted(line, key=lambda c: c.values["U"], reverse=down)


LINEAR_BATCH = 16  # U_cr searches per task (each takes milliseconds)
STEADY_BATCH = 4  # steady states per task: a task costs about 2 ms of transfer in a pool
