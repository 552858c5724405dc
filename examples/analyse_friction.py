"""Analyse a friction map with pandas.

    python examples/analyse_friction.py [results/friction]

Prints the regime counts per friction coefficient, the smallest mu at which backward
whirl appears for each (gap, speed) of the constant-speed grid, and the share of cases
in contact.
"""
import sys

import pandas as pd

from engine.analysis import onset, trusted_cells

path = sys.argv[1] if len(sys.argv) > 1 else "results/friction"
df = pd.read_parquet(path)
print(f"{len(df)} cases from {path}; statuses: {df['_status'].value_counts().to_dict()}")

print("\nregime counts per mu (all grids):")
print(pd.crosstab(df["mu"].round(4), df["regime"]).to_string())

cs = df[df["grid"] == "constant_speed"]
# Every cell, valid or not: dropping the invalid ones first would move an onset whose cell is invalid.
first = onset(cs, axis="mu", where="whirl_direction == 'backward'", by=["gap_m", "speed_hz"])
first["gap_mm"] = first.pop("gap_m") * 1e3
print("\nsmallest mu with backward whirl, per gap (mm, rows) and speed (Hz, columns); blank: none up to the largest mu;"
      " * where the onset cell or the one below it is not trusted (invalid, beyond the model's range or the rig's"
      " strength):")
# trusted is NA where no onset: that absence is as trusted as every cell along mu (all_trusted).
first["shown"] = [("" if pd.isna(m) else f"{m:.3f}") + ("" if (a if pd.isna(m) else t) else "*")
                  for m, t, a in zip(first.onset, first.trusted, first.all_trusted)]
table = first.pivot(index="gap_mm", columns="speed_hz", values="shown")
table.columns = [f"{c:.2f}" for c in table.columns]
print(table.to_string(na_rep=""))

in_contact = (df["contact_regime"] != "no_contact").mean()
print(f"\nshare of cases in contact in the analysis window: {in_contact:.1%}")
print(f"share whose penetration exceeded the penalty model's validity (pen_exceeded): {df['pen_exceeded'].mean():.1%}")
print(f"share of valid cells: {df['valid'].mean():.1%}; "
      f"why not: {df.loc[~df['valid'], 'invalid_reason'].astype(str).value_counts().to_dict()}")
print(f"share of trusted cells (valid, in the model's range, within the rig's strength): "
      f"{trusted_cells(df).mean():.1%}")
