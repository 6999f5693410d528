"""The CoNVOI-style baseline: the candidate arcs drawn on the image and the parser of the chosen path."""

import numpy as np
import pytest

from zestnav.errors import InputError
from zestnav.navigation.config import ConvoiConfig
from zestnav.navigation.convoi import PathChoiceRequest, SimulatedPathChoiceOracle, candidate_arcs, parse_path_choice


def test_candidate_arcs_start_at_the_robot_and_fan_around_the_goal():
    cfg = ConvoiConfig(n_candidates=5, length_m=3.0, fan_half_angle_rad=0.6)
    state = np.array([1.0, 2.0, 0.3])
    arcs = candidate_arcs(state, np.array([11.0, 2.0]), cfg)
    assert arcs.shape[0] == 5 and arcs.shape[2] == 3
    np.testing.assert_allclose(arcs[:, 0], np.tile(state, (5, 1)), atol=1e-12)  # every arc starts at the pose
    seg = np.linalg.norm(np.diff(arcs[:, :, :2], axis=1), axis=2).sum(axis=1)
    np.testing.assert_allclose(seg, 3.0, atol=0.11)  # arc length (to the step)
    end_bearing = np.arctan2(arcs[:, -1, 1] - 2.0, arcs[:, -1, 0] - 1.0) - 0.3
    goal_rel = -0.3  # the goal lies straight along +x, the robot heads 0.3 rad left of it
    np.testing.assert_allclose(end_bearing, goal_rel + np.linspace(-0.6, 0.6, 5), atol=1e-9)
    # the heading turns by twice the chord's bearing (a constant-curvature arc)
    np.testing.assert_allclose(arcs[:, -1, 2] - 0.3, 2 * end_bearing, atol=1e-9)
    # a goal behind the robot: the end bearings are clipped to +/- 1.4 rad so every arc starts forward
    back = candidate_arcs(state, np.array([-9.0, 2.0]), cfg)
    back_bearing = np.arctan2(back[:, -1, 1] - 2.0, back[:, -1, 0] - 1.0) - 0.3
    assert np.all(np.abs(back_bearing) <= 1.4 + 1e-9) and np.isclose(np.abs(back_bearing).max(), 1.4)


@pytest.mark.parametrize("text, n, expected", [
    ("3", 5, 2), ("Path 2 looks safest.", 5, 1), ("I pick 7, no wait, 4", 5, 3), ("0 or 9", 5, None),
    ("none of them", 5, None), ("", 5, None),
])
def test_parse_path_choice_takes_the_first_number_in_range(text, n, expected):
    assert parse_path_choice(text, n) == expected


def _request(class_image, path_uv, bearing_err):
    h, w = class_image.shape
    return PathChoiceRequest(np.zeros((h, w, 3), np.uint8), np.zeros((len(path_uv), h, w), bool),
                             np.asarray(bearing_err, dtype=float), class_image,
                             tuple(np.asarray(p, dtype=float) for p in path_uv))


def test_simulated_path_choice_prefers_passable_ground_over_the_goal_bearing():
    cls = np.zeros((40, 60), np.int32)
    cls[:, 30:] = 1  # the right half of the image is mud
    oracle = SimulatedPathChoiceOracle({0: (0.9, 0.05), 1: (0.05, 0.03)}, ConvoiConfig(choice_noise_std=0.0), seed=0)
    left = [(u, 30) for u in range(5, 25)]
    right = [(u, 30) for u in range(35, 55)]
    mixed = [(u, 30) for u in range(20, 34)]  # 4 of 14 poses on mud: the 10th percentile counts them
    ans = oracle.choose(_request(cls, [right, left, mixed], [0.0, 0.6, 0.3]))  # the mud path points at the goal
    assert ans.choice == 1 and ans.latency_s > 0
    assert ans.scores[1] > ans.scores[2] > ans.scores[0]
    # nothing in view: no choice (the answer says so); no class image: a clear error
    none = oracle.choose(_request(cls, [[(-5, 3)], [(70, 90)]], [0.0, 0.0]))
    assert none.choice is None and none.error == "no visible path"
    with pytest.raises(InputError, match="class_image"):
        oracle.choose(PathChoiceRequest(np.zeros((4, 4, 3), np.uint8), np.zeros((1, 4, 4), bool), np.zeros(1)))
