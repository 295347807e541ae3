"""Generation wall time with 1 and with N worker processes, from one run, as a speed-up.

    python -m bench.optimizer_speedup [--preset walk-1.25] [--popsize 16] [--duration 10]
                                      [--generations 2] [--workers 2]

One CMA-ES population of the preset is evaluated ``--generations`` times in this process and
the same times in a pool of ``--workers`` processes (each warmed once, as in a real run: the
warm-up is not timed). Prints both mean generation times and their ratio; target >= 1.8x with
2 workers on a 2-core machine. Also checks that both give the same costs.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

from worker.optimize import Optimization, OptimizerSettings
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
    args = parser.parse_args(argv)

    from worker.sim import PRESETS

    config = replace_config(PRESETS[args.preset].config, duration=args.duration)
    settings = OptimizerSettings(popsize=args.popsize, sigma0=args.sigma, seed=1)
    opt = Optimization.create(config, settings)
    population = [opt.to_values(z) for z in opt.ask()]

    warm_up(config_to_dict(config))
    serial = InProcessEvaluator()
    serial_times, serial_costs = [], []
    for _ in range(args.generations):
        start = time.perf_counter()
        serial_costs = [e.cost for e in serial.evaluate(config, population)]
        serial_times.append(time.perf_counter() - start)

    pool_times, pool_costs = [], []
    with ProcessPoolEvaluator(workers=args.workers) as pool:
        pool.evaluate(config, population[: args.workers])  # start and warm every process
        for _ in range(args.generations):
            start = time.perf_counter()
            pool_costs = [e.cost for e in pool.evaluate(config, population)]
            pool_times.append(time.perf_counter() - start)

    t1, tn = statistics.mean(serial_times), statistics.mean(pool_times)
    simulated = args.popsize * args.duration
    print(
        f"preset {args.preset}, population {args.popsize}, {args.duration:g} s rollouts, "
        f"{args.generations} generation(s) each"
    )
    print(f"1 worker : {t1:7.2f} s a generation ({simulated / t1:5.1f}x real time)")
    print(f"{args.workers} workers: {tn:7.2f} s a generation ({simulated / tn:5.1f}x real time)")
    print(f"speed-up : {t1 / tn:.2f}x with {args.workers} workers (target >= 1.8x on 2 cores)")
    same = serial_costs == pool_costs
    print(f"costs identical in-process and in the pool: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
