"""Loading and filtering the pairs a command reads (through ``deeplocnet.sim.dataset``).

    pairs = select_pairs(load_pairs(path, fmt), layouts="a,b", exclude_layouts=None,
                         max_distance=15.0, deduplicate_rows=False, max_pairs=None, seed=0)

Filters apply in this order: deduplicate, layouts kept, layouts dropped,
``de <= max_distance``, then a seeded random subsample of ``max_pairs``
(kept in file order). Each step raises ``ValueError`` if it leaves nothing.
"""

from __future__ import annotations

import numpy as np

from deeplocnet.sim.dataset import LabelledPairs, deduplicate


def _names(csv: str | None) -> list[str] | None:
    if csv is None:
        return None
    names = [s.strip() for s in csv.split(",") if s.strip()]
    if not names:
        raise ValueError(f"layout list == {csv!r}, names no layout")
    return names


def select_pairs(
    pairs: LabelledPairs,
    *,
    layouts: str | None = None,
    exclude_layouts: str | None = None,
    max_distance: float | None = None,
    deduplicate_rows: bool = False,
    max_pairs: int | None = None,
    seed: int = 0,
) -> LabelledPairs:
    """The pairs that pass the filters (see the module docstring)."""
    notes = []
    if deduplicate_rows:
        pairs = deduplicate(pairs)
        notes.append("deduplicated")
    keep, drop = _names(layouts), _names(exclude_layouts)
    keep_mask = np.ones(len(pairs), dtype=bool)  # both lists checked against the data as given
    if keep is not None:
        keep_mask &= pairs.layout_mask(keep, "layouts")
        notes.append(f"layouts {','.join(keep)}")
    if drop is not None:
        keep_mask &= ~pairs.layout_mask(drop, "exclude_layouts")
        notes.append(f"without layouts {','.join(drop)}")
    if not keep_mask.all():
        pairs = pairs.subset(keep_mask)
    if max_distance is not None:
        if not max_distance > 0:
            raise ValueError(f"max_distance == {max_distance}, must be > 0")
        pairs = pairs.subset(pairs.de <= max_distance)
        notes.append(f"de <= {max_distance:g} {pairs.units}")
    if max_pairs is not None:
        if max_pairs < 1:
            raise ValueError(f"max_pairs == {max_pairs}, must be >= 1")
        if len(pairs) > max_pairs:
            idx = np.sort(np.random.default_rng(seed).choice(len(pairs), max_pairs, replace=False))
            pairs = pairs.subset(idx)
            notes.append(f"random {max_pairs} (seed {seed})")
    if len(pairs) == 0:
        raise ValueError(f"no pairs left after filtering ({'; '.join(notes)})")
    if notes:
        pairs.extra["selection"] = "; ".join(notes)
    return pairs


def describe(pairs: LabelledPairs) -> str:
    """``pairs.describe()`` plus the filters applied."""
    sel = pairs.extra.get("selection")
    return pairs.describe() + (f"; selected: {sel}" if sel else "")
