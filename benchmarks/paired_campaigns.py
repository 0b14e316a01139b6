"""Two or more campaign arms on the same samples: rests, strikes and torque, paired by sample.

Each argument is ``DIR`` or ``DIR:ARM`` (a results column, e.g.
``out/land:adaptive-mpc@k25``; default: the folder's only arm). Prints, per arm, over
the samples every arm ran: at rest with no trunk or head strike, strikes, peak
commanded torque / limit <= 1.0 and <= 1.1, its median and max, errors; then, for each
arm against the first, the samples that changed (rest lost / gained, torque above 1.0
and 1.1 lost / gained) and the torque worsened by more than 1 %.

    python benchmarks/paired_campaigns.py out/base200 out/land200:adaptive-mpc@k25
"""

from __future__ import annotations

import sys

import numpy as np

from fallctl.app.results import read_rows


def arm_rows(arg: str) -> tuple[str, dict[str, dict]]:
    """(label, {sample: row}) of ``DIR`` or ``DIR:ARM``."""
    folder, _, arm = arg.partition(":")
    rows = read_rows(folder)
    arms = sorted({r["controller"] for r in rows})
    if not arm:
        if len(arms) != 1:
            sys.exit(f"{folder} holds arms {arms}: name one as {folder}:ARM")
        arm = arms[0]
    return f"{folder}:{arm}", {r["sample"]: r for r in rows if r["controller"] == arm}


def at_rest_no_strike(row: dict) -> bool:
    """At rest after impact, no trunk or head strike, ran to the end."""
    return row.get("status") == "ok" and row["time_to_rest_s"] is not None and not row["failure"]


def ratio(row: dict) -> float:
    """Peak commanded torque / limit (inf for a row without one)."""
    value = row.get("peak_torque_ratio")
    return np.inf if value is None else float(value)


def summary(rows: list[dict]) -> str:
    """One arm's line over ``rows``."""
    r = np.array([ratio(x) for x in rows])
    return (
        f"n {len(rows)}  at rest, no strike {sum(map(at_rest_no_strike, rows))}  "
        f"strikes {sum(bool(x.get('failure')) for x in rows)}  "
        f"tau <= 1.0 {int((r <= 1.0).sum())}  <= 1.1 {int((r <= 1.1).sum())}  "
        f"median {np.median(r):.3f}  max {r.max():.3f}  "
        f"errors {sum(x.get('status') != 'ok' for x in rows)}"
    )


def changes(first: list[dict], other: list[dict]) -> str:
    """Samples whose rest or torque class changed from ``first`` to ``other``."""
    rest = [(at_rest_no_strike(a), at_rest_no_strike(b)) for a, b in zip(first, other, strict=True)]
    r = [(ratio(a), ratio(b)) for a, b in zip(first, other, strict=True)]
    return (
        f"rest lost {sum(a and not b for a, b in rest)} gained {sum(b and not a for a, b in rest)}"
        f"  >1.0 fixed {sum(a > 1.0 >= b for a, b in r)} new {sum(b > 1.0 >= a for a, b in r)}"
        f"  >1.1 fixed {sum(a > 1.1 >= b for a, b in r)} new {sum(b > 1.1 >= a for a, b in r)}"
        f"  torque worse by >1 % {sum(b > 1.01 * a for a, b in r)}"
    )


def main(args: list[str]) -> None:
    arms = [arm_rows(a) for a in args]
    samples = sorted(set.intersection(*(set(rows) for _, rows in arms)))
    for label, rows in arms:
        print(f"{label:<40} {summary([rows[s] for s in samples])}")
    first = [arms[0][1][s] for s in samples]
    for label, rows in arms[1:]:
        print(f"{label} vs {arms[0][0]}: {changes(first, [rows[s] for s in samples])}")


if __name__ == "__main__":
    main(sys.argv[1:])
