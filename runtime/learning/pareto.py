"""The exact Pareto front of a power and a speed model over every configuration, vectorised with numpy.

The planner trades off *energy per metre* ``P / v`` (J/m) and *time per metre* ``1 / v`` (s/m), both minimised;
the front is also reported on (power, speed), power minimised and speed maximised. A configuration is on the front
when no other is at least as good on both objectives and better on one (weak dominance), so configurations with
identical objectives are all kept. Configurations whose predicted speed is not positive cannot cover a metre and
are left out.

For up to 2^24 options' worth of configurations the whole space is enumerated. Past that, only the options the
models use are enumerated and every other option is off (:func:`enumeration`), which the result states.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from arcus.runtime.domain.options import CP1_OPTIONS
from arcus.runtime.errors import InputError
from arcus.runtime.learning.predictor import Predictor, predictor_options, used_options
from arcus.runtime.learning.space import space_values

__all__ = [
    "MAX_ENUMERATED_OPTIONS",
    "Front",
    "enumeration",
    "front_records",
    "nondominated",
    "pareto_front",
]

MAX_ENUMERATED_OPTIONS = 24


def nondominated(a: npt.ArrayLike, b: npt.ArrayLike) -> npt.NDArray[np.bool_]:
    """Return a mask of the points not weakly dominated when minimising both ``a`` and ``b``.

    Sorts by ``a`` then ``b`` and compares each point with the running minimum of ``b`` before it: O(n log n).
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    n = a.size
    keep = np.zeros(n, dtype=np.bool_)
    if n == 0:
        return keep
    order = np.lexsort((b, a))
    sa, sb = a[order], b[order]
    run = np.minimum.accumulate(sb)
    prev = np.concatenate([[np.inf], run[:-1]])
    # The first point (in sorted order) to reach each running minimum has the smallest a among those with that b.
    starts = np.concatenate([[True], run[1:] < run[:-1]])
    first = np.maximum.accumulate(np.where(starts, np.arange(n), 0))
    prev_first = np.concatenate([[0], first[:-1]])
    dominated = (prev < sb) | ((prev == sb) & (sa[prev_first] < sa))
    keep[order] = ~dominated
    return keep


#: Point sets at least this large are first thinned by the front of a strided subset (:func:`_dominated_by_subset`).
PREFILTER_FROM = 65536


#: Points of the thinning subset spread over the whole set (a multiplicative hash of their index), and taken at
#: each objective's low end.
SPREAD_POINTS = 8192
END_POINTS = 1024


def _dominated_by_subset(a: npt.NDArray[np.float64], b: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
    """Mask of points some point of a subset's front beats strictly on ``a`` and at least ties on ``b``.

    Such points are dominated, so dropping them first leaves the front unchanged and the exact sort small. The
    subset is :data:`SPREAD_POINTS` indices spread by a multiplicative hash (a plain stride over configuration ids
    would hold the low options always off, and its front then thins half the space at best) and the
    :data:`END_POINTS` lowest on each objective; on CP1's models at most a few hundred of 2^20 points are left.
    """
    n = a.size
    ends = min(n, END_POINTS)
    # An index taken twice is the same point twice: harmless to the subset's front, so no np.unique (which
    # imports numpy.ma, 60 ms).
    sub = np.concatenate(
        [
            (np.arange(min(n, SPREAD_POINTS), dtype=np.int64) * 2654435761) % n,
            np.argpartition(a, ends - 1)[:ends],
            np.argpartition(b, ends - 1)[:ends],
        ]
    )
    keep = nondominated(a[sub], b[sub])
    fa, fb = a[sub][keep], b[sub][keep]
    order = np.argsort(fb, kind="stable")
    fb, best_a = fb[order], np.minimum.accumulate(fa[order])
    j = np.searchsorted(fb, b, side="right") - 1
    return (j >= 0) & (best_a[np.maximum(j, 0)] < a)


@dataclass(frozen=True, slots=True)
class Front:
    """Front configurations sorted by energy per metre (then time per metre, then id), with their predictions."""

    options: tuple[str, ...]
    configs: npt.NDArray[np.int64]
    power: npt.NDArray[np.float64]
    speed: npt.NDArray[np.float64]
    enumerated: int
    fixed_off: tuple[str, ...]

    @property
    def energy_per_m(self) -> npt.NDArray[np.float64]:
        """Joules per metre, ``P / v``."""
        return self.power / self.speed

    @property
    def time_per_m(self) -> npt.NDArray[np.float64]:
        """Seconds per metre, ``1 / v``."""
        return 1.0 / self.speed


def enumeration(n_options: int, used: tuple[int, ...] = ()) -> tuple[npt.NDArray[np.int64], tuple[int, ...]]:
    """Return the configuration ids to enumerate and the option indices held off.

    All ``2 ** n_options`` ids when that is at most 2^24; otherwise every combination of the ``used`` options
    with the rest off.

    Raises:
        InputError: when even the used options are more than 24.
    """
    if n_options <= MAX_ENUMERATED_OPTIONS:
        return np.arange(2**n_options, dtype=np.int64), ()
    if len(used) > MAX_ENUMERATED_OPTIONS:
        raise InputError("pareto", "options", f"the models use {len(used)} options; at most 24 can be enumerated")
    sub = np.arange(2 ** len(used), dtype=np.int64)
    ids = np.zeros_like(sub)
    for k, i in enumerate(used):
        ids |= ((sub >> k) & 1) << i
    return ids, tuple(i for i in range(n_options) if i not in set(used))


def pareto_front(
    power: Predictor,
    speed: Predictor,
    objectives: str = "energy-time",
    *,
    values: tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]] | None = None,
) -> Front:
    """Return the exact front of the two models over every configuration.

    Args:
        power: predicts watts.
        speed: predicts metres per second.
        objectives: ``energy-time`` (minimise P/v and 1/v, the planner's) or ``power-speed`` (minimise P,
            maximise v).
        values: both models' :func:`~arcus.runtime.learning.space.space_values`, when the caller has them already
            (spaces of up to 2^24 configurations), so they are not computed twice.

    Raises:
        InputError: when the models disagree on the options, or ``objectives`` is unknown.
    """
    options = predictor_options(power)
    if predictor_options(speed) != options:
        raise InputError("pareto", "options", "the power and speed models are over different options")
    used = tuple(sorted(set(used_options(power)) | set(used_options(speed))))
    ids, off = enumeration(len(options), used)
    if off:
        p, v = power.predict(ids), speed.predict(ids)
    elif values is not None:
        p, v = values
    else:
        p, v = space_values(power), space_values(speed)
    moving = v > 0
    if not moving.all():
        ids, p, v = ids[moving], p[moving], v[moving]
    if objectives == "energy-time":
        a, b = p / v, 1.0 / v
    elif objectives == "power-speed":
        a, b = p, -v
    else:
        raise InputError("pareto", "objectives", f"expected energy-time or power-speed, got {objectives!r}")
    if a.size >= PREFILTER_FROM:
        rest = np.flatnonzero(~_dominated_by_subset(a, b))
        ids, p, v, a, b = ids[rest], p[rest], v[rest], a[rest], b[rest]
    keep = nondominated(a, b)
    ids, p, v = ids[keep], p[keep], v[keep]
    order = np.lexsort((ids, 1.0 / v, p / v))
    return Front(options, ids[order], p[order], v[order], int(moving.size), tuple(options[i] for i in off))


def front_records(front: Front) -> list[dict[str, object]]:
    """Return the front in CP1's ``config_list.json`` form plus ``config`` (the id) and ``options`` (0/1 each).

    ``config_id`` is the index in the front, 0 first: the lowest energy per metre; ``power_load`` is the power in
    CP1's other unit, ``W * 1000 / 3600`` (mWh per second).
    """
    names = front.options or CP1_OPTIONS
    out: list[dict[str, object]] = []
    for k, (c, p, v) in enumerate(zip(front.configs.tolist(), front.power.tolist(), front.speed.tolist(), strict=True)):
        out.append(
            {
                "config_id": k,
                "config": int(c),
                "options": {name: int(c >> i & 1) for i, name in enumerate(names)},
                "power_load_w": float(p),
                "power_load": float(p) * 1000.0 / 3600.0,
                "speed": float(v),
            }
        )
    return out
