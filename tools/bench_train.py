"""Trainer hot paths, timed: SGD step (prepared vs raw causal states), batched decision, rollout,
and the SGD cost of one RL episode for the batch layouts and bf16 autocast of the experiments.

    python tools/bench_train.py [--repeats 60]
    python tools/bench_train.py --episode-sgd [--repeats 15]   # only the per-episode SGD cost
    python tools/bench_train.py --refresh [--repeats 5]        # only the target refresh
    python tools/bench_train.py --packing [--repeats 20]       # LSTM packing on vs off
    python tools/bench_train.py --rollouts [--repeats 7]       # episode decisions: torch vs ORT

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
    ap.add_argument(
        "--episode-sgd", action="store_true", help="only the per-episode SGD cost table"
    )
    ap.add_argument(
        "--refresh",
        action="store_true",
        help="only a target update's refresh of a full memory: raw next states vs the next "
        "slots' prepared states",
    )
    ap.add_argument(
        "--packing",
        action="store_true",
        help="only the LSTM's padding steps skipped (lstm_packing) against run, per hot path",
    )
    ap.add_argument(
        "--rollouts",
        action="store_true",
        help="only the episodes' batched decision: torch eager (packed LSTM, as the trainer) "
        "against the onnxruntime session of onnx_rollouts, at one and two threads",
    )
    args = ap.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    if args.rollouts:
        return rollouts(args.repeats)
    if args.packing:
        return packing(args.repeats)
    if args.episode_sgd:
        return episode_sgd(args.repeats)
    if args.refresh:
        return refresh(args.repeats)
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


def _random_rows(n: int, m: int, lags: int, counts: tuple[int, int], seed: int = 0):
    """Raw causal states of ``n`` transitions: ``m`` obstacle rows, of which a uniform
    ``counts[0]..counts[1]`` are real (the same count in every lag, as in an episode)."""
    import torch

    g = torch.Generator().manual_seed(seed)
    real = torch.randint(counts[0], counts[1] + 1, (n, 1, 1), generator=g)
    robot = torch.randn(n, lags, 8, generator=g)
    robot[..., 6], robot[..., 7] = 1.0, 0.3
    mask = (torch.arange(m).view(1, 1, m) < real).float().expand(n, lags, m).contiguous()
    return robot, torch.randn(n, lags, m, 5, generator=g) * 2, mask


def packing(repeats: int) -> int:
    """The LSTM hot paths with the padding steps skipped (``lstm_packing``, the ``fast``
    preset) against run: the batched decision of 8 robots (81 candidates), one SGD step of
    100 prepared transitions and a target refresh of 5000 stored states, for the arena's rows
    (1-10 real of 10) and the scenario mix's (1-20 real of 20, most scenes far fewer: 1-10).
    Timed interleaved (packed, padded, packed, ...); medians and their ratio."""
    import torch

    from cdplan.train import DecisionModule
    from cdplan.train.replay import prepare_raw, prepared_value_input

    layouts = (("arena 1-10 of 10", 10, (1, 10)), ("mix 1-10 of 20", 20, (1, 10)))
    for state in ("noncausal", "causal"):
        module = DecisionModule(backbone="lstm-rl", state=state).eval()
        value, enc = module.value, module.value.encoder
        n_l, n_a = len(module.spec.state_lags), len(module.spec.action_lags)
        opt = torch.optim.Adam(value.parameters(), lr=1e-4)
        for name, m, counts in layouts:
            robot, obst, mask = _random_rows(8, m, 1, counts)
            r, o, k = robot[:, 0], obst[:, 0], mask[:, 0]
            big = _random_rows(5000, m, n_l, counts, seed=1)
            raw = {"robot": big[0], "obstacles": big[1], "mask": big[2]}
            raw["actions"] = torch.randn(5000, n_a, 2)
            prep = prepare_raw(value, raw)
            batch = {key: v[:100] for key, v in prep.items()}
            y = torch.randn(100)

            def decide(r=r, o=o, k=k, module=module):
                with torch.no_grad():
                    module(r, o, k)

            def sgd(batch=batch, y=y, value=value, opt=opt):
                loss = ((value.evaluate(*prepared_value_input(batch)) - y) ** 2).mean()
                opt.zero_grad()
                loss.backward()
                opt.step()
                value.reapply_constraints()

            def refresh(prep=prep, value=value):
                with torch.no_grad():
                    value.evaluate(*prepared_value_input(prep))

            for label, fn, reps in (
                ("decision, 8 robots", decide, repeats),
                ("SGD step, batch 100", sgd, repeats),
                ("refresh, 5000 states", refresh, max(3, repeats // 4)),
            ):
                times: dict[bool, list[float]] = {True: [], False: []}
                for _ in range(reps):
                    for packed in (True, False):
                        enc.packed = packed
                        times[packed].append(_median_ms(fn, 1))
                on, off = statistics.median(times[True]), statistics.median(times[False])
                print(
                    f"{state:9s} {name:16s} {label:22s} padded {off:8.2f} ms, packed {on:8.2f}"
                    f" ms (x{off / on:.2f})",
                    flush=True,
                )
            enc.packed = False
    return 0


#: (batches per episode, batch size, bf16 autocast): the paper's 100 x 100 and the experiments.
EPISODE_LAYOUTS = ((100, 100, False), (25, 400, False), (100, 100, True), (25, 400, True))


def _random_prepared(value, n: int, m: int = 10, seed: int = 0):
    import torch

    from cdplan.train.replay import prepare_raw

    g = torch.Generator().manual_seed(seed)
    n_l, n_a = len(value.spec.state_lags), len(value.spec.action_lags)
    robot = torch.randn(n, n_l, 8, generator=g)
    robot[..., 6], robot[..., 7] = 1.0, 0.3
    raw = {
        "robot": robot,
        "obstacles": torch.randn(n, n_l, m, 5, generator=g) * 2,
        "mask": (torch.rand(n, n_l, m, generator=g) > 0.45).float(),
        "actions": torch.randn(n, n_a, 2, generator=g),
    }
    return prepare_raw(value, raw)


def episode_sgd(repeats: int) -> int:
    """The SGD work of one RL episode (``batches`` steps of ``batch`` transitions, the
    trainer's ``sgd_step``) per layout, median over ``repeats`` episodes; then bf16 accuracy:
    the value of 400 fixed states under autocast vs float32."""
    import torch

    from cdplan.train import DecisionModule
    from cdplan.train.replay import prepared_value_input
    from cdplan.train.trainer import sgd_autocast

    for state in ("noncausal", "causal"):
        value = DecisionModule(backbone="lstm-rl", state=state).value
        opt = torch.optim.SGD(value.parameters(), lr=1e-3, momentum=0.9)
        pool = _random_prepared(value, 400)
        y = torch.randn(400)
        base = None
        for batches, size, bf16 in EPISODE_LAYOUTS:
            batch = {k: v[:size] for k, v in pool.items()}

            def episode(batch=batch, size=size, batches=batches, bf16=bf16, v=value, o=opt, y=y):
                for _ in range(batches):
                    with sgd_autocast(bf16):
                        pred = v.evaluate(*prepared_value_input(batch))
                    loss = torch.nn.functional.mse_loss(pred.float(), y[:size])
                    o.zero_grad()
                    loss.backward()
                    o.step()
                    v.reapply_constraints()

            t = _median_ms(episode, repeats)
            base = base or t
            print(
                f"{state:9s} SGD per episode, {batches:3d} x batch {size:3d}"
                f"{' bf16' if bf16 else ' fp32'}: {t:7.1f} ms (x{base / t:.2f} vs 100 x 100 fp32)"
            )
        with torch.no_grad():
            fp32 = value.evaluate(*prepared_value_input(pool))
            with sgd_autocast(True):
                bf16v = value.evaluate(*prepared_value_input(pool)).float()
        err = (bf16v - fp32).abs()
        print(
            f"{state:9s} bf16 vs fp32 value on 400 states: max |err| {err.max():.2e}, "
            f"median {err.median():.2e} (values: median |V| {fp32.abs().median():.3f})"
        )
    return 0


def refresh(repeats: int, transitions: int = 20_000, length: int = 40) -> int:
    """A target update's refresh of ``transitions`` stored transitions (episodes of
    ``length``, 10 obstacle rows): every raw next state prepared and evaluated (before) against
    the next slot's prepared state evaluated, the last transition of each episode raw (now)."""
    import numpy as np
    import torch

    from cdplan.train import DecisionModule
    from cdplan.train.causal import CausalArrays
    from cdplan.train.replay import ReplayMemory

    rng = np.random.default_rng(0)
    for state in ("noncausal", "causal"):
        value = DecisionModule(backbone="lstm-rl", state=state).value
        n_l, n_a = len(value.spec.state_lags), len(value.spec.action_lags)
        mem = ReplayMemory(
            capacity=transitions, n_state_lags=n_l, n_action_lags=n_a, max_obstacles=10
        )
        while len(mem) < transitions:
            states = []
            for _ in range(length + 1):
                robot = rng.uniform(-4, 4, (n_l, 8)).astype(np.float32)
                robot[:, 6], robot[:, 7] = 1.0, 0.3
                obstacles = rng.uniform(-4, 4, (n_l, 10, 5)).astype(np.float32)
                obstacles[..., 4] = 0.3
                mask = (rng.uniform(size=(n_l, 10)) < 0.6).astype(np.float32)
                acts = rng.uniform(-1, 1, (n_a, 2)).astype(np.float32)
                states.append(CausalArrays(robot, obstacles, mask, acts))
            mem.push_episode(states, [0.0] * length, False, value)
        every = torch.arange(len(mem))
        before = _median_ms(lambda m=mem, v=value, e=every: m.refresh_targets(v, e), repeats)
        now = _median_ms(lambda m=mem, v=value: m.refresh_targets(v), repeats)
        print(
            f"{state:9s} target refresh of {len(mem)} transitions: raw {before:7.1f} ms, "
            f"prepared {now:7.1f} ms (x{before / now:.2f})"
        )
    return 0


def _tick_feeds(module, ticks: int = 30) -> list[dict]:
    """The packed inputs of ``ticks`` lockstep ticks of 8 training episodes (arena, 1-10
    obstacles) driven by ``module``: the batches the trainer decides on."""
    import torch

    from cdplan.runtime import as_observation, pack_inputs
    from cdplan.train.causal import history_buffer
    from cdplan.train.config import preset
    from cdplan.train.mix import training_cases
    from cdplan.train.rollout import make_envs

    cfg = preset("fast", state=module.state)
    envs = make_envs(cfg, 8)
    obs, bufs = [], []
    for env, case in zip(envs, training_cases(cfg, "train", 0, 8), strict=True):
        o, _ = env.reset(options={"case": case})
        obs.append(as_observation(o))
        bufs.append(history_buffer(module.spec))
    feeds = []
    for _ in range(ticks):
        live = [i for i, env in enumerate(envs) if env.outcome is None]
        if not live:
            break
        for i in live:
            bufs[i].begin(obs[i])
        o_l, b_l = [obs[i] for i in live], [bufs[i] for i in live]
        feed = pack_inputs(module.spec, o_l, histories=b_l, rows=cfg.max_obstacles)
        feeds.append(feed)
        with torch.no_grad():
            vel = module(*(torch.from_numpy(x) for x in feed.values()))[2].numpy()
        for j, i in enumerate(live):
            o, *_ = envs[i].step(vel[j])
            bufs[i].push(obs[i], envs[i].robot_vel)
            obs[i] = as_observation(o)
    return feeds


def rollouts(repeats: int) -> int:
    """The episodes' batched decision per tick, torch eager against onnxruntime."""
    import numpy as np
    import torch

    from cdplan.train import DecisionModule
    from cdplan.train.session import SessionDecision

    for state in ("noncausal", "causal"):
        module = DecisionModule(backbone="lstm-rl", state=state).eval()
        module.value.encoder.packed = True  # as the trainer with lstm_packing (fast)
        feeds = _tick_feeds(module)

        def eager(feeds=feeds, module=module):
            with torch.no_grad():
                for f in feeds:
                    module(*(torch.from_numpy(x) for x in f.values()))

        for threads in (1, 2):
            torch.set_num_threads(threads)
            session = SessionDecision(module, threads=threads)

            def ort(feeds=feeds, session=session):
                for f in feeds:
                    session.velocities(f)

            times = {"torch": [], "ort": []}
            for _ in range(repeats):  # interleaved, so load changes hit both
                times["torch"].append(_median_ms(eager, 1) / len(feeds))
                times["ort"].append(_median_ms(ort, 1) / len(feeds))
            t_t, t_o = (statistics.median(times[k]) for k in ("torch", "ort"))
            with torch.no_grad():
                diff = max(
                    float(
                        np.abs(
                            session.velocities(f)
                            - module(*(torch.from_numpy(x) for x in f.values()))[2].numpy()
                        ).max()
                    )
                    for f in feeds
                )
            print(
                f"{state:9s} decision per tick ({len(feeds)} ticks of <= 8 robots), {threads} "
                f"thread(s): torch {t_t:.2f} ms, onnxruntime {t_o:.2f} ms (x{t_t / t_o:.2f}); "
                f"max |velocity difference| {diff:.1e} m/s"
            )
    torch.set_num_threads(1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
