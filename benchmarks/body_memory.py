"""Memory of the whole-body occupant in the batch size: chunked against one vmap over the batch.

Each row is a fresh process (peak RSS = its high-water mark, ``ru_maxrss``) that runs
``BODY.simulate_channels`` (what sweeps and populations call) for ``B`` parameter sets of the
relaxed driver in 1.1 g braking (0.3 s settling, 0.3 s record, Δt 1 ms, float32, gains ±20 %
around the preset), with ``Execution(chunk_size=C)``:

* baseline: B = 512, one chunk;
* chunked: B = 2 048 in chunks of 512 (four chunks one after another);
* one vmap: B = 2 048 in one chunk (what the body did before chunking).

Target: the chunked row's peak RSS within 1.25 × the baseline's (memory flat in the batch size).
Writes ``benchmarks/results/body_memory.json``.

    python benchmarks/body_memory.py
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks import _results  # noqa: E402

CHILD = r"""
import dataclasses, json, resource, sys, time
import numpy as np
import jax, jax.numpy as jnp
from jaxelbow.models.body.model import BODY
from jaxelbow.models.body.rollout import BodyProtocol
from jaxelbow.models.body.scenario import load_scenario
from jaxelbow.models.body.controller import GROUPS
from jaxelbow.execution import Execution
B, C = int(sys.argv[1]), int(sys.argv[2])
sc = dataclasses.replace(load_scenario("braking"), settle_s=0.3, duration_s=0.3)
protocol = BodyProtocol(scenario=sc, max_latency=0.1)
base = BODY.preset("relaxed_unaware")
rng = np.random.default_rng(0)
gains = {f"{k}_{g}" for k in ("kp", "ki") for g in GROUPS}
p = BODY.Params(*(np.float32(getattr(base, f)) * (rng.uniform(0.8, 1.2, B).astype(np.float32) if f in gains
                  else np.ones(B, np.float32)) for f in BODY.Params._fields))
t = time.perf_counter()
out = BODY.simulate_channels(p, BODY.default_subject, protocol, execution=Execution(chunk_size=C))
head = np.asarray(out["head_x"])
wall = time.perf_counter() - t
print(json.dumps({"batch": B, "chunk": C, "wall_s": wall, "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3,
                  "finite": bool(np.isfinite(head).all()), "head_peak_mm_first": float(head[0].max() * 1e3)}))
"""


def _row(batch: int, chunk: int) -> dict:
    env = {**__import__("os").environ, "JAX_PLATFORMS": "cpu"}
    r = subprocess.run([sys.executable, "-c", CHILD, str(batch), str(chunk)], capture_output=True, text=True, env=env,
                       cwd=ROOT)
    if r.returncode != 0:
        raise SystemExit(f"row batch={batch} chunk={chunk} failed:\n{r.stderr[-2000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def main():
    rows = []
    for what, b, c in (("baseline: 512 sets, one chunk", 512, 512), ("chunked: 2 048 sets in chunks of 512", 2048, 512),
                       ("one vmap: 2 048 sets in one chunk", 2048, 4096)):
        t = time.perf_counter()
        row = {"row": what, **_row(b, c)}
        print(f"{what}: peak RSS {row['peak_rss_mb']:.0f} MB, {row['wall_s']:.1f} s in the call "
              f"({time.perf_counter() - t:.1f} s with start-up), finite {row['finite']}", flush=True)
        rows.append(row)
    base, chunked, whole = rows
    ratio = chunked["peak_rss_mb"] / base["peak_rss_mb"]
    targets = [_results.target("peak RSS, 2 048 sets chunked / 512 sets", round(ratio, 3), "<= 1.25", ratio <= 1.25)]
    same = abs(chunked["head_peak_mm_first"] - whole["head_peak_mm_first"])
    _results.print_targets(targets)
    md = _results.md_table(["row", "batch", "chunk", "peak RSS [MB]", "call [s]"],
                           [[r["row"], r["batch"], r["chunk"], f"{r['peak_rss_mb']:.0f}", f"{r['wall_s']:.1f}"] for r in rows])
    readme = [_results.caption("relaxed driver, 1.1 g braking, 0.3 s settling + 0.3 s record, float32; each row a fresh "
                               "process"), "", *md, "",
              f"The first set's head peak agrees between the chunked and the one-vmap run to {same:.2g} mm.",
              "", *_results.target_lines(targets)]
    _results.write("body_memory", {"rows": rows, "targets": targets, "readme": readme, "head_peak_agreement_mm": same})


if __name__ == "__main__":
    main()
