"""Generation wall time with 1 and with N worker processes, from one run, as a speed-up.

    python -m bench.optimizer_speedup [--preset walk-1.25] [--popsize 16] [--duration 10]
                                      [--generations 2] [--workers 2]

One CMA-ES population of the preset is evaluated ``--generations`` times in this process and
as many times in a pool of ``--workers`` processes, alternately (each pool process is warmed
once, as in a real run: the warm-up is not timed). Prints the median generation times and their
ratio; target >= 1.8x with 2 workers on an otherwise idle 2-core machine. Also checks that both
give the same costs.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

from worker.optimize import Evaluation, Optimization, OptimizerSettings
from worker.optimize.evaluators import InProcessEvaluator, ProcessPoolEvaluator, warm_up
from worker.optimize.simconfig import config_to_dict, replace_config


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.optimizer_speedup")
    parser.add_argument("--preset", default="walk-1.25")
    parser.add_argument("--popsize", type=int, default=16)
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--generations", type=int, default=2)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--sigma", type=float, default=0.3)
    parser.add_argument("--from", dest="from_", help="centre the population on this parameter set")
    args = parser.parse_args(argv)

    from worker.sim import PRESETS

    config = replace_config(PRESETS[args.preset].config, duration=args.duration)
    settings = OptimizerSettings(popsize=args.popsize, sigma0=args.sigma, seed=1)
    start = None
    if args.from_:
        from worker.optimize.warmstart import adapt_values, load_parameter_set
        from worker.sim import param_space

        start = adapt_values(load_parameter_set(args.from_).values, param_space(config)).values
    opt = Optimization.create(config, settings, start=start)
    population = [opt.to_values(z) for z in opt.ask()]

    load = os.getloadavg()
    warm_up(config_to_dict(config))
    serial_evaluator = InProcessEvaluator()
    serial_times: list[float] = []
    pool_times: list[float] = []
    serial: list[Evaluation] = []
    pooled: list[Evaluation] = []
    with ProcessPoolEvaluator(workers=args.workers) as pool:
        pool.evaluate(config, population[: args.workers])  # start and warm every process
        # Alternate the two, so that a change in what else the machine runs hits both alike.
        for _ in range(args.generations):
            begin = time.perf_counter()
            serial = serial_evaluator.evaluate(config, population)
            serial_times.append(time.perf_counter() - begin)
            begin = time.perf_counter()
            pooled = pool.evaluate(config, population)
            pool_times.append(time.perf_counter() - begin)

    t1, tn = statistics.median(serial_times), statistics.median(pool_times)
    simulated = sum(float(e.metrics.get("duration_s") or 0.0) for e in serial)
    rollout_1 = statistics.mean(e.wall_time_s for e in serial)
    rollout_n = statistics.mean(e.wall_time_s for e in pooled)
    print(
        f"preset {args.preset}, population {args.popsize}, rollouts of up to "
        f"{args.duration:g} s ({simulated / len(serial):.2f} s simulated on average: a fall "
        f"ends one), {args.generations} generation(s) each"
    )
    print(f"load average before: {load[0]:.2f} on {os.cpu_count()} cores")
    print(f"1 worker : {t1:7.2f} s a generation ({simulated / t1:5.1f}x real time)")
    print(f"{args.workers} workers: {tn:7.2f} s a generation ({simulated / tn:5.1f}x real time)")
    print(f"speed-up : {t1 / tn:.2f}x with {args.workers} workers (target >= 1.8x on 2 cores)")
    print(
        f"one rollout: {rollout_1 * 1e3:.1f} ms in-process, {rollout_n * 1e3:.1f} ms in a "
        f"pool process (a ratio far above 1 means the cores are shared with other work)"
    )
    same = [e.cost for e in serial] == [e.cost for e in pooled]
    print(f"costs identical in-process and in the pool: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
