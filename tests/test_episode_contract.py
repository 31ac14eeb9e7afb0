"""The episode's side of the controller contract: wheel outputs of the right shape (or a shape that
broadcasts to it), named refusals otherwise, and observations no controller can change."""

import numpy as np
import pytest

from navbench.algorithms.base import Controller, no_failure
from navbench.episode import Episode, EpisodeError, run_episode, run_episodes
from navbench.world.scenarios import scenario

OUTPUT = {}  # "wheels": callable(batch size) giving what Emitter.act returns


class Emitter(Controller):
    """Drives straight at 2 rad/s, in whatever form OUTPUT says."""

    name = "emitter"

    def act(self, obs):
        return OUTPUT["wheels"](len(obs["pose"])), no_failure(obs)


class PoseWriter(Controller):
    """Drives straight and tries to zero its observation's pose in place."""

    name = "pose_writer"

    def act(self, obs):
        try:
            obs["pose"][:] = 0.0
        except ValueError:
            PoseWriter.refused += 1
        return np.full((len(obs["pose"]), 2), 2.0), no_failure(obs)


class KeyRebinder(Controller):
    """Drives straight and tries to replace its observation's pose."""

    name = "key_rebinder"

    def act(self, obs):
        try:
            obs["pose"] = np.zeros_like(obs["pose"])
        except TypeError:
            KeyRebinder.refused += 1
        return np.full((len(obs["pose"]), 2), 2.0), no_failure(obs)


DURATION = 0.5  #: s


def _path_length(algorithm, n=1, mates=()):
    world = scenario("empty_room")
    eps = [Episode(algorithm, world, duration=DURATION, seed=s) for s in range(n)]
    eps += [Episode(m, world, duration=DURATION, params={"left": 2.0, "right": 2.0}) for m in mates]
    return [r.metrics["path_length_m"] for r in run_episodes(eps)]


@pytest.mark.parametrize("form", [
    lambda n: np.full((n, 2), 2.0),
    lambda n: np.array([2.0, 2.0]),  # broadcasts: every robot the same
    lambda n: np.full((n, 1), 2.0),
    lambda n: [[2.0, 2.0]] * n,  # a list of numbers is numbers
])
def test_outputs_that_broadcast_to_the_rows_are_accepted(form):
    OUTPUT["wheels"] = form
    lengths = _path_length(f"{__name__}:Emitter", n=3)
    assert lengths == pytest.approx([lengths[0]] * 3) and lengths[0] > 0.015  # 2 rad/s x 2 cm x 0.5 s


@pytest.mark.parametrize("form, n", [
    (lambda n: np.full((2, n), 2.0), 3),  # transposed
    (lambda n: np.full((n, 3), 2.0), 3),
    (lambda n: np.full((n + 1, 2), 2.0), 2),
    (lambda n: None, 1),
    (lambda n: "fast", 1),
    (lambda n: np.full((n, 2), np.nan), 2),
])
def test_other_outputs_are_refused_naming_the_controller(form, n):
    OUTPUT["wheels"] = form
    with pytest.raises(EpisodeError, match="'emitter'"):
        _path_length(f"{__name__}:Emitter", n=n)


def test_an_output_that_changes_shape_midway_is_refused():
    OUTPUT["wheels"] = lambda n: np.full((n, 2), 2.0) if Emitter.calls.append(1) or len(Emitter.calls) < 5 \
        else np.full((n, 3), 2.0)
    Emitter.calls = []
    with pytest.raises(EpisodeError, match="'emitter'.*shape \\(2, 3\\)"):
        _path_length(f"{__name__}:Emitter", n=2)


@pytest.mark.parametrize("cls", [PoseWriter, KeyRebinder])
@pytest.mark.parametrize("n, mates", [(1, ()), (2, ("constant",))])  # alone, and beside another controller
def test_no_controller_can_change_a_metric_or_a_mates_input(cls, n, mates):
    cls.refused = 0
    lengths = _path_length(f"{__name__}:{cls.__name__}", n=n, mates=mates)
    assert cls.refused == round(DURATION / 0.032)  # refused at every step
    honest = run_episode(Episode("constant", scenario("empty_room"), duration=DURATION,
                                 params={"left": 2.0, "right": 2.0})).metrics["path_length_m"]
    assert lengths == pytest.approx([honest] * len(lengths), abs=1e-12)  # the paths driven, not the ones written


class Counter(Controller):
    """Drives straight and counts the steps it is asked to act."""

    name = "counter"

    def act(self, obs):
        Counter.calls += 1
        return np.full((len(obs["pose"]), 2), 2.0), no_failure(obs)


def test_a_controller_whose_runs_have_all_ended_stops_acting():
    Counter.calls = 0
    world = scenario("empty_room")
    short = [Episode(f"{__name__}:Counter", world, duration=DURATION, seed=s) for s in range(2)]
    long = Episode("constant", world, duration=4 * DURATION, params={"left": 2.0, "right": 2.0})
    results = run_episodes(short + [long])
    assert Counter.calls == round(DURATION / 0.032)  # not the batch's 4x as many steps
    assert results[2].metrics["sim_time_s"] == pytest.approx(4 * DURATION, abs=0.032)
    alone = run_episode(Episode(f"{__name__}:Counter", world, duration=DURATION, seed=0)).metrics
    assert results[0].metrics["path_length_m"] == alone["path_length_m"]
