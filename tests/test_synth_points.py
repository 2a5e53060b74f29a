"""synth --point: extra tracked points as <name>_x, <name>_y columns and a [points] entry, from the model."""

import json

import numpy as np
from tracking_sets import TIP

from werofi_cg.cli import synth as synth_cli
from werofi_cg.cli.common import run
from werofi_cg.measurements.dataset import load_dataset
from werofi_cg.measurements.synth import Spec, make_dataset
from werofi_cg.model.points import point_tracks
from werofi_cg.model.simulation import simulate

RUN = Spec("f2.00", 2.0, heading=0.5, duration=8.0)


def test_points_are_the_models_with_their_own_noise_and_leave_the_marker_alone(tmp_path, model):
    plain = load_dataset(make_dataset(tmp_path / "plain", [RUN], {}, noise=0.001, seed=2))
    tipped = load_dataset(
        make_dataset(tmp_path / "tip", [RUN], {}, noise=0.001, seed=2, points=(TIP,), point_noise=0.003)
    )
    e0, e = plain.experiments[0], tipped.experiments[0]
    np.testing.assert_array_equal(e.x, e0.x)  # the points' noise is a stream of its own
    assert tipped.points == {"tail_tip": TIP}
    swim = simulate(frequency=2.0, amplitude=0.085, bias=0.0, duration=8.0, rate=50.0, step=1 / 300, heading0=0.5)
    clean = point_tracks(model, swim.states, swim.p, [TIP])[:, 0]
    noise = e.points["tail_tip"] - clean
    assert abs(np.std(noise) / 0.003 - 1) < 0.1 and abs(np.mean(noise)) < 5e-4
    truth = json.loads((tmp_path / "tip" / "synth.json").read_text())
    assert truth["points"] == [{"name": "tail_tip", "link": 3, "at": [0.1355, 0.0]}] and truth["point_noise_m"] == 0.003
    assert "--point tail_tip=3:0.1355,0.0" in truth["command"]


def test_the_command_line(tmp_path, capsys):
    out = tmp_path / "set"
    argv = ["--out", str(out), "--experiment", "f=2,duration=6", "--point", "tail_tip=3:0.1355,0", "--point-noise", "0"]
    assert run(synth_cli.main, argv) == 0
    assert (out / "f2.00.csv").read_text().splitlines()[0] == "t,x,y,tail_tip_x,tail_tip_y"
    bad = ["--out", str(tmp_path / "b"), "--experiment", "f=2", "--point", "spine=2:0.04,0"]
    assert run(synth_cli.main, bad) == 2
    assert "link 2 (L2) bends" in capsys.readouterr().err and not (tmp_path / "b").exists()
