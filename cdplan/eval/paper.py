"""The paper's numbers (CD-DRL-MP, sections 6.2-6.8), transcribed from its Tables 1-8.

Each row maps a method (``"noncausal"``, ``"causal"``) to its metrics under this project's keys
(``success_rate``, ``collision_rate``, ``timeout_rate``, ``nav_time`` in s, ``reward``). The
paper reports them with three decimals; they are copied as printed (bold marks dropped).
Known inconsistency, kept as printed: Table 5's causal seen success is 0.932 while the text
computes the drop as (0.932 - 0.935) / 0.932 (docs/reproduction.md).
"""

from __future__ import annotations

from typing import Any

METHODS = ("noncausal", "causal")
_KEYS = ("success_rate", "collision_rate", "timeout_rate", "nav_time", "reward")


def _pairs(text: str) -> dict[str, dict[str, float]]:
    """``"0.860/0.970 0.140/0.030 ..."`` (non-causal/causal per metric) -> per-method dicts."""
    cells = text.split()
    if len(cells) != len(_KEYS):
        raise ValueError(f"paper row: expected {len(_KEYS)} cells, got {text!r}")
    out: dict[str, dict[str, float]] = {m: {} for m in METHODS}
    for key, cell in zip(_KEYS, cells, strict=True):
        nc, c = cell.split("/")
        out["noncausal"][key] = float(nc)
        out["causal"][key] = float(c)
    return out


#: Table 1: test sets of 100..1500 cases, 1-10 obstacles, circle-crossing.
TABLE1: dict[int, dict[str, dict[str, float]]] = {
    size: _pairs(row)
    for size, row in [
        (100, "0.860/0.970 0.140/0.030 0.000/0.000 8.108/7.951 0.291/0.361"),
        (200, "0.875/0.960 0.125/0.040 0.000/0.000 8.080/7.945 0.303/0.355"),
        (300, "0.893/0.947 0.107/0.053 0.000/0.000 8.090/7.942 0.311/0.344"),
        (400, "0.890/0.940 0.110/0.060 0.000/0.000 8.086/7.943 0.309/0.341"),
        (500, "0.890/0.938 0.110/0.062 0.000/0.000 8.089/7.948 0.310/0.342"),
        (600, "0.890/0.940 0.110/0.060 0.000/0.000 8.080/7.949 0.309/0.343"),
        (700, "0.891/0.940 0.109/0.060 0.000/0.000 8.077/7.948 0.310/0.343"),
        (800, "0.891/0.940 0.109/0.060 0.000/0.000 8.075/7.958 0.311/0.343"),
        (900, "0.896/0.940 0.104/0.060 0.000/0.000 8.072/7.962 0.313/0.344"),
        (1000, "0.901/0.941 0.099/0.059 0.000/0.000 8.077/7.962 0.317/0.345"),
        (1100, "0.898/0.983 0.102/0.017 0.000/0.000 8.087/8.033 0.315/0.392"),
        (1200, "0.901/0.982 0.099/0.018 0.000/0.000 8.085/8.034 0.317/0.392"),
        (1300, "0.902/0.982 0.098/0.018 0.000/0.000 8.083/8.034 0.317/0.392"),
        (1400, "0.902/0.946 0.098/0.054 0.000/0.000 8.083/7.965 0.317/0.348"),
        (1500, "0.904/0.948 0.096/0.052 0.000/0.000 8.084/7.966 0.319/0.349"),
    ]
}
TABLE1_AVERAGE = _pairs("0.892/0.953 0.108/0.047 0.000/0.000 8.083/7.969 0.311/0.356")

#: Table 2: significance over Table 1's 15 sets. ``mean`` is (non-causal, causal).
TABLE2: dict[str, dict[str, Any]] = {
    "success_rate": {"mean": (0.892, 0.953), "levene_p": 0.027, "t_p": 6.492e-12},
    "failure_rate": {"mean": (0.108, 0.047), "levene_p": 0.027, "t_p": 6.492e-12},
    "nav_time": {"mean": (8.084, 7.969), "levene_p": 0.002, "t_p": 4.836e-13},
    "reward": {"mean": (0.311, 0.356), "levene_p": 0.003, "t_p": 5.582e-09},
}

#: Table 3: 500-case test sets with exactly n obstacles, n = 1..10.
TABLE3: dict[int, dict[str, dict[str, float]]] = {
    n: _pairs(row)
    for n, row in [
        (1, "0.994/0.978 0.006/0.022 0.000/0.000 8.238/8.298 0.399/0.389"),
        (2, "0.930/0.932 0.070/0.068 0.000/0.000 8.230/8.011 0.337/0.332"),
        (3, "0.898/0.904 0.102/0.096 0.000/0.000 8.129/7.915 0.306/0.309"),
        (4, "0.880/0.920 0.120/0.080 0.000/0.000 8.084/7.853 0.292/0.321"),
        (5, "0.866/0.945 0.134/0.055 0.000/0.000 8.040/7.856 0.287/0.342"),
        (6, "0.868/0.943 0.132/0.057 0.000/0.000 8.014/7.873 0.259/0.345"),
        (7, "0.858/0.948 0.142/0.052 0.000/0.000 8.026/7.932 0.292/0.350"),
        (8, "0.828/0.964 0.172/0.036 0.000/0.000 8.043/7.941 0.276/0.362"),
        (9, "0.868/0.934 0.132/0.066 0.000/0.000 8.019/7.981 0.300/0.343"),
        (10, "0.896/0.926 0.104/0.074 0.000/0.000 8.016/7.997 0.319/0.343"),
    ]
}

#: Table 4: (P_D, delta in m) -> metrics; 500 cases, 1-10 obstacles.
TABLE4: dict[tuple[float, float], dict[str, dict[str, float]]] = {
    setting: _pairs(row)
    for setting, row in [
        ((0.0, 0.0), "0.890/0.938 0.110/0.062 0.000/0.000 8.089/7.948 0.310/0.342"),
        ((0.1, 0.5), "0.870/0.925 0.130/0.075 0.000/0.000 8.144/7.973 0.295/0.334"),
        ((0.1, 1.0), "0.800/0.910 0.200/0.090 0.000/0.000 8.258/8.030 0.255/0.323"),
        ((0.2, 0.5), "0.870/0.935 0.130/0.065 0.000/0.000 8.124/7.979 0.297/0.334"),
        ((0.2, 1.0), "0.780/0.925 0.220/0.075 0.000/0.000 8.317/8.089 0.237/0.329"),
        ((0.3, 0.5), "0.835/0.885 0.165/0.115 0.000/0.000 8.162/8.003 0.275/0.306"),
        ((0.3, 1.0), "0.705/0.865 0.295/0.135 0.000/0.000 8.363/8.097 0.197/0.292"),
        ((0.4, 0.5), "0.860/0.940 0.140/0.060 0.000/0.000 8.222/8.033 0.288/0.330"),
        ((0.4, 1.0), "0.670/0.900 0.330/0.100 0.000/0.000 8.407/8.164 0.173/0.309"),
    ]
}

#: Table 5: trained on 5 obstacles; seen = 5, unseen = mean of the 1-4 and 6-13 sets.
TABLE5: dict[str, dict[str, dict[str, float]]] = {
    "seen": _pairs("0.902/0.932 0.098/0.068 0.000/0.000 8.311/7.985 0.302/0.329"),
    "unseen": _pairs("0.856/0.925 0.144/0.075 0.000/0.000 8.319/8.049 0.283/0.326"),
}


def _row(text: str) -> dict[str, float]:
    """``"0.876 0.062 0.062 8.443 0.307"`` (one method's five metrics) -> a metrics dict."""
    cells = text.split()
    if len(cells) != len(_KEYS):
        raise ValueError(f"paper row: expected {len(_KEYS)} cells, got {text!r}")
    return {key: float(cell) for key, cell in zip(_KEYS, cells, strict=True)}


#: Table 6: (backbone, state, training scenario) -> metrics. Each backbone trained for
#: N_e = 2000 with its original configuration, tested on 500 cases (1-10 obstacles) of its own
#: training scenario. ``state`` is ``"noncausal"`` (SARL, Crit-LSTM) or ``"causal"`` (CD-...).
TABLE6: dict[tuple[str, str, str], dict[str, float]] = {
    ("sarl", "noncausal", "circle-crossing"): _row("0.876 0.062 0.062 8.443 0.307"),
    ("sarl", "causal", "circle-crossing"): _row("0.928 0.072 0.000 7.939 0.333"),
    ("sarl", "noncausal", "square-crossing"): _row("0.970 0.024 0.006 7.884 0.363"),
    ("sarl", "causal", "square-crossing"): _row("0.984 0.016 0.000 7.798 0.363"),
    ("crit-lstm", "noncausal", "circle-crossing"): _row("0.940 0.060 0.000 7.934 0.341"),
    ("crit-lstm", "causal", "circle-crossing"): _row("0.950 0.050 0.000 7.874 0.343"),
    ("crit-lstm", "noncausal", "square-crossing"): _row("0.972 0.028 0.000 8.007 0.353"),
    ("crit-lstm", "causal", "square-crossing"): _row("0.980 0.020 0.000 7.768 0.361"),
}

#: Table 7: state variant -> metrics, averaged by the paper over its three causal models
#: (CD-DRL-MP, CD-SARL, CD-Crit-LSTM). ``v4`` is the non-causal state.
TABLE7: dict[str, dict[str, float]] = {
    "causal": _row("0.946 0.054 0.000 7.919 0.344"),
    "v1": _row("0.935 0.065 0.000 8.089 0.330"),
    "v2": _row("0.899 0.097 0.003 8.058 0.314"),
    "v3": _row("0.929 0.071 0.000 7.988 0.338"),
    "v4": _row("0.902 0.077 0.021 8.155 0.319"),
    "v5": _row("0.931 0.069 0.000 7.928 0.335"),
    "v6": _row("0.907 0.061 0.033 8.035 0.333"),
}

#: Table 8: method -> metrics over ten 500-case test sets (1-10 obstacles), all on LSTM-RL.
TABLE8: dict[str, dict[str, float]] = {
    "cd": _row("0.938 0.062 0.000 8.084 0.344"),
    "orea": _row("0.888 0.101 0.011 8.409 0.300"),
    "icarl": _row("0.882 0.118 0.000 8.312 0.290"),
}
