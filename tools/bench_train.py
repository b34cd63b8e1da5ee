"""Trainer hot paths, timed: SGD step (prepared vs raw causal states), batched decision, rollout.

    python tools/bench_train.py [--repeats 60]

Prints medians (ms) and ratios from one run; numbers from a shared machine are noisy, so
compare ratios printed by the same run. One torch thread, as the trainer uses.
"""

from __future__ import annotations

import argparse
import copy
import statistics
import time


def _median_ms(fn, repeats: int) -> float:
    for _ in range(5):
        fn()
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts) * 1e3


def main() -> int:
    import torch

    from cdplan.train import DecisionModule
    from cdplan.train.replay import prepare_raw, prepared_value_input, raw_value_input

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=60, help="timed repetitions per case")
    args = ap.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    b, m = 100, 10
    for state in ("noncausal", "causal"):
        module = DecisionModule(backbone="lstm-rl", state=state)
        value = module.value
        target = copy.deepcopy(value)
        opt = torch.optim.SGD(value.parameters(), lr=1e-3, momentum=0.9)
        n_l, n_a = len(module.spec.state_lags), len(module.spec.action_lags)
        robot = torch.randn(b, n_l, 8)
        robot[..., 6] = 1.0
        robot[..., 7] = 0.3
        raw = {
            "robot": robot,
            "obstacles": torch.randn(b, n_l, m, 5) * 2,
            "mask": (torch.rand(b, n_l, m) > 0.45).float(),
            "actions": torch.randn(b, n_a, 2),
        }
        prep = prepare_raw(value, raw)
        y = torch.randn(b)

        def step_raw(raw=raw, value=value, target=target, opt=opt):
            with torch.no_grad():
                tv = target(*raw_value_input(raw))
            loss = ((value(*raw_value_input(raw)) - tv) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            value.reapply_constraints()

        def step_prepared(prep=prep, value=value, opt=opt, y=y):
            loss = ((value.evaluate(*prepared_value_input(prep)) - y) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            value.reapply_constraints()

        t_raw = _median_ms(step_raw, args.repeats)
        t_prep = _median_ms(step_prepared, args.repeats)
        print(
            f"{state:9s} SGD step, batch {b}, {m} obstacle rows: raw + target net {t_raw:.2f} ms,"
            f" prepared + cached targets {t_prep:.2f} ms (x{t_raw / t_prep:.2f})"
        )
        r = torch.randn(8, 8)
        r[:, 6] = 1.0
        r[:, 7] = 0.3
        obst, mask = torch.randn(8, 10, 5) * 2, torch.ones(8, 10)
        module.eval()
        with torch.no_grad():
            t_dec = _median_ms(lambda f=module, r=r, o=obst, k=mask: f(r, o, k), args.repeats)
            t_one = _median_ms(
                lambda f=module, r=r, o=obst, k=mask: f(r[:1], o[:1], k[:1]), args.repeats
            )
        print(
            f"{state:9s} decision forward (81 candidates, 10 obstacles): 8 robots {t_dec:.2f} ms,"
            f" 1 robot {t_one:.2f} ms (batching x{8 * t_one / t_dec:.2f})"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
