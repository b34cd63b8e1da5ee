"""``weight_average_episodes``: the delivered weights are the exponential moving average of the
online weights, the training itself is unchanged, a killed run resumes as unbroken, and
tools/val_compare.py pairs the averaged and the last weights on validation cases."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

torch = pytest.importorskip("torch")

from run_files import KILLABLE_RUN, assert_same_run, log_rows, train_killed_after_row  # noqa: E402

from cdplan.train import TrainConfig, preset, train  # noqa: E402
from cdplan.train.trainer import _Run  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
# RL episodes one at a time, so each group moves the average by 1 / T
PLAIN = preset("smoke", **KILLABLE_RUN, il_epochs=2, parallel_envs=1, checkpoint_every=2)
AVERAGED = PLAIN.replace(weight_average_episodes=4)


def _weights(path: Path) -> dict[str, torch.Tensor]:
    return torch.load(path, weights_only=True)["value_state"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    plain, averaged = tmp_path_factory.mktemp("plain"), tmp_path_factory.mktemp("averaged")
    return (plain, train(PLAIN, plain)), (averaged, train(AVERAGED, averaged))


def test_the_average_leaves_the_training_unchanged(runs):
    (plain, s_plain), (averaged, s_avg) = runs
    last, model = _weights(averaged / "model-last.pt"), _weights(plain / "model.pt")
    assert all(torch.equal(last[k], model[k]) for k in model)
    not_val = [
        [r for r in log_rows(d / "log.csv") if r["phase"] != "val"] for d in (plain, averaged)
    ]
    assert not_val[0] == not_val[1]
    assert (s_plain["weights"], s_avg["weights"]) == ("last", "average")
    assert s_avg["files"]["last_weights"] == "model-last.pt"
    assert "last_weights" not in s_plain["files"] and not (plain / "model-last.pt").exists()
    # before any RL episode the average is the online net: the same imitation-only validation
    assert s_plain["validation_history"][0] == s_avg["validation_history"][0]


def test_model_pt_holds_the_exponential_moving_average(tmp_path, monkeypatch):
    seen: list[dict[str, torch.Tensor]] = []  # the online weights at the average's start/moves

    def recorder(method):
        def record(self, *args):
            seen.append({k: v.detach().clone() for k, v in self.value.named_parameters()})
            method(self, *args)

        return record

    monkeypatch.setattr(_Run, "start_average", recorder(_Run.start_average))
    monkeypatch.setattr(_Run, "update_average", recorder(_Run.update_average))
    train(AVERAGED, tmp_path)
    assert len(seen) == 1 + AVERAGED.rl_episodes
    expected = {k: v.clone() for k, v in seen[0].items()}  # the imitation's weights
    for w in seen[1:]:
        for k in expected:
            expected[k] += (w[k] - expected[k]) / AVERAGED.weight_average_episodes
    got = _weights(tmp_path / "model.pt")
    for k in expected:
        torch.testing.assert_close(got[k], expected[k], rtol=0, atol=1e-6)
    assert any(not torch.equal(got[k], seen[-1][k]) for k in expected)
    ckpt = torch.load(tmp_path / "checkpoint.pt", weights_only=True)
    for a, k in zip(ckpt["average"], expected, strict=True):  # parameter order
        torch.testing.assert_close(a, expected[k], rtol=0, atol=1e-6)


def test_one_episode_time_constant_gives_the_last_weights(tmp_path):
    train(PLAIN.replace(weight_average_episodes=1), tmp_path)
    last, model = _weights(tmp_path / "model-last.pt"), _weights(tmp_path / "model.pt")
    assert all(torch.equal(last[k], model[k]) for k in model)


def test_a_killed_averaged_run_resumes_as_unbroken(runs, tmp_path, monkeypatch):
    _, (averaged, summary) = runs
    run = tmp_path / "killed"
    train_killed_after_row(monkeypatch, AVERAGED, run, "rl", 7)  # checkpoint at 6
    ckpt = torch.load(run / "checkpoint.pt", weights_only=True)
    assert ckpt["episode"] == 6 and ckpt["average"] is not None
    resumed = train(AVERAGED, run, resume=True)
    assert_same_run((averaged, summary), (run, resumed))
    a, b = _weights(averaged / "model-last.pt"), _weights(run / "model-last.pt")
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_a_negative_time_constant_is_rejected():
    with pytest.raises(ValueError, match=r"^weight_average_episodes: expected >= 0, got -1$"):
        TrainConfig(weight_average_episodes=-1)


def _val_compare_tool():
    spec = importlib.util.spec_from_file_location("val_compare", ROOT / "tools/val_compare.py")
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    return tool


def test_val_compare_pairs_the_average_with_the_last_weights(runs, tmp_path, capsys):
    tool = _val_compare_tool()
    (plain, _), (averaged, _) = runs
    out = tmp_path / "c.json"
    assert tool.main([str(averaged), "--cases", "4", "--threads", "1", "--json", str(out)]) == 0
    (row,) = json.loads(out.read_text())["runs"]
    assert row["cases"] == 4 and row["success_change"]["n"] == 4
    assert "all runs" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        tool.main([str(plain), "--cases", "2"])  # no model-last.pt: not an averaged run


def test_val_compare_versus_pairs_two_runs_of_a_seed(runs, tmp_path, capsys):
    tool = _val_compare_tool()
    (plain, _), (averaged, _) = runs
    out = tmp_path / "v.json"
    argv = [str(plain), "--versus", str(averaged), "--cases", "4", "--threads", "1"]
    assert tool.main([*argv, "--json", str(out)]) == 0
    (row,) = json.loads(out.read_text())["runs"]
    assert row["models"] == {"run": str(plain / "model.pt"), "versus": str(averaged / "model.pt")}
    assert row["success_change"]["n"] == 4
    assert "versus" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        tool.main([str(plain), str(averaged), "--versus", str(averaged)])  # one per run
