"""The Spark path against `rehabplan fit` on the same rows: prints one line per check and
`N passed, M failed` last; exit 1 if any failed.

    python compare.py NAME FIT_MODEL.json STATS_MODEL.json [FIT_REJECTS.csv SPARK_REJECTS.csv]

With REHABPLAN_COMPARE_INPUT=other the inputs are different files of the same rows (a CSV
and its Parquet copy), so their SHA-256 and size are not compared.

The models are `rehabplan fit --out` and `rehabplan fit --stats --out` files: same rows and
rejects, every coefficient, covariance entry, sigma, p_eff and centre to 1e-9 relative, the
same cohort ranges. The rejects files must give the same reasons, row for row (by subject).
"""
import csv
import json
import os
import sys

REL = 1e-9


class Tally:
    def __init__(self, name):
        self.name, self.passed, self.failed = name, 0, 0

    def check(self, what, ok, detail=""):
        if ok:
            self.passed += 1
        else:
            self.failed += 1
        print(f"{'ok  ' if ok else 'FAIL'} {self.name}: {what}" + (f" ({detail})" if detail and not ok else ""))


def close(a, b, scale=None):
    s = scale if scale is not None else max(abs(a), abs(b))
    return abs(a - b) <= REL * s or a == b


def models(t, fa, fb):
    a, b = json.load(open(fa)), json.load(open(fb))
    t.check("rows", a["rows"] == b["rows"], f"{a['rows']} vs {b['rows']}")
    t.check("rejected", a["rejected"] == b["rejected"], f"{a['rejected']} vs {b['rejected']}")
    t.check("features, metric, prior", (a["features"], a["metric"], a["prior"]) == (b["features"], b["metric"], b["prior"]))
    if os.environ.get("REHABPLAN_COMPARE_INPUT") != "other":
        t.check("input sha256 and bytes", a["input"]["sha256"] == b["input"]["sha256"] and a["input"]["bytes"] == b["input"]["bytes"])
    worst = 0.0
    for f, (lo, hi) in a["cohort_ranges"].items():
        lo2, hi2 = b["cohort_ranges"][f]
        t.check(f"cohort range of {f}", lo == lo2 and hi == hi2, f"{lo}..{hi} vs {lo2}..{hi2}")
    for j in ["hip", "knee"]:
        ja, jb = a["joints"][j], b["joints"][j]
        for k, v in ja["coefficients"].items():
            w = jb["coefficients"][k]
            worst = max(worst, abs(v - w) / max(abs(v), 1e-300))
            t.check(f"{j} coefficient {k}", close(v, w), f"{v!r} vs {w!r}")
        cov_a, cov_b = ja["covariance"], jb["covariance"]
        ok = all(close(cov_a[r][c], cov_b[r][c], (abs(cov_a[r][r] * cov_a[c][c])) ** 0.5)
                 for r in range(len(cov_a)) for c in range(len(cov_a)))
        t.check(f"{j} covariance", ok)
        for k in ["sigma_pct", "p_eff", "dof"]:
            t.check(f"{j} {k}", close(ja[k], jb[k]), f"{ja[k]!r} vs {jb[k]!r}")
        for k, v in ja["centre"].items():
            t.check(f"{j} centre {k}", close(v, jb["centre"][k]), f"{v!r} vs {jb['centre'][k]!r}")
    print(f"     {t.name}: largest relative difference of a coefficient {worst:.2e}")


def reasons(path, key):
    out = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            out.setdefault(row["subject"].strip(), []).append((row["column"], row["reason"]))
    return out


def rejects(t, fa, fb):
    a, b = reasons(fa, "line"), reasons(fb, "file")
    t.check("reject count", sum(map(len, a.values())) == sum(map(len, b.values())),
            f"{sum(map(len, a.values()))} vs {sum(map(len, b.values()))}")
    diff = [(s, a.get(s), b.get(s)) for s in set(a) | set(b) if sorted(a.get(s, [])) != sorted(b.get(s, []))]
    t.check("reject reasons and columns, row for row", not diff, f"{len(diff)} differ, e.g. {diff[:2]}")


def main():
    name, fa, fb = sys.argv[1:4]
    t = Tally(name)
    models(t, fa, fb)
    if len(sys.argv) > 5:
        rejects(t, sys.argv[4], sys.argv[5])
    print(f"{t.passed} passed, {t.failed} failed")
    return 1 if t.failed else 0


if __name__ == "__main__":
    sys.exit(main())
