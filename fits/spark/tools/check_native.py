"""The extension module's feature map against the Rust reader's, on the same rows, without
Spark: prints one line per check and `N passed, M failed` last; exit 1 if any failed.

    python check_native.py COHORT.csv FIT.json FIT_REJECTS.csv

COHORT.csv: a plain cohort file (one record per line, no blank lines). FIT.json: the output of
`rehabplan fit COHORT.csv --on-bad-row skip --json --out MODEL` (its first 1000 subjects and
its model); FIT_REJECTS.csv: that run's rejects file. The module reads the file's cells
through Arrow buffers, as in the Spark job; every used row's hip and knee errors must equal
the reader's bit for bit, every rejected row must be rejected at the same line and column for
the same reason, and the features' means and ranges must match the model file's.
"""
import csv
import json
import sys

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv

import rehabplan_native


def main():
    cohort, fit_json, rejects_csv = sys.argv[1:4]
    names = open(cohort).readline().rstrip("\n").split(",")
    table = pacsv.read_csv(cohort, read_options=pacsv.ReadOptions(block_size=1 << 22),
                           convert_options=pacsv.ConvertOptions(
                               column_types={n: pa.string() for n in names}, strings_can_be_null=False))
    scorer = rehabplan_native.Scorer(names, "paper")
    zs, rejects, start = [], [], 0
    for batch in table.to_batches(max_chunksize=8192):
        cols = []
        for a in batch.columns:
            v, o, d = a.buffers()
            cols.append((None if v is None else memoryview(v).cast("B"), memoryview(o).cast("B"),
                         memoryview(d).cast("B") if d is not None else b"", a.offset))
        z, _, rej = scorer.score(cols, batch.num_rows)
        zs.append(np.frombuffer(z, dtype="<f8").reshape(-1, 7))
        rejects += [(start + r + 2, c, msg) for r, c, msg in rej]
        start += batch.num_rows
    z = np.vstack(zs)
    used = z[~np.isnan(z[:, 0])]
    fit = json.load(open(fit_json))
    passed = failed = 0

    def check(what, ok, detail=""):
        nonlocal passed, failed
        passed, failed = passed + ok, failed + (not ok)
        print(("ok   " if ok else "FAIL ") + what + ("" if ok else f" ({detail})"))

    check("rows used", len(used) == fit["rows"], f"{len(used)} vs {fit['rows']}")
    check("rows rejected", len(rejects) == fit["rejected"], f"{len(rejects)} vs {fit['rejected']}")
    listed = fit["subjects"]
    ok_rows = used[:len(listed)]
    bad = [(s["line"], s["hip_err_pct"], s["knee_err_pct"], r[5], r[6]) for s, r in zip(listed, ok_rows)
           if (s["hip_err_pct"], s["knee_err_pct"]) != (r[5], r[6])]
    check(f"hip and knee errors of the first {len(listed)} rows, bit for bit", not bad and len(listed) > 0, str(bad[:2]))
    theirs = [(int(r["line"]), int(r["column"]) if r["column"] else 0, r["reason"])
              for r in csv.DictReader(open(rejects_csv, newline=""))]
    diff = [(a, b) for a, b in zip(rejects, theirs) if a != b]
    check("rejected rows: line, column and reason", not diff and len(rejects) == len(theirs), str(diff[:2]))
    model = json.load(open(fit["out"]))
    for k, f in [(0, "height_cm"), (1, "weight_kg"), (3, "n"), (4, "distance_mm")]:
        lo, hi = model["cohort_ranges"][f]
        check(f"{f} range", (used[:, k].min(), used[:, k].max()) == (lo, hi), f"{used[:, k].min()}..{used[:, k].max()} vs {lo}..{hi}")
        mean, centre = used[:, k].mean(), model["joints"]["hip"]["centre"][f]
        check(f"{f} mean", abs(mean - centre) <= 1e-12 * abs(centre), f"{mean!r} vs {centre!r}")
    print(f"{passed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
