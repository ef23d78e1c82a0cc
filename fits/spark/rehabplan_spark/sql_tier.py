"""Tier (a): rows that carry all four simulated range ends, scored in Spark SQL alone.

The expressions mirror rehabplan's row validation (fits/src/cohort.rs `Schema::parse_row`,
`resolve_ranges`, and fits/src/metrics.rs `bounded_error_pct`) check for check, in the same
order, so that a row is refused for the same first reason, in the same words. Numbers are read
like rehabplan reads them (spaces and tabs trimmed; decimal or exponent notation, `inf`,
`nan`) and converted by Spark's correctly rounded string-to-double cast, so every value is the
same double as rehabplan's. Numbers in messages are written like rehabplan writes them for
ordinary values; a value with more than 17 significant digits may print differently.
"""

from pyspark.sql import Column
from pyspark.sql import functions as F

# (column, allowed interval as rehabplan prints it, low, high, low excluded)
RANGES = {
    "age": ("[0, 130]", 0.0, 130.0, False),
    "height_cm": ("[100, 230]", 100.0, 230.0, False),
    "weight_kg": ("[20, 250]", 20.0, 250.0, False),
    "bmi": ("[8, 100]", 8.0, 100.0, False),
    "thigh_mm": ("[200, 800]", 200.0, 800.0, False),
    "shank_mm": ("[200, 700]", 200.0, 700.0, False),
    "foot_mm": ("[50, 300]", 50.0, 300.0, False),
    "n": ("(0, 45]", 0.0, 45.0, True),
    "distance_mm": ("[100, 2000]", 100.0, 2000.0, False),
    "hip_err_pct": ("[0, 1000]", 0.0, 1000.0, False),
    "knee_err_pct": ("[0, 1000]", 0.0, 1000.0, False),
}
for _c in ["hip_sim_min", "hip_sim_max", "hip_exp_min", "hip_exp_max",
           "knee_sim_min", "knee_sim_max", "knee_exp_min", "knee_exp_max"]:
    RANGES[_c] = ("(0, 180]", 0.0, 180.0, True)

SIM_COLUMNS = ["hip_sim_min", "hip_sim_max", "knee_sim_min", "knee_sim_max"]
BMI_TOLERANCE = 0.15
DEFAULT_N_DEG = 10.0
MAX_ERROR_PCT = 1000.0
STATED_TOLERANCE_PCT = 0.005

# What Rust's f64 parse accepts: decimals with an optional exponent, `inf`, `infinity`, `nan`
# (any case, a sign allowed). One regex per cell; it keeps Java's extras out (`1d`, `0x1p3`),
# which Spark's cast would take.
NUMBER = (r"^[+-]?(([0-9]+[.]?[0-9]*|[.][0-9]+)([eE][+-]?[0-9]+)?"
          r"|[iI][nN][fF]([iI][nN][iI][tT][yY])?|[nN][aA][nN])$")


def trimmed(c: Column) -> Column:
    """The cell without leading and trailing spaces and tabs (null stays null)."""
    return F.btrim(c.cast("string"), F.lit(" \t"))


def show(v: Column) -> Column:
    """A double as rehabplan's messages write it (`number::show`): plain decimals from 1e-6 to
    below 1e15, `1e308` / `2.5e-300` style outside, `NaN`, `inf`, `-inf`."""
    a = F.abs(v)
    plain = F.regexp_replace(
        F.regexp_replace(v.cast("decimal(38,18)").cast("string"), r"0+$", ""), r"\.$", "")
    sci = F.regexp_replace(F.regexp_replace(v.cast("string"), r"\.0E", "E"), "E", "e")
    return (F.when(v.isNull(), F.lit(None).cast("string"))
            .when(F.isnan(v), F.lit("NaN"))
            .when(v == float("inf"), F.lit("inf"))
            .when(v == float("-inf"), F.lit("-inf"))
            .when(v == 0.0, F.lit("0"))
            .when((a >= 1e-6) & (a < 1e15), plain)
            .otherwise(sci))


class Cell:
    """One numeric column of the input: its text, whether it is empty, its value (each a
    column of the staged frame, so that the checks stay small expressions)."""

    def __init__(self, name: str, index: int, k: int):
        self.name = name
        self.column = index + 1
        self.text = F.col(f"_t{k}")
        self.empty = F.col(f"_e{k}")
        self.is_number = F.col(f"_n{k}")
        self.value = F.col(f"_v{k}")

    @staticmethod
    def stage(name: str, dtype: str, k: int):
        """The columns `_t`, `_e`, `_n`, `_v` of cell `k`, from the input column."""
        c = F.col(f"`{name}`")
        if dtype == "string":
            t = trimmed(c)
            number = t.rlike(NUMBER)
            # Spark's cast reads `inf`, `infinity` and `nan` too; a sign on `nan` it does not,
            # and that is NaN for rehabplan
            return [t.alias(f"_t{k}"), (t.isNull() | (t == "")).alias(f"_e{k}"), number.alias(f"_n{k}"),
                    F.when(number, F.coalesce(t.try_cast("double"), F.lit(float("nan")))).alias(f"_v{k}")]
        return [c.cast("string").alias(f"_t{k}"), c.isNull().alias(f"_e{k}"), F.lit(True).alias(f"_n{k}"),
                c.cast("double").alias(f"_v{k}")]


def in_range(name: str, v: Column) -> Column:
    _, lo, hi, open_min = RANGES[name]
    low_ok = (v > lo) if open_min else (v >= lo)
    return (~F.isnan(v)) & low_ok & (v <= hi)


class Checks:
    """The row's checks in rehabplan's order: the first that fails gives the reason.

    A reason is a list of parts: literal text, `("num", value)` (written by `show`),
    `("text", column)` or `("err", value)` (written by `error_words`). The message of the
    failing check is assembled once per row from slots, so that the query holds a handful of
    number formatters rather than one per check (Spark compiles a stage into one method)."""

    def __init__(self):
        self.cases = []  # (fails, column, parts)

    def fail(self, cond: Column, column: int, parts):
        self.cases.append((F.coalesce(cond, F.lit(False)), column, parts))

    def number(self, cell: Cell, required: bool):
        if required:
            self.fail(cell.empty, cell.column, [f"{cell.name} is empty: a value is required"])
        self.fail(~cell.empty & ~cell.is_number, cell.column,
                  [f'{cell.name} = "', ("text", cell.text), '" is not allowed: must be a number'])
        words = RANGES[cell.name][0]
        self.fail(~cell.empty & cell.is_number & ~in_range(cell.name, cell.value), cell.column,
                  [f"{cell.name} = ", ("num", cell.value), f" is not allowed: must be a finite number in {words}"])

    def ordered(self, lo: Cell, hi: Cell, lo_v: Column, hi_v: Column, column: int):
        self.fail(~(lo_v < hi_v), column,
                  [f"{hi.name} = ", ("num", hi_v), f" is not allowed: must be greater than {lo.name} = ", ("num", lo_v)])

    def first(self):
        """The 1-based index of the first check that fails (null: none)."""
        e = F.lit(None).cast("int")
        for i in reversed(range(len(self.cases))):
            e = F.when(self.cases[i][0], F.lit(i + 1)).otherwise(e)
        return e

    def reason(self, first: Column):
        """The column and the reason of check `first`."""
        def pick(values, cast):
            e = F.lit(None).cast(cast)
            for i, v in reversed(values):
                e = F.when(first == i + 1, v).otherwise(e)
            return e

        c = pick([(i, F.lit(col)) for i, (_, col, _) in enumerate(self.cases)], "int")
        slots = max(len(p) for _, _, p in self.cases)
        pieces = []
        for j in range(slots):
            kinds = {}
            for i, (_, _, parts) in enumerate(self.cases):
                if j < len(parts):
                    part = parts[j]
                    kind, v = ("lit", F.lit(part)) if isinstance(part, str) else part
                    kinds.setdefault(kind, []).append((i, v))
            piece = []
            if "lit" in kinds or "text" in kinds:
                piece.append(pick(kinds.get("lit", []) + kinds.get("text", []), "string"))
            if "num" in kinds:
                piece.append(show(pick(kinds["num"], "double")))
            if "err" in kinds:
                piece.append(error_words(pick(kinds["err"], "double")))
            pieces.append(F.coalesce(*piece) if len(piece) > 1 else piece[0])
        return c, F.when(first.isNotNull(), F.concat_ws("", *pieces))


def error_pct(rule: str, sim_lo, sim_hi, exp_lo, exp_hi) -> Column:
    """`EndRule::error_pct`, operation for operation."""
    d_min = F.abs(exp_lo - sim_lo) / sim_lo
    d_max = F.abs(exp_hi - sim_hi) / sim_hi
    return {
        "mean": F.lit(50.0) * (d_min + d_max),
        "max-end": F.lit(100.0) * d_max,
        "min-end": F.lit(100.0) * d_min,
        "worst": F.lit(100.0) * F.greatest(d_min, d_max),
    }[rule]


def error_words(e: Column) -> Column:
    """`{e:.2}` below 1e15, else `{e:.3e}` (Rust writes no `+` in the exponent)."""
    return (F.when(e.isNull(), F.lit(None).cast("string"))
            .when(F.abs(e) < 1e15, F.format_string("%.2f", e))
            .otherwise(F.regexp_replace(F.format_string("%.3e", e), r"e\+", "e")))


def score(df, names, dtypes, rules, default_distance_mm):
    """`df` (rows with all four simulated ends) with the scored columns added:
    `_z0`…`_z6` (null for a rejected row), `_disagree`, `_rcol`, `_reason`."""
    keep = [F.col(f"`{c}`").cast("string").alias(c) for c in names] + [F.col("_file")]
    numeric = [n for n in names if n in RANGES]
    staged = df.select(*keep, *[x for k, n in enumerate(numeric) for x in Cell.stage(n, dtypes[n], k)])
    cells = {n: Cell(n, names.index(n), k) for k, n in enumerate(numeric)}
    ck = Checks()
    subject_i = names.index("subject")
    st = trimmed(F.col("`subject`"))
    ck.fail(st.isNull() | (st == ""), subject_i + 1, ["subject is empty: a value is required"])
    h, w = cells["height_cm"], cells["weight_kg"]
    ck.number(h, True)
    ck.number(w, True)
    hm = h.value / 100.0
    staged = staged.withColumn("_bmi", w.value / (hm * hm))
    bmi = F.col("_bmi")
    if "bmi" in cells:
        b = cells["bmi"]
        ck.number(b, False)
        ck.fail(~b.empty & (F.abs(b.value - bmi) > BMI_TOLERANCE), b.column,
                ["bmi = ", ("num", b.value),
                 f" is not allowed: must be within {BMI_TOLERANCE} of weight_kg / (height_cm/100)^2 = ",
                 ("text", F.format_string("%.2f", bmi))])
    if "age" in cells:
        ck.number(cells["age"], False)
    for j in ["hip", "knee"]:
        lo, hi = cells[f"{j}_exp_min"], cells[f"{j}_exp_max"]
        ck.number(lo, True)
        ck.number(hi, True)
        ck.ordered(lo, hi, lo.value, hi.value, hi.column)
    for c in SIM_COLUMNS:
        ck.number(cells[c], False)
    for c in ["thigh_mm", "shank_mm", "foot_mm", "n", "distance_mm", "hip_err_pct", "knee_err_pct"]:
        if c in cells:
            ck.number(cells[c], False)

    def or_default(name, default):
        if name not in cells:
            return F.lit(default)
        c = cells[name]
        return F.when(c.empty, F.lit(default)).otherwise(c.value)

    for j in ["hip", "knee"]:
        lo, hi = cells[f"{j}_sim_min"], cells[f"{j}_sim_max"]
        ck.ordered(lo, hi, lo.value, hi.value, hi.column)
    for j, rule in zip(["hip", "knee"], rules):
        s0, s1 = cells[f"{j}_sim_min"].value, cells[f"{j}_sim_max"].value
        e0, e1 = cells[f"{j}_exp_min"].value, cells[f"{j}_exp_max"].value
        staged = staged.withColumn(f"_err_{j}", error_pct(rule, s0, s1, e0, e1))
        e = F.col(f"_err_{j}")
        ck.fail(~((e >= 0.0) & (e <= MAX_ERROR_PCT)), 0,
                [f"the {j} error ({rule}) of simulated {j} range ", ("num", s0), "..", ("num", s1),
                 " deg against measured ", ("num", e0), "..", ("num", e1), " deg is ", ("err", e),
                 f" %, which is not allowed: must be at most {MAX_ERROR_PCT:g} % (is a range end near 0, or in radians?)"])
    staged = staged.withColumn("_first", ck.first())
    rcol, reason = ck.reason(F.col("_first"))
    staged = staged.withColumn("_rcol", rcol).withColumn("_reason", reason)
    ok = F.col("_first").isNull()
    errors = [F.col("_err_hip"), F.col("_err_knee")]
    z = [h.value, w.value, bmi, or_default("n", DEFAULT_N_DEG), or_default("distance_mm", default_distance_mm),
         errors[0], errors[1]]
    disagree = F.lit(0)
    for j, e in zip(["hip", "knee"], errors):
        if f"{j}_err_pct" in cells:
            c = cells[f"{j}_err_pct"]
            disagree = disagree + F.when(~c.empty & (F.abs(c.value - e) > STATED_TOLERANCE_PCT + 1e-9), 1).otherwise(0)
    cols = [F.col(f"`{c}`") for c in names] + [F.col("_file")]
    cols += [F.when(ok, v).alias(f"_z{k}") for k, v in enumerate(z)]
    cols += [F.when(ok, disagree).otherwise(0).cast("int").alias("_disagree"),
             F.when(ok, F.lit(None)).otherwise(F.coalesce(F.col("_rcol"), F.lit(0))).cast("int").alias("_rcol"),
             F.col("_reason")]
    return staged.select(*cols)
