"""Throughput of the sharded ES generation on 1, 2, 4, ... devices, and its scaling efficiency.

    python -m benchmarks.multi_gpu_sps --devices 1 2 4 8 --population 4096 --ticks 50
    python -m benchmarks.multi_gpu_sps --devices 1 2 4 8 --population 1024 --weak

For each device count n (the first n of `jax.devices()`), one jitted ES generation over a
mesh of those devices (`benchmarks.train_sps.generation_sps`: noise of the own pairs,
rollouts of the own members, all-gather of the returns, psum of the gradient, Adam step)
is compiled and timed (median of `--repeats` runs after the first). Strong scaling
(default): the whole population is `--population` at every n. `--weak`: `--population`
members per device (n x that in all). Run from the repository root with it on PYTHONPATH
(benchmarks/gpu_env.sh sets that). Reports physics steps/s and policy (control-tick)
steps/s; scaling efficiency is sps_n / (n * sps_1), 1.0 = perfect.

CPU smoke check with forced host devices (tiny sizes, nothing written):

    XLA_FLAGS=--xla_force_host_platform_device_count=4 JAX_PLATFORMS=cpu PYTHONPATH=. \\
      python -m benchmarks.multi_gpu_sps --devices 1 2 4 --population 8 --ticks 2 --no-write
"""

import argparse
import sys

import jax

from benchmarks.common import write_results
from benchmarks.train_sps import generation_sps
from hzd_mjx.cassie.env import make_env
from hzd_mjx.es import distributed as dist


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--devices", type=int, nargs="+", default=[1, 2, 4, 8])
    parser.add_argument(
        "--population", type=int, default=4096, help="total (or, with --weak, per device)"
    )
    parser.add_argument("--ticks", type=int, default=50, help="control ticks per episode")
    parser.add_argument("--weak", action="store_true", help="fixed population per device")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs after the first")
    parser.add_argument("--no-write", action="store_true", help="print only (smoke checks)")
    args = parser.parse_args(argv)

    available = jax.devices()
    counts = sorted(set(args.devices))
    if counts[0] != 1:
        counts = [1, *counts]  # the efficiency needs the 1-device rate
    too_many = [n for n in counts if n > len(available)]
    if too_many:
        print(f"skipping {too_many}: only {len(available)} devices", file=sys.stderr)
        counts = [n for n in counts if n <= len(available)]
    for n in counts:
        dist.check_population(args.population * (n if args.weak else 1), n)

    env = make_env()
    rows = []
    for n in counts:
        pop = args.population * (n if args.weak else 1)
        row = generation_sps(env, pop, args.ticks, devices=available[:n], repeats=args.repeats)
        base = rows[0]["physics_steps_per_s"] if rows else row["physics_steps_per_s"]
        row["speedup"] = row["physics_steps_per_s"] / base
        row["scaling_efficiency"] = row["speedup"] / n
        rows.append(row)
        print(
            f"{n:3d} devices, P {pop:6d}: {row['physics_steps_per_s'] / 1e6:7.3f} M physics "
            f"steps/s ({row['policy_steps_per_s'] / 1e3:8.1f} K policy steps/s), speedup "
            f"{row['speedup']:5.2f}, efficiency {row['scaling_efficiency']:.2f} "
            f"(compile {row['compile_s']:.0f} s)",
            flush=True,
        )
    mode = "weak" if args.weak else "strong"
    line = (
        f"sharded ES generation, {mode} scaling, P {args.population}"
        f"{' per device' if args.weak else ''}, {args.ticks} ticks: "
        + ", ".join(
            f"{r['num_devices']} dev {r['physics_steps_per_s'] / 1e6:.2f} M physics steps/s "
            f"(eff {r['scaling_efficiency']:.2f})"
            for r in rows
        )
    )
    print(line)
    if not args.no_write:
        payload = {
            "scaling": mode,
            "num_available_devices": len(available),
            "device_kinds": sorted({getattr(d, "device_kind", d.platform) for d in available}),
            "rows": rows,
        }
        print(write_results("multi_gpu_sps", payload, line))
    return 0


if __name__ == "__main__":
    sys.exit(main())
