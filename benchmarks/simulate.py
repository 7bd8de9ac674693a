"""Throughput of the closed-loop simulator: esojax against its Numba and NumPy peers.

    python -m benchmarks.simulate [--loops 16384] [--repeats 2] [--quick]
    python -m benchmarks.simulate --limits [--loops 16384] [--repeats 5]
    python -m benchmarks.simulate --paper-dataset

The job timed is the whole of ``esojax.simulate``'s: N noisy loops of each plant, 10 s at
1 kHz (10 000 steps), inputs drawn uniformly from the sampling ranges of docs/method.md §2.3
(σn from each plant's own range, λ from [-80, -1]), observer discretisation, noise, the four
criteria and the 100 Hz ẑ record, results handed back as NumPy arrays. Compilation is excluded
for all three: esojax is called once on the full batch first (it compiles per padded chunk
size), Numba compiles its kernels on a tiny batch, NumPy runs a short pilot on the full batch.

Before timing, each peer is checked against esojax on noise-free loops
(:func:`benchmarks.peers.check_against_esojax`). Then runs alternate esojax, Numba, NumPy
(A B C A B C ...) ``--repeats`` times, and the script prints million loop-steps per second
(loops x 10 000 / seconds) per plant and combined (both plants' loop-steps / their total time),
best and median over the repeats, and the ratios of esojax to each peer. The goal is
esojax >= 1.0x Numba and >= 8x NumPy (combined, median).

Then, each in a fresh subprocess: esojax with ``JAX_NUM_CPU_DEVICES=1`` for reference, and
the peak RSS (``ru_maxrss``) of one ``esojax.simulate`` of N and of 4 N M1D loops, compilation
included (goal: <= 2 GB at 16 384).

``--limits`` times, instead (and the full run too, after the peers), esojax with actuator limits
(docs/method.md §1.9: :data:`LIMITS`, magnitude and rate, binding in most loops) against the same
plants without them, on the same inputs, each plant's pair back to back (A B A B ...), and prints
the ratio of their throughputs, the median of each repeat's own ratio, by the wall clock and by
the process's CPU time (the steadier of the two on a machine shared with other jobs). Goal: the
limits cost at most 5 % (both plants combined).

``--paper-dataset`` times, instead, esojax simulating the paper's whole dataset: 224 000
loops per plant (112 000 samples, each a basic and a final experiment), streamed in chunks of
16 384 by ``esojax.simulate`` itself; compilation is excluded (one warm-up chunk first).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from benchmarks.peers import sample_inputs

ROOT = Path(__file__).resolve().parents[1]

N_STEPS = 10_000
PLANTS = ("m1d", "ns")
IMPLS = ("esojax", "numba", "numpy")
NUMPY_BUDGET_S = 60.0  # a single NumPy run projected longer than this is timed on fewer loops
NUMPY_SMALL = 4096
PAPER_LOOPS = 224_000  # per plant: 112 000 samples x (basic + final experiment)
GOAL_NUMBA = 1.0
GOAL_NUMPY = 8.0
#: Actuator limits timed by ``--limits``: (u_limits, du_max) per plant, each binding in most loops
#: of the sampling ranges (M1D: the shipped m1d_limited's ±1.5 plus a rate limit; NS: its commands
#: reach ±25).
LIMITS = {"m1d": ((-1.5, 1.5), 50.0), "ns": ((-5.0, 5.0), 200.0)}
GOAL_LIMITS = 0.95
#: The clocks ``--limits`` reads, and the unit of the rates it prints from each.
CLOCKS = {"wall": "wall second", "cpu": "CPU second"}


def msteps(loops: int, seconds: float, n_steps: int = N_STEPS) -> float:
    return loops * n_steps / seconds / 1e6


def load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"{one:.2f} {five:.2f} {fifteen:.2f}"


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def inputs(plant: str, n: int, seed: int = 1):
    """n noisy loops from the sampling ranges (docs/method.md §2.3; σn uniform over the plant's range)."""
    return sample_inputs(plant, n, seed=seed, noisy=True)


# --------------------------------------------------------------------------- runners


def run_esojax(plant, args, seed=0):
    import esojax

    params, lambdas, x0, sigma_n = args
    t = time.perf_counter()
    r = esojax.simulate(plant, params, lambdas, x0, sigma_n=sigma_n, seed=seed)
    dt = time.perf_counter() - t
    return dt, int(np.asarray(r.diverged).sum())


def run_peer(module, plant, args, seed=0, n_steps=N_STEPS):
    params, lambdas, x0, sigma_n = args
    t = time.perf_counter()
    _, _, div = module.simulate(plant, params, lambdas, x0, sigma_n=sigma_n, seed=seed, n_steps=n_steps)
    dt = time.perf_counter() - t
    return dt, int(np.asarray(div).sum())


# --------------------------------------------------------------------------- sections


def agreement(n: int) -> bool:
    from benchmarks.peers import check_against_esojax, numba_peer, numpy_peer

    print(f"== agreement with esojax ({n} noise-free loops per plant; tolerance 0.5 %)")
    ok = True
    for name, module in (("numba", numba_peer), ("numpy", numpy_peer)):
        t = time.perf_counter()
        rep = check_against_esojax(module, n=n, strict=False)
        dt = time.perf_counter() - t
        for plant in ("ns", "m1d"):
            r = rep[plant]
            crit = " ".join(f"{v:.1e}" for v in r["criteria_rel"])
            zh = " ".join(f"{v:.1e}" for v in r["z_hat_rel"])
            print(
                f"  {name:6s} {plant:4s} criteria rel [IAE IAC IACD IADEE] {crit} | "
                f"z_hat rel {zh} | diverged {r['diverged']} match {r['diverged_match']} | "
                f"{'ok' if r['ok'] else 'FAIL'}"
            )
        print(f"  {name:6s} {'agrees' if rep['ok'] else 'DISAGREES'} ({dt:.1f} s incl. compile)")
        ok &= rep["ok"]
    return ok


def throughput(loops: int, repeats: int) -> dict:
    import jax

    import esojax

    esojax.use_every_core()  # before JAX starts
    from benchmarks.peers import numba_peer, numpy_peer

    data = {p: inputs(p, loops) for p in PLANTS}
    print(
        f"\n== throughput: {loops} noisy loops per plant, {N_STEPS} steps "
        f"(esojax on {jax.device_count()} CPU devices, Numba on "
        f"{_numba_threads()} threads)"
    )

    # warm-up / compilation, excluded from the timings
    t = time.perf_counter()
    for p in PLANTS:
        run_esojax(p, data[p])
    print(f"  warm-up esojax (compile at chunk {loops}, both plants): {time.perf_counter() - t:.1f} s")
    t = time.perf_counter()
    numba_peer.warmup()
    print(f"  warm-up numba (compile both kernels): {time.perf_counter() - t:.1f} s")
    pilot_steps = 400
    numpy_loops = {}
    for p in PLANTS:
        dt, _ = run_peer(numpy_peer, p, data[p], n_steps=pilot_steps)
        projected = dt * N_STEPS / pilot_steps
        numpy_loops[p] = loops if projected <= NUMPY_BUDGET_S else min(loops, NUMPY_SMALL)
        note = (
            "" if numpy_loops[p] == loops else f" > {NUMPY_BUDGET_S:.0f} s: timed on {numpy_loops[p]} loops"
        )
        print(
            f"  pilot numpy {p}: {pilot_steps} steps {dt:.2f} s, projected full run {projected:.0f} s{note}"
        )

    n_of = {
        "esojax": dict.fromkeys(PLANTS, loops),
        "numba": dict.fromkeys(PLANTS, loops),
        "numpy": numpy_loops,
    }
    runners = {
        "esojax": lambda p, a: run_esojax(p, a),
        "numba": lambda p, a: run_peer(numba_peer, p, a),
        "numpy": lambda p, a: run_peer(numpy_peer, p, a),
    }
    times = {impl: {p: [] for p in PLANTS} for impl in IMPLS}
    print(f"  load before timing: {load()}")
    for rep in range(repeats):
        for impl in IMPLS:
            for p in PLANTS:
                n = n_of[impl][p]
                a = tuple(x[:n] for x in data[p])
                dt, div = runners[impl](p, a)
                times[impl][p].append(dt)
                print(
                    f"  run {rep + 1} {impl:6s} {p:4s} {n:6d} loops {dt:7.2f} s "
                    f"{msteps(n, dt):8.1f} M steps/s  (diverged {div})",
                    flush=True,
                )
    print(f"  load after timing: {load()}")

    # rates: per plant, and combined = both plants' loop-steps / their total time, per repeat
    rates = {}
    for impl in IMPLS:
        r = {p: [msteps(n_of[impl][p], t) for t in times[impl][p]] for p in PLANTS}
        steps = sum(n_of[impl][p] for p in PLANTS) * N_STEPS
        r["combined"] = [steps / sum(times[impl][p][i] for p in PLANTS) / 1e6 for i in range(repeats)]
        rates[impl] = r

    print(f"\n  M loop-steps/s over {repeats} repeat(s), best / median")
    cols = (*PLANTS, "combined")
    print("  " + f"{'':8s}" + "".join(f"{c:>22s}" for c in cols))
    for impl in IMPLS:
        cells = "".join(
            f"{max(rates[impl][c]):10.1f} / {statistics.median(rates[impl][c]):9.1f}" for c in cols
        )
        small = [p for p in PLANTS if n_of[impl][p] != loops]
        note = f"   ({', '.join(small)} on {NUMPY_SMALL} loops)" if small else ""
        print(f"  {impl:8s}{cells}{note}")
    summary = {"rates": rates, "loops": n_of}
    for peer in ("numba", "numpy"):
        ratio = {
            c: (
                max(rates["esojax"][c]) / max(rates[peer][c]),
                statistics.median(rates["esojax"][c]) / statistics.median(rates[peer][c]),
            )
            for c in cols
        }
        cells = "".join(f"{b:9.2f}x / {m:8.2f}x" for b, m in (ratio[c] for c in cols))
        print(f"  {'vs ' + peer:8s}{cells}   (esojax / {peer}, best / median)")
        summary[f"esojax/{peer}"] = ratio
    print("\n  goal: esojax >= 1.0x numba and >= 8x numpy (combined, median)")
    for peer, goal in (("numba", GOAL_NUMBA), ("numpy", GOAL_NUMPY)):
        m = summary[f"esojax/{peer}"]["combined"][1]
        print(f"    esojax/{peer}: {m:.2f}x  (goal >= {goal:.1f}x)  {'MET' if m >= goal else 'NOT MET'}")
    return summary


def limits_cost(loops: int, repeats: int) -> dict:
    """esojax's throughput with the actuator limits of :data:`LIMITS` over that without, same inputs."""
    import dataclasses

    import jax

    import esojax

    plain = {p: esojax.get_plant(p) for p in PLANTS}
    limited = {
        p: dataclasses.replace(plain[p], name=f"{p}_limits", u_limits=LIMITS[p][0], du_max=LIMITS[p][1])
        for p in PLANTS
    }
    data = {p: inputs(p, loops) for p in PLANTS}
    print(
        f"\n== actuator limits: {loops} noisy loops per plant, {N_STEPS} steps, esojax on "
        f"{jax.device_count()} CPU devices, with (u_limits, du_max) = "
        + ", ".join(f"{p} {LIMITS[p]}" for p in PLANTS)
        + " against without"
    )
    share = {}
    for p in PLANTS:  # compile both, and say how much the limits bind
        run_esojax(plain[p], data[p])
        run_esojax(limited[p], data[p])
        a = tuple(x[:64] for x in data[p])
        _, rec = esojax.simulation.trajectory(plain[p], *a[:3], sigma_n=a[3])
        low, high = LIMITS[p][0]
        step = np.abs(np.diff(rec.u, axis=1)) > LIMITS[p][1] * plain[p].design.dt
        beyond = (rec.u < low) | (rec.u > high)
        share[p] = float((beyond.any(axis=1) | step.any(axis=1)).mean())
        print(
            f"  {p}: the limits bind in {100 * share[p]:.0f} % of 64 loops (the commanded u goes beyond them)"
        )
    # Wall seconds, and the process's CPU seconds: on a machine shared with other jobs the CPU
    # time a run needs moves far less with their load than its wall time does.
    times = {clock: {kind: {p: [] for p in PLANTS} for kind in ("plain", "limited")} for clock in CLOCKS}
    print(f"  load before timing: {load()}")
    for rep in range(repeats):
        # Each plant's two runs back to back, so a pair sees the same load on a shared machine.
        for p in PLANTS:
            for kind, family in (("plain", plain), ("limited", limited)):
                cpu = time.process_time()
                dt, div = run_esojax(family[p], data[p])
                cpu = time.process_time() - cpu
                times["wall"][kind][p].append(dt)
                times["cpu"][kind][p].append(cpu)
                print(
                    f"  run {rep + 1} {kind:7s} {p:4s} {dt:7.2f} s wall {cpu:7.2f} s CPU "
                    f"{msteps(loops, dt):8.1f} M steps/s (diverged {div})",
                    flush=True,
                )
    print(f"  load after timing: {load()}")
    cols = (*PLANTS, "combined")
    summary = {"binding": share}
    for clock, unit in CLOCKS.items():
        rates = {}
        for kind in times[clock]:
            t = times[clock][kind]
            r = {p: [msteps(loops, x) for x in t[p]] for p in PLANTS}
            total = [sum(t[p][i] for p in PLANTS) for i in range(repeats)]
            r["combined"] = [len(PLANTS) * loops * N_STEPS / x / 1e6 for x in total]
            rates[kind] = r
        print(
            "  "
            + f"{'':9s}"
            + "".join(f"{c:>22s}" for c in cols)
            + f"   (M loop-steps per {unit}, best / median)"
        )
        for kind in rates:
            cells = "".join(
                f"{max(rates[kind][c]):10.1f} / {statistics.median(rates[kind][c]):9.1f}" for c in cols
            )
            print(f"  {kind:9s}{cells}")
        # The median of each repeat's own ratio: robust to a load that drifts between repeats.
        paired = {
            c: statistics.median(a / b for a, b in zip(rates["limited"][c], rates["plain"][c], strict=True))
            for c in cols
        }
        cells = "".join(f"{paired[c]:21.3f}x" for c in cols)
        print(f"  {'ratio':9s}{cells}   (with / without, {clock}: the median of each repeat's ratio)")
        summary[clock] = {"rates": rates, "ratio": paired}
    for clock in CLOCKS:
        m = summary[clock]["ratio"]["combined"]
        verdict = "MET" if m >= GOAL_LIMITS else "NOT MET"
        print(f"  goal: with limits >= {GOAL_LIMITS:.2f}x without (both plants, {clock}): {m:.3f}x {verdict}")
    return summary


def _numba_threads() -> int:
    import numba

    return numba.get_num_threads()


def subprocess_json(argv: list[str], env: dict | None = None) -> dict:
    """Run this script's worker mode in a fresh interpreter; return its last stdout line as JSON."""
    out = subprocess.run(
        [sys.executable, "-m", "benchmarks.simulate", *argv],
        env=env,
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    )
    if out.returncode != 0:
        raise RuntimeError(f"worker {argv} failed:\n{out.stderr[-4000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def one_device_reference(loops: int, repeats: int) -> None:
    env = dict(os.environ, JAX_NUM_CPU_DEVICES="1")
    res = subprocess_json(["--_worker", "esojax-rate", str(loops), str(repeats)], env=env)
    print(
        f"\n== reference: esojax with JAX_NUM_CPU_DEVICES=1 (fresh process, {res['devices']} "
        f"device, {loops} loops, best / median of {repeats})"
    )
    for c in (*PLANTS, "combined"):
        r = res["rates"][c]
        print(f"  {c:8s} {max(r):8.1f} / {statistics.median(r):8.1f} M steps/s")


def memory(sizes: list[int]) -> None:
    print(
        "\n== peak RSS of one esojax.simulate of M1D loops (fresh process each, compile "
        "included; goal <= 2 GB at 16384)"
    )
    for n in sizes:
        res = subprocess_json(["--_worker", "rss", str(n)])
        out_mb = n * (N_STEPS // 10) * 3 * 4 / 2**20
        print(
            f"  {n:6d} loops: peak RSS {res['maxrss_mb']:7.0f} MB ({res['maxrss_mb'] / 1024:.2f} GB) "
            f"[RSS after import + inputs {res['before_mb']:.0f} MB; returned z_hat alone {out_mb:.0f} MB; "
            f"{res['seconds']:.1f} s]"
        )


def paper_dataset(loops: int) -> None:
    import jax

    import esojax

    print(
        f"== paper dataset: {loops} loops per plant (112 000 samples x basic + final "
        f"experiment), 10 000 steps, chunks of {esojax.simulation.DEFAULT_CHUNK}, "
        f"{jax.device_count()} CPU devices"
    )
    print(f"  load: {load()}")
    chunk = esojax.simulation.DEFAULT_CHUNK
    total = 0.0
    for p in PLANTS:
        a = inputs(p, loops, seed=2)
        t = time.perf_counter()
        run_esojax(p, tuple(x[:chunk] for x in a))  # compile the chunk size
        warm = time.perf_counter() - t
        dt, div = run_esojax(p, a, seed=1)
        total += dt
        print(
            f"  {p:4s} {loops} loops: {dt:7.1f} s wall ({msteps(loops, dt):.1f} M steps/s, "
            f"diverged {div}; warm-up chunk incl. compile {warm:.1f} s, excluded)",
            flush=True,
        )
    print(f"  both plants: {total:.1f} s ({total / 60:.1f} min)")
    print(f"  load after: {load()}")


# --------------------------------------------------------------------------- workers


def vm_rss_mb() -> float:
    """Current resident set size (VmRSS), MB."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def worker(argv: list[str]) -> None:
    kind = argv[0]
    if kind == "rss":
        n = int(argv[1])
        import esojax  # noqa: F401

        a = inputs("m1d", n)
        before = vm_rss_mb()
        t = time.perf_counter()
        run_esojax("m1d", a)
        dt = time.perf_counter() - t
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux
        print(json.dumps({"maxrss_mb": peak, "before_mb": before, "seconds": dt}))
    elif kind == "esojax-rate":
        loops, repeats = int(argv[1]), int(argv[2])
        import jax

        import esojax  # noqa: F401

        data = {p: inputs(p, loops) for p in PLANTS}
        for p in PLANTS:
            run_esojax(p, data[p])
        times = {p: [] for p in PLANTS}
        for _ in range(repeats):
            for p in PLANTS:
                times[p].append(run_esojax(p, data[p])[0])
        rates = {p: [msteps(loops, t) for t in times[p]] for p in PLANTS}
        rates["combined"] = [
            2 * loops * N_STEPS / (times["m1d"][i] + times["ns"][i]) / 1e6 for i in range(repeats)
        ]
        print(json.dumps({"devices": jax.device_count(), "rates": rates}))
    else:
        raise SystemExit(f"unknown worker {kind!r}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--loops", type=int, default=16_384, help="loops per plant (default 16384)")
    ap.add_argument("--repeats", type=int, default=2, help="A B C rounds (default 2)")
    ap.add_argument("--quick", action="store_true", help="smoke test: 512 loops, 1 repeat")
    ap.add_argument(
        "--paper-dataset",
        action="store_true",
        help=f"only time esojax on the paper's dataset ({PAPER_LOOPS} loops per plant)",
    )
    ap.add_argument(
        "--limits",
        action="store_true",
        help="only time esojax with actuator limits against without (docs/method.md §1.9)",
    )
    ap.add_argument("--check-loops", type=int, default=64, help="loops per plant in the agreement check")
    ap.add_argument("--_worker", nargs="+", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args._worker:
        worker(args._worker)
        return
    if args.quick:
        args.loops, args.repeats, args.check_loops = 512, 1, 16

    print(f"# {' '.join(['python', *sys.argv])}")
    print(f"# {cpu_model()}, {os.cpu_count()} cores; python {platform.python_version()}; load {load()}")
    if args.paper_dataset:
        paper_dataset(args.loops * 4 if args.quick else PAPER_LOOPS)
        return
    if args.limits:
        import jax

        print(f"# jax {jax.__version__}, numpy {np.__version__}")
        limits_cost(args.loops, args.repeats)
        return
    import jax
    import numba

    print(f"# jax {jax.__version__}, numba {numba.__version__}, numpy {np.__version__}")
    ok = agreement(args.check_loops)
    if not ok:
        print("  WARNING: a peer disagrees with esojax; its timings are not comparable")
    throughput(args.loops, args.repeats)
    limits_cost(args.loops, args.repeats)
    one_device_reference(args.loops, args.repeats)
    memory([args.loops, 4 * args.loops])


if __name__ == "__main__":
    main()
