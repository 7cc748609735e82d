"""One rule for "beyond the seed-to-seed spread", shared by every experiment script.

A figure is summarised by its values: one per training seed for a learner (that seed's mean over
its evaluation episodes), one per episode for a policy that does not train (planners, random).
The difference of two means is *beyond the spread* when Welch's two-sided test puts it below
p = 0.05: t = difference / sqrt(s1²/n1 + s2²/n2), each s the sample standard deviation (ddof 1)
of that side's values, on the Welch–Satterthwaite degrees of freedom. With 10 seeds a side that
is close to "more than twice the standard error" (also reported, as a scale); with 2 or 3 seeds
it asks for much more (3 against 3: |t| > 2.8 or so), since a spread from so few seeds is itself
uncertain. A side with one value has no spread, so the verdict is None ("n/a") — unless it is a
*yardstick*: a deterministic policy tested on the same seeded starts as the other side (a
planner), whose single value is taken as exact (then the test is a one-sample t-test).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from scipy import stats

ALPHA = 0.05  # a difference with Welch p below this is beyond the spread
VERDICT = {True: "yes", False: "no", None: "n/a (one seed)"}


def summary(values: Sequence[float]) -> dict:
    """{"mean", "std" (ddof 1; 0 for one value), "n", "values"} of per-seed or per-episode values."""
    values = [float(v) for v in values]
    if not values:
        raise ValueError("spread.summary needs at least one value")
    if not all(np.isfinite(values)):
        raise ValueError(f"spread.summary got a value that is not a finite number: {values}")
    return {"mean": float(np.mean(values)), "std": float(np.std(values, ddof=1)) if len(values) > 1 else 0.0,
            "n": len(values), "values": values}


def from_population(mean: float, std: float, n: int) -> dict:
    """``summary``'s fields from a mean and a population std (ddof 0) over ``n`` values, as
    ``evaluate.Evaluation.summary`` stores them."""
    return {"mean": float(mean), "std": float(std) * float(np.sqrt(n / (n - 1))) if n > 1 else 0.0, "n": int(n)}


def difference(a: dict, b: dict, *, yardstick: bool = False, alpha: float = ALPHA) -> dict:
    """``a`` - ``b`` (two ``summary`` dicts): {"delta", "two_se", "welch_p", "beyond_spread"}.

    ``welch_p`` and ``beyond_spread`` (``welch_p < alpha``) are None when a side has a single value,
    except that with ``yardstick`` a single-valued side counts as exact (module docstring). When
    neither side varies at all, p is 0 for any difference and 1 for none (a difference within
    float rounding of the means counts as none).
    """
    variances = [side["std"] ** 2 / side["n"] for side in (a, b)]
    error = float(np.sqrt(sum(variances)))
    delta = float(a["mean"] - b["mean"])
    counts = sorted((a["n"], b["n"]))
    if not (counts[0] > 1 or (yardstick and counts[1] > 1)):
        return {"delta": delta, "two_se": 2 * error, "welch_p": None, "beyond_spread": None}
    if error == 0:
        welch_p = 1.0 if np.isclose(a["mean"], b["mean"], rtol=1e-9, atol=1e-12) else 0.0
    else:
        dof = error ** 4 / sum(v ** 2 / (side["n"] - 1) for v, side in zip(variances, (a, b)) if v > 0)
        welch_p = float(2 * stats.t.sf(abs(delta) / error, dof))
    return {"delta": delta, "two_se": 2 * error, "welch_p": welch_p, "beyond_spread": bool(welch_p < alpha)}


def format_p(p: float | None) -> str:
    """A Welch p as the tables print it ("–" when there is none)."""
    return "–" if p is None else f"{p:.3f}" if p >= 0.001 else "< 0.001"
