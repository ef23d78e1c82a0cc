"""The cohort fit's sufficient statistics on Apache Spark.

    python -m rehabplan_spark.job COHORT --out STATS.json [--rejects FILE] [--metric M]

COHORT: a CSV file or folder of CSV files (a header in each), or Parquet, in the cohort schema
of rehabplan's README. Each row is scored as `rehabplan fit` scores it:

- tier (a), a row with all four simulated range ends (`hip_sim_min` … `knee_sim_max`): in
  Spark SQL alone (rehabplan_spark.sql_tier);
- tier (b), a row whose ranges must be simulated: on the workers by rehabplan's own reader and
  model, the `rehabplan_native` extension module, inside `mapInArrow`.

Spark then reduces the scored rows to count, mean, centred co-moments (N · covar_pop), min and
max of z = (height_cm, weight_kg, bmi, n, distance_mm, hip_err_pct, knee_err_pct), which
`rehabplan fit --stats STATS.json` finishes into the error models. Rejected rows are counted
and written with their reason. Exit codes: 0 done, 2 bad input (one line on stderr).
"""

import argparse
import hashlib
import json
import os
import shutil
import sys
import time

FORMAT = "rehabplan-fit-stats"
VERSION = 1
COLUMNS = ["height_cm", "weight_kg", "bmi", "n", "distance_mm", "hip_err_pct", "knee_err_pct"]
PROG = "rehabplan-spark"


class BadInput(Exception):
    """A user error: printed as one line, exit 2."""


def parse_args(argv):
    p = argparse.ArgumentParser(prog=PROG, description="The cohort fit's sufficient statistics on Spark.")
    p.add_argument("cohort", nargs="+", help="cohort CSV or Parquet file(s) or folder(s)")
    p.add_argument("--out", required=True, help="the statistics file to write (JSON)")
    p.add_argument("--rejects", help="rejected rows, CSV (default: beside --out as NAME.rejects.csv)")
    p.add_argument("--metric", default="paper", help="error metric, as `rehabplan fit --metric` (default paper)")
    p.add_argument("--format", choices=["csv", "parquet"], help="input format (default: from the name)")
    p.add_argument("--master", help="Spark master (default: spark-submit's, else local[*])")
    p.add_argument("--force", action="store_true", help="replace --out and --rejects if they exist")
    return p.parse_args(argv)


def is_local(path):
    return "://" not in path or path.startswith("file://")


def local_path(path):
    return path[len("file://"):] if path.startswith("file://") else path


def input_format(paths, given):
    if given:
        return given
    names = []
    for p in paths:
        lp = local_path(p)
        if is_local(p) and os.path.isdir(lp):
            names += [f for f in os.listdir(lp) if not f.startswith((".", "_"))]
        else:
            names.append(p)
    if names and all(n.endswith(".parquet") or ".parquet" in n for n in names):
        return "parquet"
    if names and all(n.endswith((".csv", ".csv.gz", ".txt")) for n in names):
        return "csv"
    raise BadInput(f"cannot tell the format of {paths[0]}: name it .csv or .parquet, or give --format csv|parquet")


def check_paths(args):
    for p in args.cohort:
        if is_local(p) and not os.path.exists(local_path(p)):
            raise BadInput(f"{p}: no such file or folder")
    for flag, p in [("--out", args.out), ("--rejects", args.rejects)]:
        if p is None:
            continue
        if os.path.exists(p) and not args.force:
            raise BadInput(f"{flag} {p}: exists (use --force to replace it)")
        d = os.path.dirname(os.path.abspath(p))
        if not os.path.isdir(d):
            raise BadInput(f"{flag} {p}: the folder {d} does not exist")
        for c in args.cohort:
            if is_local(c) and os.path.abspath(local_path(c)) == os.path.abspath(p):
                raise BadInput(f"{flag} {p}: is the input; choose another name")


def input_identity(spark, files):
    """(sha256, bytes) of the input: of its bytes for one local file (what `rehabplan fit`
    records), else of a `sha256sum`-style listing (`HASH  PATH` per file, sorted; remote files
    are listed by size instead of content)."""
    files = sorted(files)
    local = all(f.startswith("file:") for f in files)
    if local and len(files) == 1:
        path = local_path(files[0]).replace("file:", "", 1)
        h, size = hashlib.sha256(), 0
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
                size += len(block)
        return h.hexdigest(), size
    jvm, conf = spark._jvm, spark._jsc.hadoopConfiguration()
    listing, total = [], 0
    for f in files:
        p = jvm.org.apache.hadoop.fs.Path(f)
        size = p.getFileSystem(conf).getFileStatus(p).getLen()
        total += size
        if local:
            h = hashlib.sha256()
            with open(local_path(f).replace("file:", "", 1), "rb") as fh:
                for block in iter(lambda: fh.read(1 << 20), b""):
                    h.update(block)
            listing.append(f"{h.hexdigest()}  {f}\n")
        else:
            listing.append(f"{size}  {f}\n")
    return hashlib.sha256("".join(listing).encode()).hexdigest(), total


def native_scorer(names, metric):
    """The mapInArrow function of tier (b): rehabplan's reader on each Arrow batch."""

    def run(batches):
        import numpy as np
        import pyarrow as pa
        import rehabplan_native

        scorer = rehabplan_native.Scorer(names, metric)
        k = len(names)
        for b in batches:
            rows = b.num_rows
            cols = []
            for i in range(k):
                a = b.column(i)
                if a.type != pa.string():
                    a = a.cast(pa.string())
                validity, offsets, data = a.buffers()
                # Arrow exports its buffers as signed bytes; the module reads unsigned ones
                cols.append((None if validity is None else memoryview(validity).cast("B"),
                             memoryview(offsets).cast("B") if offsets is not None else b"\0\0\0\0",
                             memoryview(data).cast("B") if data is not None else b"", a.offset))
            if rows == 0:
                continue
            z, disagree, rejects = scorer.score(cols, rows)
            zz = np.frombuffer(z, dtype="<f8").reshape(rows, 7)
            mask = np.zeros(rows, dtype=bool)
            rcol = [None] * rows
            reason = [None] * rows
            for r, c, msg in rejects:
                mask[r] = True
                rcol[r] = c
                reason[r] = msg
            arrays = [b.column(i).cast(pa.string()) for i in range(k + 1)]
            arrays += [pa.array(zz[:, j], mask=mask) for j in range(7)]
            arrays += [pa.array(np.frombuffer(disagree, dtype=np.uint8).astype(np.int32)),
                       pa.array(rcol, type=pa.int32()), pa.array(reason, type=pa.string())]
            yield pa.RecordBatch.from_arrays(arrays, names=names + ["_file"] + [f"_z{j}" for j in range(7)]
                                             + ["_disagree", "_rcol", "_reason"])

    return run


def write_rejects(rejects, names, path, force):
    """One CSV: `file, column, reason` and the row's own cells (written by Spark to a folder,
    then moved to `path` when it is local)."""
    from pyspark.sql import functions as F

    out = rejects.select(
        F.col("_file").alias("file"),
        F.when(F.col("_rcol") > 0, F.col("_rcol").cast("string")).alias("column"),
        F.col("_reason").alias("reason"),
        *[F.col(f"`{c}`") for c in names],
    )
    if not is_local(path):
        out.write.mode("overwrite" if force else "errorifexists").option("header", True).csv(path)
        return
    tmp = path + ".spark-tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    out.coalesce(1).write.option("header", True).option("escape", '"').csv("file://" + os.path.abspath(tmp))
    part = [f for f in os.listdir(tmp) if f.startswith("part-") and f.endswith(".csv")]
    os.replace(os.path.join(tmp, part[0]), path)
    shutil.rmtree(tmp, ignore_errors=True)


def main(argv=None):
    args = parse_args(argv if argv is not None else sys.argv[1:])
    try:
        return run(args)
    except BadInput as e:
        print(f"{PROG}: error: {e}", file=sys.stderr)
        return 2


def run(args):
    check_paths(args)
    fmt = input_format(args.cohort, args.format)
    try:
        import rehabplan_native
    except ImportError as e:
        raise BadInput(f"the extension module rehabplan_native is not installed ({e}): run fits/spark/fit-local, or pip install its wheel")
    try:
        hip_rule, knee_rule, metric_name = rehabplan_native.metric_rules(args.metric)
    except ValueError as e:
        raise BadInput(str(e).replace("metric = ", "--metric ", 1))
    rejects_path = args.rejects or os.path.splitext(args.out)[0] + ".rejects.csv"
    if args.rejects is None and os.path.exists(rejects_path) and not args.force:
        raise BadInput(f"--rejects (default) {rejects_path}: exists (use --force to replace it)")

    os.environ.setdefault("PYSPARK_PYTHON", sys.executable)
    from pyspark.sql import SparkSession
    from pyspark import StorageLevel
    from pyspark.sql import functions as F
    from pyspark.sql.types import StructType, StructField, StringType, DoubleType, IntegerType
    from rehabplan_spark import sql_tier

    t0 = time.time()
    builder = SparkSession.builder.appName("rehabplan-fit-stats")
    if args.master:
        builder = builder.master(args.master)
    if (args.master or "").startswith("local"):
        # a local run prints one line, not Spark's log and progress bars
        log4j = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "log4j2.properties")
        builder = (builder.config("spark.ui.showConsoleProgress", "false")
                   .config("spark.ui.enabled", "false")
                   .config("spark.driver.extraJavaOptions", f"-Dlog4j.configurationFile=file:{log4j}"))
    spark = builder.getOrCreate()
    spark.sparkContext.setLogLevel("ERROR")
    paths = [p if not is_local(p) or p.startswith("file://") else "file://" + os.path.abspath(p) for p in args.cohort]
    if fmt == "csv":
        df = (spark.read.option("header", True).option("inferSchema", False).option("escape", '"')
              .option("mode", "PERMISSIVE").csv(paths))
    else:
        df = spark.read.parquet(*paths)
    names = df.columns
    try:
        rehabplan_native.Scorer(names, metric_name)
    except ValueError as e:
        raise BadInput(str(e).replace("input: line 1", f"{args.cohort[0]}: header", 1))
    files = df.inputFiles()
    if not files:
        raise BadInput(f"{args.cohort[0]}: no data files")
    sha256, size = input_identity(spark, files)
    dtypes = {n: ("string" if t == "string" else "number") for n, t in df.dtypes}
    df = df.withColumn("_file", F.input_file_name())

    def present(c):
        return F.col(f"`{c}`").isNotNull() & (sql_tier.trimmed(F.col(f"`{c}`")) != "")

    if all(c in names for c in sql_tier.SIM_COLUMNS):
        complete = present(sql_tier.SIM_COLUMNS[0])
        for c in sql_tier.SIM_COLUMNS[1:]:
            complete = complete & present(c)
    else:
        complete = F.lit(False)
    tier_b = df.filter(~complete)
    parts = []
    if all(c in names for c in sql_tier.SIM_COLUMNS):
        parts.append(sql_tier.score(df.filter(complete), names, dtypes, (hip_rule, knee_rule),
                                    rehabplan_native.default_distance_mm()).withColumn("_tier", F.lit(0)))
    out_schema = StructType([StructField(c, StringType()) for c in names + ["_file"]]
                            + [StructField(f"_z{j}", DoubleType()) for j in range(7)]
                            + [StructField("_disagree", IntegerType()), StructField("_rcol", IntegerType()),
                               StructField("_reason", StringType())])
    strings = tier_b.select(*[F.col(f"`{c}`").cast("string").alias(c) for c in names + ["_file"]])
    parts.append(strings.mapInArrow(native_scorer(names, metric_name), out_schema).withColumn("_tier", F.lit(1)))
    scored = parts[0] if len(parts) == 1 else parts[0].unionByName(parts[1])
    scored.persist(StorageLevel.MEMORY_AND_DISK)

    z = [F.col(f"_z{j}") for j in range(7)]
    aggs = [F.count(z[0]).alias("rows"), F.count("_reason").alias("rejected"),
            F.coalesce(F.sum("_disagree"), F.lit(0)).alias("disagreements"),
            F.coalesce(F.sum("_tier"), F.lit(0)).alias("native")]
    aggs += [F.avg(z[j]).alias(f"mean{j}") for j in range(7)]
    aggs += [F.min(z[j]).alias(f"min{j}") for j in range(7)]
    aggs += [F.max(z[j]).alias(f"max{j}") for j in range(7)]
    aggs += [F.covar_pop(z[a], z[b]).alias(f"c{a}_{b}") for a in range(7) for b in range(a, 7)]
    r = scored.agg(*aggs).collect()[0]
    rows, rejected = r["rows"], r["rejected"]
    tiers = {"sql": rows + rejected - r["native"], "native": r["native"]}
    rejects_file = None
    if rejected:
        write_rejects(scored.filter(F.col("_reason").isNotNull()), names, rejects_path, args.force)
        rejects_file = rejects_path
    scored.unpersist()
    elapsed = time.time() - t0
    if rows == 0:
        print(f"{PROG}: error: {args.cohort[0]}: all {rejected} rows were rejected (see {rejects_file})"
              if rejected else f"{PROG}: error: {args.cohort[0]}: no data rows", file=sys.stderr)
        spark.stop()
        return 2
    como = [[0.0] * 7 for _ in range(7)]
    for a in range(7):
        for b in range(a, 7):
            como[a][b] = como[b][a] = r[f"c{a}_{b}"] * rows
    doc = {
        "format": FORMAT,
        "version": VERSION,
        "created_by": f"{PROG} {rehabplan_native.version()} (Spark {spark.version})",
        "input": {"source": ",".join(args.cohort), "sha256": sha256, "bytes": size},
        "metric": metric_name,
        "columns": COLUMNS,
        "rows": rows,
        "rejected": rejected,
        "disagreements": int(r["disagreements"]),
        "mean": [r[f"mean{j}"] for j in range(7)],
        "comoment": como,
        "min": [r[f"min{j}"] for j in range(7)],
        "max": [r[f"max{j}"] for j in range(7)],
        "tiers": tiers,
        "rejects_file": rejects_file,
        "spark": {"master": spark.sparkContext.master,
                  "default_parallelism": spark.sparkContext.defaultParallelism,
                  "seconds": round(elapsed, 3)},
    }
    spark.stop()
    tmp = args.out + ".tmp"
    with open(tmp, "w") as f:
        json.dump(doc, f, indent=2)
        f.write("\n")
    os.replace(tmp, args.out)
    print(f"{rows} rows used, {rejected} rejected ({tiers['sql']} in Spark SQL, {tiers['native']} by the "
          f"native module) in {elapsed:.1f} s; statistics written to {args.out}"
          + (f"; rejected rows written to {rejects_file}" if rejects_file else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
