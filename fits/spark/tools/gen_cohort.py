"""A seeded synthetic cohort in the cohort schema, for the Spark job's tests and measurements.

    python gen_cohort.py ROWS OUT.csv --sims all|none|mixed [--seed S] [--bad EVERY]

--sims all: every row carries its four simulated range ends (tier a, Spark SQL);
--sims none: no sim columns (tier b, the native module simulates every row);
--sims mixed: the sim columns exist and every other row leaves them empty.
--bad EVERY (default 0 = none): every EVERY-th row is broken in one of several ways (a word
for a number, a value out of range, min >= max, a simulated end near 0), each with a known
reject reason.
"""
import argparse
import random
import sys


def main():
    p = argparse.ArgumentParser()
    p.add_argument("rows", type=int)
    p.add_argument("out")
    p.add_argument("--sims", choices=["all", "none", "mixed"], required=True)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--bad", type=int, default=0)
    a = p.parse_args()
    rnd = random.Random(a.seed)
    cols = ["subject", "height_cm", "weight_kg", "n", "distance_mm",
            "hip_exp_min", "hip_exp_max", "knee_exp_min", "knee_exp_max"]
    if a.sims != "none":
        cols += ["hip_sim_min", "hip_sim_max", "knee_sim_min", "knee_sim_max"]
    with open(a.out, "w") as f:
        f.write(",".join(cols) + "\n")
        for i in range(a.rows):
            h = rnd.uniform(158.0, 188.0)
            w = rnd.uniform(45.0, 110.0)
            n = rnd.uniform(3.0, 10.0)
            # a distance that fits the patient, so that most rows close the loop
            d = 575.0 + 4.5 * (h - 170) + rnd.uniform(-10, 10)
            # measured ranges scatter around what the device gives, more for tall patients
            he = (90.0 - n - rnd.gauss(1.0, 2.0), 90.0 + n + rnd.gauss(6.0, 3.0) - 0.05 * (h - 170))
            ke = (70.0 + rnd.gauss(5.0, 4.0), 110.0 + rnd.gauss(-4.0, 3.0) + 0.04 * (h - 170))
            row = [f"P{i}", f"{h:.1f}", f"{w:.1f}", f"{n:.2f}", f"{d:.1f}",
                   f"{he[0]:.2f}", f"{he[1]:.2f}", f"{ke[0]:.2f}", f"{ke[1]:.2f}"]
            if a.sims == "all" or (a.sims == "mixed" and i % 2 == 0):
                row += [f"{90.0 - n + rnd.gauss(0, 0.2):.2f}", f"{90.0 + n + rnd.gauss(0, 0.2):.2f}",
                        f"{70.5 + rnd.gauss(0, 1.0):.2f}", f"{109.0 + rnd.gauss(0, 1.0):.2f}"]
            elif a.sims == "mixed":
                row += ["", "", "", ""]
            if a.bad and i % a.bad == a.bad - 1:
                kind = (i // a.bad) % 5
                if kind == 0:
                    row[1] = "abc"
                elif kind == 1:
                    row[2] = "300"
                elif kind == 2:
                    row[6] = f"{float(row[5]) - 1:.2f}"
                elif kind == 3:
                    row[3] = "0"
                elif kind == 4 and len(row) > 9 and row[9]:
                    row[9] = "0.001"
                else:
                    row[0] = " "
            f.write(",".join(row) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
