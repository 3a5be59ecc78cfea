"""The open-loop decorator gait search (stepladder_env.analysis.decorator_gait)."""

import json

import numpy as np
import pytest

from stepladder_env.analysis import decorator_gait as dg


def _candidates(space, n, seed):
    lo, hi = space.bounds()
    return lo + np.random.default_rng(seed).uniform(size=(n, len(lo))) * (hi - lo)


def test_each_candidate_is_scored_on_its_own_run():
    """A candidate's outcome does not depend on the others in its batch (own window, own
    failure time): scored alone and among others it is the same."""
    space = dg.SearchSpace(omega=4.0, harmonics=2, periods=6)
    X = _candidates(space, 6, seed=1)
    together = dg.run(space, X)
    for i in (0, 3, 5):
        alone = dg.run(space, X[i:i + 1])[0]
        assert alone == together[i]


def test_a_motionless_decorator_stands_and_a_mu_axis_changes_the_walker():
    space = dg.SearchSpace(omega=4.0, harmonics=1, periods=12)
    x = np.array([0.0, 0.0, 0.0, 0.3])  # offset, A_1, φ_1, α
    (o,) = dg.run(space, x[None, :])
    assert o.status == "ok" and o.survived_periods == 12
    assert o.walking["label"] == "stands"
    assert o.walking["net"] == [0.0, 0.0]
    with_mu = dg.SearchSpace(omega=4.0, harmonics=1, mu=(0.5, 1.5))
    assert with_mu.params_of(np.array([0.0, 0.0, 0.0, 0.3, 1.2])).mu == 1.2
    assert with_mu.motion(np.array([0.1, 0.2, 0.3, 0.3, 1.2]))["omega"] == [4.0]


def test_cli_writes_a_report_and_names_a_bad_folder(tmp_path, capsys):
    out = tmp_path / "report.json"
    dg.main(["--random", "6", "--omega", "4", "--harmonics", "2", "--out", str(out)])
    (report,) = json.loads(out.read_text())
    assert report["n"] == 6 and sum(report["outcomes"].values()) == 6
    with pytest.raises(SystemExit) as e:
        dg.main(["--random", "2", "--out", str(tmp_path / "missing" / "r.json")])
    assert e.value.code == 2
    assert "does not exist" in capsys.readouterr().err
